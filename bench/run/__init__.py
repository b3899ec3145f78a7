"""A run: a scene computed (``scene``), its files written (``outputs``), and what every command shares.

The package is callable: ``bench.run(scene, spp=64, seed=0, resolution=(128, 128))`` is
``bench.run.api.run``, one scene run as ``run-bench`` runs it, returned as a ``bench.run.api.Run``
(its ``to_dict()``, ``images``, ``write(out)`` and, in a notebook, its card); ``bench.open_results(path)``
is ``bench.run.api.open_results``.  Both import ``bench.run.api`` (and with it the whole pipeline) on
their first call only, so that the commands' own imports of this package stay light.
"""

from __future__ import annotations

import sys
import types
from typing import Any


class _CallableModule(types.ModuleType):
    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from bench.run.api import run

        return run(*args, **kwargs)


def open_results(path: Any) -> Any:
    """A finished run's ``results.json`` (a path, or the folder holding it) as its index: ``bench.run.api``."""
    from bench.run.api import open_results as opened

    return opened(path)


sys.modules[__name__].__class__ = _CallableModule
