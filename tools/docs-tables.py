"""Write the manual's measured tables (docs/tables/*.md) from a run of the commands they describe.

    .venv/bin/python tools/docs-tables.py [shader programs fit sweep import gltf lab perf]   # default: all
    make docs-tables

Each table is a Markdown file that a page of the manual includes (pymdownx.snippets, mkdocs.yml), so
that no figure in the manual is typed by hand: the shader examples' verdicts on the default scenes,
the example programs' verdicts, the fit of every default scene, the example sweep's points per
second, the example model's figures, the lab's latencies and `run-bench perf`'s targets. Every file
starts with the machine, the date and how busy the machine was with other work while it ran (timings
on a shared machine are slower than on an idle one).
The commands run as a user runs them (`run-bench ...` in a subprocess), into a temporary folder.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from bench.report.format import fmt
from bench.tools.perf.machine import CpuShare, machine_info

ROOT = Path(__file__).resolve().parent.parent
TABLES = ROOT / "docs" / "tables"
RUN_BENCH = Path(sys.executable).parent / "run-bench"
SCENES = sorted(p.stem for p in (ROOT / "scenes").glob("*.toml"))
SHADERS = ("gl21-blinn.frag", "lecture.frag", "mistake-no-attenuation.frag")
PROGRAMS = (  # (bindings file, its scene), under examples/programs/
    ("world-space/two-sided.toml", "world-space/cards.toml"),
    ("materials/materials.toml", "materials/sphere-and-floor.toml"),
    ("soft-spot/soft-spot.toml", "soft-spot/spot-floor.toml"),
)
SWEEP_MODES = (  # (mode, options), on examples/sweeps/attenuation.toml
    ("1 worker, in the process", ["--workers", "1"]),
    ("process pool, 2 workers", ["--workers", "2"]),
    ("Ray, local instance of 1 CPU", ["--ray", "auto", "--workers", "1"]),
    ("Ray, local instance of 2 CPUs", ["--ray", "auto", "--workers", "2"]),
)
MINUS = "\u2212"
IDLE_SHARE = 0.05  # other work below this share of the CPU: the machine counts as idle


def run_bench(*argv: str, quiet: bool = True) -> tuple[int, float]:
    """Run ``run-bench ARGV`` (``--quiet`` unless not ``quiet``) in the project's folder; its exit status and wall
    seconds."""
    start = time.perf_counter()
    status = subprocess.run([str(RUN_BENCH), *argv, *["--quiet"][:quiet]], cwd=ROOT, check=False).returncode
    return status, time.perf_counter() - start


def two_digits(x: float) -> str:
    """A figure as the tables print it: two significant digits, 0.069 or 1.0 above 0.01, else 2.4e-6."""
    if x == 0 or not math.isfinite(x):
        return fmt(x)
    if abs(x) >= 0.01:
        x = float(f"{x:.2g}")  # 0.9998 -> 1.0
        return f"{x:.{max(0, 1 - math.floor(math.log10(abs(x))))}f}"
    mantissa, exponent = f"{x:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def signed(x: float, decimals: int = 1) -> str:
    """+12.3 or −4.5 (a true minus sign)."""
    return f"{x:+.{decimals}f}".replace("-", MINUS)


def verdict(numbers: dict) -> str:
    """A shader check's verdict on one scene: "matches (max 2.4e-6)" or "differs: max 0.78, RMSE 0.2, 0.8 % within"."""
    if numbers["passed"]:
        return f"matches (max {two_digits(numbers['max_abs_difference'])})"
    within = 100 * numbers["within_tolerance"]
    rmse = two_digits(numbers["rmse"])
    return f"differs: max {two_digits(numbers['max_abs_difference'])}, RMSE {rmse}, {within:.1f} % within"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def shader_tables(work: Path) -> list[str]:
    """The example shaders on every default scene: verdicts, exit status, and the whole command's seconds."""
    columns, statuses, fast, physical = {}, [], [], []
    for shader in SHADERS:
        frag = f"examples/shaders/{shader}"
        status, seconds = run_bench("shader", frag, "--spp", "0", "--out", str(work / shader))
        columns[shader] = json.loads((work / shader / "results.json").read_text())["scenes"]
        statuses.append(str(status))
        fast.append(f"{seconds:.1f}")
        physical.append(f"{run_bench('shader', frag, '--out', str(work / f'{shader}-16'))[1]:.1f}")
    rows = [[scene, *(verdict(columns[s][scene]) for s in SHADERS)] for scene in SCENES]
    rows += [["exit status", *statuses], ["seconds, `--spp 0`", *fast], ["seconds, default 16 spp", *physical]]
    return table(["scene", *(f"`{s}`" for s in SHADERS)], rows)


def program_tables(work: Path) -> list[str]:
    """The example programs on their scenes: the verdicts of `run-bench shader --program`."""
    rows = []
    for program, scene in PROGRAMS:
        out = work / program.replace("/", "-")
        status, seconds = run_bench(
            "shader", "--program", f"examples/programs/{program}", f"examples/programs/{scene}", "--spp", "0",
            "--out", str(out),
        )  # fmt: skip
        (numbers,) = json.loads((out / "results.json").read_text())["scenes"].values()
        rows.append([f"`{program}`", f"`{Path(scene).name}`", verdict(numbers), str(status), f"{seconds:.1f}"])
    return table(["program", "scene", "verdict", "exit status", "seconds (`--spp 0`)"], rows)


def fit_tables(work: Path) -> list[str]:
    """`run-bench fit` on every default scene, its default parameters, 64 spp, seed 0, --term total."""
    rows, fitted = [], []
    for scene in SCENES:
        status, seconds = run_bench("fit", scene, "--out", str(work / scene))
        if status:
            rows.append([scene, f"failed (exit status {status})", *[""] * 9])
            continue
        fit = json.loads((work / scene / "fit.json").read_text())
        params, loss, bias = fit["parameters"], fit["loss"], fit["bias_percent"]
        numbers = sum(3 if p["kind"] == "rgb" else 1 for p in params.values())
        rows.append([
            scene, f"{len(params)} ({numbers})", *(fmt(loss[k], 3) for k in ("initial", "calibrated", "final")),
            fmt(loss["noise_floor"], 2), " / ".join(signed(bias[k]) for k in ("configured", "calibrated", "fitted"))
            + " %", str(fit["iterations"]), f"{fit['seconds']:.2f}", f"{1e3 * fit['seconds_per_iteration']:.0f}",
            f"{seconds:.1f}",
        ])  # fmt: skip
        for key, p in params.items():
            fitted.append([scene, f"`{key}`", value_text(p["initial"]), value_text(p["fitted"])])
    head = ["scene", "parameters (numbers)", "loss as configured", "calibrated", "fitted", "noise floor",
            "bias configured / calibrated / fitted", "iterations", "fit s", "ms per iteration",
            "command s"]  # fmt: skip
    return [*table(head, rows), "", "The fitted values:", "", *table(["scene", "key", "initial", "fitted"], fitted)]


def value_text(value: float | list[float]) -> str:
    """A parameter's value as fit.json writes it, to four significant digits."""
    return ", ".join(fmt(v, 4) for v in value) if isinstance(value, list) else fmt(value, 4)


def sweep_tables(work: Path, repeats: int) -> list[str]:
    """The example sweep in each execution mode, each run into a fresh --out (nothing cached)."""
    rows = []
    for mode, options in SWEEP_MODES:
        speeds, wall = [], []
        for i in range(repeats):
            out = work / f"{options[-1]}-{options[0].strip('-')}-{i}"
            status, seconds = run_bench("sweep", "examples/sweeps/attenuation.toml", *options, "--out", str(out))
            execution = json.loads((out / "sweep.json").read_text())["execution"] if status == 0 else None
            speeds.append(f"{execution['points_per_second']:.2f}" if execution else f"exit status {status}")
            wall.append(seconds)
        rows.append([mode, f"`{' '.join(options)}`", ", ".join(speeds), f"{min(wall):.1f} to {max(wall):.1f} s"])
    return table(["mode", "options", f"points/s ({repeats} runs)", "whole command"], rows)


def import_tables(work: Path) -> list[str]:
    """`run-bench examples/models/room.toml` (the example model's import) at its defaults: the headline figures."""
    from bench.io.exr import read_exr

    status, seconds = run_bench("examples/models/room.toml", "--out", str(work))
    if status:
        return [f"`run-bench examples/models/room.toml` failed (exit status {status})."]
    (scene,) = json.loads((work / "results.json").read_text())["scenes"]
    layers, _ = read_exr(work / "room" / "render.exr")
    gl, phys = layers["gl.total"].sum(), layers["phys.total"].sum()  # every pixel: the lamp's too (background 0)
    rungs = {step["name"]: step["percent_of_physical"] for step in scene["ladder"]["steps"]}
    scales = ", ".join(f"{light['scale']:.2f}" for light in scene["calibration"]["lights"])
    emitters = scene["emitter_pixels"]
    rows = [
        ["total bias, as configured (lit surfaces)", f"{signed(scene['metrics']['total']['bias_percent']['value'])} %"],
        ["total bias over every pixel, the lamp's included", f"{signed(100 * (gl - phys) / phys)} %"],
        [f"total bias, calibrated (GL's stand-in x {scales})",
         f"{signed(scene['calibration']['metrics']['total']['bias_percent']['value'])} %"],
        [f"lamp pixels (`emitter_pixels`: {emitters['pixels']} pixels)",
         f"{signed(emitters['metrics']['bias_percent']['value'])} %"],
        *([f"ladder, {name}", f"{signed(rungs[name], 2)} % of the physical mean"]
          for name in ("shadows", "area light against its point stand-in", "indirect light")),
        *_run_rows(scene, seconds),
    ]  # fmt: skip
    return table(["figure", "value"], rows)


def _run_rows(scene: dict, seconds: float) -> list[list[str]]:
    """The rows every imported model's table ends with: the self-check, the samples reached, the command's time."""
    return [
        ["equivalence self-check, largest relative error",
         fmt(max(c["max_rel_error"] for c in scene["equivalence"]["checks"]), 2)],
        ["resolution, spp reached, median relative error",
         f"{scene['resolution'][0]} x {scene['resolution'][1]}, {scene['spp']} spp, "
         f"{100 * scene['physical_total_relative_stderr']:.1f} %"],
        ["whole command", f"{seconds:.0f} s"],
    ]  # fmt: skip


def gltf_tables(work: Path) -> list[str]:
    """`run-bench examples/models/gltf-room.toml` (the glTF example's import) at its defaults: the headline figures
    and the ladder's rungs that move the total (0.005 % of the physical mean or more)."""
    status, seconds = run_bench("examples/models/gltf-room.toml", "--out", str(work))
    if status:
        return [f"`run-bench examples/models/gltf-room.toml` failed (exit status {status})."]
    (scene,) = json.loads((work / "results.json").read_text())["scenes"]
    scales = ", ".join(f"{light['scale']:.2f}" for light in scene["calibration"]["lights"])
    rows = [
        ["total bias, as configured (lit surfaces)", f"{signed(scene['metrics']['total']['bias_percent']['value'])} %"],
        [f"total bias, calibrated (each light x {scales})",
         f"{signed(scene['calibration']['metrics']['total']['bias_percent']['value'])} %"],
        *([f"ladder, {step['name']}", f"{signed(step['percent_of_physical'], 2)} % of the physical mean"]
          for step in scene["ladder"]["steps"] if abs(step.get("percent_of_physical") or 0.0) >= 0.005),
        *_run_rows(scene, seconds),
    ]  # fmt: skip
    return table(["figure", "value"], rows)


def lab_tables(work: Path) -> list[str]:
    """tools/lab_latency.py on spot-square (its own 256 x 256), 100 changes in a row: the lab's latencies."""
    run = [sys.executable, "tools/lab_latency.py", "--changes", "100", "--out", str(work)]
    proc = subprocess.run(run, cwd=ROOT, capture_output=True, text=True, check=False)
    if proc.returncode:
        return [f"`tools/lab_latency.py` failed (exit status {proc.returncode}): {proc.stderr.strip()[-300:]}"]
    head, *lines = proc.stdout.strip().splitlines()
    rows = [[part.strip() for part in line.split(": ", 1)] for line in lines if ": " in line]
    return [f"`tools/lab_latency.py --changes 100`: {head}", "", *table(["what", "measured"], rows)]


def perf_tables(work: Path) -> list[str]:
    """`run-bench perf` (one end-to-end pair): its targets as perf.json gives them, then a run's fixed cost step by
    step."""
    status, seconds = run_bench("perf", "--e2e-pairs", "1", "--out", str(work), quiet=False)  # it has no --quiet
    if status:
        return [f"`run-bench perf --e2e-pairs 1` failed (exit status {status})."]
    perf = json.loads((work / "perf.json").read_text())
    met = {True: "yes", False: "no", None: "not judged"}
    rows = [[t["target"], fmt(t["value"], 3), t["goal"], met[t["met"]]] for t in perf["targets"]]
    share = perf["cpu_contention"].get("other_share", float("nan"))
    fixed = perf["fixed_costs"]
    steps = [["run-bench, the whole process", f"{fixed['process']['median_s']:.3f}"],
             ["a bare interpreter importing the libraries", f"{fixed['libraries']['median_s']:.3f}"],
             ["the difference", f"{fixed['above_libraries']['median']:.3f}"],
             *([f"&nbsp;&nbsp;{step}", f"{s:.3f}"] for step, s in fixed["breakdown"].items())]  # fmt: skip
    return [
        *table(["target", "value", "goal", "met"], rows), "",
        f"`run-bench perf --e2e-pairs 1`: {seconds:.0f} s; other processes took {100 * share:.0f} % of the CPU "
        "meanwhile (`perf.json`'s `cpu_contention`).", "",
        f"A run's fixed cost, step by step (`fixed_costs`: run-bench {fixed['scene']} at {fixed['width']}x"
        f"{fixed['height']}, {fixed['spp']} spp; medians of {fixed['above_libraries']['pairs']} interleaved rounds, "
        "seconds):", "",
        *table(["step", "s"], steps),
    ]  # fmt: skip


def stamp(contention: dict[str, float], command: str) -> str:
    """The line above every table: what ran, where, when, and how busy the machine was."""
    m = machine_info()
    date = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d")
    return (
        f"*Measured {date} by `{command}` on {m['cpu']} ({m['cores']} cores, {m['isa']}, "
        f"{m['memory_gib']:.0f} GiB), {platform.system()} {platform.release()}, Python {platform.python_version()}; "
        f"other work took {100 * contention['other_share']:.0f} % of the CPU meanwhile "
        f"(load average {contention['load_average'][0]:.1f})"
        + (
            ", so the seconds are slower than on an idle machine.*"
            if contention["other_share"] > IDLE_SHARE
            else ": the machine was otherwise idle.*"
        )
    )


def main(argv: list[str] | None = None) -> int:
    sections: dict[str, Callable[[Path], list[str]]] = {
        "shader": shader_tables,
        "programs": program_tables,
        "fit": fit_tables,
        "sweep": lambda work: sweep_tables(work, args.repeats),
        "import": import_tables,
        "gltf": gltf_tables,
        "lab": lab_tables,
        "perf": perf_tables,
    }
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("tables", nargs="*", choices=list(sections), default=list(sections))
    parser.add_argument("--repeats", type=int, default=2, help="runs of each sweep mode (default 2)")
    args = parser.parse_args(argv)
    TABLES.mkdir(parents=True, exist_ok=True)
    for name in args.tables or sections:
        print(f"docs-tables: {name} ...", file=sys.stderr, flush=True)
        with tempfile.TemporaryDirectory(prefix=f"docs-tables-{name}-") as work:
            busy = CpuShare()
            lines = sections[name](Path(work))
            text = "\n".join([stamp(busy.result(), f"tools/docs-tables.py {name}"), "", *lines]) + "\n"
        (TABLES / f"{name}.md").write_text(text)
        print(f"docs-tables: wrote {(TABLES / f'{name}.md').relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
