"""A run in Python: ``bench.run(...)``, one scene as ``run-bench`` runs it, and ``bench.open_results(...)``.

::

    import bench
    run = bench.run("scenes/point-sphere.toml", spp=64, seed=0, resolution=(128, 128))
    run                                  # in a notebook: the scene's card (images, figures, verdict, ladder)
    run.to_dict()                        # the scene's entry of results.json, as run-bench writes it
    run.images["total"]["gl"]            # (H, W, 3) float32; "physical", "stderr", "signed" per term
    run.write("out/")                    # run-bench's files: the report, results.json, the EXR and PNGs

The run is ``run-bench``'s: the same scene resolution (a path, a stem of ``./scenes`` or a ``Scene``), the
same overrides, sampling (``bench.run.command.samples``), pipeline (``bench.run.scene.run_scene``) and
settings, so that the same inputs and seed give the numbers ``run-bench SCENE --spp N --seed S
--resolution WxH`` writes.  A bad argument raises (``BadInput`` naming it, or ``FileNotFoundError``); it is
the command line that turns errors into exit statuses.  Progress shows while it runs (a bar on standard
error, in a notebook the same bar in the cell); ``progress=False`` keeps it quiet.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bench.base.jsonsafe import jsonsafe
from bench.base.messages import BadInput
from bench.report.card import results_index_html, run_card_html
from bench.report.format import fmt_pm, slug
from bench.results.document import Results, SceneResult, build_results, read_json
from bench.run import command, console, outputs, resources
from bench.run.scene import SceneRun, run_scene
from bench.scene import Scene

__all__ = ["ResultsIndex", "Run", "open_results", "run", "scene_images"]

SIDES = {"gl": "gl", "phys": "physical", "signed": "signed", "flip": "flip"}  # layer prefix -> images' key


class RunError(BadInput, ValueError):
    """An argument of ``bench.run`` that ``run-bench`` would refuse as an option; the message names it."""


def scene_images(flat: Mapping[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """A run's layers by term: ``{"total": {"gl", "physical", "stderr", "signed", "flip", "mesa"}, ...}``, each
    (H, W, 3) (FLIP (H, W)), where the run has it (``signed``, ``flip`` only where the comparison ran; the
    term ``calibrated`` is GL calibrated against the physical total; ``indirect`` is physical only)."""
    images: dict[str, dict[str, np.ndarray]] = {}
    for name, image in flat.items():
        parts = name.split(".")
        if name == "opengl.mesa":
            images.setdefault("total", {})["mesa"] = image
        elif parts[0] in SIDES and len(parts) in (2, 3):
            kind = "stderr" if parts[2:] == ["stderr"] else SIDES[parts[0]]
            images.setdefault(parts[1], {})[kind] = image
    return images


class Run:
    """One scene run as ``run-bench`` runs it (``bench.run``): its numbers, images and files.

    ``result`` is the scene's typed entry of results.json (``SceneResult``), ``results`` the whole document
    of this run (settings, software), ``images`` its layers by term (``scene_images``), ``scene`` the scene as
    rendered (overrides applied) and ``scene_run`` the pipeline's ``SceneRun``.
    """

    def __init__(self, scene_run: SceneRun, results: Results) -> None:
        self.scene_run = scene_run
        self.results = results
        self.images = scene_images(scene_run.images)

    @property
    def stem(self) -> str:
        return self.scene_run.stem

    @property
    def scene(self) -> Scene:
        return self.scene_run.scene

    @property
    def result(self) -> SceneResult:
        return self.scene_run.result

    def to_dict(self) -> dict[str, Any]:
        """The scene's entry of results.json as run-bench writes it: plain JSON data, NaN as None."""
        return jsonsafe(self.result.model_dump(mode="json", by_alias=True))

    def write(self, out: str | Path) -> Path:
        """run-bench's files for this run under ``out`` (its rules: only what run-bench wrote there is replaced,
        one run at a time); returns the report's index."""
        out = Path(out)
        with command.locked(out, False, console.console().print):
            outputs.check_outputs([self.stem], out)
            return outputs.write_outputs([self.scene_run], self.results, out)

    def _repr_html_(self) -> str:
        return run_card_html(self.result, self.scene_run.images)

    def __repr__(self) -> str:
        r = self.result
        total = (r.metrics or {}).get("total")
        calibrated = r.calibration.metrics.get("total") if r.calibration else None
        width, height = r.resolution
        figures = (f"calibrated bias {fmt_pm(calibrated.bias_percent.value, calibrated.bias_percent.stderr)} %, "
                   if calibrated else "")  # fmt: skip
        verdict = total.significance.verdict if total else f"withheld: {r.withheld}"
        return f"<bench.Run {r.stem}: {width}x{height}, {r.spp} spp, seed {r.seed}: {figures}{verdict}>"


def _scene_and_stem(scene: str | Path | Scene) -> tuple[Scene, str, Path | None]:
    """The scene (a path, a stem of ./scenes or a Scene) as run-bench reads it, its stem, its file."""
    from bench.scene.imported import load_scene_or_model

    if isinstance(scene, Scene):
        stem = scene.path.stem if scene.path is not None else slug(scene.name, set())
        return scene, stem, scene.path
    if not isinstance(scene, str | Path):
        raise RunError(
            f"scene: expected a scene file, a scene's name in scenes/ or a Scene, got {type(scene).__name__}"
        )
    (path,) = command.resolve_scenes([str(scene)])
    if slug(path.stem, set()) != path.stem:  # as run-bench: the stem names the scene's folder and page
        raise RunError(f"{path}: the file name {path.stem!r} names the scene's output folder and report page: use "
                       f"letters, digits, '.', '_' and '-' only (e.g. {slug(path.stem, set())}.toml)")  # fmt: skip
    return load_scene_or_model(path), path.stem, path


def _option(name: str, value: Any, parse: Any) -> Any:
    """``value`` checked as run-bench checks its option ``--name`` (``RunError`` with that option's message)."""
    import argparse

    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RunError(f"{name}: expected a number, got {value!r}")
    try:
        return parse(repr(value))
    except argparse.ArgumentTypeError as err:
        raise RunError(f"{name}: {err}") from None


def _resolution(value: Any) -> tuple[int, int] | None:
    import argparse

    if value is None:
        return None
    try:
        width, height = value
    except (TypeError, ValueError):
        raise RunError(f"resolution: expected (width, height), got {value!r}") from None
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (width, height)):
        raise RunError(f"resolution: expected (width, height) in whole pixels, got {value!r}")
    try:
        return command.resolution(f"{width}x{height}")
    except argparse.ArgumentTypeError as err:
        raise RunError(f"resolution: {err}") from None


def run(
    scene: str | Path | Scene,
    *,
    spp: int | None = None,
    seed: int = 0,
    resolution: tuple[int, int] | None = None,
    target_error: float | None = None,
    time_budget: float | None = None,
    shading: str | None = None,
    specular: str | None = None,
    spot: str = "gl",
    progress: bool = True,
) -> Run:
    """Run ``scene`` as ``run-bench SCENE`` with the same options does, and return the ``Run``.

    ``scene``: a scene file (TOML, or a model file imported in memory), the name of a scene in ``./scenes``,
    or a ``Scene``.  ``spp``, ``seed``, ``resolution`` ((width, height)), ``target_error``, ``time_budget``
    (seconds), ``shading``, ``specular`` and ``spot`` are run-bench's options of those names, checked as it
    checks them; with none of ``spp``, ``target_error`` and ``time_budget`` the samples are run-bench's
    default (64 spp, then more until 2 % median relative error, at most 1024).  ``progress`` shows the bar.
    """
    import bench
    from bench.base.backend import check_variant
    from bench.physical import PhysicalOptions
    from bench.scene import with_overrides
    from bench.scene.mitsuba import scene_meshes

    check_variant()
    choices = {"shading": ("vertex", "fragment"), "specular": ("blinn", "phong"), "spot": ("gl", "mitsuba")}
    for (name, allowed), value in zip(choices.items(), (shading, specular, spot)):
        if value not in (*allowed, None) or (name == "spot" and value is None):
            raise RunError(f"{name}: expected one of {', '.join(allowed)}, got {value!r}")
    target_error = _option("target_error", target_error, command.target_error)
    time_budget = _option("time_budget", time_budget, command.seconds)
    size = _resolution(resolution)
    loaded, stem, path = _scene_and_stem(scene)
    loaded = with_overrides(loaded, resolution=size, shading=shading, specular=specular)
    spp, target, most = command.samples(spp, target_error, time_budget)
    triangles = sum(len(mesh.faces) for mesh in scene_meshes(loaded))
    resources.check_memory(str(path) if path is not None else stem, loaded.camera.resolution, spp, triangles)
    out = console.console(quiet=not progress)
    with console.scene_progress(out, 1) as step:
        width, height = loaded.camera.resolution
        resources.map_large_blocks(width * height)  # as run-bench: how freed arrays leave the process
        scene_run = run_scene(loaded, stem, spp=spp, seed=seed, options=PhysicalOptions(spot=spot),
                              progress=lambda what: step(stem, what), target_error=target,
                              time_budget=time_budget, max_spp=most)  # fmt: skip
        step(stem, "done")
    settings = {"spp": spp, "seed": seed, "resolution": size, "shading": shading, "specular": specular, "spot": spot,
                "variant": bench.variant(), "target_error": target, "time_budget": time_budget}  # fmt: skip
    return Run(scene_run, build_results([scene_run.result], settings))


class ResultsIndex:
    """A finished run's ``results.json`` (``open_results``): ``results`` the document, ``folder`` where it lies;
    in a notebook its index (each scene's thumbnails, where its folder holds them, figures and verdict)."""

    def __init__(self, results: Results, folder: Path) -> None:
        self.results = results
        self.folder = folder

    @property
    def scenes(self) -> list[SceneResult]:
        return list(self.results.scenes)

    def __len__(self) -> int:
        return len(self.results.scenes)

    def __getitem__(self, stem: str) -> dict[str, Any]:
        """A scene's entry of results.json, as plain data (``Run.to_dict``'s form)."""
        for scene in self.results.scenes:
            if scene.stem == stem:
                return jsonsafe(scene.model_dump(mode="json", by_alias=True))
        raise KeyError(stem)

    def to_dict(self) -> dict[str, Any]:
        """The whole document as plain data (results.json's own text, parsed)."""
        return json.loads(json.dumps(jsonsafe(self.results.model_dump(mode="json", by_alias=True))))

    def _repr_html_(self) -> str:
        return results_index_html(self.results, self.folder)

    def __repr__(self) -> str:
        stems = ", ".join(s.stem for s in self.results.scenes)
        return f"<bench.ResultsIndex {self.folder / 'results.json'}: {len(self)} scene(s): {stems}>"


def open_results(path: str | Path) -> ResultsIndex:
    """A finished run's index from its ``results.json`` (or the folder that holds it, e.g. ``reports``);
    ``ResultsError`` naming the file and the first bad field where it is not one."""
    path = Path(path)
    if path.is_dir():
        path = path / "results.json"
    return ResultsIndex(read_json(path), path.parent)
