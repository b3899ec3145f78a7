"""three.js r188's own renders (``engines.threejs_oracle``) against closed forms written from three.js's source.

The closed forms below are three.js's, read from the shader chunks of the
installed package, not the testbench's kernel: a ``MeshLambertMaterial`` of
colour ``k`` shows ``k / pi * (ambient + sum of E)`` (``BRDF_Lambert``,
``RE_Direct_Lambert``, ``RE_IndirectDiffuse_Lambert``), with a light's
``E = color * intensity * saturate(n . l) * spot * falloff`` (``WebGLLights``
multiplies colour and intensity), ``falloff = window / max(d^decay, 0.01)``,
``window = saturate(1 - (d / distance)^4)^2`` when ``distance > 0`` and 1
otherwise (``getDistanceAttenuation``), and for a spot ``smoothstep(cos(angle),
cos(angle * (1 - penumbra)), cos)`` of the angle to its axis
(``getSpotAttenuation``).  They are evaluated in float64 at the world positions
three.js rasterized (SwiftShader snaps vertices to its sub-pixel grid, so pixel
centres would not do).

The tolerance, per pixel and channel: ``R * L + DELTA * scale * sum_i
|dL/dx_i|``.  ``R = 2^-18`` (32 float32 ulps) covers the shader's float32
arithmetic (SwiftShader's ``pow`` as ``exp2(y log2 x)``, ``normalize``, a dozen
products); measured: at most 6.4e-7 relative (5 ulps) where no window or
spot edge is near.  The second term covers the two passes interpolating
different varyings (three.js shades at ``-vViewPosition``; the position pass
writes the world position): the positions the two saw differ by a few ulps of
the view-space coordinates, ``DELTA = 2^-20`` (8 ulps) of ``scale``, the
largest distance of a shaded point from the eye; measured: 1.9e-7 (point) and
5.6e-7 (spot) world units, against the 3.9e-6 allowed in these scenes (scale 4.1).  The
slope ``dL/dx_i`` is the larger one-sided secant of the closed form over
``H``, so a kink (the window's cutoff, the spot's edges) takes its steeper
side.  Each test also shows that a plausible wrong law (the window W1 for W2, a
decay off by 0.001, a linear spot edge, ...) exceeds the tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from engines.threejs_oracle import THREE_VERSION, ThreeRender

R = 2.0**-18
DELTA = 2.0**-20
H = 1e-4  # secant step for the slope, world units: far above the positions' discrepancy, far below a pixel

EYE = np.array([0.0, 3.0, 0.0])
CAMERA = {"eye": EYE, "target": (0.0, 0.0, 0.0), "up": (0.0, 0.0, -1.0), "fovy_deg": 80.0}
HALF = 2.0  # the quad's half size: the camera sees tan(40 deg) * 3 = 2.52 each side, so the border is empty


def quad(diffuse=(1.0, 1.0, 1.0)) -> dict:
    """A 4 x 4 quad at y = 0 facing +y, counterclockwise seen from above."""
    h = HALF
    return {
        "positions": [(-h, 0.0, -h), (h, 0.0, -h), (h, 0.0, h), (-h, 0.0, h)],
        "normals": [(0.0, 1.0, 0.0)] * 4,
        "indices": [(0, 2, 1), (0, 3, 2)],
        "diffuse": diffuse,
    }


def scene(lights, resolution=(64, 64), diffuse=(1.0, 1.0, 1.0), ambient=None) -> dict:
    out = {"resolution": resolution, "camera": CAMERA, "meshes": [quad(diffuse)], "lights": lights}
    if ambient is not None:
        out["ambient"] = ambient
    return out


# three.js's laws (lights_pars_begin.glsl.js, lights_lambert_pars_fragment.glsl.js, common.glsl.js), in float64.
def saturate(x):
    return np.clip(x, 0.0, 1.0)


def distance_attenuation(d, cutoff, decay, window_power=2):
    falloff = 1.0 / np.maximum(d**decay, 0.01)
    if cutoff > 0:
        falloff = falloff * saturate(1.0 - (d / cutoff) ** 4) ** window_power
    return falloff


def smoothstep(e0, e1, x):
    t = saturate((x - e0) / (e1 - e0))
    return t * t * (3.0 - 2.0 * t)


def lambert(p, lights, diffuse=(1.0, 1.0, 1.0), ambient=(0.0, 0.0, 0.0), normal=(0.0, 1.0, 0.0), **law):
    """three.js's outgoing radiance of a Lambert surface at the world positions ``p`` (..., 3).

    ``law`` replaces parts for the wrong laws: ``window_power`` (2), ``decay_offset`` (0), ``spot_edge`` (a
    function of (coneCos, penumbraCos, cos)), ``penumbra_cos`` (a function of (angle, penumbra))."""
    p = np.asarray(p, dtype=np.float64)
    total = np.zeros(p.shape[:-1] + (3,)) + np.asarray(ambient, dtype=np.float64)
    for light in lights:
        to_light = np.asarray(light["position"], dtype=np.float64) - p
        d = np.linalg.norm(to_light, axis=-1)
        unit = to_light / d[..., None]
        scale = light["intensity"] * distance_attenuation(
            d, light["distance"], light["decay"] + law.get("decay_offset", 0.0), law.get("window_power", 2)
        )
        if light["type"] == "spot":
            axis = np.asarray(light["direction"], dtype=np.float64)
            axis = axis / np.linalg.norm(axis)
            angle, penumbra = light["angle_rad"], light["penumbra"]
            cone_cos = math.cos(angle)
            penumbra_cos = law.get("penumbra_cos", lambda a, q: math.cos(a * (1.0 - q)))(angle, penumbra)
            scale = scale * law.get("spot_edge", smoothstep)(cone_cos, penumbra_cos, -(unit @ axis))
        n_dot_l = saturate(unit @ np.asarray(normal, dtype=np.float64))
        total = total + (scale * n_dot_l)[..., None] * np.asarray(light["color"], dtype=np.float64)
    return total * np.asarray(diffuse, dtype=np.float64) / math.pi


def tolerance(law, p: np.ndarray) -> np.ndarray:
    """``R * L + DELTA * scale * sum_i |dL/dx_i|`` at the positions ``p`` (n, 3), per channel."""
    value = law(p)
    slope = np.zeros_like(value)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = H
        slope += np.maximum(np.abs(law(p + step) - value), np.abs(value - law(p - step))) / H
    scale = np.linalg.norm(p - EYE, axis=-1).max()
    return R * np.abs(value) + DELTA * scale * slope


def worst(render: ThreeRender, law) -> float:
    """The largest |three.js - law| / tolerance over the covered pixels and channels."""
    p = render.world_position[render.covered].astype(np.float64)
    error = np.abs(render.rgb[render.covered].astype(np.float64) - law(p))
    allowed = tolerance(law, p)
    ratio = np.where(allowed > 0, error / np.where(allowed > 0, allowed, 1.0), np.where(error > 0, np.inf, 0.0))
    return float(ratio.max())  # where the law is 0 and flat (beyond a cutoff, a black channel), exactly 0


def test_the_oracle_is_three_r188_on_webgl2(threejs):
    r = threejs(scene([]))
    assert r.revision == THREE_VERSION.split(".")[1]
    assert r.renderer  # WebGL 2 ran
    assert r.rgb.dtype == np.float32 and r.world_position.dtype == np.float32 and r.covered.dtype == bool


def test_the_camera_and_rows_are_as_documented(threejs):
    """Row 0 is the top, fovy vertical, width != height: the positions are the pinhole rays' hits on the quad."""
    width, height = 80, 48
    r = threejs(scene([], resolution=(width, height)))
    assert r.rgb.shape == r.world_position.shape == (height, width, 3) and r.covered.shape == (height, width)
    forward, up = np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, -1.0])
    right = np.cross(forward, up)
    t = math.tan(math.radians(CAMERA["fovy_deg"]) / 2)
    x = (2 * (np.arange(width) + 0.5) / width - 1) * t * width / height
    y = (1 - 2 * (np.arange(height) + 0.5) / height) * t
    rays = forward + x[None, :, None] * right + y[:, None, None] * up
    hit = EYE + rays * (EYE[1] / -rays[..., 1:2])  # on y = 0
    pixel = 2 * EYE[1] * t / height  # a pixel's size on the quad
    inside = np.abs(hit[..., [0, 2]]).max(axis=-1)
    assert r.covered[inside < HALF - pixel].all() and not r.covered[inside > HALF + pixel].any()
    assert 0 < r.covered.sum() < width * height
    assert np.abs(r.world_position - hit)[r.covered].max() < pixel / 8  # SwiftShader's snapping: 1/16 pixel
    assert (r.rgb[~r.covered] == 0).all() and (r.world_position[~r.covered] == 0).all()
    top, left = r.covered.any(axis=1).argmax(), r.covered.any(axis=0).argmax()  # the first covered row, column
    assert r.world_position[top, width // 2, 2] < -1.9 and r.world_position[height // 2, left, 0] < -1.9  # -z, -x


POINT = {"type": "point", "position": (0.3, 1.0, -0.2), "color": (1.0, 0.8, 0.6), "intensity": 5.0, "distance": 2.5,
         "decay": 1.7}  # fmt: skip


def test_a_point_light_with_distance_and_decay(threejs):
    r = threejs(scene([POINT]))
    p = r.world_position[r.covered].astype(np.float64)
    d = np.linalg.norm(p - POINT["position"], axis=-1)
    assert (d < POINT["distance"]).sum() > 500 and (d > POINT["distance"]).sum() > 100  # inside and beyond the cutoff
    assert (r.rgb[r.covered][d > POINT["distance"]] == 0).all()
    assert worst(r, lambda p: lambert(p, [POINT])) <= 1.0
    assert worst(r, lambda p: lambert(p, [POINT], window_power=1)) > 10  # W1 for W2
    assert worst(r, lambda p: lambert(p, [POINT], decay_offset=1e-3)) > 1
    assert worst(r, lambda p: lambert(p, [{**POINT, "intensity": POINT["intensity"] * (1 + 1e-4)}])) > 1


SPOT = {"type": "spot", "position": (0.2, 1.5, 0.1), "direction": (0.3, -1.0, -0.2), "color": (0.9, 1.0, 0.7),
        "intensity": 8.0, "distance": 4.0, "decay": 2.0, "angle_rad": 0.6, "penumbra": 0.4}  # fmt: skip


def test_a_spot_light_with_penumbra(threejs):
    r = threejs(scene([SPOT], resolution=(64, 48)))
    p = r.world_position[r.covered].astype(np.float64)
    to_point = p - SPOT["position"]
    axis = np.asarray(SPOT["direction"]) / np.linalg.norm(SPOT["direction"])
    cos = (to_point @ axis) / np.linalg.norm(to_point, axis=-1)
    cone, penumbra = math.cos(SPOT["angle_rad"]), math.cos(SPOT["angle_rad"] * (1 - SPOT["penumbra"]))
    assert (cos < cone).sum() > 100 and ((cos > cone) & (cos < penumbra)).sum() > 100 and (cos > penumbra).sum() > 100
    assert (r.rgb[r.covered][cos < cone - 1e-4] == 0).all()
    assert worst(r, lambda p: lambert(p, [SPOT])) <= 1.0
    assert worst(r, lambda p: lambert(p, [SPOT], spot_edge=lambda a, b, x: saturate((x - a) / (b - a)))) > 10
    assert worst(r, lambda p: lambert(p, [SPOT], penumbra_cos=lambda a, q: math.cos(a * q))) > 10
    assert worst(r, lambda p: lambert(p, [SPOT], window_power=1)) > 10


NO_WINDOW = {"type": "point", "position": (-0.4, 0.7, 0.5), "color": (1.0, 1.0, 1.0), "intensity": 3.0,
             "distance": 0.0, "decay": 2.0}  # fmt: skip


def test_an_inverse_square_point_light_without_a_window(threejs):
    r = threejs(scene([NO_WINDOW]))
    assert r.rgb[r.covered].min() > 0  # no cutoff anywhere
    assert worst(r, lambda p: lambert(p, [NO_WINDOW])) <= 1.0
    assert worst(r, lambda p: lambert(p, [{**NO_WINDOW, "distance": 10.0}])) > 10  # a far window is still seen
    assert worst(r, lambda p: lambert(p, [NO_WINDOW], decay_offset=1e-3)) > 1


@pytest.mark.parametrize("diffuse", [(0.5, 0.6, 0.7), (1.0, 0.25, 0.0)])
def test_ambient_and_two_lights_on_a_coloured_surface(threejs, diffuse):
    ambient = (0.2, 0.3, 0.4)
    lights = [POINT, NO_WINDOW]
    r = threejs(scene(lights, diffuse=diffuse, ambient=ambient))
    assert worst(r, lambda p: lambert(p, lights, diffuse, ambient)) <= 1.0
    assert worst(r, lambda p: lambert(p, lights, diffuse)) > 10  # ambient left out
    assert worst(r, lambda p: lambert(p, lights, diffuse, np.multiply(ambient, math.pi))) > 10  # ambient without 1/pi


def test_the_page_server_is_local_and_serves_only_the_page_and_three(threejs):
    from urllib.error import HTTPError
    from urllib.request import urlopen

    from engines import threejs_oracle

    threejs(scene([]))  # started
    host, port = threejs_oracle._get_session().server.server_address[:2]
    assert host == "127.0.0.1"
    for path in ("/index.html", "/oracle.js", "/node_modules/three/build/three.module.js"):
        with urlopen(f"http://{host}:{port}{path}") as response:
            assert response.status == 200
    for path in (
        "/",
        "/package.json",
        "/node_modules/three/package.json",
        "/node_modules/three/build/%2e%2e/package.json",
    ):
        with pytest.raises(HTTPError) as refused:
            urlopen(f"http://{host}:{port}{path}")
        assert refused.value.code == 404, path
