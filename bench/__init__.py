"""A testbench comparing OpenGL's fixed-function lighting with physically based light.

Importing ``bench`` selects the Dr.Jit / Mitsuba variant once (see
``bench.base.backend``): ``llvm_ad_rgb`` unless the environment variable
``BENCH_VARIANT`` names another (a variant that cannot be selected is raised
where one is needed: ``bench.base.backend.check_variant``).

From Python, ``bench.run(scene, spp=64, seed=0, resolution=(128, 128))`` is
``run-bench``'s run of one scene, its numbers, images and files
(``bench.run.api``: in a notebook it shows as the scene's card), and
``bench.open_results("reports/results.json")`` a finished run's index; both
load the run stage on first use.
"""

from bench.base.backend import select_from_environment as _select_from_environment
from bench.base.backend import use_variant, variant

__version__ = "0.1.0"

_select_from_environment()

__all__ = ["__version__", "open_results", "run", "use_variant", "variant"]


def __getattr__(name: str):
    """``bench.run`` (the package ``bench.run``, which a call runs a scene with) and ``bench.open_results``."""
    if name in ("run", "open_results"):
        import importlib

        runs = importlib.import_module("bench.run")  # imports bench.run.api only when called
        return runs if name == "run" else runs.open_results
    raise AttributeError(f"module 'bench' has no attribute {name!r}")
