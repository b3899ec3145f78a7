"""The ``--out`` folder: run-bench replaces only what it wrote there, one run at a time, each output in one step.

Ownership.  Every folder run-bench writes under --out holds a marker,
``.run-bench``, listing the files it wrote there; the top-level files it
writes (``index.html``, ``results.json``, ``perf.json``, ``perf.svg``, ``sweep.json``) are
listed in ``run-bench.json`` in --out.  ``check_replaceable`` refuses
(``OutputError``, naming it) anything in the way of an output that is not
one of these: a folder without the marker or holding anything the marker
does not list, a file the manifest does not list, a symbolic link (never
followed, never replaced), or an --out that is not a folder.  Callers check
before rendering; ``Staging.commit`` checks again, since a run is long.

Exclusion.  ``lock_outputs`` holds an advisory lock (``flock``) on
``--out/.run-bench.lock`` for a whole run; another process gets
``OutputsBusy`` naming the holder's pid, or waits.  The lock file is removed
on release (a waiter that then holds a removed file tries again), and so is
an --out the run created but never wrote into.  The lock is reentrant within
a process, so ``write_outputs`` takes it when its caller has not.

Atomicity.  A run writes into a staging folder ``--out/.run-bench.tmp.<pid>.<n>``;
``commit`` moves each output into place in one rename, in the order given,
with interrupts held back until all are in.  Folders are swapped with
``renameat2(RENAME_EXCHANGE)`` where Linux offers it, so the old one is
never missing; elsewhere two renames.  The replaced outputs end up in the
staging folder, which is then removed.  Staging folders of a killed run
(SIGKILL, power loss) are removed by the next run that takes the lock.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import functools
import itertools
import json
import os
import shutil
import stat
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from bench.base.files import uninterrupted, write_text
from bench.base.messages import BadInput

MARKER = ".run-bench"  # in each folder run-bench wrote: the files it wrote there
MANIFEST = "run-bench.json"  # in --out: the top-level files run-bench wrote
LOCK = ".run-bench.lock"
STAGING_PREFIX = ".run-bench.tmp."
TOP_LEVEL_FILES = (
    "index.html",
    "results.json",
    "perf.json",
    "perf.svg",
    "sweep.json",
    "fit.json",
    "fitted.toml",
    "gl-calls.c",
    "laws.json",
)
MARKER_FORMAT, MANIFEST_FORMAT = "run-bench-folder/1", "run-bench-outputs/1"
_REMOVE_HINT = "remove it or choose another --out"


class OutputError(BadInput, OSError):
    """An output cannot be written without replacing something run-bench did not write (the message names it)."""


class OutputsBusy(OutputError):
    """Another process holds the lock on the output folder."""

    def __init__(self, out: Path, pid: int | None) -> None:
        who = f"another run-bench (pid {pid})" if pid else "another run-bench"
        super().__init__(f"{out}: in use by {who}; wait for it to finish, or use --wait")
        self.pid = pid


def reserved_name(name: str) -> bool:
    """Whether a scene folder may not take ``name``: run-bench's own files and names, '.' and '..'."""
    low = name.lower()  # case-insensitive file systems (macOS, Windows) see Index.HTML as index.html
    return low in {*TOP_LEVEL_FILES, MANIFEST, ".", ".."} or low.startswith(MARKER)


# ---------------------------------------------------------------------------
# Ownership


def check_out_folder(out: Path) -> None:
    """Raise ``OutputError`` unless ``out`` is a folder or can be made one."""
    out = Path(out)
    if out.is_dir():
        return
    if os.path.lexists(out):
        kind = "a symbolic link to nothing" if out.is_symlink() and not out.exists() else "not a folder"
        raise OutputError(f"{out}: exists and is {kind}; choose another --out")
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{out}: cannot be made a folder ({parent} is a file); choose another --out")


def read_manifest(out: Path) -> set[str]:
    """The top-level files ``run-bench.json`` in ``out`` says run-bench wrote (empty when there is none)."""
    path = Path(out) / MANIFEST
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return set()
    problem = f"{path}: exists and is not run-bench's list of its outputs; {_REMOVE_HINT}"
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(problem)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, RecursionError):  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise OutputError(problem) from None
    files = data.get("files") if isinstance(data, dict) and data.get("format") == MANIFEST_FORMAT else None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise OutputError(problem)
    return set(files)


def _marker_files(folder: Path) -> set[str] | None:
    """The files a folder's marker lists, or None when it has no valid marker."""
    marker = folder / MARKER
    try:
        if not stat.S_ISREG(os.lstat(marker).st_mode):
            return None
        data = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    files = data.get("files") if isinstance(data, dict) and data.get("format") == MARKER_FORMAT else None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return set(files)


def _walk(folder: Path) -> Iterator[tuple[Path, os.stat_result]]:
    """Every entry under ``folder`` with its ``lstat``, without following symbolic links."""
    with os.scandir(folder) as entries:
        for entry in sorted(entries, key=lambda e: e.name):
            path, st = Path(entry.path), entry.stat(follow_symlinks=False)
            yield path, st
            if stat.S_ISDIR(st.st_mode):
                yield from _walk(path)


def _link_error(path: Path) -> OutputError:
    return OutputError(f"{path}: is a symbolic link; run-bench never replaces links; {_REMOVE_HINT}")


def _check_folder(folder: Path) -> None:
    files = _marker_files(folder)
    if files is None:
        raise OutputError(f"{folder}: exists and was not written by run-bench; {_REMOVE_HINT}")
    parents = {p for f in files for p in Path(f).parents if p != Path(".")}
    for path, st in _walk(folder):
        rel = path.relative_to(folder)
        if stat.S_ISLNK(st.st_mode):
            raise _link_error(path)
        if rel.as_posix() == MARKER or (rel.as_posix() in files and stat.S_ISREG(st.st_mode)):
            continue
        if stat.S_ISDIR(st.st_mode) and rel in parents:
            continue
        raise OutputError(f"{path}: was not written by run-bench (it would be replaced with {folder}); {_REMOVE_HINT}")


def own_folders(out: Path) -> list[Path]:
    """The folders directly in ``out`` that run-bench wrote and that hold only what their marker lists."""
    found = []
    if not out.is_dir():
        return found
    for path in sorted(out.iterdir()):
        if path.is_dir() and not path.is_symlink() and not path.name.startswith(STAGING_PREFIX):
            try:
                _check_folder(path)
            except OutputError:
                continue
            found.append(path)
    return found


def check_replaceable(out: Path, names: Iterable[str]) -> None:
    """Raise ``OutputError`` naming the first thing in the way of outputs ``out/<name>`` that run-bench did not write.

    A name may be absent, a folder with a valid marker that holds only what
    the marker lists, or (for ``TOP_LEVEL_FILES``) a file the manifest lists.
    """
    out = Path(out)
    check_out_folder(out)
    if not out.exists():
        return
    listed = read_manifest(out)
    for name in names:
        path = out / name
        try:
            st = os.lstat(path)
        except FileNotFoundError:
            continue
        if stat.S_ISLNK(st.st_mode):
            raise _link_error(path)
        if stat.S_ISDIR(st.st_mode) and name not in TOP_LEVEL_FILES:
            _check_folder(path)
        elif not (stat.S_ISREG(st.st_mode) and name in TOP_LEVEL_FILES and name in listed):
            raise OutputError(f"{path}: exists and was not written by run-bench; {_REMOVE_HINT}")


def write_marker(folder: Path) -> None:
    """Mark ``folder`` as run-bench's: its marker lists every file in it (written last, so it lists them all)."""
    files = sorted(
        p.relative_to(folder).as_posix() for p, st in _walk(folder) if stat.S_ISREG(st.st_mode) and p.name != MARKER
    )
    note = "written by run-bench, which replaces this folder only while it holds nothing but these files"
    write_text(folder / MARKER, json.dumps({"format": MARKER_FORMAT, "note": note, "files": files}, indent=1) + "\n")


def _write_manifest(path: Path, files: set[str]) -> None:
    note = "the top-level files run-bench wrote in this folder; it replaces no others"
    write_text(path, json.dumps({"format": MANIFEST_FORMAT, "note": note, "files": sorted(files)}, indent=1) + "\n")


# ---------------------------------------------------------------------------
# Exclusion

_held: dict[str, int] = {}  # real path of an --out this process has locked -> nesting depth


def _same_file(fd: int, path: Path) -> bool:
    try:
        st = os.stat(path, follow_symlinks=False)
    except FileNotFoundError:
        return False
    here = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (here.st_dev, here.st_ino)


def _holder(fd: int) -> int | None:
    text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    return int(text) if text.isdigit() else None


class _Lock:
    """The flock on ``out/.run-bench.lock``; fields are set inside ``uninterrupted`` so release always sees them."""

    def __init__(self, out: Path) -> None:
        self.out, self.path = out, out / LOCK
        self.fd: int | None = None
        self.created: list[Path] = []  # folders made for --out, outermost first

    def _make_folders(self) -> None:
        missing = [p for p in [self.out, *self.out.absolute().parents] if not p.exists()]
        for p in reversed(missing):
            with uninterrupted():
                try:
                    os.mkdir(p)
                except FileExistsError:  # made by someone else meanwhile: theirs
                    continue
                self.created.append(p)

    def acquire(self, wait: bool, on_wait: Callable[[int | None], None] | None) -> None:
        while True:
            self._make_folders()
            with uninterrupted():
                try:
                    fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
                except FileNotFoundError:  # the last holder removed the --out it had made: make it again
                    continue
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    busy = False
                except BlockingIOError:
                    busy = True
                self.fd = fd  # from here on release() closes it
            if busy:
                pid = _holder(fd)
                if not wait:
                    raise OutputsBusy(self.out, pid)
                if on_wait is not None:
                    on_wait(pid)
                    on_wait = None
                fcntl.flock(fd, fcntl.LOCK_EX)  # SIGINT/SIGTERM still interrupt the wait
            if _same_file(fd, self.path):
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
                return
            with uninterrupted():  # the holder removed the file as it let go: lock the one there now
                self.fd = None
                os.close(fd)

    def release(self) -> None:
        with uninterrupted():
            holder = False
            if self.fd is not None:
                try:  # a no-op where this fd holds the lock; only the holder may remove the file
                    fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    holder = _same_file(self.fd, self.path)
                except BlockingIOError:
                    pass
            if holder:
                os.unlink(self.path)
            for folder in reversed(self.created):  # an --out this run made and left empty goes again
                try:
                    os.rmdir(folder)
                except OSError:
                    break
            if self.fd is not None:  # last: a waiter wakes to find the file gone and makes its own
                os.close(self.fd)
                self.fd = None


@contextmanager
def lock_outputs(
    out: Path, *, wait: bool = False, on_wait: Callable[[int | None], None] | None = None
) -> Iterator[None]:
    """Hold the lock on output folder ``out`` (made if missing) for the block; reentrant within a process.

    Raises ``OutputsBusy`` when another process holds it, unless ``wait``
    (then ``on_wait(pid)`` is called once before waiting).  Staging folders
    left by a killed run are removed once the lock is held.
    """
    out = Path(out)
    check_out_folder(out)
    key = os.path.realpath(out)
    if key in _held:
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    lock = _Lock(out)
    try:
        lock.acquire(wait, on_wait)
        _held[key] = 1
        for stale in out.glob(STAGING_PREFIX + "*"):
            if stale.is_dir() and not stale.is_symlink():
                shutil.rmtree(stale, ignore_errors=True)
        yield
    finally:
        _held.pop(key, None)
        lock.release()


# ---------------------------------------------------------------------------
# Atomicity

_counter = itertools.count()
_AT_FDCWD, _RENAME_NOREPLACE, _RENAME_EXCHANGE = -100, 1, 2


@functools.cache
def _renameat2() -> Callable[..., int] | None:
    fn = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    if fn is not None:
        fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
        fn.restype = ctypes.c_int
    return fn


def _rename(src: Path, dst: Path, flags: int) -> bool:
    """``renameat2(src, dst, flags)``; False where the system or file system does not offer it."""
    fn = _renameat2()
    if fn is None:
        return False
    if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(dst))


def _swap_in(src: Path, dst: Path, spare: Path) -> None:
    """Move ``src`` to ``dst`` in one step; what ``dst`` held ends up at ``src`` or ``spare``."""
    if not os.path.lexists(dst):
        if not _rename(src, dst, _RENAME_NOREPLACE):
            os.rename(src, dst)
    elif src.is_dir():
        if not _rename(src, dst, _RENAME_EXCHANGE):
            os.rename(dst, spare)
            os.rename(src, dst)
    else:
        os.replace(src, dst)


class Staging:
    """A folder in ``out`` that a run writes into; ``commit`` moves its outputs into place."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.path: Path | None = None

    def create(self) -> Path:
        while True:
            candidate = self.out / f"{STAGING_PREFIX}{os.getpid()}.{next(_counter)}"
            with uninterrupted():  # noted before it exists, so remove() finds it whenever an interrupt lands
                self.path = candidate
                try:
                    os.mkdir(candidate, 0o700)
                    return candidate
                except FileExistsError:
                    self.path = None

    def commit(self, names: Sequence[str]) -> None:
        """Move ``path/<name>`` to ``out/<name>`` for each name, in order, after checking again what they replace.

        Folders are marked first; top-level files are added to the manifest
        before they land, so a run killed half-way leaves none unlisted.
        """
        assert self.path is not None
        for name in names:
            if (self.path / name).is_dir():
                write_marker(self.path / name)
        with uninterrupted():
            check_replaceable(self.out, names)
            listed = read_manifest(self.out)
            files = {n for n in names if (self.path / n).is_file()}
            if not files <= listed:
                _write_manifest(self.path / MANIFEST, listed | files)
                os.replace(self.path / MANIFEST, self.out / MANIFEST)
            spare = self.path / f"{MARKER}.replaced"
            spare.mkdir()
            for name in names:
                _swap_in(self.path / name, self.out / name, spare / name)

    def remove(self) -> None:
        with uninterrupted():
            if self.path is not None:
                shutil.rmtree(self.path, ignore_errors=True)
                self.path = None


@contextmanager
def staging(out: Path) -> Iterator[Staging]:
    """A staging folder in ``out`` for the block, removed after it (with whatever it still holds)."""
    stage = Staging(out)
    try:
        stage.create()
        yield stage
    finally:
        stage.remove()
