"""The HTML report: built from synthetic results and images, checked as files and in headless Chromium.

The browser tests open the generated pages in Debian's Chromium through Selenium and Debian's
chromedriver (both installed by ``make setup``), and drive the page as a person would: they click
the A/B flip, move the wipe slider and the exposure control with the keyboard, and hover over a
render to read its pixel values.
"""

from __future__ import annotations

import base64
import json
import math
import re
import struct
import time
import zlib
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from chromium import chromium

from bench.report import write_report
from bench.report.charts import Axis
from bench.report.format import fmt_pm, script_json, slug
from bench.report.images import apply_lut, png_bytes
from bench.results import ResultsError

W, H = 64, 48  # non-square, so a swapped x and y shows
XSS_NAME = "<script>alert(1)</script>"
XSS_DESCRIPTION = "</script><script>alert(2)</script> & <img src=x onerror=alert(3)>"
TERMS = ("emission", "ambient", "diffuse", "specular", "total")


# --------------------------------------------------------------------------------------------
# Synthetic results and images, following the results.json contract
# --------------------------------------------------------------------------------------------


def synthetic_images(seed: int = 0) -> dict[str, np.ndarray]:
    """Per-term renders with known values: GL ramps in x (red) and y (green), the physical side
    brighter and bluer on the left, so every pixel differs between the two."""
    rng = np.random.default_rng(seed)
    x = (np.arange(W, dtype=np.float32) + 0.5) / W
    y = (np.arange(H, dtype=np.float32) + 0.5) / H
    xx, yy = np.meshgrid(x, y)
    images: dict[str, np.ndarray] = {}
    for k, term in enumerate(TERMS):
        scale = 1.0 if term == "total" else 0.2 + 0.15 * k
        gl = np.stack([xx, yy, np.full_like(xx, 0.25)], axis=-1) * scale
        phys = np.stack([0.9 - 0.6 * xx, 0.3 + 0.5 * yy, 1.3 - xx], axis=-1) * scale  # exceeds 1 at the left
        phys += rng.normal(0, 0.01, phys.shape).astype(np.float32)
        images[f"gl.{term}"] = gl.astype(np.float32)
        images[f"phys.{term}"] = phys.astype(np.float32)
        images[f"phys.{term}.stderr"] = np.full_like(gl, 0.01, dtype=np.float32)
        images[f"signed.{term}"] = (gl - phys).astype(np.float32)  # GL - physical, as bench.compare
    images["phys.indirect"] = (0.05 * np.stack([xx, xx, yy], axis=-1)).astype(np.float32)
    images["flip.total"] = np.clip(np.abs(images["signed.total"]).mean(axis=-1), 0, 1).astype(np.float32)
    images["opengl.mesa"] = (images["gl.total"] * 1.001).astype(np.float32)  # the real-OpenGL section's image
    return images


def _m(value: float, stderr: float) -> dict[str, float]:
    return {"value": value, "stderr": stderr}


def synthetic_term_metrics(k: int) -> dict:
    return {
        "rmse": _m(0.01 * (k + 1), 0.001),
        "relmse": _m(1.1e-05 * (k + 1), 2e-7),
        "smape": _m(0.12, 0.003),
        "bias_percent": _m(-3.4 + k, 0.21),
        "psnr_db": _m(32.5, 0.4),
        "ciede2000_mean": _m(2.31 + k, 0.042),
        "ciede2000_p95": _m(7.9, 0.3),
        "flip_mean": _m(0.081, 0.0012),
        "mse_noise_corrected": _m(1e-4 * (k + 1), 2e-6),
        "relmse_noise_corrected": _m(1e-5 * (k + 1), 2e-7),
        "per_channel": {"rmse": [0.01, 0.02, 0.03], "bias_percent": [-1.0, 2.0, 3.5]},
        "rmse_noise_floor": 0.004,
        "significance": {
            "verdict": "significant" if k % 2 == 0 else "within noise",
            "decided_by": "the per-pixel and the image-mean z-test" if k % 2 == 0 else "both z-tests pass",
            "pixel_test": {"fraction_passed": 0.93, "threshold": 4.9, "passed": False},
            "mean_test": {"z": 12.3, "difference": 0.01, "stderr": 0.001, "passed": k % 2 == 1},
        },
    }


def synthetic_falloff(light: int, kc: float, kl: float, kq: float) -> dict:
    d = np.geomspace(2.1, 4.3, 48)
    gl = 1 / (kc + kl * d + kq * d**2)
    phys = 1 / d**2
    ratio = gl / phys
    weight = np.exp(-(((d - 3.0) / 0.5) ** 2))
    sign = np.sign(ratio - 1)
    crossings = [float(d[i]) for i in np.nonzero(sign[1:] != sign[:-1])[0]]
    near = np.abs(ratio - 1) < 0.1
    edges = np.flatnonzero(np.diff(np.concatenate([[0], near.astype(int), [0]])))
    within = [[float(d[a]), float(d[b - 1])] for a, b in zip(edges[::2], edges[1::2])]
    return {
        "light": light,
        "kc": kc,
        "kl": kl,
        "kq": kq,
        "distance_range": [2.1, 4.3],
        "pixels": 1000,
        "curve": {
            "d": d.tolist(),
            "gl": gl.tolist(),
            "physical": phys.tolist(),
            "ratio": ratio.tolist(),
            "weight": (weight / weight.sum()).tolist(),
        },
        "crossings": crossings,
        "within_10_percent": within,
        "fit_keep_kc": {"kc": 1.0, "kl": 0.05, "kq": 0.2, "rms_rel_error": 0.12, "max_rel_error": 0.2},
        "fit_intensity": {"scale": 0.8, "rms_rel_error": 0.3, "max_rel_error": 0.5},
        "measured": {
            "physical_exponent": 2.0000004,
            "physical_stderr": 2e-6,
            "gl_exponent": 0.61,
            "gl_stderr": 1e-4,
            "gl_predicted_exponent": 0.6100001,
            "gl_local_exponent": [0.4, 0.8],
            "pixels": 1000,
            "materials": 2,
        }
        if light == 0
        else None,
        "measured_note": None if light == 0 else "fewer lit pixels at different distances than the fit needs",
    }


def synthetic_ladder(contributions: list[tuple[str, float, float]]) -> dict:
    """Ladder steps from (name, contribution, stderr): the first is the starting value."""
    steps, running = [], 0.0
    for i, (name, amount, se) in enumerate(contributions):
        running = amount if i == 0 else running + amount
        contribution = 0.0 if i == 0 else amount
        steps.append({"name": name, "kind": ("gl", "convention", "physics")[min(i, 2)], "value": running,
                      "contribution": contribution, "stderr": se, "z": contribution / se if se else None,
                      "verdict": "significant" if abs(contribution) > 2.576 * se else "within noise",
                      "percent_of_physical": 100 * contribution / 0.2, "rmse_to_physical": 0.01})  # fmt: skip
    return steps


def synthetic_results() -> dict:
    full = {
        "stem": "point-sphere",
        "name": "Point light on a sphere",
        "description": "One positional light with GL's default attenuation (1, 0, 0).",
        "file": "scenes/point-sphere.toml",
        "scene_hash": "0123abcd",
        "resolution": [W, H],
        "spp": 64,
        "seed": 0,
        "physical_total_relative_stderr": 0.031,
        "physical_options": {"spot": "gl", "bsdf": "modphong", "max_depth": 16},
        "parameters": {
            "camera": {"eye": [0, 0, 5], "target": [0, 0, 0], "fov": 40.0, "resolution": [W, H]},
            "light_model": {"ambient": [0.2, 0.2, 0.2, 1.0], "local_viewer": False, "specular": "blinn"},
            "lights": [{"position": [2, 2, 3, 1], "diffuse": [1, 1, 1, 1], "constant_attenuation": 1.0}],
            "shapes": [{"type": "sphere", "radius": 1.0, "material": {"shininess": 32.0}}],
        },
        "mapping_notes": ["lights[0]: point light, intensity = diffuse colour", "shapes[0]: modified Phong BSDF"],
        "opengl": {
            "renderer": "GLSL 1.20 GL 2.1 shader, per fragment",
            "compared": True,
            "reason": None,
            "interior_pixels": 3000,
            "within_tolerance": 1.0,
            "max_abs_difference": 2e-6,
            "passed": True,
        },
        "equivalence": {
            "passed": True,
            "checks": [
                {"term": t, "passed": True, "max_rel_error": 1.1e-05, "compared": 3909, "excluded": 22, "detail": ""}
                for t in ("ambient", "diffuse", "specular")
            ],
        },
        "metrics": {t: synthetic_term_metrics(k) for k, t in enumerate(("ambient", "diffuse", "specular", "total"))},
        "falloff": [synthetic_falloff(0, 1.0, 0.1, 0.02), synthetic_falloff(1, 6.0, 0.3, 0.0)],
        "ladder": {
            "steps": synthetic_ladder(
                [
                    ("GL as configured", 0.0, 0.0),
                    ("physical 1/d^2 falloff", -0.03, 0.001),
                    ("energy-conserving specular", 0.012, 0.0008),
                    ("no clamping", 0.004, 0.0005),
                    ("shadows", -0.021, 0.0009),
                    ("indirect light", 0.009, 0.0011),
                    ("area of the light", -0.024, 0.001),
                ]
            ),
            "total_difference": {"value": -0.05, "stderr": 0.002},
            "metric": "mean radiance over the pixels that see a surface; contributions: rung - previous",
            "light_units": [0.5],
        },
        "calibration": {
            "method": "GL light colours x g_i, NNLS",
            "lights": [
                {
                    "light": 0,
                    "scale": 0.25,
                    "stderr": 0.001,
                    "lights_anything": True,
                    "gl_diffuse": [0.25, 0.25, 0.25],
                    "gl_specular": [0.25, 0.25, 0.25],
                    "physical_intensity": [12.566, 12.566, 12.566],
                }
            ],
            "ambient": {
                "scale": 3.5,
                "stderr": 0.01,
                "gl_ambient": [0.7, 0.7, 0.7],
                "environment_radiance": [0.057, 0.057, 0.057],
            },
            "residual_rms": 0.01,
            "metrics": {
                t: {**synthetic_term_metrics(k), "flip_mean": _m(None, None)}
                for k, t in enumerate(("ambient", "diffuse", "specular", "total"))
            },
        },
        "summary": "GL is 38.2 % brighter than the path tracer, mostly from the light units.",
        "withheld": None,
        "emitter_pixels": {"pixels": 12, "metrics": synthetic_term_metrics(5)},
        "seconds": 1.5,
    }
    # Numbers that do not exist are null, NaN or infinite; every text field carries markup that must stay text.
    unknown = {name: {"value": None, "stderr": None} for name in ("relmse", "smape", "bias_percent", "flip_mean")}
    hostile = {
        **full,
        "stem": "xss-scene",
        "name": XSS_NAME,
        "description": XSS_DESCRIPTION,
        "parameters": {
            **full["parameters"],
            "shapes": [{"type": "sphere", "name": "</script><b>x</b>", "material": {"name": "<i>not html</i>"}}],
        },
        "mapping_notes": ["</li><script>alert(4)</script>"],
        "equivalence": {"passed": True, "checks": []},
        "falloff": [],
        "ladder": None,
        "calibration": None,
        "summary": "<script>alert(5)</script>",
        "metrics": {
            "total": {
                **synthetic_term_metrics(0),
                **unknown,
                "rmse": {"value": float("nan"), "stderr": None},
                "psnr_db": {"value": float("inf"), "stderr": None},
            }
        },
    }
    return {
        "schema": "bench-results/3",
        "created": "2026-01-01T00:00:00+00:00",
        "software": {"bench": "0.1.0", "mitsuba": "3.9.1", "drjit": "1.5.0", "variant": "llvm_ad_rgb"},
        "settings": {
            "spp": 64,
            "seed": 0,
            "resolution": None,
            "shading": None,
            "specular": None,
            "spot": "gl",
            "variant": "llvm_ad_rgb",
            "target_error": None,
            "time_budget": None,
        },
        "conventions": {"exposure": "0", "tone_map": "none (clamp)", "relmse_epsilon": "0.01"},
        "scenes": [full, hostile],
    }


def synthetic_image_set() -> dict[str, dict[str, np.ndarray]]:
    images = synthetic_images()
    partial = {k: images[k] for k in ("gl.total", "phys.total")}
    return {"point-sphere": images, "xss-scene": partial}


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report")
    (out / "perf.svg").write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="200" height="60"><rect width="200" height="60" fill="#ddd"/>'
        '<text x="10" y="35">perf</text></svg>'
    )
    perf = {"total_seconds": 12.5, "scenes": [{"stem": "point-sphere", "gl_ms": 3.2, "ok": True}], "label": "x"}
    index = write_report(synthetic_results(), synthetic_image_set(), out, perf=perf)
    assert index == out / "index.html"
    return out


# --------------------------------------------------------------------------------------------
# The files
# --------------------------------------------------------------------------------------------


def test_writes_an_index_and_a_page_per_scene_and_no_temporary_files(report):
    assert (report / "index.html").is_file()
    assert (report / "point-sphere" / "index.html").is_file()
    assert (report / "xss-scene" / "index.html").is_file()
    assert not [p for p in report.rglob("*") if p.name.endswith(".tmp")]


def test_pages_are_self_contained(report):
    for page in report.rglob("*.html"):
        html = page.read_text()
        assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html), page
        assert "@import" not in html and "url(" not in html
        for uri in re.findall(r"""src="([^"]+)\"""", html):
            assert uri.startswith("data:"), uri


def test_scene_text_is_escaped(report):
    for page in (report / "index.html", report / "xss-scene" / "index.html"):
        html = page.read_text()
        assert XSS_NAME not in html
        assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
        assert "<img src=x" not in html and "alert(2)</script>" not in html
        assert "<script>alert(4)" not in html
        # The only script elements are the page's own: the data block and the viewer.
        assert len(re.findall(r"<script\b", html)) == (0 if page.name == "index.html" and page.parent == report else 2)


def test_inline_json_cannot_close_the_script():
    text = str(script_json({"name": "</script><b>&", "line": "\u2028", "nan": float("nan")}))
    assert "<" not in text and ">" not in text and "&" not in text and "\u2028" not in text
    assert json.loads(text) == {"name": "</script><b>&", "line": "\u2028", "nan": None}


def test_charts_are_well_formed_svg(report):
    html = (report / "point-sphere" / "index.html").read_text()
    charts = re.findall(r"<svg\b.*?</svg>", html, flags=re.S)
    assert len(charts) == 5  # attenuation and ratio per light, the ladder
    for svg in charts:
        ElementTree.fromstring(svg)
    ladder = charts[-1]
    assert ladder.count("<rect") == 8  # start, six steps, the total
    assert "physical 1/d^2 falloff" in ladder


def test_missing_pieces_show_as_na(report):
    html = (report / "xss-scene" / "index.html").read_text()
    assert "no positional light" in html
    assert html.count("n/a") >= 5
    assert "∞" in html  # PSNR of identical images


def test_emitter_pixels_have_their_own_table(report):
    html = (report / "point-sphere" / "index.html").read_text()
    assert 'id="emitter-metrics-table"' in html and "These 12 pixels see an emitter directly" in html


def test_index_has_cards_headline_numbers_and_performance(report):
    html = (report / "index.html").read_text()
    assert html.count('class="card"') == 2
    assert "5.31 ± 0.04" in html  # the total CIEDE2000 mean of point-sphere
    assert 'href="point-sphere/index.html"' in html and 'href="xss-scene/index.html"' in html
    assert 'id="performance"' in html and "data:image/svg+xml;base64," in html
    assert "total_seconds" in html and "scenes[0].gl_ms" in html and "scenes[0].ok" not in html


def with_scenes(*scenes: dict) -> dict:
    return {**synthetic_results(), "scenes": list(scenes)}


def test_an_empty_result_still_writes_an_index(tmp_path):
    index = write_report(with_scenes(), {}, tmp_path)
    assert "No scenes" in index.read_text()
    odd = [{**synthetic_results()["scenes"][1], "stem": stem} for stem in ("../odd name", "")]
    write_report(with_scenes(*odd), {"../odd name": {"gl.total": np.zeros((4, 4))}}, tmp_path)
    assert (tmp_path / "odd-name" / "index.html").is_file() and (tmp_path / "scene" / "index.html").is_file()


def test_malformed_results_are_refused_naming_the_field(tmp_path):
    # A typed document: a missing or mistyped field is an error that names it, and nothing is written.
    scene = synthetic_results()["scenes"][0]
    missing = {k: v for k, v in scene.items() if k != "equivalence"}
    with pytest.raises(ResultsError, match=r"scenes\[0\]\.equivalence: Field required"):
        write_report(with_scenes(missing), {}, tmp_path)
    with pytest.raises(ResultsError, match=r"scenes\[0\]\.name: Input should be a valid string"):
        write_report(with_scenes({**scene, "name": 42}), {}, tmp_path)
    bad_metric = {**scene, "metrics": {"total": {**scene["metrics"]["total"], "rmse": "big"}}}
    with pytest.raises(ResultsError, match=r"scenes\[0\]\.metrics\.total\.rmse"):
        write_report(with_scenes(bad_metric), {}, tmp_path)
    assert not list(tmp_path.iterdir())


def test_malformed_images_and_perf_still_render(tmp_path):
    scene = {**synthetic_results()["scenes"][1], "stem": "odd"}
    images = {"odd": {"gl.total": "not an image", "phys.total": np.zeros((2, 3, 5)), "flip.total": [[0.5]]}}
    write_report(with_scenes(scene), images, tmp_path, perf=[1, {"a": 2}])
    html = (tmp_path / "odd" / "index.html").read_text()
    assert "n/a" in html
    assert "[1].a" in (tmp_path / "index.html").read_text()


def test_rewriting_replaces_the_pages_whole(tmp_path):
    write_report(synthetic_results(), synthetic_image_set(), tmp_path)
    first = (tmp_path / "index.html").stat().st_ino
    write_report(with_scenes(), {}, tmp_path)
    assert (tmp_path / "index.html").stat().st_ino != first  # a new file renamed into place
    assert "No scenes" in (tmp_path / "index.html").read_text()


def test_number_formatting_with_uncertainty():
    assert fmt_pm(2.3126, 0.0421) == "2.31 ± 0.04"  # one digit of error, two when it starts with 1 or 2
    assert fmt_pm(2.3126, 0.021) == "2.313 ± 0.021"
    assert fmt_pm(-3.4, 0.21) == "-3.40 ± 0.21"
    assert fmt_pm(1234.4, 12) == "1234 ± 12"
    assert fmt_pm(1.1e-05, 2e-7) == "(1.100 ± 0.020)e-05"
    assert fmt_pm(0.5) == "0.5" and fmt_pm(None) == "n/a" and fmt_pm(float("nan"), 1) == "n/a"
    assert fmt_pm(float("inf")) == "∞" and fmt_pm(True) == "n/a"


def test_slugs_are_safe_and_unique():
    taken: set[str] = set()
    assert slug("point-sphere", taken) == "point-sphere"
    assert slug("point-sphere", taken) == "point-sphere-2"
    assert slug("../../etc", taken) == "etc"
    assert slug(None, taken) == "scene"


def test_png_encoder_writes_a_valid_png():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    data = png_bytes(rgb)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert (width, height) == (3, 2)
    idat = data[data.index(b"IDAT") + 4 : data.index(b"IEND") - 8]
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(2, 1 + 9)
    np.testing.assert_array_equal(rows[:, 1:].reshape(2, 3, 3), rgb)


def test_axes_map_values_and_pick_ticks():
    log = Axis(1.0, 100.0, 0.0, 200.0, log=True)
    assert log(10.0) == pytest.approx(100.0)
    assert log.ticks() == [1, 2, 5, 10, 20, 50, 100]
    lin = Axis(-0.053, 0.004, 0.0, 100.0)
    assert lin.ticks() == [-0.05, -0.04, -0.03, -0.02, -0.01, 0.0]
    narrow = Axis(2.0, 4.4, 0.0, 100.0, log=True)
    assert narrow.ticks() == [2.0, 2.5, 3.0, 3.5, 4.0]


def test_colour_maps_cover_the_range():
    from bench.report.images import DIVERGING, VIRIDIS

    ends = apply_lut(np.array([-1.0, 0.0, 1.0]), -1.0, 1.0, DIVERGING)
    assert ends[1].min() > 235  # white in the middle
    assert ends[0][2] > ends[0][0] and ends[2][0] > ends[2][2]  # blue below, red above
    lightness = VIRIDIS.astype(float) @ [0.2126, 0.7152, 0.0722]
    assert np.all(np.diff(lightness) >= -1)  # brighter with value


# --------------------------------------------------------------------------------------------
# In the browser
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium driven by Selenium, with a fresh profile and no network features."""
    with chromium() as driver:
        yield driver


def open_page(driver, path: Path, ready: bool = True) -> None:
    driver.get(path.as_uri())
    deadline = time.monotonic() + 20
    script = "return document.readyState === 'complete' && (!arguments[0] || !!document.body.dataset.ready)"
    while not driver.execute_script(script, ready):
        assert time.monotonic() < deadline, "the page did not finish loading"
        time.sleep(0.05)
    assert driver.execute_script("return document.body.dataset.ready || 'none'") in ("1", "none")


def severe_console_entries(driver) -> list[dict]:
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def assert_page_is_sound(driver) -> None:
    """No console errors, no dialogs, no network, every image decoded, every canvas drawn."""
    assert severe_console_entries(driver) == []
    assert driver.execute_script("return window.__dialogs") == []
    resources = driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
    assert all(r.startswith(("data:", "blob:")) for r in resources), resources
    bad_images = driver.execute_script(
        "return [...document.images].filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt)"
    )
    assert bad_images == []
    blank = driver.execute_script(
        """return [...document.querySelectorAll('canvas')].filter(c => {
             const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
             for (let i = 3; i < d.length; i += 4) if (d[i] !== 0) return false;
             return true;
           }).map(c => c.id)"""
    )
    assert blank == []


def canvas_pixel(driver, canvas_id: str, x: int, y: int) -> list[int]:
    return driver.execute_script(
        "const c = document.getElementById(arguments[0]);"
        "return [...c.getContext('2d').getImageData(arguments[1], arguments[2], 1, 1).data]",
        canvas_id,
        x,
        y,
    )[:3]


def shown(value: np.ndarray, exposure: float = 0.0, srgb: bool = False) -> list[int]:
    """What the page should draw for linear RGB ``value``: scaled, clamped, optionally sRGB-encoded."""
    x = np.clip(np.asarray(value, np.float64) * 2.0**exposure, 0, 1)
    if srgb:
        x = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    return [round(v * 255) for v in x]


def close(a: list[int], b: list[int]) -> bool:
    return all(abs(p - q) <= 1 for p, q in zip(a, b))


def save_screenshot(driver, path: Path) -> Path:
    """A full-page screenshot (through the DevTools protocol, beyond the viewport)."""
    size = driver.execute_script(
        "return [document.documentElement.scrollWidth, Math.min(document.documentElement.scrollHeight, 12000)]"
    )
    shot = driver.execute_cdp_cmd(
        "Page.captureScreenshot",
        {
            "format": "png",
            "captureBeyondViewport": True,
            "clip": {"x": 0, "y": 0, "width": size[0], "height": size[1], "scale": 1},
        },
    )
    path.write_bytes(base64.b64decode(shot["data"]))
    print(f"screenshot: {path}")
    return path


def test_scene_page_in_the_browser(browser, report, tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    images = synthetic_images()
    gl, phys = images["gl.total"], images["phys.total"]
    open_page(browser, report / "point-sphere" / "index.html")
    assert_page_is_sound(browser)
    assert browser.find_element(By.ID, "scene-name").text == "Point light on a sphere"
    assert len(browser.find_elements(By.CSS_SELECTOR, "section.term")) == 6  # five terms and indirect light

    # The side-by-side canvases show the renders as they are (exposure 0, no sRGB).
    px, py = 5, 7
    assert close(canvas_pixel(browser, "gl-total", px, py), shown(gl[py, px]))
    assert close(canvas_pixel(browser, "phys-total", px, py), shown(phys[py, px]))

    # The comparison viewer: GL left of the wipe. The A/B flip swaps the sides.
    assert close(canvas_pixel(browser, "cmp-total", px, py), shown(gl[py, px]))
    browser.find_element(By.ID, "flip-total").click()
    assert browser.find_element(By.ID, "cmp-total").get_attribute("data-left") == "phys"
    assert close(canvas_pixel(browser, "cmp-total", px, py), shown(phys[py, px]))
    ActionChains(browser).send_keys("f").perform()  # the key flips back
    assert close(canvas_pixel(browser, "cmp-total", px, py), shown(gl[py, px]))

    # The wipe: all the way left shows only the right side's render, all the way right only the left's.
    slider = browser.find_element(By.ID, "slider-total")
    qx = W - 3
    assert close(canvas_pixel(browser, "cmp-total", qx, py), shown(phys[py, qx]))
    slider.send_keys(Keys.END)
    assert close(canvas_pixel(browser, "cmp-total", qx, py), shown(gl[py, qx]))
    slider.send_keys(Keys.HOME)
    assert close(canvas_pixel(browser, "cmp-total", px, py), shown(phys[py, px]))

    # Hover: the read-out shows the values of the pixel under the mouse, in both renders.
    canvas = browser.find_element(By.ID, "phys-total")
    rect = browser.execute_script("const r = arguments[0].getBoundingClientRect(); return [r.width, r.height]", canvas)
    dx, dy = -70, 30  # from the centre, in CSS pixels
    hx = math.floor((rect[0] / 2 + dx) / rect[0] * W)
    hy = math.floor((rect[1] / 2 + dy) / rect[1] * H)
    ActionChains(browser).move_to_element_with_offset(canvas, dx, dy).perform()
    readout = browser.find_element(By.ID, "readout-total")
    field = lambda name: readout.find_element(By.CSS_SELECTOR, f'[data-field="{name}"]').text  # noqa: E731
    assert field("xy") == f"({hx}, {hy})"
    np.testing.assert_allclose([float(v) for v in field("gl").split(",")], gl[hy, hx], rtol=1e-5)
    np.testing.assert_allclose([float(v) for v in field("phys").split(",")], phys[hy, hx], rtol=1e-5)
    np.testing.assert_allclose([float(v) for v in field("stderr").split(",")], [0.01] * 3, rtol=1e-5)
    np.testing.assert_allclose([float(v) for v in field("diff").split(",")], gl[hy, hx] - phys[hy, hx], atol=1e-6)
    assert float(field("flip")) == pytest.approx(float(images["flip.total"][hy, hx]), rel=1e-5)

    # Exposure: ten steps of 0.1 to the right double the values; the sRGB toggle encodes them.
    exposure = browser.find_element(By.ID, "exposure")
    exposure.send_keys(*([Keys.ARROW_RIGHT] * 10))
    assert browser.find_element(By.ID, "exposure-value").text == "+1.0 EV"
    assert close(canvas_pixel(browser, "gl-total", px, py), shown(gl[py, px], exposure=1))
    assert canvas_pixel(browser, "gl-total", px, py) != canvas_pixel(browser, "gl-diffuse", px, py)
    browser.find_element(By.ID, "srgb").click()
    assert close(canvas_pixel(browser, "phys-total", px, py), shown(phys[py, px], exposure=1, srgb=True))
    browser.find_element(By.ID, "exposure-reset").click()
    assert close(canvas_pixel(browser, "phys-total", px, py), shown(phys[py, px], srgb=True))

    assert_page_is_sound(browser)
    shot = save_screenshot(browser, tmp_path / "scene.png")
    assert shot.stat().st_size > 10_000


def test_hostile_scene_page_shows_its_name_as_text(browser, report, tmp_path):
    from selenium.webdriver.common.by import By

    open_page(browser, report / "xss-scene" / "index.html")
    assert_page_is_sound(browser)
    assert browser.find_element(By.ID, "scene-name").text == XSS_NAME
    assert browser.find_element(By.ID, "scene-description").text == XSS_DESCRIPTION
    assert browser.title.startswith(XSS_NAME)
    assert browser.execute_script("return document.scripts.length") == 2
    save_screenshot(browser, tmp_path / "hostile.png")


def test_index_page_in_the_browser(browser, report, tmp_path):
    from selenium.webdriver.common.by import By

    open_page(browser, report / "index.html", ready=False)
    assert_page_is_sound(browser)
    cards = browser.find_elements(By.CSS_SELECTOR, "article.card")
    assert [c.find_element(By.CSS_SELECTOR, "h3").text for c in cards] == ["Point light on a sphere", XSS_NAME]
    assert len(browser.find_elements(By.CSS_SELECTOR, ".card img")) == 4
    assert browser.find_elements(By.CSS_SELECTOR, "#performance img")
    save_screenshot(browser, tmp_path / "index.png")

    # Following a card's link opens that scene's page.
    cards[0].find_element(By.CSS_SELECTOR, "h3 a").click()
    open_page(browser, report / "point-sphere" / "index.html")
    assert browser.current_url.endswith("/point-sphere/index.html")
    assert_page_is_sound(browser)


def test_the_real_opengl_section_shows_both_images_and_the_map(report):
    page = (report / "point-sphere" / "index.html").read_text()
    section = page[page.index('<section id="opengl">') : page.index('<section id="equivalence">')]
    assert "Mesa (real OpenGL)" in section and "the kernel" in section and "Mesa − kernel, signed" in section
    assert section.count("<img ") >= 4  # two images, the map and its colour bar
    assert "100.00 %" in section


def test_an_exact_physical_total_shows_its_zero_error(tmp_path):
    # No environment and no indirect light: the total's median relative error is 0, a value, not a missing one.
    scene = {**synthetic_results()["scenes"][0], "physical_total_relative_stderr": 0.0}
    write_report(with_scenes(scene), {}, tmp_path)
    html = (tmp_path / scene["stem"] / "index.html").read_text()
    assert "<dt>physical total, median relative error</dt><dd>0.00 %</dd>" in html


def test_the_index_shows_each_scenes_error_budget(report):
    # The bar splits the as-configured bias by the ladder's kinds: share_k = -100 sum(contributions of kind k) / P,
    # with P the last rung's mean (the physical total), so the shares add up to 100 (GL - P) / P.
    html = (report / "index.html").read_text()
    cards = html.split('<article class="card"')[1:]
    assert len(cards) == 2 and "budget-gl" not in cards[1]  # the second scene has no ladder
    steps = synthetic_results()["scenes"][0]["ladder"]["steps"]
    physical, start = steps[-1]["value"], steps[0]["value"]
    expected = {kind: -100 * sum(s["contribution"] for s in steps if s["kind"] == kind) / physical
                for kind in ("gl", "convention", "physics")}  # fmt: skip
    shown = {k: float(v) for k, v in re.findall(r'class="budget-(\w+)" data-share="([^"]+)"', cards[0])}
    assert shown == pytest.approx(expected, rel=1e-5)
    assert sum(shown.values()) == pytest.approx(100 * (start - physical) / physical, rel=1e-5)
    calibrated = synthetic_results()["scenes"][0]["calibration"]["metrics"]["total"]["bias_percent"]["value"]
    assert re.search(r'class="budget-calibrated"[^>]*>[+−]' + re.escape(f"{abs(calibrated):.4g}"), cards[0])
