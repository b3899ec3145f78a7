"""``run-bench laws``: the atlas's numbers against the laws' closed forms, and the command's files and refusals."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.io import outdir
from bench.laws import CONE_LAWS, DISTANCE_LAWS
from bench.tools.laws.atlas import FRACTIONS, atlas_document, atlas_laws, relative
from bench.tools.laws.page import page_html

ROOT = Path(__file__).parent.parent
R = 8.0
REL = 1e-12
W1_LAWS = ("gltf", "sample-viewer")  # q = 1 - x^4
W2_LAWS = ("threejs", "filament", "godot", "babylon-gltf", "unity-urp")  # q = (1 - x^4)^2 where the clamp is not
PHYSICAL = ("gl", "inverse-square", "babylon-physical")  # q = 1 from the clamp on


@pytest.fixture(scope="module")
def doc():
    return atlas_document(R)


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=REL, abs_tol=0.0)


def test_every_law_of_the_registry_is_in_the_atlas(doc):
    assert list(doc["laws"]) == list(DISTANCE_LAWS)
    assert list(doc["cones"]["laws"]) == list(CONE_LAWS)
    assert doc["range"] == R
    for name, entry in doc["laws"].items():
        assert entry["source"] and entry["description"], name
        assert list(entry["relative"]) == ["0.25", "0.5", "0.75", "0.9"], name
        for key in ("within_1_percent_up_to", "within_10_percent_up_to", "near_clamp", "parameters"):
            assert key in entry, (name, key)


def test_relative_values_at_half_the_range_are_the_closed_forms(doc):
    laws = doc["laws"]
    assert laws["gltf"]["relative"]["0.5"] == pytest.approx(0.9375, rel=REL)  # W1 = 1 - x^4
    assert laws["sample-viewer"]["relative"]["0.5"] == pytest.approx(0.9375, rel=REL)
    assert laws["threejs"]["relative"]["0.5"] == pytest.approx(0.87890625, rel=REL)  # W2 = (1 - x^4)^2
    for name in ("filament", "godot", "babylon-gltf", "unity-urp"):
        assert laws[name]["relative"]["0.5"] == pytest.approx(0.87890625, rel=REL), name
    # Unreal's 1 cm^2: W2 d^2 / (d^2 + 1e-4 m^2) at d = 4 m
    assert laws["unreal"]["relative"]["0.5"] == pytest.approx(0.87890625 * 16.0 / (16.0 + 0.01**2), rel=REL)
    assert str(laws["unreal"]["relative"]["0.5"]).startswith("0.8789007")


@pytest.mark.parametrize("x", FRACTIONS)
def test_relative_values_follow_the_windows(doc, x):
    laws = doc["laws"]
    for name in W1_LAWS:
        assert close(laws[name]["relative"][f"{x:g}"], 1.0 - x**4), name
    for name in W2_LAWS:
        assert close(laws[name]["relative"][f"{x:g}"], (1.0 - x**4) ** 2), name
    for name in PHYSICAL:
        assert close(laws[name]["relative"][f"{x:g}"], 1.0), name
    assert close(laws["threejs-legacy"]["relative"][f"{x:g}"], ((1.0 - x) * x * R) ** 2)  # no inverse square
    assert close(laws["babylon-standard"]["relative"][f"{x:g}"], (1.0 - x) * (x * R) ** 2)


@pytest.mark.parametrize(("percent", "p"), [("1", 0.01), ("10", 0.1)])
def test_the_stretches_within_the_bands_end_where_the_windows_leave_them(doc, percent, p):
    laws, up_to, start = doc["laws"], f"within_{percent}_percent_up_to", f"within_{percent}_percent_from"
    for name in W1_LAWS:  # 1 - x^4 = 1 - p
        assert close(laws[name][up_to], R * p**0.25), name
        assert laws[name][start] == 0.0, name
    for name in W2_LAWS:  # (1 - x^4)^2 = 1 - p
        assert close(laws[name][up_to], R * (1.0 - math.sqrt(1.0 - p)) ** 0.25), name
        assert laws[name][start] == laws[name]["near_clamp"], name
    for name in PHYSICAL:
        assert laws[name][up_to] == R, name
    # Unreal: W2 d^2 / (d^2 + 1 cm^2) = 1 - p at both ends; the stretch begins beyond the 1 cm clamp
    unreal = atlas_laws(R)["unreal"]
    for d in (laws["unreal"][start], laws["unreal"][up_to]):
        assert float(relative(unreal, np.array([d]))[0]) == pytest.approx(1.0 - p, rel=1e-12)
    assert laws["unreal"][start] > laws["unreal"]["near_clamp"]
    assert laws["unreal"][start] == pytest.approx(0.01 * math.sqrt((1.0 - p) / p), rel=1e-5)  # W2 ~ 1 there


def test_the_stretch_ends_at_the_last_float_inside_the_band(doc):
    gltf = atlas_laws(R)["gltf"]
    end = doc["laws"]["gltf"]["within_1_percent_up_to"]
    q = relative(gltf, np.array([end, np.nextafter(end, math.inf)]))
    assert abs(q[0] - 1.0) <= 0.01 < abs(q[1] - 1.0)


def test_near_clamps_and_parameters(doc):
    laws = doc["laws"]
    expected = {"gl": None, "inverse-square": None, "gltf": None, "sample-viewer": None, "threejs": 0.1,
                "filament": 0.01, "unreal": 0.01, "godot": 1e-4, "babylon-physical": math.sqrt(1e-7),
                "babylon-gltf": math.sqrt(1e-7), "unity-urp": math.sqrt(2.0**-14)}  # fmt: skip
    for name, clamp in expected.items():
        assert laws[name]["near_clamp"] == (None if clamp is None else pytest.approx(clamp, rel=1e-12)), name
    assert laws["gl"]["parameters"] == {"constant_attenuation": 0.0, "linear_attenuation": 0.0,
                                        "quadratic_attenuation": 1.0}  # fmt: skip
    for name in ("threejs", "threejs-legacy", "godot"):
        assert laws[name]["parameters"] == {"falloff.range": R, "falloff.decay": 2.0}, name
    assert laws["gltf"]["parameters"] == {"falloff.range": R}
    assert laws["inverse-square"]["parameters"] == {}


def test_cone_factors(doc):
    cones = doc["cones"]["laws"]
    ci, co, c = math.cos(math.radians(20.0)), math.cos(math.radians(35.0)), math.cos(math.radians(27.5))
    t = (c - co) / (ci - co)
    for name in ("gltf", "filament", "unreal", "babylon-gltf", "unity-urp"):
        assert cones[name]["factor"]["27.5"] == pytest.approx(t * t, rel=1e-12), name
        assert cones[name]["factor"]["10"] == 1.0 and cones[name]["factor"]["40"] == 0.0, name
    for name in ("sample-viewer", "threejs", "threejs-legacy"):
        assert cones[name]["factor"]["27.5"] == pytest.approx(t * t * (3.0 - 2.0 * t), rel=1e-12), name
    assert cones["gl"]["factor"]["10"] == pytest.approx(math.cos(math.radians(10.0)) ** 8, rel=1e-12)
    assert cones["gl"]["factor"]["40"] == 0.0
    assert cones["godot"]["factor"]["27.5"] == pytest.approx(1.0 - (1.0 - c) / (1.0 - co), rel=1e-12)  # exponent 1
    assert cones["babylon-physical"]["factor"]["40"] > 0.0  # no cut


def test_a_short_range_leaves_the_laws_without_an_inverse_square_outside_the_bands():
    short = atlas_document(1.0)
    for name in ("threejs-legacy", "babylon-standard"):  # q <= 1/16 and 4/27 at R = 1
        entry = short["laws"][name]
        assert entry["within_1_percent_from"] is None and entry["within_1_percent_up_to"] is None, name
    assert "<svg" in page_html(short)


def run_laws(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bench.cli", "laws", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=120)  # fmt: skip


def test_the_command_writes_laws_json_and_its_page(tmp_path, doc):
    out = tmp_path / "atlas"
    proc = run_laws("--range", "8", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    written = json.loads((out / "laws.json").read_text())
    assert written == json.loads(json.dumps(doc))
    assert written["laws"]["gltf"]["relative"]["0.5"] == 0.9375
    page = (out / "index.html").read_text()
    assert page.count("<svg") == 2 and "<script" not in page and 'src="http' not in page
    for name in [*DISTANCE_LAWS, *CONE_LAWS]:
        assert f">{name}<" in page, name
    assert sorted(p.name for p in out.iterdir()) == ["index.html", "laws.json", outdir.MANIFEST]


UNLISTED = "bench.io.outdir.TOP_LEVEL_FILES does not list laws.json, so a rerun may not replace it"


def test_a_second_run_replaces_the_first(tmp_path):
    out = tmp_path / "atlas"
    assert run_laws("--range", "8", "--out", str(out), "--quiet").returncode == 0
    proc = run_laws("--range", "4", "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "laws.json").read_text())["range"] == 4.0


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_a_bad_range_is_one_line_exit_2_and_nothing_written(tmp_path, value):
    out = tmp_path / "atlas"
    proc = run_laws(f"--range={value}", "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("run-bench laws: --range: "), proc.stderr
    assert f"got {value!r}" in proc.stderr
    assert sorted(tmp_path.iterdir()) == []
