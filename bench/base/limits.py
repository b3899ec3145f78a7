"""The ranges the testbench accepts, in one place, and why (the README's scene-format section lists them).

Scene values are read and checked in float64, but both renderers work in
float32 (Dr.Jit's kernel, Mitsuba's meshes, rays and samplers), whose normal
numbers span about 1.2e-38 to 3.4e38 with 24-bit mantissas.  The limits keep
every quantity the renders form inside that range with room to spare:

* coordinates (camera eye and target, light positions, translations and every
  tessellated vertex): |x|, |y|, |z| <= 1e6, so distances are below 3.5e6,
  their squares below 1.2e13 and the attenuation kc + kl d + kq d^2 below
  1.2e19 (also Mitsuba's far clip plane is at 1e6 from the eye);
* directions (a directional light's xyz, spot directions, up, rotation
  axes): length in [1e-18, 1e18], so their squared length is a normal float32
  and normalising them neither overflows nor divides by zero;
* scales and the sphere radius: |s| in [1e-6, 1e6], so a transform's
  determinant is a normal float32 and it stays invertible;
* colours: |c| <= 1e6, attenuation coefficients 0 or in [1e-6, 1e6] (a
  coefficient that rounds to 0 in float32 would turn 1/(kc + ...) into 1/0),
  so colour times attenuation stays below float32's maximum even squared;
* the field of view: [0.01, 179] degrees (tan(fov / 2) finite and non-zero).

Resources: tessellation, pixels, samples per pixel and lights are bounded so
that a run fits a workstation (``bench.run.resources`` estimates the memory of a
run before it starts); seeds are 32-bit, as the samplers take them, and
non-negative below 2^31, as EXR headers store them (signed 32-bit integers).
"""

from __future__ import annotations

import math
from typing import Any

from bench.base.messages import shown

COORDINATE_LIMIT = 1e6
DIRECTION_MIN, DIRECTION_MAX = 1e-18, 1e18
SCALE_MIN, SCALE_MAX = 1e-6, 1e6
COLOUR_LIMIT = 1e6
ATTENUATION_MIN, ATTENUATION_MAX = 1e-6, 1e6
FOV_MIN, FOV_MAX = 0.01, 179.0
TARGET_SEPARATION = 1e-4  # |target - eye| relative to the larger of 1 and the coordinates (float32 tells them apart)
UP_SEPARATION = 1e-4  # sine of the angle between up and the viewing direction

MAX_SLICES, MAX_STACKS = 1024, 1024  # a sphere of 1024 x 1024 has 2,095,104 triangles
MAX_SUBDIVISIONS = 128  # a teapot of 128 x 128 per patch has 1,048,576 triangles
MAX_TRIANGLES = 1 << 21  # per scene (2,097,152), meshes from files included
MAX_MESH_FILE_BYTES = 1 << 29  # 512 MiB: read before its triangles can be counted
MAX_SHAPES = 1024
MAX_LIGHTS_LIMIT = 64  # the highest light_model.max_lights: the kernel unrolls its light loop
MAX_SCENE_FILE_BYTES = 1 << 24  # 16 MiB of TOML (meshes belong in OBJ/PLY files)
MAX_RESOLUTION = 16384  # pixels along either side
MAX_PIXELS = 1 << 24  # width x height, e.g. 4096 x 4096
MIN_SPP = 2  # standard errors need two samples
MAX_SPP = 1 << 16
SEED_BOUND = 1 << 31  # 0 <= seed < 2^31


def check_seed(seed: Any) -> int:
    """``seed`` if it is an integer in [0, 2^31); else ValueError naming ``seed``."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_BOUND:
        raise ValueError(f"seed: must be an integer with 0 <= seed < 2^31 (2147483648), got {shown(seed)}")
    return seed


def check_spp(spp: Any) -> int:
    """``spp`` if it is an integer in [MIN_SPP, MAX_SPP]; else ValueError naming ``spp``."""
    if isinstance(spp, bool) or not isinstance(spp, int) or not MIN_SPP <= spp <= MAX_SPP:
        raise ValueError(
            f"spp: must be an integer in [{MIN_SPP}, {MAX_SPP}] (standard errors need 2 samples), got {shown(spp)}"
        )
    return spp


def norm(v: tuple[float, ...]) -> float:
    """The Euclidean length in float64, without overflow for large components."""
    return math.hypot(*v)


# --precision: the arithmetic an image is held to (bench.opengl.pixel_check.tolerance gives each its bound)
PRECISIONS = ("float32", "highp", "mediump")
