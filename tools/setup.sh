#!/usr/bin/env bash
# Set-up for the testbench on Debian 12: system packages, then .venv with the project.
# Safe to re-run: each step is skipped when already done.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${VENV:-.venv}
# System packages: a libLLVM Dr.Jit 1.5 can use (Debian 12's default LLVM 15 and 16 abort
# with "Cannot select: fminimum"), Mesa's OSMesa for the OpenGL oracle, and Python with venv.
need=()
have_pkg() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
if ! have_pkg libllvm19 && ! have_pkg libllvm22; then need+=(libllvm19); fi
have_pkg libosmesa6 || need+=(libosmesa6)
# Headless Chromium and its WebDriver for the report's browser test (tests/test_report.py), and the
# font the report's pages name.
for pkg in chromium chromium-driver fonts-dejavu-core; do have_pkg "$pkg" || need+=("$pkg"); done
if ! command -v python3 >/dev/null || ! python3 -c 'import sys, venv, ensurepip; assert sys.version_info >= (3, 11)' 2>/dev/null; then
  need+=(python3 python3-venv)
fi
# node and npm for the three.js oracle (tests/engines/threejs_oracle.py); Debian's npm pulls in nodejs.
command -v npm >/dev/null || need+=(npm)
if ((${#need[@]})); then
  if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
    echo "setup: installing system packages: ${need[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq "${need[@]}" >/dev/null
  else
    echo "setup: missing system packages: ${need[*]}" >&2
    echo "setup: install them with: sudo apt-get install ${need[*]}" >&2
    exit 1
  fi
fi

# The virtual environment, with pinned versions (constraints.txt pins every dependency).
stamp="$VENV/.installed"
if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV"
  python3 -m venv "$VENV"
fi
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ constraints.txt -nt "$stamp" ]; then
  echo "setup: installing the project into $VENV"
  "$VENV/bin/python" -m pip install -q --upgrade pip
  "$VENV/bin/python" -m pip install -q -c constraints.txt -e ".[test,ray,docs]"  # ray: run-bench sweep --ray; docs: make docs
  touch "$stamp"
fi

# three.js r188 for the three.js oracle (tests/engines/threejs_oracle.py); package-lock.json pins three 0.188.0.
if ! grep -qs '"version": "0.188.0"' tests/engines/threejs/node_modules/three/package.json; then
  echo "setup: installing three.js 0.188.0 into tests/engines/threejs/node_modules"
  npm ci --prefix tests/engines/threejs --no-audit --no-fund --loglevel=error
fi

# The Khronos glTF Validator for run-bench export's files (tests/engines/test_gltf_export.py); package-lock.json
# pins gltf-validator 2.0.0-dev.3.10.
if ! grep -qs '"version": "2.0.0-dev.3.10"' tests/engines/gltf-validator/node_modules/gltf-validator/package.json; then
  echo "setup: installing gltf-validator 2.0.0-dev.3.10 into tests/engines/gltf-validator/node_modules"
  npm ci --prefix tests/engines/gltf-validator --no-audit --no-fund --loglevel=error
fi
