"""The lab's web app (Starlette on uvicorn, updates as server-sent events) and the state it serves.

Routes (every one needs the token the address carries, ``?token=...``: 403 without it; only the hosts
127.0.0.1 and localhost are served):

* ``GET /``: the page (``bench/report/templates/lab.html.j2``), GL's first image in it;
* ``POST /change``: ``{"key": "lights[0].quadratic_attenuation", "value": 0.5}``; the reply is GL's new
  image, rendered at once by the kernel (its values enter as opaque Dr.Jit variables, so a change of a
  value recompiles nothing), or 400 with ``{"error": ...}``, the loader's one line naming the file and
  the key, the last good scene kept (``bench.tools.lab.edits``);
* ``GET /events``: the physical side's updates for the current change (``bench.tools.lab.accumulate``): the
  image (``physical``), the biases (``figures``), the ladder (``ladder``), and the report's progress;
* ``GET /scene.toml``: the edited scene as a scene file, downloaded;
* ``POST /report``: a normal run's report of the edited scene, written to the lab's ``--out``.

No path comes from the page: the scene is the one given on the command line, the report's folder the
command line's ``--out``.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import multiprocessing
import secrets
import threading
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs

import anyio
from sse_starlette.sse import EventSourceResponse
from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response
from starlette.routing import Route

import bench
from bench.base.jsonsafe import jsonsafe
from bench.base.messages import BadInput, one_line
from bench.gl import render_gbuffer, shade_image
from bench.report.format import script_json
from bench.report.images import pack_floats, png_data_uri
from bench.report.kit import display_width, render
from bench.results.document import build_results
from bench.run import command, outputs
from bench.run import scene as pipeline
from bench.scene import Scene, SceneError
from bench.scene.mitsuba import scene_meshes
from bench.scene.writer import scene_toml
from bench.tools.lab.accumulate import Job, serve
from bench.tools.lab.edits import EditedScene, controls

MAX_BODY = 16 << 10  # bytes of a change: a key and a value
POLL_SECONDS = 0.05  # how often an event stream looks for a newer update
HOSTS = ["127.0.0.1", "localhost"]


class Lab:
    """The edited scene, GL's images of it, the path tracer's process and its latest updates."""

    def __init__(self, path: Path, *, resolution: tuple[int, int] | None, seed: int, out: Path):
        self.edits = EditedScene(path, resolution)
        self.seed, self.out = seed, out
        self.lock = threading.Lock()
        self.generation = 0
        self.updates: dict[str, dict] = {}  # event name -> the latest update of the current generation
        self.report: dict[str, Any] | None = None
        self._seq = itertools.count()  # every update's number: an event stream sends each once
        self._geometry(self.edits.scene)
        self.gl = shade_image(self.edits.scene, self.gbuffer, meshes=self.meshes)
        spawn = multiprocessing.get_context("spawn")  # a fresh interpreter: Dr.Jit's threads do not survive fork
        jobs_in, self._jobs = spawn.Pipe(duplex=False)
        self._results, results_out = spawn.Pipe(duplex=False)
        self._process = spawn.Process(target=serve, args=(jobs_in, results_out, bench.variant()), daemon=True)
        self._process.start()
        jobs_in.close()
        results_out.close()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self._submit()

    def _geometry(self, scene: Scene) -> None:
        self.meshes = scene_meshes(scene)
        self.gbuffer = render_gbuffer(scene, self.meshes)
        self._seen = _geometry_of(scene)

    def _submit(self) -> None:
        job = Job(self.generation, self.edits.scene, self.seed, command.DEFAULT_TARGET_ERROR, command.DEFAULT_MAX_SPP)
        self._jobs.send(job)

    def change(self, key: Any, value: Any) -> dict[str, Any]:
        """Apply a change; GL's new image (packed for the page) and its generation, or SceneError."""
        with self.lock:
            scene = self.edits.change(key, value)
            if _geometry_of(scene) != self._seen:  # the camera or a shape moved: what each pixel sees
                self._geometry(scene)
            self.gl = shade_image(scene, self.gbuffer, meshes=self.meshes)
            self.generation += 1
            self.updates = {}
            reply = {"generation": self.generation, "gl": pack_floats(self.gl["total"])}
            self._submit()  # after GL's image is ready to go: the path tracer's batch competes for the cores
            return reply

    def _read(self) -> None:
        while True:
            try:
                update = self._results.recv()
            except (EOFError, OSError):
                return
            with self.lock:
                update["seq"] = next(self._seq)
                if update["generation"] == self.generation:
                    self.updates[update["event"]] = update

    def latest(self) -> list[dict]:
        with self.lock:
            return [*self.updates.values(), *([self.report] if self.report else [])]

    def start_report(self) -> bool:
        """Write a normal run's report of the edited scene in the background; False if one is being written."""
        with self.lock:
            if self.report and self.report["state"] == "running":
                return False
            self.report = {"event": "report", "state": "running", "message": "writing the report…",
                           "seq": next(self._seq)}  # fmt: skip
            scene, stem = self.edits.scene, self.edits.path.stem
        threading.Thread(target=self._report, args=(scene, stem), daemon=True).start()
        return True

    def _report(self, scene: Scene, stem: str) -> None:
        try:
            index = write_run_report(scene, stem, self.edits.path, self.out, self.seed)
            done = {"state": "written", "message": f"report written: {index.resolve()}"}
        except (BadInput, OSError) as err:
            done = {"state": "failed", "message": f"no report: {one_line(err)}"}
        with self.lock:
            self.report = {"event": "report", **done, "seq": next(self._seq)}

    def close(self) -> None:
        """Stop the path tracer's process."""
        try:
            self._jobs.send(None)
        except OSError:
            pass
        self._process.join(5)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(5)


def _geometry_of(scene: Scene) -> tuple:
    """What decides which surface each pixel sees: the camera and the shapes but their materials."""
    shapes = tuple(dataclasses.replace(s, material=None, back_material=None) for s in scene.shapes)
    return scene.camera, shapes


def write_run_report(scene: Scene, stem: str, path: Path, out: Path, seed: int) -> Path:
    """``run-bench``'s default run of ``scene`` (``stem`` names its folder) into ``out``: its index."""
    with command.locked(out, wait=False, say=lambda _text: None):
        outputs.check_outputs([stem], out, files=[path])
        spp, target, most = command.DEFAULT_SPP, command.DEFAULT_TARGET_ERROR, command.DEFAULT_MAX_SPP
        run = pipeline.run_scene(scene, stem, spp=spp, seed=seed, target_error=target, max_spp=most)
        settings = {"spp": spp, "seed": seed, "resolution": list(scene.camera.resolution),
                    "shading": None, "specular": None, "spot": "gl", "variant": bench.variant(),
                    "target_error": target, "time_budget": None}  # fmt: skip
        return outputs.write_outputs([run], build_results([run.result], settings), out)


class TokenRequired:
    """ASGI middleware: a request without the lab's token is refused with 403."""

    def __init__(self, app, token: str):
        self.app, self.token = app, token.encode()

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] == "http":
            given = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token", [""])[0]
            if not secrets.compare_digest(given.encode("latin-1", "replace"), self.token):
                refusal = PlainTextResponse("403: this address needs the token run-bench lab printed", 403)
                await refusal(scope, receive, send)
                return
        await self.app(scope, receive, send)


def page(lab: Lab) -> str:
    """The lab's page for the current scene."""
    scene, edits = lab.edits.scene, lab.edits
    width, height = scene.camera.resolution
    panel = display_width(lab.gl["total"])
    groups: dict[str, list] = {}
    for c in controls(scene):
        groups.setdefault(c.group, []).append(c)
    blank = png_data_uri(_grey(height, width))
    return render("lab.html.j2", page={
        "name": scene.name, "file": str(edits.path), "stem": edits.path.stem, "seed": lab.seed,
        "target": f"{100 * command.DEFAULT_TARGET_ERROR:g} %", "max_spp": command.DEFAULT_MAX_SPP,
        "width": width, "height": height, "panel_px": panel, "css_height": round(panel * height / width),
        "groups": list(groups.items()), "blank": blank, "out": str(lab.out),
        "data": script_json({"generation": lab.generation, "gl": pack_floats(lab.gl["total"])}),
    })  # fmt: skip


def _grey(height: int, width: int):
    import numpy as np

    return np.full((height, width, 3), 128, np.uint8)


def app(lab: Lab, token: str) -> Starlette:
    """The web app serving ``lab`` to requests that carry ``token``."""

    def index(_request: Request) -> Response:
        return HTMLResponse(page(lab))

    async def change(request: Request) -> Response:
        body = await request.body()
        if len(body) > MAX_BODY:
            return JSONResponse({"error": f"a change is at most {MAX_BODY} bytes"}, 413)
        try:
            data = json.loads(body)
        except (ValueError, RecursionError):
            return JSONResponse({"error": 'expected JSON: {"key": ..., "value": ...}'}, 400)
        if not isinstance(data, dict) or set(data) != {"key", "value"}:
            return JSONResponse({"error": "expected an object with exactly a key and a value"}, 400)
        try:
            reply = await anyio.to_thread.run_sync(lab.change, data["key"], data["value"])
        except SceneError as err:
            return JSONResponse({"error": one_line(err)}, 400)
        return JSONResponse(reply)

    async def events(request: Request) -> Response:
        async def stream():
            sent: dict[str, int] = {}  # event name -> the number of the update last sent
            while not await request.is_disconnected():
                for update in lab.latest():
                    if sent.get(update["event"]) != update["seq"]:
                        sent[update["event"]] = update["seq"]
                        yield {"event": update["event"], "data": json.dumps(jsonsafe(update), allow_nan=False)}
                await anyio.sleep(POLL_SECONDS)

        return EventSourceResponse(stream(), ping=15)

    def scene_file(_request: Request) -> Response:
        with lab.lock:
            scene = lab.edits.file_scene()
        text = scene_toml(scene, lab.edits.path)
        disposition = f'attachment; filename="{lab.edits.path.stem}.toml"'
        return Response(text, media_type="application/toml", headers={"Content-Disposition": disposition})

    def report(_request: Request) -> Response:
        if not lab.start_report():
            return JSONResponse({"error": "a report is being written"}, 409)
        return JSONResponse({"state": "running"}, 202)

    routes = [
        Route("/", index),
        Route("/change", change, methods=["POST"]),
        Route("/events", events),
        Route("/scene.toml", scene_file),
        Route("/report", report, methods=["POST"]),
    ]
    middleware = [Middleware(TrustedHostMiddleware, allowed_hosts=HOSTS), Middleware(TokenRequired, token=token)]
    return Starlette(routes=routes, middleware=middleware)
