"""Choosing libLLVM and the variant: a usable LLVM is found, an unusable one is a clear error."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import bench
from bench.base.backend import BackendError, find_libllvm, llvm_major, use_variant


def touch(path):
    path.write_bytes(b"\x7fELF")
    return path


def test_version_from_debian_file_names(tmp_path):
    assert llvm_major("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1") == 15
    assert llvm_major("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1") == 19
    assert llvm_major("/usr/lib/x86_64-linux-gnu/libLLVM-22.so") == 22
    assert llvm_major("/usr/lib/x86_64-linux-gnu/libLLVM-14.0.6.so.1") == 14
    target = touch(tmp_path / "libLLVM.so.19.1")
    (tmp_path / "libLLVM.so").symlink_to(target)
    assert llvm_major(tmp_path / "libLLVM.so") == 19  # unversioned name: follow the link


def test_picks_the_newest_usable_llvm(tmp_path):
    for name in ("libLLVM-14.so.1", "libLLVM-15.so.1", "libLLVM.so.19.1", "libLLVM-22.so.1"):
        touch(tmp_path / name)
    assert find_libllvm([str(tmp_path)]).name == "libLLVM-22.so.1"


def test_only_unusable_llvm_is_a_clear_error(tmp_path):
    touch(tmp_path / "libLLVM-15.so.1")
    touch(tmp_path / "libLLVM-16.so.1")
    with pytest.raises(BackendError) as info:
        find_libllvm([str(tmp_path)])
    message = str(info.value)
    assert "LLVM 15" in message and "LLVM 16" in message
    assert "apt-get install libllvm19" in message and "DRJIT_LIBLLVM_PATH" in message


def test_no_llvm_at_all(tmp_path):
    with pytest.raises(BackendError, match="found no libLLVM"):
        find_libllvm([str(tmp_path)])


def test_import_selects_the_variant_and_a_usable_library():
    assert bench.variant() == os.environ.get("BENCH_VARIANT", "llvm_ad_rgb")
    if bench.variant().startswith("llvm"):
        assert llvm_major(os.environ["DRJIT_LIBLLVM_PATH"]) >= 19


def test_unknown_variant_is_refused():
    with pytest.raises(BackendError, match="must be one of"):
        use_variant("scalar_spectral")


def test_import_fails_cleanly_on_a_missing_llvm_path(tmp_path):
    # A wrong DRJIT_LIBLLVM_PATH is an error message, not a crash inside Dr.Jit: importing bench keeps it for the
    # first use of the variant (bench.variant(), a run) to raise, and a command says it in one line, exit 2.
    env = {**os.environ, "DRJIT_LIBLLVM_PATH": str(tmp_path / "libLLVM-19.so")}
    proc = subprocess.run([sys.executable, "-c", "import bench; bench.variant()"], env=env, capture_output=True,
                          text=True)  # fmt: skip
    assert proc.returncode != 0
    assert "DRJIT_LIBLLVM_PATH" in proc.stderr and "no such file" in proc.stderr
    command = [sys.executable, "-m", "bench.cli", "point-sphere", "--out", str(tmp_path / "out")]
    proc = subprocess.run(command, env=env, capture_output=True, text=True, cwd=Path(__file__).parent.parent)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith("run-bench: DRJIT_LIBLLVM_PATH=") and "no such file" in proc.stderr
