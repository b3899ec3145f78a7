"""three.js r188 itself as an oracle: a scene drawn by its WebGLRenderer in headless Chromium, read back as floats.

``render_threejs`` sends a small scene (meshes with ``MeshLambertMaterial``,
point and spot lights, an optional ambient light) to the page
``threejs/index.html``, which imports three.js 0.188.0 from
``threejs/node_modules`` (``npm ci --prefix tests/engines/threejs``) and draws
it into a ``WebGLRenderTarget`` of ``FloatType`` (``EXT_color_buffer_float``)
with ``ColorManagement.enabled = false``, ``outputColorSpace =
LinearSRGBColorSpace`` and no tone mapping: the pixels are three.js's linear
outgoing radiance in float32, as its shaders computed it.  A second pass with
the same vertex transform (``begin_vertex``, ``project_vertex``) writes the
interpolated world position per fragment: Chromium runs WebGL on SwiftShader
(``--use-angle=swiftshader``), which snaps vertices to its sub-pixel grid, so
a closed form is to be compared at the positions three.js rasterized, not at
the pixel centres' rays.

The page is served over HTTP from 127.0.0.1 only (ES modules do not load from
``file://``), serving nothing but the page, its script and three.js's build.
One Chromium and one server live per process (started on the first render,
closed at exit or by ``close_threejs``): a cold start takes about a second and a
render of 64 x 64 some tens of milliseconds.
"""

from __future__ import annotations

import atexit
import base64
import json
import math
import posixpath
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import ClassVar
from urllib.parse import unquote

import browser
import numpy as np

HERE = Path(__file__).parent / "threejs"
THREE_VERSION = "0.188.0"
THREE_PACKAGE = HERE / "node_modules" / "three" / "package.json"
# WebGL 2 on SwiftShader, with float render targets (EXT_color_buffer_float); browser.FLAGS come first.
FLAGS = (
    "--headless=new",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
)
SERVED = ("/index.html", "/oracle.js", "/node_modules/three/build/")
LOAD_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class ThreeRender:
    """One render: ``rgb`` (H, W, 3) float32 linear radiance, row 0 the image top; ``world_position`` (H, W, 3)
    float32, the world position three.js interpolated at each covered pixel (0 elsewhere); ``covered`` (H, W) bool,
    the pixels a mesh covers; ``renderer`` WebGL's renderer string; ``revision`` three.js's ``REVISION``;
    ``milliseconds`` the two passes and their read-backs in the page."""

    rgb: np.ndarray
    world_position: np.ndarray
    covered: np.ndarray
    renderer: str
    revision: str
    milliseconds: float


def installed_three_version() -> str | None:
    """The version of three in ``threejs/node_modules``, None when it is not installed."""
    try:
        return str(json.loads(THREE_PACKAGE.read_text())["version"])
    except (OSError, ValueError, KeyError):
        return None


def threejs_available() -> str | None:
    """None when three.js renders can run here, else the reason they cannot (for ``pytest.skip``)."""
    version = installed_three_version()
    install = "run `npm ci --prefix tests/engines/threejs` (tools/setup.sh does)"
    if version is None:
        return f"three.js is not installed in {HERE}/node_modules: {install}"
    if version != THREE_VERSION:
        return f"three {version} is installed, the oracle needs {THREE_VERSION}: {install}"
    if missing := browser.missing():
        return f"{', '.join(missing)} not found: run `make setup` (it installs chromium and chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed: run `make setup`"
    return None


class _Handler(SimpleHTTPRequestHandler):
    """Files of ``threejs/`` on the allow-list ``SERVED``, with JavaScript's MIME type; no log lines."""

    extensions_map: ClassVar[dict[str, str]] = {
        **SimpleHTTPRequestHandler.extensions_map,
        ".js": "text/javascript",
        ".html": "text/html",
    }

    def do_GET(self):
        path = unquote(self.path.split("?", 1)[0].split("#", 1)[0])
        if path != posixpath.normpath(path) or not any(
            path == s or (s[-1] == "/" and path.startswith(s)) for s in SERVED
        ):
            self.send_error(404)
            return
        super().do_GET()

    def do_HEAD(self):
        self.send_error(405)

    def log_message(self, format, *args):
        pass


class _Session:
    """The page server on 127.0.0.1 and one Chromium with the page loaded."""

    def __init__(self):
        if reason := threejs_available():
            raise RuntimeError(reason)
        self.server = ThreadingHTTPServer(("127.0.0.1", 0), partial(_Handler, directory=str(HERE)))
        self.thread = threading.Thread(target=self.server.serve_forever, name="threejs-page-server", daemon=True)
        self.thread.start()
        self.profile = tempfile.mkdtemp(prefix="threejs-chromium-")
        self.driver = None
        try:
            self.driver = browser.start(self.profile, FLAGS, {"goog:loggingPrefs": {"browser": "ALL"}})
            host, port = self.server.server_address[:2]
            self.driver.get(f"http://{host}:{port}/index.html")
            self._wait_for_page()
        except BaseException:
            self.close()
            raise

    def _wait_for_page(self):
        deadline = time.monotonic() + LOAD_TIMEOUT_S
        while True:
            state = self.driver.execute_script("return [window.threejsReady === true, window.threejsError || null];")
            if state[0]:
                return
            if state[1] or time.monotonic() > deadline:
                raise RuntimeError(f"the three.js page did not load: {state[1] or 'timed out'}; {self.console()}")
            time.sleep(0.02)

    def console(self) -> str:
        try:
            return "; ".join(entry["message"] for entry in self.driver.get_log("browser"))
        except Exception:  # the log is for the message only
            return ""

    def close(self):
        if self.driver is not None:
            try:
                self.driver.quit()
            finally:
                self.driver = None
        self.server.shutdown()
        self.server.server_close()
        shutil.rmtree(self.profile, ignore_errors=True)


_session: _Session | None = None
_lock = threading.Lock()


def _get_session() -> _Session:
    global _session
    with _lock:
        if _session is None:
            _session = _Session()
            atexit.register(close_threejs)
        return _session


def close_threejs() -> None:
    """Close the Chromium and the page server of this process, if started (the next render starts them again)."""
    global _session
    with _lock:
        if _session is not None:
            try:
                _session.close()
            finally:
                _session = None


def _vector(value, name: str, n: int = 3) -> list[float]:
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (n,) or not np.isfinite(v).all():
        raise ValueError(f"{name} must be {n} finite numbers, not {value!r}")
    return [float(x) for x in v]


def _depth_range(eye: np.ndarray, target: np.ndarray, positions: list[np.ndarray]) -> tuple[float, float]:
    """A near and far plane around the meshes' vertices' depths along the view axis."""
    forward = target - eye
    forward /= np.linalg.norm(forward)
    depth = np.concatenate([(p - eye) @ forward for p in positions]) if positions else np.array([1.0])
    far = max(float(depth.max()), 1e-3) * 1.5
    nearest = float(depth.min())
    near = nearest * 0.5 if nearest > 0 else far * 1e-4
    return max(near, far * 1e-6), far


def page_arguments(scene: dict) -> dict:
    """``scene`` (see ``render_threejs``) checked and with its defaults, as the page's ``renderScene`` takes it."""
    width, height = (int(x) for x in scene["resolution"])
    if width < 1 or height < 1:
        raise ValueError(f"resolution must be positive, not {scene['resolution']!r}")
    c = scene["camera"]
    eye, target = np.asarray(_vector(c["eye"], "camera.eye")), np.asarray(_vector(c["target"], "camera.target"))
    meshes, positions = [], []
    for i, m in enumerate(scene["meshes"]):
        p = np.asarray(m["positions"], dtype=np.float64).reshape(-1, 3)
        n = np.asarray(m["normals"], dtype=np.float64).reshape(-1, 3)
        f = np.asarray(m["indices"], dtype=np.int64).reshape(-1, 3)
        if n.shape != p.shape:
            raise ValueError(f"mesh {i}: {len(n)} normals for {len(p)} positions")
        if f.size and (f.min() < 0 or f.max() >= len(p)):
            raise ValueError(f"mesh {i}: an index outside 0..{len(p) - 1}")
        positions.append(p)
        meshes.append({
            "positions": p.reshape(-1).tolist(),
            "normals": n.reshape(-1).tolist(),
            "indices": f.reshape(-1).tolist(),
            "diffuse": _vector(m.get("diffuse", (1.0, 1.0, 1.0)), f"mesh {i} diffuse"),
        })  # fmt: skip
    near, far = _depth_range(eye, target, positions)
    lights = []
    for i, light in enumerate(scene.get("lights", ())):
        kind = light["type"]
        if kind not in ("point", "spot"):
            raise ValueError(f"light {i}: type {kind!r} is not 'point' or 'spot'")
        out = {
            "type": kind,
            "position": _vector(light["position"], f"light {i} position"),
            "color": _vector(light.get("color", (1.0, 1.0, 1.0)), f"light {i} color"),
            "intensity": float(light.get("intensity", 1.0)),
            "distance": float(light.get("distance", 0.0)),
            "decay": float(light.get("decay", 2.0)),
        }
        if kind == "spot":
            out["direction"] = _vector(light["direction"], f"light {i} direction")
            out["angle_rad"] = float(light.get("angle_rad", math.pi / 3))
            out["penumbra"] = float(light.get("penumbra", 0.0))
        lights.append(out)
    ambient = scene.get("ambient")
    return {
        "resolution": [width, height],
        "camera": {
            "eye": eye.tolist(),
            "target": target.tolist(),
            "up": _vector(c.get("up", (0.0, 1.0, 0.0)), "camera.up"),
            "fovy_deg": float(c["fovy_deg"]),
            "near": float(c.get("near", near)),
            "far": float(c.get("far", far)),
        },
        "meshes": meshes,
        "lights": lights,
        "ambient": None if ambient is None else _vector(ambient, "ambient"),
    }


def _floats(text: str, height: int, width: int) -> np.ndarray:
    """The page's base64 float32 RGBA, bottom row first, as (H, W, 4) with row 0 the top."""
    rgba = np.frombuffer(base64.b64decode(text), dtype="<f4").reshape(height, width, 4)
    return np.ascontiguousarray(rgba[::-1])


def render_threejs(scene: dict) -> ThreeRender:
    """``scene`` drawn by three.js r188 (``MeshLambertMaterial``, per fragment) in headless Chromium's WebGL 2.

    ``scene`` is a dict (lists or NumPy arrays; colours linear, no colour management)::

        resolution: (width, height) in pixels
        camera: {eye: (x, y, z), target: (x, y, z), up: (x, y, z) = (0, 1, 0),
                 fovy_deg: the vertical field of view (PerspectiveCamera.fov),
                 near, far: optional clip planes (default: around the meshes' depths)}
        meshes: [{positions: (N, 3) world space, normals: (N, 3), indices: (M, 3) triangles, counterclockwise
                  seen from the front (three.js's FrontSide: back faces are culled),
                  diffuse: (r, g, b) = (1, 1, 1), MeshLambertMaterial.color}]
        lights: [{type: "point" | "spot", position: (x, y, z), color: (r, g, b) = (1, 1, 1), intensity = 1,
                  distance = 0 (cutoff of the window; 0: no window), decay = 2,
                  spot only: direction: (x, y, z) from the light (its target is position + direction),
                  angle_rad = pi / 3 (SpotLight.angle), penumbra = 0}]
        ambient: (r, g, b), optional: an AmbientLight of this colour and intensity 1

    three.js's radiance for a Lambert surface of colour ``diffuse``: ``diffuse / pi * (ambient + sum over lights
    of color * intensity * saturate(n . l) * spot * distance_attenuation)`` (``lights_pars_begin``,
    ``lights_lambert_pars_fragment``).  RuntimeError when three.js is not installed, Chromium does not start or
    WebGL reports an error.
    """
    arguments = page_arguments(scene)
    session = _get_session()
    out = session.driver.execute_script("return window.renderScene(arguments[0]);", arguments)
    width, height = arguments["resolution"]
    if out["messages"]:
        raise RuntimeError(f"three.js: {'; '.join(out['messages'])}")
    rgba = _floats(out["rgba"], height, width)
    position = _floats(out["position"], height, width)
    covered = position[..., 3] > 0.5
    return ThreeRender(
        rgb=np.ascontiguousarray(rgba[..., :3]),
        world_position=np.where(covered[..., None], position[..., :3], np.float32(0.0)),
        covered=covered,
        renderer=str(out["renderer"]),
        revision=str(out["revision"]),
        milliseconds=float(out["ms"]),
    )
