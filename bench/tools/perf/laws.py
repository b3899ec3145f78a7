"""The GL kernel under each engine's light laws against GL's own, interleaved in one run (``run-bench perf``).

Every engine's pair of laws (``bench.laws.ENGINES``) replaces the laws of the benchmark lights
(``workloads.benchmark_lights``: a positional light gets the engine's distance law with range 10, a spot its
cone with inner 20 and outer 45 degrees, where the engine has an inner angle), and ``light_vertices`` lights
the same vertices under each, round-robin (``timing.time_rounds``), so the ratios to GL's laws are of calls
timed side by side.  The goal: every law within 10 % of GL's time.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from bench.laws import CONE_LAWS, DEFAULT_LAW, DISTANCE_LAWS, ENGINES
from bench.tools.perf.config import Config
from bench.tools.perf.measure import Progress
from bench.tools.perf.timing import pair_ratios, ratio_stats, time_rounds
from bench.tools.perf.workloads import workload

LAWS_GOAL = 1.10  # an engine's laws cost at most 10 % more than GL's


def engine_lights(lights: list, engine: str) -> list:
    """``lights`` with ``engine``'s distance law (range 10) and cone (inner 20, outer 45 degrees) where GL's were."""
    if engine == DEFAULT_LAW:
        return list(lights)
    falloff_cls, cone_cls = DISTANCE_LAWS[engine], CONE_LAWS[engine]
    out = []
    for light in lights:
        falloff = falloff_cls(range=10.0 if falloff_cls.HAS_RANGE else None)
        cone = cone_cls(20.0 if cone_cls.HAS_INNER else 0.0, 45.0) if light.is_spot else light.cone
        out.append(dataclasses.replace(light, falloff=falloff, cone=cone))
    return out


def measure_laws(cfg: Config, progress: Progress) -> dict[str, Any]:
    """Per engine: the kernel's median time on ``cfg.laws_size`` vertices and its per-round ratio to GL's laws."""
    from bench.gl import light_vertices

    progress(f"the kernel under each engine's laws ({cfg.laws_size:.0e} vertices, {cfg.laws_lights} lights)")
    w = workload(cfg.laws_size, cfg.laws_lights)

    def call(lights: list):
        return lambda: light_vertices(w.positions, w.normals, lights, w.material, w.model)

    calls = [call(engine_lights(w.lights, engine)) for engine in ENGINES]
    timings = time_rounds(calls, cfg.runs)
    gl = timings[0][0].runs_s
    laws = {}
    for engine, (timing, _) in zip(ENGINES, timings):
        laws[engine] = {"median_s": timing.median_s, "first_s": timing.first_s,
                        "over_gl": ratio_stats(pair_ratios(timing.runs_s, gl))}  # fmt: skip
    return {"n": cfg.laws_size, "lights": cfg.laws_lights, "runs": cfg.runs, "laws": laws}
