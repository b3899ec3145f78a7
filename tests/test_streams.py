"""Output that reads anywhere: the summary on stdout, the progress on stderr, in every subcommand; the summary at
the width it is given with every figure on one line with its uncertainty; a bad environment and a stopped start
handled like bad options.

Each command runs as a user runs it (a subprocess, stdout and stderr piped apart, small settings).
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.report.format import fmt_pm

ROOT = Path(__file__).parent.parent
SMALL = ["--resolution", "24x24", "--spp", "4"]
GRID = """scene = "{scene}"
[run]
spp = 4
resolution = [16, 16]
[[axes]]
key = "lights[0].quadratic_attenuation"
values = [0.0, 1.0]
"""


def run_bench(args: list[str], cwd: Path = ROOT, env: dict | None = None, timeout: float = 300):
    environment = {k: v for k, v in os.environ.items() if k != "COLUMNS"} | (env or {})
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=environment)  # fmt: skip


def figures(results: dict) -> list[str]:
    """Every figure of the summary as ``fmt_pm`` prints it, from results.json."""
    shown = []
    for scene in results["scenes"]:
        total = scene["metrics"]["total"]
        calibrated = scene["calibration"]["metrics"]["total"]
        for m in (calibrated["bias_percent"], total["bias_percent"], total["ciede2000_mean"], total["flip_mean"]):
            shown.append(fmt_pm(m["value"], m["stderr"]))
    return shown


@pytest.fixture(scope="module")
def grid(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("grid") / "grid.toml"
    path.write_text(GRID.format(scene=(ROOT / "scenes" / "point-sphere.toml").as_posix()))
    return path


def test_run_bench_redirected_writes_the_summary_and_the_report_line(tmp_path):
    out = tmp_path / "out"
    proc = run_bench(["point-sphere", "glowing-panel", *SMALL, "--out", str(out)])
    assert proc.returncode == 0, proc.stderr
    assert "GL vs path traced, total term" in proc.stdout
    assert proc.stdout.rstrip().splitlines()[-1] == f"Report: {(out / 'index.html').resolve()}"
    assert proc.stderr == ""  # the progress bar is drawn only on a terminal; nothing else goes there
    results = json.loads((out / "results.json").read_text())
    lines = proc.stdout.splitlines()
    assert max(map(len, lines)) <= 132  # a log: 132 columns
    for figure in figures(results):
        assert any(figure in line for line in lines), figure


@pytest.mark.parametrize("columns", [100, 60, 40])
def test_the_summary_honours_columns_and_keeps_each_figure_whole(columns, tmp_path):
    out = tmp_path / "out"
    proc = run_bench(["point-sphere", "directional-cube", "colour-products", *SMALL, "--out", str(out)],
                     env={"COLUMNS": str(columns)})  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    results = json.loads((out / "results.json").read_text())
    lines = proc.stdout.splitlines()
    table = [line for line in lines if not line.startswith("Report: ")]  # a path is printed whole
    assert max(map(len, table)) <= columns, "\n".join(table)
    assert "…" not in proc.stdout  # nothing cut
    for figure in figures(results):
        assert any(figure in line for line in lines), (figure, proc.stdout)
    for scene in results["scenes"]:
        assert any(scene["stem"] in line for line in lines)


def test_json_keeps_stdout_for_the_document(tmp_path):
    proc = run_bench(["point-sphere", *SMALL, "--out", str(tmp_path / "out"), "--json"])
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["scenes"][0]["stem"] == "point-sphere"
    assert "GL vs path traced, total term" in proc.stderr and "Report: " in proc.stderr


def test_every_subcommand_prints_its_results_on_stdout_and_its_progress_on_stderr(tmp_path, grid):
    out = tmp_path / "out"
    image = tmp_path / "first"
    assert run_bench(["point-sphere", "--spp", "2", "--out", str(image), "--quiet"]).returncode == 0  # its own size
    commands = {  # name: (args, what its results say on stdout, what its progress says on stderr or None)
        "equivalence": (["point-sphere", "--check-equivalence", "--resolution", "24x24"], "Equivalence self-check",
                        None),
        "shader": (["shader", "examples/shaders/gl21-blinn.frag", "point-sphere", "--resolution", "24x24", "--spp", "0",
                    "--out", str(out / "shader")], "matches GL on every scene; report: ", None),
        "compare-image": (["compare-image", str(image / "point-sphere" / "render.exr"), "--scene", "point-sphere",
                           "--layer", "gl.total", "--spp", "0", "--out", str(out / "compare")], "point-sphere", None),
        "fit": (["fit", "point-sphere", *SMALL, "--out", str(out / "fit")], "calibrated, ", "fit: iteration"),
        "sweep": (["sweep", str(grid), "--workers", "1", "--out", str(out / "sweep")], "2 points: 2 done",
                  "[2/2]"),
        "import": (["import", "examples/models/room.obj", "--out", str(out / "room.toml")], "run it with: ", None),
        "laws": (["laws", "--out", str(out / "laws")], "distance laws and", None),
        "perf": (["perf", "--quick", "--out", str(out / "perf")], "Wrote ", None),
    }  # fmt: skip
    for name, (args, result, progress) in commands.items():
        proc = run_bench(args)
        assert proc.returncode == 0, (name, proc.stderr[-2000:])
        assert result in proc.stdout, (name, proc.stdout[-2000:])
        assert result not in proc.stderr, name
        if progress is not None:
            assert progress in proc.stderr and progress not in proc.stdout, (name, proc.stderr[-2000:])
        quiet = run_bench([*args, "--quiet"]) if progress is not None else None  # nor the progress
        if quiet is not None:
            assert (quiet.returncode, quiet.stdout, quiet.stderr) == (0, "", ""), name


@pytest.mark.parametrize("args", [["point-sphere", *SMALL], ["sweep", "no-such-grid.toml"],
                                  ["import", "examples/models/room.obj"]])  # fmt: skip
@pytest.mark.parametrize("value", ["bogus", "cuda_ad_rgb"])
def test_a_bad_bench_variant_is_one_line_and_exit_2(args, value, tmp_path):
    if value == "cuda_ad_rgb":
        import drjit as dr

        if dr.has_backend(dr.JitBackend.CUDA):
            pytest.skip("this machine has a CUDA GPU: cuda_ad_rgb is a good variant here")
    proc = run_bench([*args, "--out", str(tmp_path / "out")], env={"BENCH_VARIANT": value})
    name = "run-bench sweep" if args[0] == "sweep" else "run-bench import" if args[0] == "import" else "run-bench"
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == "" and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"{name}: BENCH_VARIANT: variant ") and value in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()
    if args[0] == "point-sphere":  # the same words as the option: a bad --variant
        option = run_bench([*args, "--out", str(tmp_path / "out"), "--variant", value])
        assert option.returncode == 2 and option.stderr.count("\n") == 1
        if value == "cuda_ad_rgb":
            assert option.stderr.removeprefix("run-bench: ") == proc.stderr.removeprefix("run-bench: BENCH_VARIANT: ")


def test_variant_overrides_a_bad_bench_variant(tmp_path):
    proc = run_bench(["point-sphere", "--resolution", "8x8", "--spp", "2", "--variant", "llvm_ad_rgb", "--out",
                      str(tmp_path / "out")], env={"BENCH_VARIANT": "bogus"})  # fmt: skip
    assert proc.returncode == 0, proc.stderr


def closed_port() -> int:
    """A loopback port nothing listens on (bound, then closed)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("before", ["missing", "with a file of mine"])
def test_a_ray_sweep_stopped_while_it_connects_leaves_out_as_it_was(before, tmp_path, grid):
    pytest.importorskip("ray")
    out = tmp_path / "X"
    if before != "missing":
        out.mkdir()
        (out / "notes.txt").write_text("mine")
    listing = sorted(p.name for p in out.iterdir()) if out.exists() else None
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    env |= {"RAY_py_gcs_connect_timeout_s": "1", "RAY_gcs_rpc_server_connect_timeout_s": "1"}  # retry, quickly
    command = [sys.executable, "-m", "bench.cli", "sweep", str(grid), "--ray", f"127.0.0.1:{closed_port()}",
               "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        first = proc.stderr.readline()  # the plan's line: the sweep holds --out and is starting Ray
        assert "2 to run (ray" in first, first
        time.sleep(3)  # in ray.init's retries
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted by SIGINT" in err
    assert (sorted(p.name for p in out.iterdir()) if out.exists() else None) == listing
    assert not re.search(r"Traceback", err), err[-2000:]
