"""The pytest plugin ``bench-image`` (``bench.pytest_plugin``), run on test files of its own with ``pytester``.

The inner runs get the plugin the way a user's do, from the ``pytest11``
entry point of the installed project (no ``-p``).  Their images are real
renders: the kernel's image of point-sphere (deterministic: within 1e-5
relative + 1e-6) and path-traced totals (Monte Carlo: z-tests against the
reference's standard error).  A changed image fails and leaves a difference
EXR and a page; references are written only with ``--image-regen``.
"""

from __future__ import annotations

import json
import re
from importlib.metadata import entry_points
from pathlib import Path

from bench.io.exr import read_exr
from bench.io.references import load_reference

pytest_plugins = ["pytester"]

ROOT = Path(__file__).parent.parent

DETERMINISTIC = f"""
from bench.gl import shade_image
from bench.scene import load_scene

SCENE = load_scene({str(ROOT / "scenes" / "point-sphere.toml")!r})


def test_kernel(image_regression):
    image_regression.check(shade_image(SCENE)["total"] * FACTOR)
"""

MONTE_CARLO = f"""
from bench.physical import render_terms
from bench.scene import load_scene
from bench.base.terms import Estimate

SCENE = load_scene({str(ROOT / "scenes" / "point-sphere.toml")!r})


def test_path_traced(image_regression):
    spp = 32 if image_regression.regenerating else 8
    total = render_terms(SCENE, spp, 1 if image_regression.regenerating else 2)["total"]
    scaled = Estimate(total.mean * FACTOR, total.stderr * FACTOR)
    image_regression.check({{"phys.total": scaled}}, spp=spp, attributes={{"seed": 1}})
"""


def test_the_plugin_is_registered_by_the_installed_entry_point():
    (plugin,) = entry_points(group="pytest11", name="bench-image")
    assert plugin.value == "bench.pytest_plugin"
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert '[project.entry-points.pytest11]\nbench-image = "bench.pytest_plugin"' in pyproject


def test_image_regen_writes_a_reference_only_when_given(pytester):
    pytester.makepyfile(test_kernel=DETERMINISTIC.replace("FACTOR", "1.0"))
    references = pytester.path / "test_kernel"  # beside the test module, named after it
    result = pytester.runpytest()
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(
        ["*test_kernel: no reference 'test_kernel'; pytest --image-regen writes it from this test"]
    )
    assert not references.exists()  # a missing reference is not created

    result = pytester.runpytest("--image-regen")
    result.assert_outcomes(failed=1)  # a regenerating run never passes unnoticed
    result.stdout.fnmatch_lines(["*test_kernel.exr: reference regenerated (--image-regen)*"])
    layers, entry = load_reference(references, "test_kernel")
    assert sorted(layers) == ["gl.total"] and entry["resolution"] == [256, 256]
    written = (references / "test_kernel.exr").read_bytes()

    pytester.runpytest().assert_outcomes(passed=1)
    assert (references / "test_kernel.exr").read_bytes() == written  # comparing never writes


def test_a_failing_comparison_writes_the_difference_exr_and_page(pytester):
    pytester.makepyfile(test_kernel=DETERMINISTIC.replace("FACTOR", "1.0"))
    pytester.runpytest("--image-regen").assert_outcomes(failed=1)
    pytester.makepyfile(test_kernel=DETERMINISTIC.replace("FACTOR", "1.0001"))  # beyond 1e-5 relative + 1e-6
    diff_dir = pytester.path / "diffs"
    result = pytester.runpytest("--image-diff-dir", str(diff_dir))
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*test_kernel: gl.total: max |difference|*"])
    folder = diff_dir / "test_kernel.py__test_kernel"
    layers, attributes = read_exr(folder / "test_kernel.diff.exr")
    assert sorted(layers) == ["gl.total", "gl.total.difference", "gl.total.reference", "gl.total.score"]
    assert layers["gl.total.score"].max() > 1.0 and attributes["test"] == "test_kernel.py::test_kernel"
    assert abs(layers["gl.total.difference"]).max() > 1e-5
    page = (folder / "test_kernel.html").read_text()
    assert "differs from reference test_kernel" in page and "gl.total" in page
    assert page.count("data:image/png;base64,") >= 4 and "<script" not in page
    # without --image-diff-dir: in the test's tmp_path, named in the failure
    result = pytester.runpytest()
    result.assert_outcomes(failed=1)
    named = re.search(r"difference: (\S+\.diff\.exr)", result.stdout.str())
    assert named and Path(named.group(1)).is_file() and (Path(named.group(1)).parent / "test_kernel.html").is_file()


def test_monte_carlo_layers_are_compared_with_z_tests(pytester):
    # a reference at 32 spp (seed 1); the test renders 8 spp with another seed: within noise.  5 % brighter is not.
    pytester.makepyfile(test_path_traced=MONTE_CARLO.replace("FACTOR", "1.0"))
    pytester.runpytest("--image-regen").assert_outcomes(failed=1)
    references = pytester.path / "test_path_traced"
    manifest = json.loads((references / "manifest.json").read_text())
    assert manifest["references"]["test_path_traced"]["spp"] == 32
    assert manifest["references"]["test_path_traced"]["seed"] == 1
    assert sorted(manifest["references"]["test_path_traced"]["layers"]) == ["phys.total", "phys.total.stderr"]
    pytester.runpytest().assert_outcomes(passed=1)
    pytester.makepyfile(test_path_traced=MONTE_CARLO.replace("FACTOR", "1.05"))
    result = pytester.runpytest()
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*phys.total:*blocks pass, image-mean z*"])


def manual_example() -> str:
    """The manual's plugin example (docs/plugin.md), exactly as printed."""
    text = (ROOT / "docs" / "plugin.md").read_text()
    (block,) = [
        b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "def test_my_shading(image_regression)" in b
    ]
    return block


EXAMPLE_SETUP = f"""
from bench.gl import shade_image
from bench.physical import render_terms
from bench.scene import load_scene, with_overrides

SCENE = with_overrides(load_scene({str(ROOT / "scenes" / "point-sphere.toml")!r}), resolution=(32, 32))
estimate = render_terms(SCENE, 64, 0)["total"]


def render():
    return shade_image(SCENE)["total"] * FACTOR
"""


def test_the_manuals_example_as_printed_passes_after_one_image_regen(pytester):
    pytester.makepyfile(test_readme=EXAMPLE_SETUP.replace("FACTOR", "1.0") + manual_example())
    first = pytester.runpytest("-q", "--image-regen")
    first.assert_outcomes(failed=1)  # regenerating never passes unnoticed
    first.stdout.fnmatch_lines(["*test_my_shading.exr: reference regenerated (--image-regen)*"])
    layers = sorted(json.loads((pytester.path / "test_readme" / "manifest.json").read_text())["references"]
                    ["test_my_shading"]["layers"])  # fmt: skip
    assert layers == ["gl.total", "phys.total", "phys.total.stderr"]  # both checks, in the test's one reference
    pytester.runpytest("-q").assert_outcomes(passed=1)


def test_every_check_of_a_test_runs_before_it_fails(pytester):
    pytester.makepyfile(test_readme=EXAMPLE_SETUP.replace("FACTOR", "1.0") + manual_example())
    pytester.runpytest("-q", "--image-regen").assert_outcomes(failed=1)
    pytester.makepyfile(test_readme=EXAMPLE_SETUP.replace("FACTOR", "1.01") + manual_example().replace(
        "image_regression.check({", "image_regression.check({k: Estimate(v.mean * 1.1, v.stderr) for k, v in {"
    ).replace('"phys.total": estimate}', '"phys.total": estimate}.items()}').replace(
        "def test_my_shading", "from bench.base.terms import Estimate\n\n\ndef test_my_shading"))  # fmt: skip
    result = pytester.runpytest("-q")
    result.assert_outcomes(failed=1)
    # The failures section alone: on CI, pytest repeats whole messages in its short summary.
    text = result.stdout.str().split("short test summary info")[0]
    assert "gl.total" in text and "phys.total" in text and text.count("difference: ") == 2, text
