"""What one ``run-bench perf`` run measures: sizes, light counts, repeats (the full run and ``--quick``)."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Config:
    """What one run measures; every measurement module reads its sizes from here."""

    sizes: tuple[int, ...] = (10_000, 30_000, 100_000, 300_000, 1_000_000, 3_000_000, 10_000_000)
    light_counts: tuple[int, ...] = (1, 2, 4, 8, 32)
    numpy_sizes: tuple[int, ...] = (10_000, 100_000, 1_000_000)
    mesa_sizes: tuple[int, ...] = (10_000, 100_000, 1_000_000)
    max_work: dict[str, float] = dataclasses.field(default_factory=lambda: {"numpy": 1.6e7, "mesa": 1e7})
    runs: int = 5
    image: tuple[int, int] = (4096, 4096)
    image_chunk_rows: int = 512
    image_lights: int = 8
    headline_size: int = 1_000_000
    headline_lights: int = 8
    check_size: int = 100_000
    slope_from: int = 100_000
    scenes: tuple[str, ...] | None = None  # None: every scene in ./scenes
    scene_resolution: tuple[int, int] | None = None
    spp: int = 16
    physical_runs: int = 5
    cold_start: tuple[int, int] = (100_000, 8)
    # render_terms against one plain mi.render of the same scene (bench.tools.perf.renders), per scene
    terms_scenes: tuple[str, ...] = ("teapot-gold", "eight-lights")
    terms_resolution: tuple[int, int] | None = None  # None: each scene's own
    terms_spp: int = 64  # run-bench's default
    terms_runs: int = 5  # interleaved pairs, after a first call of each
    # run_scene and its files against the plain render, and the comparison's share of run_scene (one scene)
    e2e_scene: str = "teapot-gold"
    e2e_resolution: tuple[int, int] = (512, 512)
    e2e_spp: int = 256
    e2e_runs: int = 3  # interleaved pairs; each costs about a minute at 512x512 and 256 spp on 2 cores
    e2e_warmup_resolution: tuple[int, int] | None = (64, 64)  # compiles the kernels cheaply; None: no warm-up
    process_runs: int = 3  # interleaved pairs of the run-bench process (e2e_scene, _resolution, _spp) and mi.render
    # peak resident memory of run_scene in a new process, per pixel (bench.tools.perf.process)
    memory_scene: str = "eight-lights"
    memory_resolution: tuple[int, int] = (1024, 1024)
    memory_spp: int = 16
    # a run's fixed cost: a small run-bench process against its libraries' import (bench.tools.perf.fixed)
    fixed_scene: str = "teapot-gold"
    fixed_resolution: tuple[int, int] = (16, 16)
    fixed_spp: int = 2
    fixed_runs: int = 5  # interleaved rounds
    # the lab in headless Chromium: a change until GL's image is on screen (bench.tools.perf.lab)
    lab_scene: str = "spot-square"
    lab_changes: int = 10
    # the kernel under each engine's light laws against GL's (bench.tools.perf.laws)
    laws_size: int = 1_000_000
    laws_lights: int = 8
    smoke_test: bool = False  # --quick: the sizes are too small for the goals to mean anything

    @classmethod
    def quick(cls) -> Config:
        """Small sizes and few repeats: a smoke test of every measurement in seconds."""
        return cls(
            smoke_test=True,
            sizes=(1_000, 10_000),
            light_counts=(1, 8, 32),
            numpy_sizes=(1_000, 10_000),
            mesa_sizes=(1_000, 10_000),
            runs=3,
            image=(512, 512),
            image_chunk_rows=128,
            headline_size=10_000,
            check_size=10_000,
            slope_from=1_000,
            scenes=("point-sphere",),
            scene_resolution=(32, 32),
            spp=4,
            physical_runs=2,
            cold_start=(1_000, 8),
            terms_scenes=("point-sphere",),
            terms_resolution=(32, 32),
            terms_spp=4,
            terms_runs=2,
            e2e_scene="point-sphere",
            e2e_resolution=(32, 32),
            e2e_spp=4,
            e2e_runs=1,
            e2e_warmup_resolution=None,
            process_runs=1,
            memory_scene="point-sphere",
            memory_resolution=(32, 32),
            memory_spp=4,
            fixed_scene="point-sphere",
            fixed_runs=1,
            lab_changes=2,
            laws_size=10_000,
        )
