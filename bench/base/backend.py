"""Choose the Dr.Jit / Mitsuba variant once, and a libLLVM that Dr.Jit can use.

Dr.Jit's LLVM backend loads libLLVM at run time.  Debian 12's default LLVM 15
(and 16) abort inside Dr.Jit with "Cannot select: fminimum", and LLVM 14 is
refused, so before ``import drjit`` this module points ``DRJIT_LIBLLVM_PATH``
at libLLVM 19 or newer.  A path the user set is honoured as it is.

The variant is ``llvm_ad_rgb`` unless ``BENCH_VARIANT`` asks for another
(``cuda_ad_rgb`` on an NVIDIA GPU); ``use_variant`` switches it before any
rendering.  Importing ``bench`` selects it (``select_from_environment``) and
never fails for it: a variant that cannot be selected there (a bogus name, no
GPU, no libLLVM) is kept and raised by ``check_variant`` and ``variant``, which
every command calls first (one line, exit 2) and every run of a scene too,
until ``use_variant`` selects one that works.
"""

from __future__ import annotations

import glob
import os
import re
import sysconfig
from pathlib import Path

from bench.base.messages import BadInput

MIN_LLVM_MAJOR = 19
DEFAULT_VARIANT = "llvm_ad_rgb"
VARIANTS = ("llvm_ad_rgb", "cuda_ad_rgb")

_LLVM_NAME = re.compile(r"^libLLVM(?:-(\d+)[.\d]*\.so(?:\.[.\d]+)?|\.so\.(\d+)(?:\.[.\d]+)?)$")


class BackendError(BadInput, ImportError):
    """No usable Dr.Jit backend; the message says what to install or set."""


def llvm_major(path: str | Path) -> int | None:
    """LLVM major version encoded in a libLLVM file name (following symlinks), or None."""
    for name in (Path(path).name, Path(os.path.realpath(path)).name):
        m = _LLVM_NAME.match(name)
        if m:
            return int(m.group(1) or m.group(2))
    return None


def default_search_dirs() -> list[str]:
    multiarch = sysconfig.get_config_var("MULTIARCH") or ""
    dirs = [f"/usr/lib/{multiarch}"] if multiarch else []
    dirs += sorted(glob.glob("/usr/lib/llvm-*/lib"), reverse=True)
    dirs += ["/usr/lib64", "/usr/lib", "/usr/local/lib"]
    return dirs


def find_libllvm(search_dirs: list[str] | None = None) -> Path:
    """The newest libLLVM with major version >= 19 in ``search_dirs``.

    Raises ``BackendError`` naming what was found and what to install.
    """
    found: dict[Path, int] = {}
    for d in search_dirs if search_dirs is not None else default_search_dirs():
        for candidate in glob.glob(os.path.join(d, "libLLVM*.so*")):
            major = llvm_major(candidate)
            if major is not None and os.path.isfile(candidate):
                found[Path(candidate)] = major
    usable = {p: v for p, v in found.items() if v >= MIN_LLVM_MAJOR}
    if usable:
        return max(usable, key=lambda p: (usable[p], -len(p.name)))
    if found:
        seen = ", ".join(f"{p} (LLVM {v})" for p, v in sorted(found.items()))
        detail = f"found only {seen}, which Dr.Jit cannot use (LLVM 15 and 16 abort with 'Cannot select: fminimum')"
    else:
        detail = "found no libLLVM at all"
    raise BackendError(
        f"Dr.Jit's LLVM backend needs libLLVM {MIN_LLVM_MAJOR} or newer; {detail}. "
        "Install it with 'apt-get install libllvm19' (or libllvm22), or set DRJIT_LIBLLVM_PATH to such a library."
    )


def configure_libllvm() -> Path:
    """Set ``DRJIT_LIBLLVM_PATH`` (unless already set) before Dr.Jit is imported."""
    given = os.environ.get("DRJIT_LIBLLVM_PATH")
    if given:
        if not os.path.isfile(given):
            raise BackendError(f"DRJIT_LIBLLVM_PATH={given}: no such file; point it at libLLVM 19 or newer")
        return Path(given)
    path = find_libllvm()
    os.environ["DRJIT_LIBLLVM_PATH"] = str(path)
    return path


_pending: list[BackendError] = []  # why the variant of the environment could not be selected, if it could not


def select_from_environment() -> None:
    """Select ``$BENCH_VARIANT`` (default ``llvm_ad_rgb``), as importing ``bench`` does; what fails is kept, named
    after the variable where the variable chose the variant, for ``check_variant`` to raise."""
    name = os.environ.get("BENCH_VARIANT")
    try:
        use_variant(name if name is not None else DEFAULT_VARIANT)
    except BackendError as err:
        _pending[:] = [BackendError(f"BENCH_VARIANT: {err}") if name is not None else err]


def check_variant() -> None:
    """Raise the ``BackendError`` that kept the environment's variant from being selected, if one did (and no
    ``use_variant`` has selected another since)."""
    if _pending:
        raise _pending[0]


def use_variant(name: str) -> str:
    """Select the Mitsuba variant ``name`` (one of ``VARIANTS``) and return it."""
    if name not in VARIANTS:
        raise BackendError(f"variant {name!r}: must be one of {', '.join(VARIANTS)}")
    if name.startswith("llvm"):
        configure_libllvm()
    else:
        try:
            configure_libllvm()  # Mitsuba still JIT-compiles some host code; not fatal on a GPU box
        except BackendError:
            pass
    import drjit as dr
    import mitsuba as mi

    backend = dr.JitBackend.LLVM if name.startswith("llvm") else dr.JitBackend.CUDA
    if not dr.has_backend(backend):
        what = "a working libLLVM" if name.startswith("llvm") else "an NVIDIA GPU with a CUDA driver"
        raise BackendError(f"variant {name}: Dr.Jit's {backend.name} backend is unavailable here (needs {what})")
    if mi.variant() != name:
        mi.set_variant(name)
    _pending.clear()
    return name


def variant() -> str:
    """The active variant (``check_variant``'s error where none could be selected)."""
    check_variant()
    import mitsuba as mi

    return mi.variant()
