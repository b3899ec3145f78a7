"""``run-bench compare-image``: an image from another renderer against the kernel (and the path tracer).

The kernel's own image passes (EXR exactly; PNG within half a code through the
transfer function) and fails when changed: by 1e-3 relative, by one pixel, by
one code, or read with the wrong transfer function.  Mesa's renders of every
default scene, a second rasteriser with its own edge rules and sub-pixel grid,
pass on the compared pixels.  Bad input exits 2 with one line and writes nothing.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.cli import main
from bench.gl import render_gbuffer, shade_image
from bench.gl.glsl import FRAGMENT_SHADER
from bench.io.exr import exr_layers, write_exr
from bench.opengl.mesa_render import render_scene
from bench.physical import render_terms
from bench.report.images import png_bytes
from bench.scene import load_scene
from bench.scene.mitsuba import scene_meshes
from bench.tools.compare_image.load import linear_to_srgb, srgb_to_linear
from bench.tools.compare_image.pixels import SUBPIXEL

ROOT = Path(__file__).parent.parent
SCENES = sorted((ROOT / "scenes").glob("*.toml"))


@pytest.fixture(autouse=True)
def in_project(monkeypatch):
    monkeypatch.chdir(ROOT)  # scene names resolve against ./scenes, as for run-bench


def run(*args: str | Path) -> int:
    try:
        return main(["compare-image", *map(str, args)])
    except SystemExit as exit:  # argparse's errors
        return int(exit.code)


def results(out: Path) -> dict:
    return json.loads((out / "results.json").read_text())


def kernel(stem: str) -> np.ndarray:
    return shade_image(load_scene(ROOT / "scenes" / f"{stem}.toml"))["total"]


def write_rgb(path: Path, rgb: np.ndarray, half: bool = False) -> Path:
    """An EXR as most renderers write it: channels R, G, B (float32, or half floats)."""
    import OpenEXR

    dtype = np.float16 if half else np.float32
    channels = {c: np.ascontiguousarray(rgb[..., i], dtype=dtype) for i, c in enumerate("RGB")}
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, channels) as f:
        f.write(str(path))
    return path


def write_png(path: Path, codes: np.ndarray) -> Path:
    if codes.dtype == np.uint8:
        path.write_bytes(png_bytes(codes))
    else:  # 16 bits: through Mitsuba's writer
        import mitsuba as mi

        mi.Bitmap(codes, mi.Bitmap.PixelFormat.RGB).write(str(path))
    return path


def test_the_kernels_own_image_as_exr_matches_and_is_set_beside_the_path_tracer(tmp_path, capsys):
    image = write_exr(tmp_path / "mine.exr", {"gl.total": kernel("teapot-gold")})
    out = tmp_path / "out"
    assert run(image, "--scene", "teapot-gold", "--spp", "8", "--out", out) == 0
    r = results(out)
    assert r["passed"] and r["max_abs_difference"] == 0.0 and r["pixels_outside"] == 0
    assert r["compared_pixels"] > 5000 and r["input"]["format"] == "exr" and r["input"]["layer"] == "gl.total"
    physical = r["physical"]
    assert physical["spp"] == 8
    assert physical["image"]["metrics"] == physical["kernel"]["metrics"]  # the same image, the same figures
    assert physical["image"]["metrics"]["rmse"]["stderr"] > 0  # with the path tracer's uncertainty
    assert physical["image"]["significance"]["verdict"] in ("within noise", "significant")
    for name in ("image.png", "kernel.png", "difference.png", "outside.png", "physical.png"):
        assert (out / "teapot-gold" / name).is_file()
    page = (out / "index.html").read_text()
    assert "mine.exr against GL's equation" in page and 'class="matches"' in page
    assert "data:image/png;base64," in page and "<script" not in page  # self-contained, static
    assert "matches the kernel on scene teapot-gold" in capsys.readouterr().out


def test_the_physical_means_standard_error_takes_the_channels_as_correlated(tmp_path):
    from bench.tools.compare_image.check import check_image
    from bench.tools.compare_image.load import read_image

    scene = load_scene(ROOT / "scenes" / "point-sphere.toml")
    image = read_image(write_rgb(tmp_path / "k.exr", kernel("point-sphere")))
    check = check_image(scene, "point-sphere", image, spp=4)
    s = check.physical.stderr[check.compared]  # (N, 3): the compared pixels' per-channel standard errors
    by_hand = np.sqrt(np.sum(s.mean(axis=-1) ** 2)) / len(s)  # a pixel's channels share their light paths
    assert check.numbers()["physical"]["physical_mean_stderr"] == pytest.approx(by_hand, rel=1e-12)
    assert by_hand > 1.2 * np.sqrt(np.sum(s**2)) / s.size  # independent treatment: too small


def test_a_perturbed_image_differs_and_the_report_shows_where(tmp_path):
    import mitsuba as mi

    k = kernel("point-sphere")
    out = tmp_path / "out"
    assert run(write_rgb(tmp_path / "scaled.exr", k * 1.001), "--scene", "point-sphere", "--spp", "0",
               "--out", out) == 1  # fmt: skip
    r = results(out)
    assert not r["passed"] and r["pixels_outside"] > 0.5 * r["compared_pixels"]
    # one compared pixel 1e-3 brighter: exactly that pixel is outside
    compared = np.argwhere(gb_compared("point-sphere"))
    y, x = (int(v) for v in compared[len(compared) // 2])
    one = k.copy()
    one[y, x] += 1e-3
    assert run(write_rgb(tmp_path / "one.exr", one), "--scene", "point-sphere", "--spp", "0", "--out", out) == 1
    r = results(out)
    assert r["pixels_outside"] == 1 and (r["worst_pixels"][0]["x"], r["worst_pixels"][0]["y"]) == (x, y)
    outside = np.array(mi.Bitmap(str(out / "point-sphere" / "outside.png")))
    assert np.argwhere((outside == np.array([255, 0, 200])).all(axis=-1)).tolist() == [[y, x]]
    assert 'class="differs"' in (out / "index.html").read_text()


def test_a_half_float_exr_matches_within_its_rounding(tmp_path):
    k = kernel("spot-square")
    out = tmp_path / "out"
    assert (
        run(write_rgb(tmp_path / "half.exr", k, half=True), "--scene", "spot-square", "--spp", "0", "--out", out) == 0
    )
    r = results(out)
    assert r["passed"] and r["max_abs_difference"] > 1e-5  # half floats: beyond the float tolerance, within 2^-11
    assert "half floats" in (out / "index.html").read_text()
    assert run(write_rgb(tmp_path / "off.exr", k * 1.002, half=True), "--scene", "spot-square", "--spp", "0",
               "--out", out) == 1  # fmt: skip


@pytest.mark.parametrize("bits", [8, 16])
def test_a_png_of_the_clamped_kernel_image_matches_within_half_a_code(tmp_path, bits):
    top = 2**bits - 1
    k = kernel("teapot-gold")  # clamped by GL; its highlight reaches 1
    assert k.max() == 1.0
    codes = np.round(linear_to_srgb(k) * top).astype(np.uint8 if bits == 8 else np.uint16)
    out = tmp_path / "out"
    png = write_png(tmp_path / "srgb.png", codes)
    assert run(png, "--scene", "teapot-gold", "--transfer", "srgb", "--spp", "0", "--out", out) == 0
    r = results(out)
    assert r["passed"] and r["input"]["bits"] == bits and r["input"]["transfer"] == "srgb"
    decoded = srgb_to_linear(codes / top)
    assert r["max_abs_difference"] == pytest.approx(np.abs(decoded - k)[gb_compared("teapot-gold")].max(), rel=1e-9)
    # the same codes read as linear values: gamma-encoded values compared by accident, caught
    assert run(png, "--scene", "teapot-gold", "--transfer", "linear", "--spp", "0", "--out", out) == 1
    if bits == 8:  # one code off at one pixel is outside (a step is at least 3e-4 in linear, the slack 1e-5)
        y, x = k.shape[0] // 2, k.shape[1] // 2  # the teapot, at the centre
        assert gb_compared("teapot-gold")[y, x]
        codes[y, x, 1] = codes[y, x, 1] + 1 if codes[y, x, 1] < top else codes[y, x, 1] - 1
        assert run(write_png(tmp_path / "off.png", codes), "--scene", "teapot-gold", "--transfer", "srgb",
                   "--spp", "0", "--out", out) == 1  # fmt: skip
        assert results(out)["pixels_outside"] == 1


def gb_compared(stem: str) -> np.ndarray:
    from bench.tools.compare_image.pixels import compared_pixels

    scene = load_scene(ROOT / "scenes" / f"{stem}.toml")
    meshes = scene_meshes(scene)
    return compared_pixels(scene, meshes, render_gbuffer(scene, meshes))


def test_run_bench_s_own_gl_png_matches_with_linear_transfer(tmp_path):
    from bench.io.exr import write_png as run_bench_png

    png = run_bench_png(tmp_path / "gl.png", kernel("colour-products"))  # as run-bench writes <scene>/gl.png
    assert run(png, "--scene", "colour-products", "--transfer", "linear", "--spp", "0", "--out", tmp_path / "o") == 0


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_mesa_renders_of_every_default_scene_match(tmp_path, path):
    # Another rasteriser (llvmpipe: its own edge rules, a 1/256-pixel grid, float32 plane equations): its per-fragment
    # GLSL image, and where the scene's specular is GL's Blinn-Phong its fixed-function Gouraud image, match the
    # kernel's per-fragment and per-vertex images on the compared pixels.
    scene = load_scene(path)
    meshes = scene_meshes(scene)
    renders = {"fragment": render_scene(scene, FRAGMENT_SHADER, meshes=meshes)}
    if scene.light_model.specular == "blinn":
        renders["vertex"] = render_scene(scene, None, meshes=meshes)
    for shading, image in renders.items():
        exr = write_rgb(tmp_path / f"mesa-{shading}.exr", image.rgb)
        out = tmp_path / shading
        assert run(exr, "--scene", path.stem, "--shading", shading, "--spp", "0", "--out", out, "--quiet") == 0
        r = results(out)
        assert r["compared_pixels"] > 1500 and r["max_abs_difference"] < 1e-3, (shading, r["max_abs_difference"])


def test_the_compared_pixels_leave_out_silhouettes_and_creases_only():
    # directional-cube: the cube's edges are creases (face normals); a pixel centre within SUBPIXEL of one is left out,
    # and so is every pixel beside the background.  Most of the visible pixels are compared.
    from bench.tools.compare_image.pixels import near_discontinuity, same_shape_neighbourhood

    scene = load_scene(ROOT / "scenes" / "directional-cube.toml")
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    same = same_shape_neighbourhood(gb.shape_index)
    near = near_discontinuity(scene, meshes, gb)
    assert 0 < (same & near).sum() < 50  # a few centres lie within 1/128 pixel of a crease
    assert (same & ~near).sum() > 0.9 * gb.hit.sum()
    assert SUBPIXEL == 1 / 128


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    return err


def test_a_wrong_size_exits_2_with_one_line_naming_the_file_and_both_sizes(tmp_path, capsys):
    image = write_rgb(tmp_path / "small.exr", kernel("point-sphere")[:64, :96])
    out = tmp_path / "out"
    assert run(image, "--scene", "point-sphere", "--out", out) == 2
    err = one_line_error(capsys)
    assert "small.exr" in err and "96x64" in err and "256x256" in err and "point-sphere" in err
    assert not out.exists()  # nothing written


def test_a_missing_file_exits_2_with_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert run(tmp_path / "nowhere.exr", "--scene", "point-sphere", "--out", out) == 2
    assert "nowhere.exr: no such image file" in one_line_error(capsys)
    assert not out.exists()
    # through the installed command too
    proc = subprocess.run([str(Path(sys.executable).parent / "run-bench"), "compare-image", "nowhere.png",
                           "--scene", "point-sphere", "--out", str(out)], capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "nowhere.png" in proc.stderr
    assert not out.exists()


def test_other_bad_input_exits_2_with_one_line_naming_the_file_or_option(tmp_path, capsys):
    k = kernel("point-sphere")
    png = write_png(tmp_path / "k.png", np.round(k * 255).astype(np.uint8))
    scene = load_scene(ROOT / "scenes" / "point-sphere.toml")
    layered = write_exr(tmp_path / "render.exr", exr_layers(shade_image(scene), render_terms(scene, 2, 0)))
    (tmp_path / "notes.png").write_text("not an image")
    out = tmp_path / "out"
    cases = [
        ((png, "--scene", "point-sphere"), "--transfer: ", "k.png is a PNG file"),  # no transfer function
        ((write_rgb(tmp_path / "k.exr", k), "--scene", "point-sphere", "--transfer", "srgb"), "--transfer srgb",
         "k.exr is an OpenEXR file"),
        ((png, "--scene", "point-sphere", "--transfer", "srgb", "--layer", "x"), "--layer", "k.png"),
        ((layered, "--scene", "point-sphere"), "render.exr", "choose one with --layer"),
        ((layered, "--scene", "point-sphere", "--layer", "gl.nothing"), "--layer", "gl.total"),
        ((tmp_path / "notes.png", "--scene", "point-sphere"), "notes.png", "neither an OpenEXR nor a PNG"),
        ((png, "--transfer", "srgb"), "--scene", "required"),
        ((png, "--scene", "no-such-scene", "--transfer", "srgb"), "no-such-scene", "no such scene file"),
        ((png, "--scene", "point-sphere", "--transfer", "gamma"), "--transfer", "invalid choice"),
        ((png, "--scene", "point-sphere", "--transfer", "srgb", "--spp", "1"), "--spp", "2"),
        ((png, "--scene", "point-sphere", "--transfer", "srgb", "--seed", "-1"), "--seed", "2^31"),
    ]  # fmt: skip
    for args, *expected in cases:
        assert run(*args, "--out", out) == 2, args
        err = one_line_error(capsys)
        assert err.startswith("run-bench compare-image: ") and all(e in err for e in expected), (args, err)
        assert not out.exists()
    # the layer chosen, a run-bench render.exr compares its GL total
    assert run(layered, "--scene", "point-sphere", "--layer", "gl.total", "--spp", "0", "--out", out) == 0


# --------------------------------------------------------------------------------------------
# --precision: wider bounds for another implementation's arithmetic, never for a wrong equation
# --------------------------------------------------------------------------------------------


def _variant(stem: str, **changes) -> np.ndarray:
    """The kernel's total of a default scene with its light model or every light changed."""
    import dataclasses

    scene = load_scene(ROOT / "scenes" / f"{stem}.toml")
    if "light_model" in changes:
        scene = dataclasses.replace(scene, light_model=dataclasses.replace(scene.light_model, **changes["light_model"]))
    if "lights" in changes:
        scene = dataclasses.replace(scene, lights=[dataclasses.replace(x, **changes["lights"]) for x in scene.lights])
    return shade_image(scene)["total"]


def test_at_highp_a_left_out_term_or_a_wrong_sign_still_differs(tmp_path):
    out = tmp_path / "out"
    for precision in ("highp", "mediump"):  # the kernel's own image matches at every precision
        assert run(write_rgb(tmp_path / "k.exr", kernel("spot-square")), "--scene", "spot-square", "--spp", "0",
                   "--precision", precision, "--out", out) == 0  # fmt: skip
        assert results(out)["precision"] == precision and results(out)["bias"]["passed"]
    terms = shade_image(load_scene(ROOT / "scenes" / "point-sphere.toml"))
    broken = {
        "no-global-ambient": ("point-sphere", _variant("point-sphere", light_model={"ambient": (0, 0, 0, 1)})),
        "no-attenuation": ("spot-square", _variant("spot-square", lights={
            "constant_attenuation": 1.0, "linear_attenuation": 0.0, "quadratic_attenuation": 0.0})),
        "specular-subtracted": ("point-sphere", terms["total"] - 2.0 * terms["specular"]),
    }  # fmt: skip
    for name, (stem, image) in broken.items():
        for precision in ("highp", "mediump"):
            assert run(write_rgb(tmp_path / f"{name}.exr", image), "--scene", stem, "--spp", "0",
                       "--precision", precision, "--out", out) == 1, (name, precision)  # fmt: skip
            r = results(out)
            assert r["suggested_precision"] is None, name
            if name != "specular-subtracted":  # a term left out everywhere: biased (the highlight alone: by its size)
                assert not r["bias"]["passed"] and abs(r["bias"]["z"]) > 10, (name, precision)
        if name == "no-global-ambient":
            assert r["pixels_outside"] == 0  # at mediump every pixel lies within; the bias test alone catches it


def test_the_precision_option_is_checked(tmp_path, capsys):
    image = write_rgb(tmp_path / "k.exr", kernel("point-sphere"))
    assert run(image, "--scene", "point-sphere", "--precision", "lowp", "--out", tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert "--precision: invalid choice: 'lowp'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
