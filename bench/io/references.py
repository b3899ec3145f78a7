"""Stored reference renders (``reference/``): writing them on request, and comparing new renders with them.

Each default scene has ``reference/<stem>.exr`` (the layers of
``bench.io.exr.exr_layers``) and an entry in ``reference/manifest.json``
(scene hash, resolution, spp, seed, variant, layers, SHA-256 of the file).
Deterministic layers (the GL terms and the physical emission, diffuse and
specular passes) are float32; Monte Carlo layers and standard errors are
half floats, which keeps the repository small.

Comparison:
* deterministic layers: |new - ref| <= 1e-5 |ref| + 1e-6 + a per pixel: the
  first two cover float32 rounding of the shading itself, ``a`` the float32
  hit points, which differ between instruction sets (AVX2, AVX-512):
  ``rounding_allowance`` shades the hits again, moved by the
  float32 intersection error bound, and takes the largest change (pixels
  whose hit may land on another shape are not compared);
* Monte Carlo layers (ambient, indirect, total): per-pixel z-tests with Sidak
  correction and an image-mean z-test at family-wise alpha = 0.001, with
  z = (new - ref) / sqrt(s_new^2 + s_ref^2 + (2^-11 ref)^2 + 6e-8^2).  As in
  Mitsuba's render tests the new render's error comes from the reference's
  per-sample variance v = s_ref^2 spp_ref, floored at 1e-4 (Mitsuba's floor,
  for pixels whose rare bright paths the reference never sampled):
  s_new = sqrt(max(v, 1e-4) / spp_new).  A low-spp render's own variance
  estimate would miss those paths.  The last two terms cover half-float
  rounding (relative, and the spacing of subnormals).  The z-tests run on
  means over ``BLOCK`` x ``BLOCK`` pixel blocks: at a low test spp a pixel's
  mean over rare bright indirect paths is far from normal, a block's mean is
  (central limit), and a changed render still moves the blocks.
Nothing overwrites a reference unless ``update_references`` is called.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.base.files import write_text
from bench.base.messages import key, listing, one_line, shown, shown_path
from bench.base.terms import GL_TERMS, PHYSICAL_TERMS, Estimate
from bench.compare import stats
from bench.gl import GBuffer, rounding_variants, shade_image
from bench.io.exr import ExrError, read_exr, write_exr
from bench.scene.geometry import TriangleMesh
from bench.scene.model import Scene

MANIFEST = "manifest.json"
MONTE_CARLO = ("ambient", "indirect", "total")
GL_RTOL, GL_ATOL = stats.ROUNDING_RTOL, stats.ROUNDING_ATOL  # float32 rounding (bench.compare.stats)
HALF_REL = 2.0**-11
HALF_SUBNORMAL = 6e-8
VARIANCE_FLOOR = 1e-4  # per-sample variance floor of Mitsuba's render tests
BLOCK = 4


class ReferencesError(ExrError):
    """A reference is missing, corrupt, or does not match the render it is compared with."""


def __getattr__(name: str) -> type[ReferencesError]:
    # ``ReferenceError``, the error's name in the public interface, stays importable; resolved on access rather
    # than bound as a module attribute, which would shadow Python's builtin ReferenceError in this module.
    if name == "ReferenceError":
        return ReferencesError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def half_layers(layers: dict[str, np.ndarray]) -> set[str]:
    return {name for name in layers if name.endswith(".stderr") or name in {f"phys.{t}" for t in MONTE_CARLO}}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_manifest(ref_dir: Path) -> dict:
    """The parsed ``manifest.json`` of ``ref_dir``: an object whose ``references`` is an object (entries unchecked)."""
    path = Path(ref_dir) / MANIFEST
    where = shown_path(path)
    if not path.is_file():
        raise ReferencesError(f"{where}: no reference manifest; create references with run-bench --update-references")
    try:
        manifest = json.loads(path.read_bytes().decode("utf-8-sig"))
    except ValueError as err:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise ReferencesError(f"{where}: malformed manifest ({one_line(err, 120)})") from None
    except RecursionError:
        raise ReferencesError(f"{where}: malformed manifest (arrays or objects nested too deeply)") from None
    except OSError as err:
        raise ReferencesError(f"{where}: cannot read the manifest: {err.strerror or err}") from None
    if not isinstance(manifest, dict):
        raise ReferencesError(f"{where}: malformed manifest (expected a JSON object, got {_json_type(manifest)})")
    if not isinstance(manifest.get("references"), dict):
        got = _json_type(manifest["references"]) if "references" in manifest else "nothing"
        raise ReferencesError(f"{where}: references: expected an object of scene entries, got {got}")
    return manifest


def _json_type(value: object) -> str:
    names = {dict: "an object", list: "an array", str: "a string", bool: "a boolean", type(None): "null"}
    return names.get(type(value), "a number")


def manifest_entry(ref_dir: Path, stem: str) -> dict:
    """The manifest's entry for ``stem``, checked field by field (the message names the manifest and the key)."""
    path = Path(ref_dir) / MANIFEST
    entry = read_manifest(ref_dir)["references"].get(stem)
    if entry is None:
        raise ReferencesError(
            f"{shown_path(path)}: no reference for scene {shown(stem)}; create it with run-bench --update-references"
        )
    prefix = f"{shown_path(path)}: references.{key(stem)}"
    if not isinstance(entry, dict):
        raise ReferencesError(f"{prefix}: expected an object, got {_json_type(entry)}")

    def need(name: str, ok: bool, expected: str) -> None:
        if not ok:
            got = shown(entry[name]) if name in entry else "nothing"
            raise ReferencesError(f"{prefix}.{name}: expected {expected}, got {got}; restore the manifest from git")

    def integer(v: object, low: int) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v >= low

    file = entry.get("file")
    need("file", isinstance(file, str) and file not in ("", ".", "..") and Path(file).name == file,
         "a file name in the reference folder")  # fmt: skip
    sha = entry.get("sha256")
    need("sha256", isinstance(sha, str) and re.fullmatch(r"[0-9a-f]{64}", sha) is not None, "64 hex digits")
    layers = entry.get("layers")
    need("layers", isinstance(layers, list) and bool(layers) and all(isinstance(n, str) for n in layers),
         "a list of layer names")  # fmt: skip
    res = entry.get("resolution")
    need("resolution", isinstance(res, list) and len(res) == 2 and all(integer(r, 1) for r in res),
         "[width, height]")  # fmt: skip
    need("spp", integer(entry.get("spp"), 2), "an integer >= 2")
    need("scene_hash", isinstance(entry.get("scene_hash", ""), str), "a string")
    return entry


def update_references(entries: list[tuple[str, dict[str, np.ndarray], dict]], ref_dir: Path) -> Path:
    """Write references for (stem, layers, attributes) entries and rewrite the manifest; returns its path."""
    ref_dir = Path(ref_dir)
    ref_dir.mkdir(parents=True, exist_ok=True)
    try:
        manifest = read_manifest(ref_dir)
    except ReferencesError:
        manifest = {"schema": "bench-references/1", "references": {}}
    for stem, layers, attributes in entries:
        path = write_exr(ref_dir / f"{stem}.exr", layers, attributes, half_layers=half_layers(layers))
        height, width = next(iter(layers.values())).shape[:2]  # write_exr holds every layer to one shape
        manifest["references"][stem] = {
            "file": path.name,
            "sha256": _sha256(path),
            "layers": sorted(layers),
            "resolution": [int(width), int(height)],
            **{k: attributes[k] for k in ("scene_hash", "spp", "seed", "variant") if k in attributes},
        }
    return write_text(ref_dir / MANIFEST, json.dumps(manifest, indent=1, sort_keys=True))


@dataclass(frozen=True)
class LayerCheck:
    layer: str
    passed: bool
    detail: str


@dataclass(frozen=True)
class ReferenceCheck:
    stem: str
    checks: tuple[LayerCheck, ...]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def failures(self) -> list[str]:
        return [f"{self.stem}: {c.layer}: {c.detail}" for c in self.checks if not c.passed]


def load_reference(ref_dir: Path, stem: str, scene_hash: str | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """A reference's layers and manifest entry, after checking it is the one the manifest describes.

    Checked, each with a one-line ``ReferencesError``: the manifest's shape and
    the entry's fields, that the file exists and has the manifest's checksum,
    the scene hash (when given), that the file holds the listed layers, and
    that they have the listed resolution.
    """
    ref_dir = Path(ref_dir)
    entry = manifest_entry(ref_dir, stem)
    path = ref_dir / entry["file"]
    where = shown_path(path)
    if not path.is_file():
        raise ReferencesError(f"{where}: reference file missing (listed in {shown_path(ref_dir / MANIFEST)})")
    if _sha256(path) != entry["sha256"]:
        raise ReferencesError(f"{where}: contents differ from the manifest's checksum (corrupt or edited); "
                             "restore it from git")  # fmt: skip
    if scene_hash is not None and entry.get("scene_hash") != scene_hash:
        raise ReferencesError(
            f"{where}: made for a different version of scene {shown(stem)} (scene_hash "
            f"{shown(entry.get('scene_hash'), 20)}, now {shown(scene_hash, 20)}); if the scene file was changed on "
            "purpose, regenerate with run-bench --update-references"
        )
    layers, _ = read_exr(path, expect_layers=entry["layers"])
    extra = sorted(set(layers) - set(entry["layers"]))
    if extra:
        raise ReferencesError(f"{where}: holds layer(s) {listing(extra, show=shown)} the manifest does not list; "
                             "restore both from git")  # fmt: skip
    width, height = entry["resolution"]
    for name, image in layers.items():
        if image.shape[:2] != (height, width):
            raise ReferencesError(
                f"{where}: layer {shown(name)} is {image.shape[1]}x{image.shape[0]}, the manifest says {width}x{height}"
            )
    return layers, entry


def reference_layers() -> list[str]:
    """The layers a run's EXR has (``exr_layers``), which a reference must hold to be compared with."""
    return [f"gl.{t}" for t in GL_TERMS] + [f"phys.{t}{s}" for t in PHYSICAL_TERMS for s in ("", ".stderr")]


def check_reference(
    ref_dir: Path, stem: str, scene_hash: str, resolution: tuple[int, int], layers: list[str] | None = None
) -> dict:
    """Check, before rendering, everything ``compare_with_reference`` will rely on; returns the manifest entry.

    ``load_reference``'s checks, then that the reference has the render's
    ``resolution`` (references are rendered at each scene's own resolution)
    and every layer of ``layers`` (default ``reference_layers()``).
    """
    entry = manifest_entry(ref_dir, stem)
    where = shown_path(Path(ref_dir) / entry["file"])
    if tuple(entry["resolution"]) != tuple(resolution):
        w, h = entry["resolution"]
        raise ReferencesError(
            f"{where}: the reference is {w}x{h}, the render would be {resolution[0]}x{resolution[1]}: references are "
            "rendered at each scene's own resolution; if the scene file's resolution changed on purpose, regenerate "
            "its reference (run-bench --update-references, without --resolution)"
        )
    load_reference(ref_dir, stem, scene_hash)
    missing = [name for name in (reference_layers() if layers is None else layers) if name not in entry["layers"]]
    if missing:
        raise ReferencesError(f"{where}: the reference lacks layer(s) {listing(missing, show=shown)}; restore it "
                             "from git")  # fmt: skip
    return entry


def block_mean(a: np.ndarray) -> np.ndarray:
    """Means over BLOCK x BLOCK pixel blocks of an (H, W, 3) image (a partial edge block is dropped)."""
    h, w = (a.shape[0] // BLOCK) * BLOCK, (a.shape[1] // BLOCK) * BLOCK
    return a[:h, :w].reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, -1).mean(axis=(1, 3))


def deterministic_tolerance(reference: np.ndarray, allowance: np.ndarray | None = None) -> np.ndarray:
    """|new - ref| may be at most this per pixel and channel in a deterministic layer: 1e-5 |ref| + 1e-6 (float32
    rounding of the shading) plus ``allowance`` (``rounding_allowance``; inf: not compared)."""
    tol = GL_RTOL * np.abs(reference) + GL_ATOL
    return tol if allowance is None else tol + allowance


def monte_carlo_stderr(reference: np.ndarray, reference_stderr: np.ndarray, spp_ref: float, spp: int) -> np.ndarray:
    """The standard error of new - ref per pixel and channel in a Monte Carlo layer (module docstring): the new
    render's from the reference's per-sample variance, floored, the reference's own, and half-float rounding."""
    s_new2 = np.maximum(reference_stderr**2 * spp_ref, VARIANCE_FLOOR) / spp
    return np.sqrt(s_new2 + reference_stderr**2 + (HALF_REL * np.abs(reference)) ** 2 + HALF_SUBNORMAL**2)


def blocks(x: np.ndarray, r: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The BLOCK x BLOCK means of the new render ``x`` and the reference ``r`` and the standard error ``s``
    of their difference carried to the block means (the pixels' errors independent)."""
    return block_mean(x), block_mean(r), np.sqrt(block_mean(s**2) / BLOCK**2)


def compare_with_reference(
    stem: str,
    layers: dict[str, np.ndarray],
    ref_dir: Path,
    scene_hash: str,
    spp: int,
    alpha: float = 1e-3,
    allowance: dict[str, np.ndarray] | None = None,
) -> ReferenceCheck:
    """Compare a new render's layers (``exr_layers``, ``spp`` samples) with the stored reference (module docstring).

    ``allowance`` adds, per deterministic layer and pixel, how far the render
    may differ through float32 hit points on another CPU
    (``rounding_allowance``); without it the layers must agree
    to float rounding of the shading alone.
    """
    ref, entry = load_reference(ref_dir, stem, scene_hash)
    spp_ref = float(entry["spp"])
    checks = []
    for name, image in sorted(layers.items()):
        if name.endswith(".stderr"):
            continue
        if name not in ref:
            raise ReferencesError(f"{Path(ref_dir) / (stem + '.exr')}: reference lacks layer {name!r}")
        r = ref[name].astype(np.float64)
        x = np.asarray(image, dtype=np.float64)
        if r.shape != x.shape:
            raise ReferencesError(
                f"{Path(ref_dir) / (stem + '.exr')}: layer {name!r} is {r.shape[1]}x{r.shape[0]}, "
                f"the render {x.shape[1]}x{x.shape[0]}; render at the reference's resolution"
            )
        term = name.split(".", 1)[1]
        if name.startswith("phys.") and term in MONTE_CARLO:
            s = monte_carlo_stderr(r, ref[f"{name}.stderr"].astype(np.float64), spp_ref, spp)
            xb, rb, sb = blocks(x, r, s)
            pixel = stats.pixel_z_test(xb, rb, sb, alpha=alpha)
            mean = stats.mean_z_test(x, r, s, alpha=alpha)
            detail = f"{100 * pixel.fraction_passed:.2f}% of {BLOCK}x{BLOCK} blocks pass, image-mean z {mean.z:+.2f}"
            checks.append(LayerCheck(name, pixel.passed and mean.passed, detail))
        else:
            rounding = np.zeros_like(r) if allowance is None or name not in allowance else allowance[name]
            beyond_shading = np.abs(x - r) > deterministic_tolerance(r)
            err = np.abs(x - r) - deterministic_tolerance(r, rounding)
            worst = float(np.max(np.abs(x - r)))
            detail = f"max |difference| {worst:.2e}"
            if allowance is not None:
                detail += (
                    f"; {int(beyond_shading.any(axis=-1).sum())} px beyond shading rounding, "
                    f"{int(np.isinf(rounding).any(axis=-1).sum())} px at silhouettes not compared"
                )
            checks.append(LayerCheck(name, bool(np.all(err <= 0)), detail))
    return ReferenceCheck(stem, tuple(checks))


def rounding_allowance(
    scene: Scene,
    meshes: list[TriangleMesh],
    gb: GBuffer,
    physical: dict[str, Estimate],
    gl: dict[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """Per deterministic EXR layer, how far another CPU's render may differ through float32 hit points alone.

    The GL terms are shaded again on ``rounding_variants`` of the G-buffer (hits
    moved by the float32 intersection error bound); a pixel's allowance is the
    largest change.  The physical diffuse and specular passes are Mitsuba's own
    renders of the same hits: they take the relative change of GL's shadowed
    terms (shadow edges move with the hit) times their value; physical emission
    is GL's.  Pixels whose hit may move onto another shape or the background
    get an infinite allowance: their value is not comparable between CPUs.
    ``gl`` is the scene's GL images (``shade_image`` of ``gb``), when already made.
    """
    variants, off = rounding_variants(gb, meshes)
    base = shade_image(scene, gb, meshes=meshes) if gl is None else gl
    base_shadowed = shade_image(scene, gb, meshes=meshes, shadows=True)
    lit = ("diffuse", "specular")  # the terms shadows change
    change = {t: np.zeros(base[t].shape) for t in GL_TERMS}
    change_shadowed = {t: np.zeros(base[t].shape) for t in lit}
    for v in variants:
        moved, moved_shadowed = shade_image(scene, v, meshes=meshes), shade_image(scene, v, meshes=meshes, shadows=True)
        for t in GL_TERMS:
            change[t] = np.maximum(change[t], np.abs(moved[t].astype(np.float64) - base[t]))
        for t in lit:
            change_shadowed[t] = np.maximum(change_shadowed[t], np.abs(moved_shadowed[t] - base_shadowed[t]))
    allowance = {f"gl.{t}": change[t] for t in GL_TERMS}
    allowance["phys.emission"] = change["emission"].copy()
    for t in lit:
        relative = change_shadowed[t] / np.maximum(np.abs(base_shadowed[t]), 1e-6)
        allowance[f"phys.{t}"] = relative * np.abs(physical[t].mean)
    for a in allowance.values():
        a[off] = np.inf
    return allowance
