"""What the benchmarks light: the ``eight-lights`` scene's lights, material and model on random or G-buffer points.

One workload for every implementation, so that their throughputs are ratios of the same work.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from bench.scene import Light, LightModel, Material

WORKLOAD_SCENE = Path(__file__).resolve().parents[3] / "scenes" / "eight-lights.toml"


@dataclasses.dataclass(frozen=True)
class Workload:
    """Eye-space vertices and what lights them: the arguments of every implementation."""

    positions: np.ndarray  # (N, 3) float32, eye space
    normals: np.ndarray  # (N, 3) float32, unit
    lights: list[Light]  # eye space
    material: Material
    model: LightModel

    @property
    def args(self) -> tuple:
        """``(positions, normals, lights, material, model)``, as ``light_vertices`` takes them."""
        return self.positions, self.normals, self.lights, self.material, self.model


def benchmark_lights(count: int) -> tuple[list[Light], Material, LightModel]:
    """``count`` eye-space lights of the eight-lights scene (cycled, each cycle moved), its material and model."""
    from bench.gl import eye_space_lights
    from bench.scene import load_scene
    from bench.scene.camera import eye_from_world

    scene = load_scene(WORKLOAD_SCENE)
    base = eye_space_lights(scene.lights, eye_from_world(scene.camera))
    lights = []
    for i in range(count):
        light, cycle = base[i % len(base)], i // len(base)
        if cycle:
            x, y, z, w = light.position
            light = dataclasses.replace(light, position=(x + 0.25 * cycle * (w or 1.0), y, z, w))
        lights.append(light)
    model = dataclasses.replace(scene.light_model, max_lights=max(count, scene.light_model.max_lights))
    return lights, scene.shapes[0].material, model


def workload(count: int, n_lights: int, seed: int = 0) -> Workload:
    """Random eye-space points in front of the camera with random unit normals, lit by ``benchmark_lights``."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-2.0, 2.0, (count, 3)).astype(np.float32)
    positions[:, 2] -= 6.0
    normals = rng.standard_normal((count, 3), dtype=np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return Workload(positions, normals, *benchmark_lights(n_lights))


def synthetic_gbuffer(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """G-buffer-like eye-space positions and normals, (H*W, 3) float32: a sphere in front of a wall."""
    v, u = np.meshgrid(
        np.linspace(1, -1, height, dtype=np.float32), np.linspace(-1, 1, width, dtype=np.float32), indexing="ij"
    )
    r2 = u * u + v * v
    inside = r2 < 1.0
    bulge = np.sqrt(np.maximum(1.0 - r2, 0.0))
    positions = np.stack([2.0 * u, 2.0 * v, np.where(inside, 2.0 * bulge, 0.0) - 6.0], axis=-1).reshape(-1, 3)
    normals = np.stack([np.where(inside, u, 0.0), np.where(inside, v, 0.0), np.where(inside, bulge, 1.0)], axis=-1)
    return np.ascontiguousarray(positions, dtype=np.float32), np.ascontiguousarray(normals.reshape(-1, 3), np.float32)
