"""--out: run-bench replaces only what it wrote, refuses the rest before rendering, one run at a time, and
leaves no temporary or half-written file after SIGINT or SIGTERM at any point (real processes where it matters)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.base.files import Interrupted, interrupts_raise, uninterrupted
from bench.cli import main
from bench.io import outdir
from bench.io.outdir import MANIFEST, MARKER, OutputError, OutputsBusy, check_replaceable, lock_outputs
from bench.run import outputs
from bench.run import scene as pipeline
from bench.tools.perf import main as perf_main

ROOT = Path(__file__).parent.parent
TINY = ["--resolution", "16x16", "--spp", "2", "--quiet"]
CLI = [sys.executable, "-m", "bench.cli"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def scene_file(folder: Path, stem: str) -> Path:
    """A copy of scenes/point-sphere.toml called ``stem``.toml."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{stem}.toml"
    path.write_text((ROOT / "scenes" / "point-sphere.toml").read_text())
    return path


def snapshot(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: file contents, link targets, folders."""
    if not folder.exists():
        return {}
    found: dict[str, bytes | str] = {}
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder).as_posix()
        found[rel] = f"-> {os.readlink(path)}" if path.is_symlink() else path.read_bytes() if path.is_file() else "dir"
    return found


def leftovers(folder: Path) -> list[str]:
    """Lock files, staging folders and temporary files run-bench may have left under ``folder``."""
    return [p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.name.startswith(".run-bench.")
            or ".tmp" in p.name]  # fmt: skip


def one_line(err: str) -> str:
    err = err.strip()
    assert err.count("\n") == 0, err
    return err


@pytest.fixture
def no_rendering(monkeypatch):
    """Refusals must come before any rendering: rendering fails the test."""

    def render(*_args, **_kwargs):
        raise AssertionError("rendered before refusing")

    monkeypatch.setattr(pipeline, "run_scene", render)


# ---------------------------------------------------------------------------
# Only its own outputs


def test_a_user_folder_named_like_a_scene_is_refused_untouched(tmp_path, capsys, no_rendering):
    out = tmp_path / "out"
    (out / "docs").mkdir(parents=True)
    (out / "docs" / "thesis.tex").write_text("\\documentclass{book}\n")
    before = snapshot(out)
    assert main([str(scene_file(tmp_path, "docs")), "--out", str(out), *TINY]) == 2
    assert one_line(capsys.readouterr().err) == (
        f"run-bench: {out / 'docs'}: exists and was not written by run-bench; remove it or choose another --out"
    )
    assert snapshot(out) == before  # nothing written, not even the lock file


def test_a_previous_output_is_replaced_and_nothing_else(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "notes").mkdir(parents=True)
    (out / "notes" / "todo.txt").write_text("mine")
    (out / ".gitkeep").write_text("")
    scene = str(scene_file(tmp_path, "ball"))
    assert main([scene, "--out", str(out), *TINY, "--seed", "1"]) == 0
    marker = json.loads((out / "ball" / MARKER).read_text())
    assert marker["files"] == ["gl.png", "index.html", "physical.png", "render.exr"]
    assert json.loads((out / MANIFEST).read_text())["files"] == ["index.html", "results.json"]
    assert main([scene, "--out", str(out), *TINY, "--seed", "2"]) == 0
    assert json.loads((out / "results.json").read_text())["settings"]["seed"] == 2
    assert (out / "ball" / "render.exr").is_file() and (out / "ball" / MARKER).is_file()
    assert (out / "notes" / "todo.txt").read_text() == "mine" and (out / ".gitkeep").exists()
    assert sorted(p.name for p in out.iterdir()) == [".gitkeep", "ball", "index.html", "notes", "results.json",
                                                     MANIFEST]  # fmt: skip
    assert leftovers(out) == []
    capsys.readouterr()

    # A file the user added to a marked folder is not run-bench's either: the folder is no longer replaced.
    (out / "ball" / "notes.txt").write_text("keep me")
    assert main([scene, "--out", str(out), *TINY]) == 2
    assert f"{out / 'ball' / 'notes.txt'}: was not written by run-bench" in one_line(capsys.readouterr().err)
    assert (out / "ball" / "notes.txt").read_text() == "keep me"


def _symlinked_folder(out: Path, tmp_path: Path) -> Path:
    target = tmp_path / "elsewhere"
    target.mkdir()
    (target / "precious.txt").write_text("x")
    (out / "ball").symlink_to(target)
    return out / "ball"


@pytest.mark.parametrize(
    "case",
    ["index.html of the user", "symlinked scene folder", "symlinked results.json", "out is a file",
     "under a file", "bad manifest", "stem results.json", "stem .run-bench.tmp", "same stem twice", "bad perf.json"],
)  # fmt: skip
def test_anything_else_in_the_way_is_refused_before_rendering(case, tmp_path, capsys, no_rendering):
    out = tmp_path / "out"
    out.mkdir()
    scenes = [scene_file(tmp_path, "ball")]
    if case == "index.html of the user":
        (out / "index.html").write_text("<p>my homepage</p>")
        named = out / "index.html"
    elif case == "symlinked scene folder":
        named = _symlinked_folder(out, tmp_path)
    elif case == "symlinked results.json":
        (tmp_path / "mine.json").write_text("{}")
        (out / "results.json").symlink_to(tmp_path / "mine.json")
        named = out / "results.json"
    elif case == "out is a file":
        out.rmdir()
        out.write_text("a file")
        named = out
    elif case == "under a file":
        out.rmdir()
        out.write_text("a file")
        named = out = out / "sub"
    elif case == "bad manifest":
        (out / MANIFEST).write_text("my own notes")
        named = out / MANIFEST
    elif case == "stem results.json":
        scenes = [scene_file(tmp_path, "results.json")]
        named = scenes[0]
    elif case == "stem .run-bench.tmp":
        scenes = [scene_file(tmp_path, ".run-bench.tmp.1")]
        named = scenes[0]
    elif case == "same stem twice":
        scenes.append(scene_file(tmp_path / "other", "ball"))
        named = scenes[1]
    else:
        (out / "perf.json").write_text("{not json")
        named = out / "perf.json"
    before = snapshot(tmp_path)
    assert main([*map(str, scenes), "--out", str(out), *TINY]) == 2
    err = one_line(capsys.readouterr().err)
    assert err.startswith(f"run-bench: {named}: "), err
    assert snapshot(tmp_path) == before


def test_check_replaceable_accepts_only_what_run_bench_wrote(tmp_path):
    check_replaceable(tmp_path / "missing", ["a", "index.html"])  # nothing there yet
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / MARKER).write_text(json.dumps({"format": outdir.MARKER_FORMAT, "files": ["x.png"]}))
    (tmp_path / "a" / "x.png").write_bytes(b"")
    check_replaceable(tmp_path, ["a"])
    (tmp_path / "a" / "x.png").unlink()
    (tmp_path / "a" / "x.png").symlink_to("/etc/passwd")  # a link where run-bench's file was
    with pytest.raises(OutputError, match="is a symbolic link"):
        check_replaceable(tmp_path, ["a"])
    (tmp_path / "index.html").write_text("")
    with pytest.raises(OutputError, match=r"index\.html: exists and was not written by run-bench"):
        check_replaceable(tmp_path, ["index.html"])
    (tmp_path / MANIFEST).write_text(json.dumps({"format": outdir.MANIFEST_FORMAT, "files": ["index.html"]}))
    check_replaceable(tmp_path, ["index.html"])


def test_perf_refuses_a_perf_json_it_did_not_write(tmp_path, capsys, monkeypatch):
    import bench.tools.perf

    monkeypatch.setattr(bench.tools.perf, "run", lambda *_a, **_k: pytest.fail("measured before refusing"))
    (tmp_path / "perf.json").write_text("{}")
    assert perf_main(["--quick", "--out", str(tmp_path)]) == 2
    assert one_line(capsys.readouterr().err) == (
        f"run-bench perf: {tmp_path / 'perf.json'}: exists and was not written by run-bench; "
        "remove it or choose another --out"
    )


def test_a_failed_run_leaves_no_out_folder_it_made(tmp_path, capsys, monkeypatch):
    def fail(*_args, **_kwargs):
        raise OSError("disk on fire")

    monkeypatch.setattr(pipeline, "run_scene", fail)
    out = tmp_path / "new" / "out"
    assert main([str(scene_file(tmp_path, "ball")), "--out", str(out), *TINY]) == 2
    assert "disk on fire" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


# ---------------------------------------------------------------------------
# One run at a time

HOLDER = """
import sys
from bench.io.outdir import lock_outputs
with lock_outputs(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()  # until the test closes it
"""


@pytest.fixture
def holder(tmp_path):
    """Another process holding the lock on tmp_path/out until the test closes its stdin."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, cwd=ROOT, env=ENV)  # fmt: skip
    assert proc.stdout.readline() == "locked\n"
    yield out, proc
    proc.stdin.close()
    proc.wait(timeout=30)


def test_a_second_run_on_the_same_out_exits_2_at_once(holder, tmp_path):
    out, proc = holder
    started = time.monotonic()
    run = subprocess.run([*CLI, str(scene_file(tmp_path, "ball")), "--out", str(out), *TINY], capture_output=True,
                         text=True, cwd=ROOT, env=ENV, timeout=120)  # fmt: skip
    assert run.returncode == 2
    assert one_line(run.stderr) == (
        f"run-bench: {out}: in use by another run-bench (pid {proc.pid}); wait for it to finish, or use --wait"
    )
    assert time.monotonic() - started < 30  # at once: no rendering
    assert sorted(p.name for p in out.iterdir()) == [outdir.LOCK]  # the holder's lock file, nothing else
    with pytest.raises(OutputsBusy), lock_outputs(out):  # and within this process too
        pass


def test_wait_waits_for_the_other_run(holder, tmp_path):
    out, proc = holder
    run = subprocess.Popen([*CLI, str(scene_file(tmp_path, "ball")), "--out", str(out), "--wait", *TINY[:-1]],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV)  # fmt: skip
    try:
        assert run.stderr.readline().startswith(f"Waiting for the run-bench (pid {proc.pid})")
        time.sleep(1.0)
        assert run.poll() is None and not (out / "results.json").exists()
        proc.stdin.close()  # the other run ends
        _, err = run.communicate(timeout=120)
        assert run.returncode == 0, err
    finally:
        if run.poll() is None:
            run.kill()
    assert (out / "results.json").is_file() and (out / "ball" / "render.exr").is_file()
    assert leftovers(out) == []


def test_the_lock_file_goes_with_the_lock_and_a_waiter_takes_the_new_one(tmp_path):
    out = tmp_path / "out"
    with lock_outputs(out):
        assert (out / outdir.LOCK).read_text() == f"{os.getpid()}\n"
        with lock_outputs(out):  # reentrant within a process
            pass
        assert (out / outdir.LOCK).exists()
    assert not out.exists()  # made for the lock, left empty: removed again


def test_a_killed_runs_staging_folder_goes_when_the_lock_is_next_taken(tmp_path):
    stale = tmp_path / f"{outdir.STAGING_PREFIX}99999.0"  # what SIGKILL leaves: no handler runs
    (stale / "ball").mkdir(parents=True)
    (stale / "ball" / "render.exr").write_bytes(b"half")
    (tmp_path / ".run-bench-notes").write_text("a name close to run-bench's, but not its")
    with lock_outputs(tmp_path):
        assert not stale.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".run-bench-notes"]


# ---------------------------------------------------------------------------
# Interrupts


def test_interrupts_raise_once_and_wait_out_uninterrupted_blocks():
    with interrupts_raise():
        with pytest.raises(Interrupted) as info:
            signal.raise_signal(signal.SIGTERM)
        assert info.value.exit_code == 143
        signal.raise_signal(signal.SIGINT)  # ignored while the first unwinds
    with interrupts_raise():
        done = []
        with pytest.raises(Interrupted) as info:
            with uninterrupted():
                signal.raise_signal(signal.SIGINT)
                done.append("the block went on")
        assert done and info.value.exit_code == 130
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


@pytest.fixture(scope="module")
def tiny_run():
    """One rendered scene, and its results for a given seed (only the settings differ), to write again and again."""
    import bench
    from bench.results import build_results
    from bench.scene import load_scene, with_overrides

    scene = with_overrides(load_scene(ROOT / "scenes" / "point-sphere.toml"), resolution=(16, 16))
    run = pipeline.run_scene(scene, "ball", spp=2)

    def results(seed: int = 0):
        settings = {"spp": 2, "seed": seed, "resolution": (16, 16), "shading": None, "specular": None, "spot": "gl",
                    "variant": bench.variant(), "target_error": None, "time_budget": None}  # fmt: skip
        return build_results([run.result], settings)

    return [run], results


def _signal_after(module, name, monkeypatch, signum=signal.SIGTERM):
    real = getattr(module, name)

    def wrapped(*args, **kwargs):
        result = real(*args, **kwargs)
        signal.raise_signal(signum)
        return result

    monkeypatch.setattr(module, name, wrapped)


@pytest.mark.parametrize("point", ["write_exr", "write_png", "write_report", "write_marker"])
def test_an_interrupt_while_writing_leaves_out_as_it_was(point, tiny_run, tmp_path, monkeypatch):
    runs, results = tiny_run
    out = tmp_path / "out"
    outputs.write_outputs(runs, results(1), out)
    (out / "mine.txt").write_text("mine")
    before = snapshot(out)
    _signal_after(outdir if point == "write_marker" else outputs, point, monkeypatch)
    with interrupts_raise(), pytest.raises(Interrupted):
        outputs.write_outputs(runs, results(2), out)
    assert snapshot(out) == before


def test_an_interrupt_while_moving_outputs_into_place_waits_until_all_are_in(tiny_run, tmp_path, monkeypatch):
    runs, results = tiny_run
    out = tmp_path / "out"
    outputs.write_outputs(runs, results(1), out)
    before = snapshot(out)
    _signal_after(outdir, "_swap_in", monkeypatch, signal.SIGINT)  # after the first of three
    with interrupts_raise(), pytest.raises(Interrupted):
        outputs.write_outputs(runs, results(2), out)
    assert snapshot(out).keys() == before.keys()
    assert json.loads((out / "results.json").read_text())["settings"]["seed"] == 2  # all of the new run's are in
    assert leftovers(out) == []


# A real run-bench whose write phase pauses where the test says, so that a signal sent from outside lands there.
PAUSED = """
import sys, time
import bench.run.outputs, bench.io.outdir
where = {"write": (bench.run.outputs, "write_png", 60), "move": (bench.io.outdir, "_swap_in", 1)}
module, name, seconds = where[sys.argv[1]]
real = getattr(module, name)
def paused(*args, **kwargs):
    result = real(*args, **kwargs)
    print("paused", flush=True)
    time.sleep(seconds)
    return result
setattr(module, name, paused)
from bench.cli import main
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize(("where", "signum"), [("write", signal.SIGTERM), ("write", signal.SIGINT),
                                               ("move", signal.SIGTERM)])  # fmt: skip
def test_a_signal_to_a_real_run_leaves_no_temporary_or_partial_file(where, signum, tmp_path):
    out = tmp_path / "out"
    scene = str(scene_file(tmp_path, "ball"))
    assert main([scene, "--out", str(out), *TINY, "--seed", "1"]) == 0  # a previous run's outputs
    before = snapshot(out)
    proc = subprocess.Popen([sys.executable, "-c", PAUSED, where, scene, "--out", str(out), *TINY, "--seed", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV)  # fmt: skip
    assert proc.stdout.readline() == "paused\n"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum
    assert one_line(err) == f"run-bench: interrupted by {signal.Signals(signum).name}; temporary files removed"
    assert leftovers(out) == []
    if where == "write":
        assert snapshot(out) == before  # the previous run's outputs, untouched
    else:  # the outputs were moving into place: they all arrived, the new run's
        assert snapshot(out).keys() == before.keys()
        assert json.loads((out / "results.json").read_text())["settings"]["seed"] == 2


def test_sigterm_at_once_after_the_lock_is_taken(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([*CLI, str(scene_file(tmp_path, "ball")), "--out", str(out), *TINY],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV)  # fmt: skip
    deadline = time.monotonic() + 60
    while not (out / outdir.LOCK).exists():
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.001)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert proc.returncode == 143
    assert not out.exists() or (leftovers(out) == [] and (out / "ball" / MARKER).is_file())  # nothing or all


def test_an_index_covers_the_scene_folders_of_earlier_runs(tmp_path):
    """A two-scene run into a folder that holds an earlier run's scenes: the index links its own two and lists the
    others as from an earlier run, with their date; nothing is removed."""
    from bench.cli import main

    out = tmp_path / "reports"
    common = ["--resolution", "16x16", "--spp", "2", "--out", str(out), "--quiet"]
    assert main(["point-sphere", "falloff-plane", "spot-square", *common]) == 0
    assert main(["point-sphere", "falloff-plane", *common]) == 0
    page = (out / "index.html").read_text()
    assert 'href="point-sphere/index.html"' in page and 'href="falloff-plane/index.html"' in page
    earlier = page.split('id="earlier"')[1]
    assert '<a href="spot-square/index.html">spot-square</a> (20' in earlier and "point-sphere" not in earlier
    assert (out / "spot-square" / "render.exr").is_file()


def test_every_output_folder_the_docs_suggest_is_git_ignored():
    import re

    root = Path(__file__).parent.parent
    texts = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    suggested = {m for t in texts for m in re.findall(r"--out ([A-Za-z0-9_][A-Za-z0-9_./-]*)", t.read_text())}
    suggested = {s for s in suggested if not s.split(".")[0].isupper() and s != "here"}  # DIR, SCENE.toml: placeholders
    assert suggested >= {"results/today", "reports/mine"}
    files = [f"{folder}/index.html" for folder in sorted(suggested)] + ["ray-token"]
    proc = subprocess.run(["git", "check-ignore", "--no-index", *files], cwd=root, capture_output=True, text=True)
    assert sorted(proc.stdout.split()) == sorted(files), proc.stdout


def test_own_files_nested_too_deeply_are_refused_in_one_line(tmp_path):
    """run-bench.json and a perf.json in --out, nested beyond the JSON decoder's recursion: OutputError (exit 2 at
    the command line), not a RecursionError."""
    from bench.io.outdir import OutputError, read_manifest
    from bench.run.outputs import check_outputs

    deep = "[" * 100_000 + "]" * 100_000
    (tmp_path / "run-bench.json").write_text(deep)
    with pytest.raises(OutputError, match="is not run-bench's list of its outputs"):
        read_manifest(tmp_path)
    (tmp_path / "run-bench.json").unlink()
    (tmp_path / "perf.json").write_text(deep)
    with pytest.raises(OutputError, match=r"perf\.json: not valid JSON"):
        check_outputs(["point-sphere"], tmp_path)
