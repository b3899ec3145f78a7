"""``bench.run(...)`` and ``bench.open_results(...)``: a run in Python is run-bench's run, and its card reads anywhere.

The same scene, settings and seed give the CLI's numbers: ``Run.to_dict()`` equals the entry run-bench writes
to results.json (the seconds aside, which are timings), and ``Run.write`` writes run-bench's files.  The card
(``_repr_html_``) is one self-contained fragment under 1 MB at 256 x 256.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bench
from bench.base.messages import BadInput
from bench.io.outdir import OutputError
from bench.report.format import fmt_pm
from bench.results.document import ResultsError
from bench.run.api import Run, RunError

ROOT = Path(__file__).parent.parent
TIMINGS = ("seconds",)  # the only fields of a scene's entry that depend on the machine's speed


def without_timings(entry: dict) -> dict:
    return {k: v for k, v in entry.items() if k not in TIMINGS}


@pytest.fixture(scope="module")
def small_run() -> Run:
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ROOT)
        return bench.run("point-sphere", spp=8, seed=3, resolution=(40, 32), progress=False)


def test_to_dict_is_the_clis_results_entry_for_the_same_settings(small_run, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "bench.cli", "point-sphere", "--spp", "8", "--seed", "3",
                           "--resolution", "40x32", "--out", str(out), "--quiet"], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    written = json.loads((out / "results.json").read_text())
    assert without_timings(small_run.to_dict()) == without_timings(written["scenes"][0])
    assert small_run.results.settings.model_dump(mode="json") == written["settings"]
    assert small_run.to_dict()["metrics"]["total"]["bias_percent"]["stderr"] > 0  # a real, noisy comparison


def test_another_seed_gives_other_numbers(small_run):
    other = bench.run(small_run.scene, spp=8, seed=4, progress=False)
    assert other.result.scene_hash == small_run.result.scene_hash
    a, b = (r.to_dict()["metrics"]["total"]["bias_percent"]["value"] for r in (small_run, other))
    assert a != b


def test_images_hold_every_term(small_run):
    images = small_run.images
    assert set(images) == {"emission", "ambient", "diffuse", "specular", "total", "indirect", "calibrated"}
    for term in ("emission", "ambient", "diffuse", "specular", "total"):
        assert {"gl", "physical", "stderr", "signed"} <= set(images[term]), term
        for kind in ("gl", "physical", "stderr", "signed"):
            assert images[term][kind].shape == (32, 40, 3) and images[term][kind].dtype == np.float32
        same = np.isclose(images[term]["signed"], images[term]["gl"] - images[term]["physical"], atol=1e-4)
        assert same.mean() > 0.99, term  # the report's signed map: GL - physical
    assert set(images["indirect"]) == {"physical", "stderr"}
    assert images["total"]["flip"].shape[:2] == (32, 40)
    physical = small_run.scene_run.physical["total"]
    assert np.array_equal(images["total"]["physical"], physical.mean.astype(np.float32))  # the EXR layer
    assert np.array_equal(images["total"]["stderr"], physical.stderr.astype(np.float32))


def test_write_writes_the_clis_files_and_open_results_reads_them(small_run, tmp_path):
    index = small_run.write(tmp_path / "out")
    assert index == tmp_path / "out" / "index.html" and index.is_file()
    for name in ("results.json", "point-sphere/render.exr", "point-sphere/gl.png", "point-sphere/index.html"):
        assert (tmp_path / "out" / name).is_file(), name
    written = json.loads((tmp_path / "out" / "results.json").read_text())
    assert written["scenes"][0] == small_run.to_dict()
    small_run.write(tmp_path / "out")  # run-bench's own files are replaced
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "point-sphere").mkdir()  # a folder of the user's in the way: refused, kept
    with pytest.raises(OutputError, match="point-sphere"):
        small_run.write(tmp_path / "mine")
    assert list((tmp_path / "mine").iterdir()) == [tmp_path / "mine" / "point-sphere"]

    opened = bench.open_results(tmp_path / "out")
    assert len(opened) == 1 and opened["point-sphere"] == small_run.to_dict()
    html = opened._repr_html_()
    assert 'data-stem="point-sphere"' in html and html.count("data:image/png;base64,") == 2
    total = small_run.result.metrics["total"]
    assert fmt_pm(total.flip_mean.value, total.flip_mean.stderr) in html
    (tmp_path / "bad.json").write_text('{"schema": 3}')
    with pytest.raises(ResultsError, match=r"bad\.json"):
        bench.open_results(tmp_path / "bad.json")


def test_the_card_is_self_contained_and_small_at_256():
    noisy = bench.run(ROOT / "scenes" / "teapot-gold.toml", spp=4, resolution=(256, 256), progress=False)
    html = noisy._repr_html_()
    assert len(html.encode()) < 1_000_000, len(html.encode())
    assert html.startswith('<div class="bench-card" data-stem="teapot-gold">') and html.endswith("</div>")
    assert "\n\n" not in html  # one HTML block, also for a Markdown page
    assert "<script" not in html and re.findall(r"(?:src|href)=\"(?!data:)", html) == []  # nothing fetched
    assert html.count("data:image/png;base64,") >= 4  # GL, physical, the error map and its colour bar
    assert "<svg" in html and "error ladder" in html  # the ladder, as the report draws it
    calibrated = noisy.result.calibration.metrics["total"].bias_percent
    assert f"{fmt_pm(calibrated.value, calibrated.stderr)} %" in html
    assert noisy.result.metrics["total"].significance.verdict in html
    assert repr(noisy).startswith("<bench.Run teapot-gold: 256x256, 4 spp, seed 0: calibrated bias ")


def test_a_scene_built_in_code_runs_under_its_name():
    from bench.scene import load_scene

    scene = load_scene(ROOT / "scenes" / "point-sphere.toml")
    import dataclasses

    built = dataclasses.replace(scene, path=None, name="My sphere!")
    run = bench.run(built, spp=2, resolution=(8, 8), progress=False)
    assert run.stem == "My-sphere" and run.to_dict()["file"] is None


@pytest.mark.parametrize(
    ("kwargs", "error", "words"),
    [
        ({"scene": "no-such-scene"}, FileNotFoundError, "no-such-scene"),
        ({"resolution": (0, 5)}, RunError, "resolution"),
        ({"resolution": "64x64"}, RunError, "resolution"),
        ({"spp": 1}, ValueError, "spp"),
        ({"seed": -1}, ValueError, "seed"),
        ({"shading": "flat"}, RunError, "shading"),
        ({"target_error": 1.5}, RunError, "target_error"),
        ({"time_budget": 0}, RunError, "time_budget"),
    ],
)
def test_bad_arguments_raise_naming_them(kwargs, error, words):
    args = {"scene": ROOT / "scenes" / "point-sphere.toml", "spp": 2, "resolution": (8, 8), "progress": False}
    with pytest.raises(error, match=words):
        bench.run(**{**args, **kwargs})


def test_a_bad_bench_variant_raises_in_python_and_import_still_works():
    code = ("import bench\nfrom bench.base.backend import BackendError\ntry:\n bench.run('point-sphere')\n"
            "except BackendError as err:\n print('raised:', err)\n")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env={**__import__("os").environ, "BENCH_VARIANT": "bogus"})  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("raised: BENCH_VARIANT: variant 'bogus': must be one of"), proc.stdout
    assert issubclass(RunError, BadInput)
