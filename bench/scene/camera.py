"""The camera, once for both sides: gluLookAt's eye space and Mitsuba's sensor.

OpenGL lights in eye space, where the eye sits at the origin looking down -z
with +y up (gluLookAt).  Mitsuba renders from a ``perspective`` sensor whose
``fov_axis = 'y'`` matches gluPerspective's vertical field of view; both are
placed by the same look-at.
"""

from __future__ import annotations

import numpy as np

from bench.scene import Camera


def eye_from_world(camera: Camera) -> np.ndarray:
    """The 4x4 gluLookAt matrix taking world points to eye space (float64)."""
    eye = np.asarray(camera.eye, dtype=np.float64)
    forward = np.asarray(camera.target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    side = np.cross(forward, np.asarray(camera.up, dtype=np.float64))
    side /= np.linalg.norm(side)
    up = np.cross(side, forward)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = side, up, -forward
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def transform_points(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Apply a 4x4 affine matrix to (..., 3) points."""
    return p @ m[:3, :3].T + m[:3, 3]


def transform_vectors(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Apply the linear part of a rigid 4x4 matrix to (..., 3) directions."""
    return v @ m[:3, :3].T


def sensor_dict(camera: Camera, sampler: dict | None = None) -> dict:
    """A Mitsuba ``perspective`` sensor matching the GL camera.

    The default sampler is ``stratified`` with ``jitter=False`` and one sample
    per pixel, and the film uses a box filter, so each pixel is rendered at
    exactly its centre (the G-buffer's rays).
    """
    import mitsuba as mi

    width, height = camera.resolution
    return {
        "type": "perspective",
        "fov": camera.fov,
        "fov_axis": "y",
        "near_clip": 1e-3,
        "far_clip": 1e6,
        "to_world": mi.ScalarTransform4f().look_at(origin=camera.eye, target=camera.target, up=camera.up),
        "sampler": sampler or {"type": "stratified", "sample_count": 1, "jitter": False},
        "film": {
            "type": "hdrfilm",
            "width": width,
            "height": height,
            "pixel_format": "rgb",
            "rfilter": {"type": "box"},
        },
    }
