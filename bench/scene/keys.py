"""Scene keys: a value of a scene file named by its dotted key, as the sweep, the fit and the lab name it.

``lights[0].quadratic_attenuation``, ``lights[0].position[1]``, ``shapes[0].material.shininess``,
``camera.eye``: table names and array indices, a name quoted where TOML would quote it
(``materials."gold leaf".diffuse[2]``).  ``set_value`` sets a value in a scene file's TOML data, which the
loader (``scene_from_dict``) then checks as it checks a file's values.
"""

from __future__ import annotations

import re
from typing import Any

from bench.base.messages import key as shown_key
from bench.base.messages import shown

_SEGMENT = re.compile(r'(?:([A-Za-z0-9_-]+)|"([^"\\]*)")((?:\[[0-9]{1,6}\])*)')


def parse_key(text: Any) -> list[str | int]:
    """A dotted key as its segments: table names (str) and array indices (int); ValueError when malformed."""
    if not isinstance(text, str) or not text:
        raise ValueError(f"expected a dotted key such as lights[0].position, got {shown(text)}")
    segments: list[str | int] = []
    pos = 0
    while True:
        m = _SEGMENT.match(text, pos)
        if not m:
            raise ValueError(f"expected a dotted key such as lights[0].position, got {shown(text)}")
        segments.append(m.group(1) if m.group(1) is not None else m.group(2))
        segments += [int(i) for i in re.findall(r"\[([0-9]+)\]", m.group(3))]
        pos = m.end()
        if pos == len(text):
            return segments
        if text[pos] != ".":
            raise ValueError(f"expected a dotted key such as lights[0].position, got {shown(text)}")
        pos += 1


def key_text(segments: list[str | int]) -> str:
    """Segments written back as a dotted key (names quoted where TOML would quote them)."""
    out = ""
    for s in segments:
        out += f"[{s}]" if isinstance(s, int) else ("." if out else "") + shown_key(s)
    return out


def set_value(data: dict[str, Any], segments: list[str | int], value: Any) -> None:
    """Set ``value`` at ``segments`` in scene TOML ``data`` (in place); ValueError saying what does not exist.

    Missing tables are made (their fields take the loader's defaults); a material given by name becomes
    an inline table based on it, so ``shapes[0].material.shininess`` works on ``material = "gold"``.
    Array entries must exist: a sweep changes the base scene's lights and shapes, it adds none.
    """
    here: Any = data
    for i, seg in enumerate(segments):
        last = i == len(segments) - 1
        where = key_text(segments[: i + 1])
        if isinstance(seg, int):
            if not isinstance(here, list):
                raise ValueError(f"{key_text(segments[:i])} is not an array in the base scene")
            if seg >= len(here):
                owner = key_text(segments[:i])
                noun = {"lights": ("light", "lights"), "shapes": ("shape", "shapes")}.get(owner, ("entry", "entries"))
                raise ValueError(f"{where} does not exist: the base scene has {len(here)} {noun[len(here) != 1]}")
            if last:
                here[seg] = value
                return
            here = here[seg]
            continue
        if not isinstance(here, dict):
            raise ValueError(f"{key_text(segments[:i])} is not a table in the base scene")
        if last:
            here[seg] = value
            return
        nxt = segments[i + 1]
        if seg not in here:
            if isinstance(nxt, int):
                raise ValueError(f"{where} is not in the base scene: set the whole {where} rather than an entry")
            here[seg] = {}
        elif seg in ("material", "back_material") and isinstance(here[seg], str) and isinstance(nxt, str):
            here[seg] = {"base": here[seg]}  # a named material, changed field by field
        here = here[seg]
