"""run-bench sweep: a 2 x 2 grid of tiny renders the same in this process, a process pool and Ray; the cache;
a failing point; an interrupted sweep; bad grid files as one line with exit status 2."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from bench.base.files import Interrupted
from bench.cli import main
from bench.tools.sweep import run as sweep_run
from bench.tools.sweep.grid import expand, load_grid, parse_key

BASE = """name = "Sphere over a floor"
[camera]
eye = [0, 4, 3]
target = [0, 0, 0]
resolution = [16, 16]
[light_model]
ambient = [0.0, 0.0, 0.0]
[[lights]]
position = [1, 3, 2, 1]
specular = [0, 0, 0]
constant_attenuation = 1.0
quadratic_attenuation = 0.5
[[shapes]]
type = "sphere"
material = { diffuse = [0.7, 0.3, 0.2], specular = [0.0, 0.0, 0.0], shininess = 16 }
[[shapes]]
type = "rectangle"
rotate = [1, 0, 0, -90]
translate = [0, -1, 0]
scale = 8
normals = "face"
material = { diffuse = [0.6, 0.6, 0.6] }
"""
GRID = """
name = "Shininess x attenuation"
scene = "base.toml"
[run]
spp = 4
seed = 3
[[axes]]
key = "shapes[0].material.shininess"
values = [8, 64]
[[axes]]
name = "attenuation"
keys = ["lights[0].constant_attenuation", "lights[0].quadratic_attenuation"]
values = [[1, 0.5], [0.5, 1]]
labels = ["soft", "steep"]
"""


def run(argv: list[str]) -> int:
    """``main``'s exit status, also where an option error exits (argparse raises SystemExit)."""
    try:
        return main(argv)
    except SystemExit as exit:
        return int(exit.code)


def figures(doc: dict) -> list[dict]:
    return [p["figures"] for p in sorted(doc["points"], key=lambda p: p["index"])]


@pytest.fixture(scope="module")
def grid_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("grid")
    (folder / "base.toml").write_text(BASE)
    (folder / "grid.toml").write_text(GRID)
    return folder


@pytest.fixture(scope="module")
def serial(grid_dir) -> tuple[Path, dict]:
    """The grid run in this process (--workers 1): the figures every other mode must reproduce."""
    out = grid_dir / "serial"
    assert main(["sweep", str(grid_dir / "grid.toml"), "--workers", "1", "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "sweep.json").read_text())


def test_expand_sets_each_value_through_the_loader(grid_dir):
    points = expand(load_grid(grid_dir / "grid.toml"))
    assert [p.coords for p in points] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    last = points[3].scene
    assert last.shapes[0].material.shininess == 64.0 and last.shapes[0].material.diffuse[:3] == (0.7, 0.3, 0.2)
    assert (last.lights[0].constant_attenuation, last.lights[0].quadratic_attenuation) == (0.5, 1.0)
    assert last.name == "Sphere over a floor (64, steep)" and len({p.scene_hash for p in points}) == 4
    assert parse_key('materials."gold leaf".diffuse[2]') == ["materials", "gold leaf", "diffuse", 2]


def test_serial_sweep_writes_points_sweep_json_and_atlas(serial):
    out, doc = serial
    assert doc["format"] == "bench-sweep/1" and doc["execution"]["mode"] == "serial"
    assert doc["settings"] == {"spp": 4, "seed": 3, "spot": "gl", "variant": doc["software"]["variant"],
                               "resolution": None}  # fmt: skip
    assert [p["status"] for p in doc["points"]] == ["done"] * 4 and not any(p["cached"] for p in doc["points"])
    for p in doc["points"]:  # sweep.json's figures are the point's own results.json numbers
        scene = json.loads((out / p["folder"] / "results.json").read_text())["scenes"][0]
        assert scene["scene_hash"] == p["scene_hash"] and scene["seed"] == 3 and scene["spp"] == 4
        assert p["figures"]["total_bias_percent"] == scene["metrics"]["total"]["bias_percent"]
        assert p["figures"]["calibrated_total_rmse"] == scene["calibration"]["metrics"]["total"]["rmse"]
        assert p["figures"]["falloff"][0]["within_10_percent"] == scene["falloff"][0]["within_10_percent"]
        assert (out / p["page"]).is_file()
    assert any(p["figures"]["total_rmse"]["stderr"] > 0 for p in doc["points"])  # Monte Carlo noise: a real test
    atlas = (out / "index.html").read_text()
    hrefs = set(re.findall(r'href="(point-[0-9a-f]{16}/[^"]+)"', atlas))
    assert hrefs == {p["page"] for p in doc["points"]}  # every cell and row links to its scene page
    assert atlas.count("<svg") >= 5 and 'id="falloff"' in atlas and not re.search(r'(src|href)="(https?:)?//', atlas)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no lock, no staging left


def test_pool_matches_serial(serial, grid_dir):
    out = grid_dir / "pool"
    assert main(["sweep", str(grid_dir / "grid.toml"), "--workers", "2", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["execution"]["mode"] == "pool" and doc["execution"]["workers"] == 2
    assert figures(doc) == figures(serial[1])
    assert [p["scene_hash"] for p in doc["points"]] == [p["scene_hash"] for p in serial[1]["points"]]


def test_ray_matches_serial(serial, grid_dir):
    import ray  # noqa: F401  (the set-up installs the ray extra: a missing Ray fails here, it is not skipped)

    out = grid_dir / "ray"
    assert main(["sweep", str(grid_dir / "grid.toml"), "--ray", "auto", "--workers", "2", "--out", str(out),
                 "--quiet"]) == 0  # fmt: skip
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["execution"]["mode"] == "ray" and doc["execution"]["ray_address"] == "auto"
    assert figures(doc) == figures(serial[1])


def test_rerun_takes_finished_points_from_the_cache(serial, grid_dir, tmp_path, monkeypatch):
    out = tmp_path / "copy"
    shutil.copytree(serial[0], out)
    calls = []

    def no_render(task):
        calls.append(task.index)
        return {"index": task.index, "key": task.key, "error": "RuntimeError: rendered"}

    monkeypatch.setattr(sweep_run, "run_point", no_render)
    grid = str(grid_dir / "grid.toml")
    assert main(["sweep", grid, "--workers", "1", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "sweep.json").read_text())
    assert calls == [] and all(p["cached"] for p in doc["points"]) and figures(doc) == figures(serial[1])
    assert doc["execution"]["points_run"] == 0
    assert main(["sweep", grid, "--workers", "1", "--out", str(out), "--quiet", "--seed", "4"]) == 1  # other settings
    doc = json.loads((out / "sweep.json").read_text())
    assert calls == [0, 1, 2, 3] and [p["status"] for p in doc["points"]] == ["failed"] * 4


def test_a_failing_point_is_reported_and_the_others_finish(tmp_path, capsys):
    (tmp_path / "tri.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "none.obj").write_text("v -1 -1 0\nv 1 -1 0\nv 0 1 0\n")  # loads, but has no triangles
    (tmp_path / "mesh.toml").write_text('[camera]\nresolution = [12, 12]\n[light_model]\nambient = [0, 0, 0]\n'
                                        '[[lights]]\nposition = [0, 0, 3, 1]\n'
                                        '[[shapes]]\ntype = "mesh"\nfilename = "tri.obj"\n')  # fmt: skip
    (tmp_path / "g.toml").write_text('scene = "mesh.toml"\n[run]\nspp = 2\n[[axes]]\nkey = "shapes[0].filename"\n'
                                     'values = ["none.obj", "tri.obj"]\n')  # fmt: skip
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "g.toml"), "--workers", "1", "--out", str(out)]) == 1
    doc = json.loads((out / "sweep.json").read_text())
    bad, good = doc["points"]
    assert bad["status"] == "failed" and "none.obj has no triangles" in bad["error"] and bad["figures"] is None
    assert good["status"] == "done" and (out / good["page"]).is_file()
    assert "FAILED" in capsys.readouterr().out and "has no triangles" in (out / "index.html").read_text()


def replay(serial) -> callable:
    """A ``run_point`` that renders nothing: it returns what the serial sweep's worker returned for the point."""
    out, doc = serial
    by_key = {p["key"]: p for p in doc["points"]}

    def run_point(task):
        point = by_key[task.key]
        folder = out / point["folder"]
        files = {f.relative_to(folder).as_posix(): f.read_bytes() for f in sorted(folder.rglob("*"))
                 if f.is_file() and f.name not in (".run-bench", "point.json")}  # fmt: skip
        return {"index": task.index, "key": task.key, "figures": point["figures"], "files": files,
                "scene_hash": point["scene_hash"], "seconds": point["seconds"]}  # fmt: skip

    return run_point


def test_an_interrupted_sweep_keeps_its_finished_points(serial, grid_dir, tmp_path, monkeypatch):
    finished, calls = replay(serial), []

    def interrupted_second(task):
        calls.append(task.index)
        if len(calls) == 2:
            raise Interrupted(2)  # SIGINT while the second point runs
        return finished(task)

    monkeypatch.setattr(sweep_run, "run_point", interrupted_second)
    out, grid = tmp_path / "out", str(grid_dir / "grid.toml")
    assert main(["sweep", grid, "--workers", "1", "--out", str(out), "--quiet"]) == 130
    doc = json.loads((out / "sweep.json").read_text())
    assert [p["status"] for p in doc["points"]] == ["done", "pending", "pending", "pending"]
    assert figures(doc)[0] == figures(serial[1])[0] and not (out / "index.html").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no lock, no staging folder left
    calls.clear()
    monkeypatch.setattr(sweep_run, "run_point", lambda task: calls.append(task.index) or finished(task))
    assert main(["sweep", grid, "--workers", "1", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "sweep.json").read_text())
    assert calls == [1, 2, 3] and doc["points"][0]["cached"] and figures(doc) == figures(serial[1])


BAD_GRIDS = [
    (
        'key = "lights[3].position"\nvalues = [[0, 1, 0, 1]]',
        "axes[0].key: lights[3] does not exist: the base scene has 1 light",
    ),
    ('key = "lights[0].positon"\nvalues = [[0, 1, 0, 1]]', "axes[0].key: lights[0].positon: unknown key"),
    ('key = "lights[0"\nvalues = [1]', "axes[0].key: expected a dotted key such as lights[0].position"),
    (
        'key = "shapes[0].material.shininess"\nvalues = [8, 500]',
        "axes[0].values[1]: shapes[0].material.shininess: must be in [0, 128], got 500",
    ),
    (
        'key = "lights[0].position[1]"\nrange = { start = 1, stop = 2 }',
        "axes[0].range: expected numbers start and stop and one of num or step",
    ),
    (
        'keys = ["lights[0].constant_attenuation"]\nvalues = [1, 2]',
        "axes[0].values[0]: expected a list of 1 value (one per key), got 1",
    ),
    (
        'key = "camera.fov"\nvalues = [30, 40]\n[[axes]]\nkey = "camera"\nvalues = [{}]',
        "axes[1].key: camera overlaps camera.fov, which axes[0].key sets already",
    ),
    (
        'key = "lights[0].constant_attenuation"\nvalues = [1, 0]\n[[axes]]\nkey = "lights[0].quadratic_attenuation"\n'
        "values = [0.5, 0]",
        "points[3] (lights[0].constant_attenuation = 0, lights[0].quadratic_attenuation = 0): "
        "lights[0].constant_attenuation: constant, linear and quadratic attenuation are all zero",
    ),
    ('key = "camera.fov"\nvalues = [30]\n[atlas]\nfigures = ["bias"]', "atlas.figures[0]: unknown figure 'bias'"),
]


@pytest.mark.parametrize(("axes", "expected"), BAD_GRIDS)
def test_bad_grid_is_one_line_exit_2_and_nothing_written(grid_dir, tmp_path, capsys, axes, expected):
    (tmp_path / "base.toml").write_text(BASE)
    grid = tmp_path / "bad.toml"
    grid.write_text(f'scene = "base.toml"\n[[axes]]\n{axes}\n')
    out = tmp_path / "out"
    assert run(["sweep", str(grid), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"run-bench sweep: {grid}: ") and expected in err, err
    assert not out.exists()


@pytest.mark.parametrize(
    ("text", "args", "expected"),
    [
        ('scene = "nope.toml"\n[[axes]]\nkey = "camera.fov"\nvalues = [30]\n', [], "scene: "),
        ('scene = "base.toml"\n', [], "axes: expected at least one [[axes]] table"),
        ('scene = "base.toml"\nzip = true\n', [], "zip: unknown key"),
        ('scene = "base.toml"\n[run]\nspp = 1\n[[axes]]\nkey = "camera.fov"\nvalues = [30]\n', [], "run.spp: must be"),
        ('scene = "base.toml"\n[[axes]]\nkey = "camera.fov"\nvalues = [30]\n', ["--workers", "0"], "--workers: "),
        (
            'scene = "base.toml"\n[[axes]]\nkey = "camera.fov"\nvalues = [30]\n',
            ["--spp", "1"],
            "--spp: expected an integer in [2, 65536]",
        ),
    ],
)
def test_bad_grid_files_and_options(tmp_path, capsys, text, args, expected):
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "g.toml").write_text(text)
    out = tmp_path / "out"
    assert run(["sweep", str(tmp_path / "g.toml"), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err, err
    assert not out.exists()
