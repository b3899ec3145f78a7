"""The fit's loss: GL's image of a term, from the kernel in AD mode, against the path tracer's, in relative error.

Over the pixels that see a surface, channel by channel,

    r_p = (g_p(v) - f_p) / sqrt(f_p^2 + s_p^2 + 0.01),    loss = mean r_p^2

with g the GL term (``bench.gl.shade_pixels``: the same kernel as every GL
image, clamped as the scene is configured), f the physical render of the
term and s its standard error: the report's relMSE (``bench.compare.metrics``,
floor 0.01) with the noise variance in the denominator, so that a noisy
pixel counts less.  The floor keeps a pixel that is black in the physical
render (a shadow GL does not cast, a silhouette facet that faces away)
from dominating.  A GL image equal to the path tracer's expectation scores
the noise floor mean s^2 / (f^2 + s^2 + 0.01) on average (``noise_floor``).

The Jacobian dr/dv comes from forward-mode AD, one pass per number v the
kernel is given, on one recorded graph; the gradient of the loss from
reverse mode (``gradient``; the tests hold both to finite differences).
"""

from __future__ import annotations

from collections.abc import Sequence

import drjit as dr
import mitsuba as mi
import numpy as np

from bench.analysis.fitting.parameters import Parameter
from bench.base.terms import Estimate
from bench.compare.metrics import RELMSE_EPSILON
from bench.gl import GBuffer, shade_pixels
from bench.laws import spot_cosine
from bench.scene.geometry import TriangleMesh
from bench.scene.model import Light, Scene

TERMS = ("total", "diffuse", "specular", "ambient")


class Objective:
    """The residuals r(v) of ``scene``'s GL ``term`` against ``target``, and their derivatives by AD."""

    def __init__(
        self,
        scene: Scene,
        gbuffer: GBuffer,
        meshes: list[TriangleMesh],
        target: Estimate,
        term: str,
        parameters: Sequence[Parameter],
    ):
        if term not in TERMS:
            raise ValueError(f"term: must be one of {', '.join(TERMS)}, got {term!r}")
        self.scene, self.gbuffer, self.meshes, self.term = scene, gbuffer, meshes, term
        self.parameters = list(parameters)
        order = [pix for pix, _ in shade_pixels(scene, gbuffer, meshes=meshes)]  # the pixel order of the residuals
        self.pixels = np.concatenate(order) if order else np.zeros(0, dtype=np.int64)
        f = target.mean.reshape(-1, 3)[self.pixels].astype(np.float64)
        s = target.stderr.reshape(-1, 3)[self.pixels].astype(np.float64)
        if not np.any(f):
            raise ValueError(f"term {term!r}: the physical render is black where the camera sees a surface: "
                             "nothing to fit")  # fmt: skip
        self.target = f.reshape(-1)
        self.weight = 1.0 / np.sqrt(f * f + s * s + RELMSE_EPSILON).reshape(-1)
        self.noise_floor = float(np.mean((s * s).reshape(-1) * self.weight**2))
        self.given = {}
        for p in self.parameters:
            if p.key.endswith(".spot_cutoff"):
                light = scene.lights[int(p.key.split("[")[1].split("]")[0])]
                self.given[p.key + "_edge"] = edge_width(light, gbuffer)

    def kernel_values(self, v: Sequence) -> dict[str, object]:
        """The kernel's ``values`` for the parameters at v (one entry per parameter: its kernel numbers)."""
        values = dict(self.given)
        for p, vp in zip(self.parameters, v):
            if p.kind == "scale":
                c = p.configured
                values[p.key] = mi.Color3f(c[0], c[1], c[2]) * vp[0]
            elif p.kind == "rgb":
                values[p.key] = mi.Color3f(vp[0], vp[1], vp[2])
            else:
                values[p.key] = vp[0]
        return values

    def _image(self, values: dict | None, scene: Scene | None = None) -> list[mi.Float]:
        """The term at the residuals' pixels, shape by shape, as flat Dr.Jit arrays (RGB interleaved)."""
        shaded = shade_pixels(scene or self.scene, self.gbuffer, meshes=self.meshes, values=values)
        return [dr.ravel(lit[self.term]) for _, lit in shaded]

    def _variables(self, v: Sequence[np.ndarray], grad: bool) -> list[list[mi.Float]]:
        out = []
        for vp in v:
            xs = [dr.opaque(mi.Float, float(x)) for x in np.atleast_1d(vp)]  # opaque: the kernels are reused
            if grad:
                for x in xs:
                    dr.enable_grad(x)
            out.append(xs)
        return out

    def residuals(self, v: Sequence[np.ndarray]) -> np.ndarray:
        """r at v (a list of arrays, one per parameter, of the kernel's numbers)."""
        images = self._image(self.kernel_values(self._variables(v, grad=False)))
        dr.eval(images)
        return self._weighted(images)

    def scene_residuals(self, scene: Scene | None = None) -> np.ndarray:
        """r for a scene's own numbers (default this one's): the loss as configured, bounds included."""
        images = self._image(None, scene)
        dr.eval(images)
        return self._weighted(images)

    def _weighted(self, images: list[mi.Float]) -> np.ndarray:
        g = np.concatenate([img.numpy() for img in images]).astype(np.float64) if images else np.zeros(0)
        return (g - self.target) * self.weight

    def jacobian(self, v: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """r and dr/dv at v (columns in parameter order, a colour's channels in turn), by forward-mode AD."""
        variables = self._variables(v, grad=True)
        images = self._image(self.kernel_values(variables))
        dr.eval(images)
        r = self._weighted(images)
        columns = []
        for xs in variables:
            for x in xs:
                dr.forward_from(x, flags=dr.ADFlag.ClearVertices)  # keep the graph for the next parameter
                grads = [dr.grad(img) for img in images]
                dr.eval(grads)
                columns.append(np.concatenate([g.numpy() for g in grads]).astype(np.float64) * self.weight)
                for img in images:
                    dr.clear_grad(img)
        return r, np.stack(columns, axis=1) if columns else np.zeros((r.size, 0))

    def gradient(self, v: Sequence[np.ndarray]) -> tuple[float, list[np.ndarray]]:
        """The loss and d loss / dv at v by reverse-mode AD (one backward pass)."""
        variables = self._variables(v, grad=True)
        images = self._image(self.kernel_values(variables))
        ends = np.cumsum([dr.width(img) for img in images])
        loss = mi.Float(0.0)
        for img, a, b in zip(images, [0, *ends[:-1]], ends):  # per shape: no buffer to gather them into
            target, weight = (mi.Float(x[a:b].astype(np.float32)) for x in (self.target, self.weight))
            loss += dr.sum(dr.square((img - target) * weight))
        loss /= max(int(self.target.size), 1)
        dr.backward(loss)
        return float(loss[0]), [np.array([float(dr.grad(x)[0]) for x in xs]) for xs in variables]


def edge_width(light: Light, gbuffer: GBuffer) -> float:
    """The width in cos (-VP . s) over which a spot's edge derivative is spread: half the step across its edge.

    The step is the median change of -VP . s between horizontally and
    vertically adjacent pixels (both seeing a surface) that the configured
    edge passes between; without such pairs, the median step in front of the
    spot.  The logistic edge of ``bench.gl.kernel`` then spans a few pixels
    (its sum over pixels spaced two widths apart is within 1e-3 of its
    integral), and it samples the image close to the edge: the residuals it
    weighs are those of pixels within about a width of the edge.
    """
    hit = gbuffer.hit
    to_light, _ = light.towards(gbuffer.position.reshape(-1, 3))
    c = spot_cosine(to_light, light.spot_direction).reshape(hit.shape)
    edge = light.cone.cos_cutoff
    pairs = [(c[:, 1:], c[:, :-1], hit[:, 1:] & hit[:, :-1]), (c[1:], c[:-1], hit[1:] & hit[:-1])]
    across = np.concatenate([np.abs(a - b)[both & ((a - edge) * (b - edge) <= 0)] for a, b, both in pairs])
    front = np.concatenate([np.abs(a - b)[both & (a > 0) & (b > 0)] for a, b, both in pairs])
    steps = across[across > 0] if np.any(across > 0) else front[front > 0]
    return 0.5 * float(np.median(steps)) if steps.size else 1e-3
