"""A testbench comparing OpenGL's fixed-function lighting with physically based light.

Importing ``bench`` selects the Dr.Jit / Mitsuba variant once (see
``bench.base.backend``): ``llvm_ad_rgb`` unless the environment variable
``BENCH_VARIANT`` names another.
"""

import os as _os

from bench.base.backend import use_variant, variant

__version__ = "0.1.0"

use_variant(_os.environ.get("BENCH_VARIANT", "llvm_ad_rgb"))

__all__ = ["__version__", "use_variant", "variant"]
