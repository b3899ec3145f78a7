"""Every command the README and the manual print runs as printed, and exits as its page says.

The convention, for README.md and docs/*.md:

- Commands are the lines of fenced ``sh`` blocks (a line ending in a backslash continues on the next); other
  blocks (``text``, ``console``, ``toml``, ``python``, untagged) are shown, not run.
- A line that starts with ``.venv/bin/run-bench`` or ``run-bench`` is run: the page's commands in order, in a
  fresh copy of the repository for each page (git's tracked and untracked, not ignored, files; its ``.venv`` a
  link to the project's, by absolute path, so that ``.venv/bin/run-bench`` resolves as printed), without a
  shell: one command a line, no pipes, redirections or ``&&``.  ``BROWSER=true`` keeps the lab from opening a
  browser here.
- ``make`` lines are not run: they set up and run everything (``make test`` is this suite, ``make docs`` the
  first test of tests/test_docs.py, ``make bench`` and ``make sweep`` the commands the pages print).
- The exit status a command must have is 0, unless its line's comment says ``exits N``.  A command another page
  printed before (the same words and settings; pages in the order README.md, docs/ by name) runs once, there:
  the pages' commands stand alone, each on the shipped files and its own outputs.
- A line whose comment says ``placeholder`` names something of the reader's (``mine.exr``, ``my.frag``,
  ``head-node``): it is not run.  A line whose comment says ``until Ctrl-C`` serves: it runs until it prints its
  first line (the address), then gets SIGINT and must exit 130.
- An HTML comment just before a block, ``<!-- docs-commands: ... -->``, which the rendered page does not show:
  ``OPTIONS`` (say ``--resolution 32x32 --spp 4``): the page allows small settings; each option is appended to
  every command of the block whose parser has it, overriding the printed one (argparse keeps the last), except
  ``--resolution`` to a command with references (``--update-references``, ``--compare-references``: rendered at
  each scene's own resolution) and ``--spp`` to ``--compare-references`` (its z-tests need the printed
  samples); ``as printed``: nothing appended (as with no comment); ``not run: WHY``: the block is not run, WHY
  names what tests it instead; ``file NAME``: the block (of any language) is written to NAME in the copy before
  the page's commands run (the page says to save it there).

Every other line of an ``sh`` block must be a comment or blank, so that nothing is left out unnoticed.
"""

from __future__ import annotations

import importlib
import os
import re
import select
import shlex
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from bench.cli import SUBCOMMANDS, build_parser

ROOT = Path(__file__).parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"(?:^<!-- docs-commands: (?P<note>[^\n]*?) -->\n)?^```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^```$",
                   re.M | re.S)  # fmt: skip
RUNNERS = (".venv/bin/run-bench", "run-bench")
COMMAND_TIMEOUT = 300


@dataclass
class Command:
    where: str  # page:line
    printed: str
    argv: list[str]
    status: int = 0
    serves: bool = False


@dataclass
class Plan:
    files: dict[str, str] = field(default_factory=dict)
    commands: list[Command] = field(default_factory=list)
    left_out: list[tuple[str, str]] = field(default_factory=list)  # (where, why)


def logical_lines(body: str, first: int) -> list[tuple[int, str]]:
    """(line number, line) with backslash continuations joined."""
    out, pending, start = [], "", first
    for i, line in enumerate(body.split("\n")):
        if not pending:
            start = first + i
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        out.append((start, pending + line))
        pending = ""
    return out


def options_of(tokens: list[str]) -> dict[str, bool]:
    """The options the command's parser has: option -> whether it takes a value."""
    parser = build_parser()
    if len(tokens) > 1 and tokens[1] in SUBCOMMANDS:
        parser = importlib.import_module(SUBCOMMANDS[tokens[1]][0]).build_parser()
    return {opt: action.nargs != 0 for opt, action in parser._option_string_actions.items()}


def small(tokens: list[str], settings: list[str]) -> list[str]:
    """Of ``settings`` (options, each followed by its value if it has one), those the command takes, as the
    module docstring says."""
    taken = options_of(tokens)
    references = {"--update-references", "--compare-references"} & set(tokens)
    out, i = [], 0
    while i < len(settings):
        option = settings[i]
        value = settings[i + 1 : i + 2] if i + 1 < len(settings) and not settings[i + 1].startswith("--") else []
        i += 1 + len(value)
        if option not in taken or (option == "--resolution" and references):
            continue
        if option == "--spp" and "--compare-references" in tokens:
            continue
        out += [option, *value]
    return out


def plan(page: Path, seen: dict[tuple[str, ...], str]) -> Plan:
    """The page's files and commands; ``seen``: the commands of the pages before, and where they are."""
    text = page.read_text(encoding="utf-8")
    name = page.relative_to(ROOT).as_posix()
    result = Plan()
    for block in BLOCK.finditer(text):
        note, lang, body = block.group("note") or "", block.group("lang"), block.group("body")
        first = text[: block.start("body")].count("\n") + 1
        if note.startswith("file "):
            result.files[note.removeprefix("file ").strip()] = body
            continue
        if lang != "sh":
            continue
        if note.startswith("not run: "):
            result.left_out.append((f"{name}:{first}", note.removeprefix("not run: ")))
            continue
        settings = [] if note in ("", "as printed") else shlex.split(note)
        for number, line in logical_lines(body.rstrip("\n"), first):
            where, stripped = f"{name}:{number}", line.strip()
            if not stripped or stripped.startswith("#"):
                continue
            comment = m.group(1) if (m := re.search(r"\s#\s(.*)$", stripped)) else ""
            tokens = shlex.split(stripped, comments=True)
            if tokens[0] == "make":
                result.left_out.append((where, "a make target"))
                continue
            assert tokens[0] in RUNNERS, f"{where}: not a command the convention knows: {stripped}"
            assert not {"|", ">", ">>", "<", "&&", ";", "||"} & set(tokens), f"{where}: one command a line: {stripped}"
            if "placeholder" in comment:
                result.left_out.append((where, "a placeholder"))
                continue
            status = int(m.group(1)) if (m := re.search(r"\bexits (\d+)\b", comment)) else 0
            argv = [*tokens, *small(tokens, settings)]
            if (before := seen.setdefault(tuple(argv), where)) != where:
                result.left_out.append((where, f"run on {before}"))
                continue
            result.commands.append(Command(where, stripped, argv, status, "until Ctrl-C" in comment))
    return result


def copy_of_the_repository(to: Path) -> Path:
    listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                            capture_output=True, check=True).stdout.decode().split("\0")  # fmt: skip
    for name in filter(None, listed):
        source = ROOT / name
        if source.is_file() and not source.is_symlink():
            (to / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, to / name)
    (to / ".venv").symlink_to((ROOT / ".venv").resolve())
    return to


def serve_until_ctrl_c(argv: list[str], cwd: Path, env: dict) -> tuple[int, str]:
    proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 120)
        first = proc.stdout.readline() if ready else ""
        if not first:
            proc.kill()
            return -1, f"no first line: {proc.stderr.read()[-1500:]}"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        return proc.returncode, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def run(command: Command, cwd: Path, env: dict) -> tuple[int, str]:
    runner = ROOT / ".venv" / "bin" / "run-bench" if command.argv[0] == "run-bench" else cwd / command.argv[0]
    argv = [str(runner), *command.argv[1:]]
    if command.serves:
        return serve_until_ctrl_c(argv, cwd, env)
    proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=COMMAND_TIMEOUT)
    return proc.returncode, (proc.stderr or proc.stdout)[-1500:]


SEEN: dict[tuple[str, ...], str] = {}
PLANS = {page.relative_to(ROOT).as_posix(): plan(page, SEEN) for page in PAGES}


@pytest.mark.parametrize("page", [name for name, p in PLANS.items() if p.commands])
def test_the_pages_commands_run_as_printed(page, tmp_path):
    work = copy_of_the_repository(tmp_path / "repo")
    for name, text in PLANS[page].files.items():
        (work / name).write_text(text, encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "BENCH_VARIANT")} | {"BROWSER": "true"}
    wrong = []
    for command in PLANS[page].commands:
        started = time.perf_counter()
        status, said = run(command, work, env)
        expected = 130 if command.serves else command.status
        if status != expected:
            seconds = time.perf_counter() - started
            wrong.append(f"{command.where}: {command.printed}\n  ran {shlex.join(command.argv)}: exit {status}, "
                         f"the page says {expected} ({seconds:.1f} s)\n  {said.strip()}")  # fmt: skip
    assert wrong == [], "\n".join(wrong)


def test_the_convention_finds_what_the_pages_print():
    """The pages' commands are found as the docstring says: what is run, with what, and what is left out."""
    commands = {c.where.split(":")[0]: [] for p in PLANS.values() for c in p.commands}
    for p in PLANS.values():
        for c in p.commands:
            commands[c.where.split(":")[0]].append(c)
    assert sum(len(p.commands) for p in PLANS.values()) >= 30
    (program,) = commands["docs/programs.md"]
    assert program.status == 1 and program.argv[-1] == "point-sphere"  # continued over a backslash
    assert {c.argv[1] for c in commands["docs/lab.md"] if c.serves} == {"lab"}
    first = commands["docs/run-bench.md"][0]
    assert first.argv == [".venv/bin/run-bench", "--resolution", "32x32", "--spp", "4"]
    update = next(c for c in commands["docs/run-bench.md"] if "--update-references" in c.argv)
    assert "--resolution" not in update.argv and update.argv[-2:] == ["--spp", "4"]
    compare = next(c for c in commands["docs/run-bench.md"] if "--compare-references" in c.argv)
    assert compare.argv[-2:] == ["--spp", "32"]  # the printed samples kept
    perf = next(c for c in commands["docs/run-bench.md"] if c.argv[1:2] == ["perf"])
    assert perf.argv == [".venv/bin/run-bench", "perf", "--quick"]
    assert "GRID.toml" in PLANS["docs/sweep.md"].files
    left_out = {why for p in PLANS.values() for _, why in p.left_out}
    assert {"a placeholder", "a make target"} <= left_out
    assert "run on docs/run-bench.md:" in " ".join(why for _, why in PLANS["docs/sweep.md"].left_out)
