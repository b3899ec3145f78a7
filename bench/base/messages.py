"""Error messages that stay one printable, bounded line whatever the input holds.

Scene files, manifests and command lines can hold anything: a key with a
newline, a value with an escape sequence that clears the terminal, an array of
a million numbers.  Messages quote such input only through these helpers:
``shown`` (a value, repr-like, truncated), ``key`` (a table key), ``shown_path``
(a file name), ``listing`` (a list of allowed names) and, last of all,
``one_line`` (a whole message, as the command line prints it).

``BadInput`` is the base of every error the user can fix by changing what
they gave (a scene, a file, an option, the output folder, the machine's
backend): the command line prints its message as one line and exits 2
(``bench.run.command``), whatever stage raised it.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

VALUE_LIMIT = 80  # characters of an echoed value
KEY_LIMIT = 40  # characters of an echoed key
PATH_LIMIT = 160  # characters of an echoed file name (its end is kept: the file's own name)
LINE_LIMIT = 500  # characters of a whole message
ELLIPSIS = "..."
_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


class BadInput(Exception):
    """Input the user can fix; its message names the file and key, or the option, in one line."""


def escape(text: str) -> str:
    """``text`` with every non-printable character (controls, line separators, ESC) as a backslash escape."""
    if text.isprintable():
        return text
    out = []
    for ch in text:
        if ch.isprintable():
            out.append(ch)
        elif ch in _NAMED:
            out.append(_NAMED[ch])
        elif ord(ch) < 0x100:
            out.append(f"\\x{ord(ch):02x}")
        elif ord(ch) < 0x10000:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(f"\\U{ord(ch):08x}")
    return "".join(out)


def truncate(text: str, limit: int) -> str:
    """``text`` cut to at most ``limit`` characters, the cut marked with an ellipsis."""
    return text if len(text) <= limit else text[: max(limit - len(ELLIPSIS), 0)] + ELLIPSIS


def shown(value: Any, limit: int = VALUE_LIMIT) -> str:
    """A value as a message quotes it: like repr (TOML's true/false), printable, at most ``limit`` characters.

    Nested and huge values cost no more than ``limit``: lists and tables are
    written only as far as the limit reaches, strings are cut before quoting.
    """
    parts: list[str] = []
    budget = [limit + 1]  # one more than fits, so that a cut shows

    def put(text: str) -> bool:
        parts.append(text[: budget[0]])
        budget[0] -= len(text)
        return budget[0] > 0

    def walk(v: Any, depth: int) -> bool:
        if isinstance(v, bool):
            return put("true" if v else "false")
        if isinstance(v, int):
            return put(repr(v) if v.bit_length() <= 200 else f"{'-' if v < 0 else ''}<a {v.bit_length()}-bit integer>")
        if isinstance(v, str):
            return put(escape(repr(v[: budget[0] + 2])))
        if isinstance(v, (list, tuple, dict)):
            if depth > 8:
                return put("[...]" if not isinstance(v, dict) else "{...}")
            is_dict = isinstance(v, dict)
            if not put("{" if is_dict else "["):
                return False
            for i, item in enumerate(v.items() if is_dict else v):
                if i and not put(", "):
                    return False
                if is_dict:
                    if not (put(key(item[0])) and put(" = ") and walk(item[1], depth + 1)):
                        return False
                elif not walk(item, depth + 1):
                    return False
            return put("}" if is_dict else "]")
        return put(escape(repr(v)[: budget[0]]))

    walk(value, 0)
    return truncate("".join(parts), limit)


def key(name: Any) -> str:
    """A table key as a message names it: bare if TOML would write it bare, else quoted and escaped."""
    if isinstance(name, str) and _BARE_KEY.fullmatch(name) and len(name) <= KEY_LIMIT:
        return name
    if isinstance(name, str):
        inner = escape(truncate(name, KEY_LIMIT)).replace('"', '\\"')
        return f'"{inner}"'
    return shown(name, KEY_LIMIT)


def shown_path(path: str | Path, limit: int = PATH_LIMIT) -> str:
    """A file name as a message names it: printable, and if long, its end (where the file's own name is)."""
    text = escape(str(path))
    return text if len(text) <= limit else ELLIPSIS + text[-(limit - len(ELLIPSIS)) :]


def listing(names: Iterable[Any], limit: int = 12, show: Callable[[Any], str] | None = None) -> str:
    """Names joined with commas, at most ``limit`` of them (then how many more), each written by ``show`` (``key``)."""
    names = [(show or key)(n) for n in names]
    more = len(names) - limit
    return ", ".join(names[:limit]) + (f" and {more} more" if more > 0 else "")


def one_line(message: Any, limit: int = LINE_LIMIT) -> str:
    """A whole message as one printable line of at most ``limit`` characters."""
    return truncate(escape(str(message)), limit)
