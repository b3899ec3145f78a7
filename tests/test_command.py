"""Every run-bench command refuses a bad option the same way (``bench.run.command``): one line on standard error,
the same words in every command apart from its name, and exit status 2, before anything is imported or run."""

from __future__ import annotations

import pytest

from bench.cli import PROG, SUBCOMMANDS
from bench.cli import main as run_bench

# The commands that path-trace take --spp; perf's sample counts are --terms-spp and --e2e-spp.
SPP_OPTION = {"": "--spp", "shader": "--spp", "compare-image": "--spp", "fit": "--spp", "sweep": "--spp",
              "perf": "--e2e-spp"}  # fmt: skip
NO_SPP = ("lab", "import", "laws", "export")  # the lab path-traces to the default run's target; the others do not
COMMANDS = sorted([*SPP_OPTION, *NO_SPP])
# Positional arguments that parse (nothing is opened before the options are checked).
POSITIONALS = {"": (), "shader": ("my.frag",), "compare-image": ("my.exr", "--scene", "point-sphere"),
               "fit": ("point-sphere",), "sweep": ("grid.toml",), "perf": (), "lab": ("point-sphere",),
               "import": ("model.obj",), "laws": (), "export": ("point-sphere", "--out", "x.glb")}  # fmt: skip


def refusal(capsys: pytest.CaptureFixture[str], name: str, *argv: str) -> str:
    """The one line that ``run-bench NAME ARGV`` prints, checked to be one line with exit status 2."""
    with pytest.raises(SystemExit) as exit_info:
        run_bench([name, *argv] if name else list(argv))
    captured = capsys.readouterr()
    assert exit_info.value.code == 2
    assert captured.out == ""
    assert captured.err.endswith("\n") and captured.err.count("\n") == 1, captured.err
    return captured.err.strip()


def test_every_subcommand_is_covered():
    assert set(COMMANDS) == {"", *SUBCOMMANDS}


@pytest.mark.parametrize("value", ["1", "0.5", "65537", "many"])
def test_a_bad_spp_reads_the_same_in_every_command(capsys, value):
    messages = {}
    for name in SPP_OPTION:
        prog = f"{PROG} {name}".strip()
        line = refusal(capsys, name, SPP_OPTION[name], value)
        assert line.startswith(f"{prog}: {SPP_OPTION[name]}: "), line
        assert line.endswith(f"(see {prog} --help)"), line
        messages[name] = line.removeprefix(f"{prog}: {SPP_OPTION[name]}: ").removesuffix(f"(see {prog} --help)")
    assert len(set(messages.values())) == 1, messages
    assert f"got {value!r}" in messages[""]
    assert "[2, 65536]" in messages[""]


def test_an_unknown_option_reads_the_same_in_every_command(capsys):
    messages = set()
    for name in COMMANDS:
        prog = f"{PROG} {name}".strip()
        line = refusal(capsys, name, *POSITIONALS[name], "--bogus")
        assert line.startswith(f"{prog}: ") and line.endswith(f"(see {prog} --help)"), line
        messages.add(line.removeprefix(f"{prog}: ").removesuffix(f"(see {prog} --help)"))
    assert len(messages) == 1, messages
    assert "--bogus" in messages.pop()


SEED = ("", "compare-image", "fit", "sweep", "lab")  # the commands that take --seed and --resolution
RESOLUTION = (("", "--resolution"), ("shader", "--resolution"), ("fit", "--resolution"), ("sweep", "--resolution"),
              ("perf", "--e2e-resolution"), ("lab", "--resolution"))  # fmt: skip


def test_a_bad_seed_reads_the_same_in_every_command(capsys):
    lines = {refusal(capsys, name, "--seed=-1").removeprefix(f"{PROG} {name}".strip()) for name in SEED}
    assert len({line.split(" (see ")[0] for line in lines}) == 1, lines
    assert "got '-1'" in lines.pop()


def test_a_bad_resolution_reads_the_same_in_every_command(capsys):
    lines = set()
    for name, option in RESOLUTION:
        line = refusal(capsys, name, option, "0x5")
        lines.add(line.removeprefix(f"{PROG} {name}".strip() + f": {option}").split(" (see ")[0])
    assert len(lines) == 1, lines
    line = lines.pop()
    assert "expected WIDTHxHEIGHT" in line and "got '0x5'" in line
