"""``run-bench lab [SCENE]``: change a light or a material in the browser and watch GL and physical light answer.

The lab serves one scene on http://127.0.0.1:PORT/?token=... (the first line
it prints; it opens a browser unless ``--no-browser``): GL's image beside the
path tracer's, in the report's viewer (exposure, A/B, wipe, pixel values),
the signed error map, the live figures (the as-configured and calibrated
total bias, the ladder's largest rungs, the error budget, the physical
samples so far), and a control per scene number keyed by the scene key.  A
change re-renders GL at once through the kernel and restarts the path tracer,
which accumulates in a process of its own until the default run's target
(``bench.tools.lab.accumulate``).  "save scene" downloads the edited scene; "report"
writes a normal run's report of it to ``--out``.  It binds 127.0.0.1 only,
every request needs the token, and Ctrl-C stops it (exit 130).

``edits`` the scene as the page changes it, ``accumulate`` the physical side,
``server`` the web app.
"""

from __future__ import annotations

import argparse
import secrets
import socket
import sys
import threading
import webbrowser
from pathlib import Path

from bench.base.messages import BadInput
from bench.run import command

PROG = "run-bench lab"
DEFAULT_OUT = Path("reports/lab")


class LabError(BadInput):
    """The lab cannot start as asked (its port is taken); the message names the option."""


def build_parser() -> argparse.ArgumentParser:
    p = command.OneLineParser(prog=PROG, description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    p.add_argument("scene", nargs="?", help="a scene file, or a scene's name in ./scenes (default: the first there)")
    p.add_argument("--port", type=command.bounded(0, 65535), default=0, help="the port (default 0: a free one)")
    p.add_argument("--no-browser", action="store_true", help="print the address only; open no browser")
    p.add_argument("--resolution", type=command.resolution, metavar="WxH", help="override the scene's resolution")
    p.add_argument("--seed", type=command.seed, default=0, help="the path tracer's seed, 0 <= seed < 2^31 (default 0)")
    command.add_output(p, DEFAULT_OUT, f'where "report" writes (default: {DEFAULT_OUT})', quiet=False)
    command.add_variant(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    return command.run(PROG, lambda: _serve(args), variant=args.variant, interrupted="the lab stopped")


def _listening(port: int) -> socket.socket:
    """A socket listening on 127.0.0.1:``port`` (0: a free port), or LabError naming --port."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.bind(("127.0.0.1", port))
        sock.listen(64)
    except OSError as err:
        sock.close()
        raise LabError(f"--port: cannot listen on 127.0.0.1:{port}: {err.strerror or err}") from None
    return sock


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from bench.tools.lab.server import Lab, app

    path = command.resolve_scenes([args.scene] if args.scene else [])[0]
    sock = _listening(args.port)
    lab = Lab(path, resolution=args.resolution, seed=args.seed, out=args.out)
    token = secrets.token_urlsafe(24)
    try:
        url = f"http://127.0.0.1:{sock.getsockname()[1]}/?token={token}"
        print(url, flush=True)
        if not args.no_browser:
            threading.Timer(0.3, webbrowser.open, (url,)).start()
        config = uvicorn.Config(app(lab, token), log_level="warning", access_log=False, timeout_graceful_shutdown=2)
        uvicorn.Server(config).run(sockets=[sock])
    finally:
        lab.close()
        sock.close()
    return command.EXIT_OK
