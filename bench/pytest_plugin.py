"""The pytest plugin ``bench-image``: compare images in tests against stored references, as the testbench does.

Registered through the ``pytest11`` entry point ``bench-image`` (pyproject.toml),
so any test in an environment where the project is installed can ask for the
``image_regression`` fixture (``-p no:bench-image`` turns it off)::

    def test_my_renderer(image_regression):
        image_regression.check(render())                       # an (H, W, 3) array: a deterministic layer
        image_regression.check({"phys.total": estimate}, spp=64)  # an Estimate: a Monte Carlo layer

References are ``bench.io.references``' files: ``<dir>/<name>.exr`` and
``<dir>/manifest.json`` (default: a folder named after the test module beside
it, and the test's name), compared by ``compare_with_reference`` with the
testbench's statistics: deterministic layers (``gl.<term>`` and the other
names) within 1e-5 |ref| + 1e-6 plus an optional per-pixel ``allowance``;
Monte Carlo layers (``phys.ambient``, ``phys.indirect``, ``phys.total``,
each with its ``.stderr``) by z-tests on 4 x 4 pixel blocks and the image
mean, with the reference's and the new render's standard errors (the latter
from the reference's per-sample variance at the test's ``spp``).

On a failure the fixture writes ``<name>.diff.exr`` (per layer: the test's
image, ``.reference``, ``.difference`` = test − reference and ``.score``: how
far beyond the tolerance, > 1 fails) and ``<name>.html`` (one self-contained
page) into the test's ``tmp_path``, or ``--image-diff-dir DIR/<test>``, and
names both in the failure.  A missing reference fails; references are written
only with ``--image-regen``, which (re)writes every reference a test checks
and fails that test so that a run with it never passes unnoticed (as
pytest-regressions' ``--force-regen``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("bench-image", "image comparison against stored references (bench.pytest_plugin)")
    group.addoption(
        "--image-regen",
        action="store_true",
        default=False,
        help="write the references image_regression.check compares with from this run's images "
        "(and fail those tests); without it a missing reference fails",
    )
    group.addoption(
        "--image-diff-dir",
        metavar="DIR",
        default=None,
        help="write failing comparisons' difference EXR and page to DIR/<test> (default: the test's tmp_path)",
    )


@pytest.fixture
def image_regression(request: pytest.FixtureRequest) -> ImageRegression:
    """Compare images with stored references (module docstring)."""
    return ImageRegression(request)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Any:
    """After the test body: write what ``--image-regen`` gathered and fail with every check that failed, so that
    all of a test's checks run (and regenerate) before it fails."""
    try:
        return (yield)
    finally:
        regression = getattr(item, "funcargs", {}).get("image_regression")
        if isinstance(regression, ImageRegression):
            regression.finish()


def file_name(text: str) -> str:
    """``text`` as a plain file name: brackets of a parametrised test become '-', anything unusual '_'."""
    text = text.replace("[", "-").replace("]", "")
    return re.sub(r"[^A-Za-z0-9._-]", "_", text).strip(".") or "image"


def as_layers(image: Any) -> dict[str, np.ndarray]:
    """The EXR layers of ``image``: an array is ``gl.total``, an ``Estimate`` ``phys.total`` with its ``.stderr``;
    a mapping's values may be either (an Estimate adds ``<name>.stderr``).  TypeError / ValueError otherwise."""
    from bench.base.terms import Estimate
    from bench.io.references import MONTE_CARLO

    items = (
        image.items()
        if isinstance(image, Mapping)
        else [("phys.total" if isinstance(image, Estimate) else "gl.total", image)]
    )
    layers: dict[str, np.ndarray] = {}
    for name, value in items:
        if not isinstance(name, str) or not name:
            raise TypeError(f"image_regression: layer names are non-empty strings, got {name!r}")
        if isinstance(value, Estimate):
            layers[name], layers[f"{name}.stderr"] = value.mean, value.stderr
        else:
            layers[name] = value
    shape = None
    for name, value in list(layers.items()):
        a = np.asarray(value, dtype=np.float32)
        if a.ndim != 3 or a.shape[2] != 3 or 0 in a.shape:
            raise ValueError(f"image_regression: layer {name!r}: expected an (H, W, 3) image, got shape {a.shape}")
        if shape is not None and a.shape != shape:
            raise ValueError(f"image_regression: layer {name!r} is {a.shape}, another {shape}")
        shape, layers[name] = a.shape, a
    for name in layers:
        if name in {f"phys.{t}" for t in MONTE_CARLO} and f"{name}.stderr" not in layers:
            raise ValueError(
                f"image_regression: Monte Carlo layer {name!r} needs its standard error: pass an "
                f"Estimate or a {name + '.stderr'!r} layer"
            )
    return layers


def _monte_carlo(layers: Mapping[str, np.ndarray]) -> list[str]:
    from bench.io.references import MONTE_CARLO

    return [n for n in layers if n in {f"phys.{t}" for t in MONTE_CARLO}]


class ImageRegression:
    """The ``image_regression`` fixture: ``check`` (fails the test) and ``compare`` (returns the verdict)."""

    def __init__(self, request: pytest.FixtureRequest) -> None:
        self.request = request
        self.regenerating = bool(request.config.getoption("image_regen"))
        path = Path(request.path)
        self.reference_dir = path.parent / path.stem
        self.name = file_name(request.node.name)
        self.failures: list[str] = []  # of the checks so far; the test fails with all of them after its body
        self.gathered: dict[tuple[Path, str], tuple[dict[str, np.ndarray], dict[str, Any]]] = {}  # --image-regen

    def finish(self) -> None:
        """Write the references gathered under ``--image-regen`` (every check of one name in one file), then fail
        the test with every failure (``pytest_runtest_call``)."""
        __tracebackhide__ = True
        for (ref_dir, name), (layers, attributes) in self.gathered.items():
            path = store_reference(ref_dir, name, layers, attributes)
            self.failures.append(f"{path}: reference regenerated (--image-regen); look at it, commit it, and run "
                                 "again without --image-regen to compare")  # fmt: skip
        self.gathered.clear()
        failures, self.failures = self.failures, []
        if failures:
            pytest.fail("\n".join(failures), pytrace=False)

    def compare(
        self,
        image: Any,
        *,
        name: str | None = None,
        reference_dir: str | Path | None = None,
        spp: int | None = None,
        scene_hash: str | None = None,
        allowance: Mapping[str, np.ndarray] | None = None,
        alpha: float = 1e-3,
    ) -> Any:
        """The ``ReferenceCheck`` of ``image`` (``as_layers``) against the reference ``name`` in ``reference_dir``.

        ``spp``: the samples per pixel of the Monte Carlo layers (required when
        there are some); ``scene_hash``, when given, must be the reference's;
        ``allowance``: per deterministic layer, how far each pixel may differ
        besides float32 rounding (``rounding_allowance``; inf: not compared).
        Raises ``ReferencesError`` when there is no such reference or it does not fit.
        """
        from bench.io.references import compare_with_reference

        layers = as_layers(image)
        if _monte_carlo(layers) and spp is None:
            raise ValueError(f"image_regression: Monte Carlo layer(s) {', '.join(_monte_carlo(layers))}: give spp")
        ref_dir = Path(reference_dir) if reference_dir is not None else self.reference_dir
        return compare_with_reference(
            name or self.name,
            layers,
            ref_dir,
            scene_hash,
            spp or 1,
            alpha,
            None if allowance is None else dict(allowance),
        )

    def check(self, image: Any, *, attributes: Mapping[str, str | int | float] | None = None, **options: Any) -> Any:
        """``compare`` (``options``: its keywords, ``name`` to ``alpha``), and the test fails after its body (with a
        difference EXR and page) when ``image`` differs, so that every check of the test runs first; with
        ``--image-regen`` the reference is written instead after the test body, every check of one name into one
        file (``attributes``: more EXR header and manifest fields, e.g. seed and variant), and the test fails.
        Returns the ``ReferenceCheck`` (None when there is nothing to compare with)."""
        __tracebackhide__ = True
        from bench.io.references import ReferencesError

        name = options.pop("name", None) or self.name
        given_dir = options.pop("reference_dir", None)
        ref_dir = Path(given_dir) if given_dir is not None else self.reference_dir
        spp, allowance, alpha = options.get("spp"), options.get("allowance"), options.get("alpha", 1e-3)
        if self.regenerating:
            self._gather(ref_dir, name, as_layers(image), spp, options.get("scene_hash"), attributes)
            return None
        if not has_reference(ref_dir, name):
            self.failures.append(f"{ref_dir}: no reference {name!r}; pytest --image-regen writes it from this test")
            return None
        try:
            check = self.compare(image, name=name, reference_dir=ref_dir, **options)
        except ReferencesError as err:  # corrupt, or not the image's reference
            self.failures.append(str(err))
            return None
        if not check.passed:
            folder = self._diff_dir()
            exr, page = write_failure(
                folder, name, as_layers(image), ref_dir, check, spp or 1, allowance, alpha, self.request.node.nodeid
            )
            lines = "\n".join(check.failures())
            self.failures.append(f"{lines}\ndifference: {exr}\npage: {page}")
        return check

    def _gather(self, ref_dir: Path, name: str, layers: dict[str, np.ndarray], spp: int | None,
                scene_hash: str | None, attributes: Mapping[str, str | int | float] | None) -> None:  # fmt: skip
        """Keep ``layers`` for the reference ``name``: checks of one name (the test's, by default) share a file."""
        from bench.results.document import version_attributes

        if _monte_carlo(layers) and spp is None:
            raise ValueError(f"image_regression: Monte Carlo layer(s) {', '.join(_monte_carlo(layers))}: give spp")
        versions = version_attributes()  # as run-bench --update-references writes them
        extra = {"scene_hash": scene_hash} if scene_hash is not None else {}
        held, held_attributes = self.gathered.setdefault((ref_dir, name), ({}, {}))
        held.update(layers)
        held_attributes.update({**dict(attributes or {}), **extra, "spp": spp or held_attributes.get("spp", 2),
                                **versions})  # fmt: skip

    def _diff_dir(self) -> Path:
        given = self.request.config.getoption("image_diff_dir")
        if given:
            return Path(given) / file_name(self.request.node.nodeid)
        return Path(self.request.getfixturevalue("tmp_path"))


def has_reference(ref_dir: Path, name: str) -> bool:
    """Whether ``ref_dir`` has a manifest with an entry ``name`` (a malformed manifest counts as having it: the
    comparison then says what is wrong with it)."""
    from bench.io.references import MANIFEST, ReferencesError, read_manifest

    if not (Path(ref_dir) / MANIFEST).exists():
        return False
    try:
        return name in read_manifest(ref_dir)["references"]
    except ReferencesError:
        return True


def store_reference(
    ref_dir: Path, name: str, layers: Mapping[str, np.ndarray], attributes: Mapping[str, str | int | float]
) -> Path:
    """Write ``<ref_dir>/<name>.exr`` and its manifest entry (``update_references``); returns the file.

    A manifest that is there but does not parse raises ``ReferencesError`` rather
    than being replaced: it may list other tests' references.
    """
    from bench.io.references import MANIFEST, read_manifest, update_references

    ref_dir = Path(ref_dir)
    if (ref_dir / MANIFEST).exists():
        read_manifest(ref_dir)
    update_references([(name, dict(layers), dict(attributes))], ref_dir)
    return ref_dir / f"{name}.exr"


def layer_scores(
    layers: Mapping[str, np.ndarray],
    ref: Mapping[str, np.ndarray],
    spp_ref: float,
    spp: int,
    allowance: Mapping[str, np.ndarray] | None,
    alpha: float,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per compared layer: (score, compared) with score (H, W, 3) how far each pixel is beyond its tolerance
    (> 1 fails; Monte Carlo layers: the 4 x 4 block's |z| over the Sidak-corrected bound) and compared (H, W) bool:
    the statistics of ``compare_with_reference``, per pixel, for the failure's EXR and page."""
    from bench.compare import stats
    from bench.io.references import BLOCK, blocks, deterministic_tolerance, monte_carlo_stderr

    out = {}
    for name, image in layers.items():
        if name.endswith(".stderr") or name not in ref:
            continue
        x, r = np.asarray(image, dtype=np.float64), ref[name].astype(np.float64)
        if name in _monte_carlo(layers):
            s = monte_carlo_stderr(r, ref[f"{name}.stderr"].astype(np.float64), spp_ref, spp)
            xb, rb, sb = blocks(x, r, s)
            bound = stats.pixel_z_test(xb, rb, sb, alpha=alpha).threshold
            z = np.abs(xb - rb) / np.maximum(sb, 1e-7) / bound
            score = np.zeros_like(x)
            score[: z.shape[0] * BLOCK, : z.shape[1] * BLOCK] = np.repeat(np.repeat(z, BLOCK, 0), BLOCK, 1)
            compared = np.zeros(x.shape[:2], dtype=bool)
            compared[: z.shape[0] * BLOCK, : z.shape[1] * BLOCK] = True
        else:
            tol = deterministic_tolerance(r, None if allowance is None else allowance.get(name))
            compared = np.isfinite(tol).all(axis=-1)
            score = np.where(np.isfinite(tol), np.abs(x - r) / tol, 0.0)
        out[name] = (np.nan_to_num(score, nan=np.inf), compared)
    return out


def write_failure(
    folder: Path,
    name: str,
    layers: Mapping[str, np.ndarray],
    ref_dir: Path,
    check: Any,
    spp: int,
    allowance: Mapping[str, np.ndarray] | None,
    alpha: float,
    test: str,
) -> tuple[Path, Path]:
    """Write ``<name>.diff.exr`` and ``<name>.html`` for a failed ``check`` into ``folder``; returns their paths."""
    from bench.base.files import write_text
    from bench.io.exr import write_exr
    from bench.io.references import load_reference
    from bench.report import kit
    from bench.report.images import framebuffer_bytes

    ref, entry = load_reference(ref_dir, name)
    scores = layer_scores(layers, ref, float(entry["spp"]), spp, allowance, alpha)
    failed = [c.layer for c in check.checks if not c.passed]
    diff_layers: dict[str, np.ndarray] = {}
    sections = []
    for layer, (score, compared) in sorted(scores.items()):
        x, r = np.asarray(layers[layer], dtype=np.float64), ref[layer].astype(np.float64)
        diff_layers.update(
            {layer: x, f"{layer}.reference": r, f"{layer}.difference": x - r, f"{layer}.score": np.minimum(score, 1e30)}
        )
        if layer not in failed:
            continue
        detail = next(c.detail for c in check.checks if c.layer == layer)
        outside = compared & (score > 1.0).any(axis=-1)
        width = kit.display_width(x)
        figures = [
            kit.figure(framebuffer_bytes(x), "test", width),
            kit.figure(framebuffer_bytes(r), "reference", width),
            kit.signed_figure(x - r, compared, "ΔY = Y(test − reference); red: the test is brighter", width),
            kit.figure(kit.beyond_map(r, compared, outside), kit.BEYOND, width),
        ]
        sections.append({"layer": layer, "detail": detail, "outside": int(outside.sum()), "figures": figures})
    folder.mkdir(parents=True, exist_ok=True)
    exr = write_exr(folder / f"{file_name(name)}.diff.exr", diff_layers, {"test": test, "reference": name})
    page = kit.render(
        "image_regression.html.j2",
        test=test,
        name=name,
        reference=str(Path(ref_dir) / entry["file"]),
        spp=entry["spp"] if _monte_carlo(ref) else None,
        failures="\n".join(check.failures()),
        sections=sections,
        exr=exr.name,
    )
    return exr, write_text(folder / f"{file_name(name)}.html", page)
