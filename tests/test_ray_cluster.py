"""run-bench sweep --ray on a two-node Ray cluster on this machine, started as docs/sweep.md's recipe says.

Ray 2.60 authenticates with a token by default: the head, the worker node and the driver (run-bench) share it
through ``RAY_AUTH_MODE=token`` and ``RAY_AUTH_TOKEN_PATH``.  Every node is started with
``--node-ip-address 127.0.0.1`` and the driver connects to ``127.0.0.1:PORT``, so the cluster stays on this
machine.  The 2 x 2 grid of tests/test_sweep.py must give the figures of the process pool.
"""

from __future__ import annotations

import json
import os
import secrets
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_sweep import BASE, GRID, figures

from bench.cli import main

RAY = Path(sys.executable).parent / "ray"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ray_cli(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(RAY), *args], env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, f"ray {' '.join(args)} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    return proc


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """(address, environment) of a head node and one worker node of one CPU each, stopped afterwards."""
    folder = tmp_path_factory.mktemp("ray-cluster")
    token = folder / "token"
    token.write_text(secrets.token_hex(32))
    env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token)}
    port = free_port()
    address = f"127.0.0.1:{port}"
    try:
        ray_cli("start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port), "--num-cpus", "1",
                "--include-dashboard", "false", "--disable-usage-stats", env=env)  # fmt: skip
        ray_cli("start", "--address", address, "--node-ip-address", "127.0.0.1", "--num-cpus", "1", env=env)
        deadline = time.monotonic() + 60
        while True:  # the worker node registers with the head asynchronously
            status = ray_cli("status", "--address", address, env=env).stdout
            active = status.split("Active:")[1].split("Pending:")[0] if "Active:" in status else ""
            if active.count("node_") >= 2:
                break
            assert time.monotonic() < deadline, f"the worker node never joined:\n{status}"
            time.sleep(1)
        yield address, env
    finally:
        subprocess.run([str(RAY), "stop", "--force"], env=env, capture_output=True, timeout=120)


def run_bench(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    """run-bench in a process of its own, as a user runs it: Ray's token settings are read once per process, so a
    driver in the test's own process would carry them into the local Ray instances of later tests."""
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip


def test_a_token_authenticated_two_node_cluster_runs_the_grid_as_the_pool(cluster, tmp_path):
    address, env = cluster
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "grid.toml").write_text(GRID)
    assert main(["sweep", str(tmp_path / "grid.toml"), "--workers", "2", "--out", str(tmp_path / "pool"),
                 "--quiet"]) == 0  # fmt: skip
    # the driver needs the cluster's token too (env holds RAY_AUTH_MODE and RAY_AUTH_TOKEN_PATH)
    proc = run_bench("sweep", str(tmp_path / "grid.toml"), "--ray", address, "--out", str(tmp_path / "ray"),
                     "--quiet", env=env)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    pool = json.loads((tmp_path / "pool" / "sweep.json").read_text())
    doc = json.loads((tmp_path / "ray" / "sweep.json").read_text())
    assert doc["execution"]["mode"] == "ray" and doc["execution"]["ray_address"] == address
    assert [p["status"] for p in doc["points"]] == ["done"] * 4
    assert figures(doc) == figures(pool)


def test_a_driver_without_the_token_is_refused_in_one_line(cluster, tmp_path):
    address, env = cluster
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "grid.toml").write_text(GRID)
    env = {k: v for k, v in env.items() if k != "RAY_AUTH_TOKEN_PATH"}
    env["HOME"] = str(tmp_path)  # and no ~/.ray/auth_token to fall back on
    proc = run_bench("sweep", str(tmp_path / "grid.toml"), "--ray", address, "--out", str(tmp_path / "ray"),
                     "--quiet", env=env)  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith(f"run-bench sweep: --ray: {address}: cannot start or reach"), line
    assert ("cannot start or reach Ray (the cluster authenticates with a token, Ray's default: run run-bench with "
            "RAY_AUTH_MODE=token and the head's token in RAY_AUTH_TOKEN_PATH or RAY_AUTH_TOKEN; docs/sweep.md): "
            "AuthenticationError: ") in line, line  # fmt: skip
    assert not (tmp_path / "ray").exists()
