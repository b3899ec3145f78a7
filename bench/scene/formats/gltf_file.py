"""A glTF 2.0 file as data: its JSON (from a ``.gltf`` or a GLB's JSON chunk), its buffers and its accessors.

A file from outside is hostile, so everything is checked before it is used
(Khronos, glTF 2.0 specification, sections 3.6 Binary data storage, 3.7
Geometry (accessors), 4.4 GLB file format):

* the container: JSON that is UTF-8 text of one object (no NaN or Infinity
  literals), ``asset.version`` 2.x; a GLB's 12-byte header (magic ``glTF``,
  version 2, its length the file's), its first chunk JSON, an optional
  second chunk BIN (a chunk of another type after them is ignored, as the
  specification says);
* URIs (of buffers and images): a ``data:`` URI in base64, or a relative
  path that stays inside the model's folder: no scheme (``http:``,
  ``file:``, a drive letter), no absolute path, no ``..`` segment, no link
  that leads out.  A URI is refused before anything is opened, and a message
  quotes only the URI, never what another file holds;
* extensionsRequired: only those the reader honours or whose absence changes
  nothing it reproduces (``SUPPORTED_REQUIRED``); Draco and meshopt
  compression are refused by name;
* accessors: every count times stride is checked against its bufferView,
  every bufferView against its buffer and every buffer against the bytes it
  really has, before the first byte is read into an array; an accessor with
  no bufferView (zeros) may hold no more bytes than the model's files.

Components: float, and the integers signed or unsigned, 8, 16 or 32 bits,
normalized (``c / 127``, ``c / 255``, ..., signed clamped at -1, section
3.11) or not (KHR_mesh_quantization), with ``byteStride``; sparse accessors
are read (their indices strictly increasing, below the count).  Bad input
raises ``GltfError``: one line naming the file and the key
(``accessors[3].count``).
"""

from __future__ import annotations

import base64
import binascii
import json
import math
import re
import struct
from functools import lru_cache
from pathlib import Path, PureWindowsPath
from typing import Any
from urllib.parse import unquote

import numpy as np

from bench.base.files import read_limited
from bench.base.limits import MAX_MESH_FILE_BYTES
from bench.base.messages import shown, shown_path
from bench.scene.model import ModelError

MAX_FILE_BYTES = MAX_MESH_FILE_BYTES  # the .gltf or .glb, and each buffer file
GLB_MAGIC, GLB_VERSION = b"glTF", 2
CHUNK_JSON, CHUNK_BIN = 0x4E4F534A, 0x004E4942
# (numpy type, bytes, the divisor of a normalized integer: 2^(bits - 1) - 1 signed, 2^bits - 1 unsigned)
COMPONENTS = {5120: ("i1", 1, 127.0), 5121: ("u1", 1, 255.0), 5122: ("<i2", 2, 32767.0),
              5123: ("<u2", 2, 65535.0), 5125: ("<u4", 4, 4294967295.0), 5126: ("<f4", 4, None)}  # fmt: skip
INDEX_COMPONENTS = (5121, 5123, 5125)  # unsigned byte, short, int
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
# Required extensions the reader honours (lights, materials, quantized attributes) or that change only what it does
# not reproduce anyway (textures, read and named as not reproduced); any other is refused by name.
SUPPORTED_REQUIRED = ("KHR_lights_punctual", "KHR_materials_emissive_strength", "KHR_materials_specular",
                      "KHR_materials_ior", "KHR_mesh_quantization", "KHR_texture_transform", "KHR_texture_basisu",
                      "EXT_texture_webp", "EXT_texture_avif")  # fmt: skip
_KNOWN_UNSUPPORTED = {"KHR_draco_mesh_compression": "Draco-compressed meshes",
                      "EXT_meshopt_compression": "meshopt-compressed buffers",
                      "KHR_meshopt_compression": "meshopt-compressed buffers",
                      "EXT_mesh_gpu_instancing": "GPU instancing"}  # fmt: skip
_SCHEME = re.compile(r"([A-Za-z][A-Za-z0-9+.\-]*):")
_VERSION = re.compile(r"(\d+)\.(\d+)")


class GltfError(ModelError):
    """A bad glTF file; the message names the file and the key."""


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


class GltfFile:
    """A glTF file's JSON (``data``) and GLB binary chunk, with typed reads that name the key on failure.

    ``external_files()``: the files its buffers and images refer to (checked,
    not opened).  ``accessor()``: an accessor's elements as float64 (or
    int64 indices), its buffers read on first use.
    """

    def __init__(self, path: Path, data: dict, binary: bytes | None, size: int) -> None:
        self.path, self.data, self.binary, self.size = path, data, binary, size
        self.shown = shown_path(path)
        self._buffers: dict[int, bytes] = {}

    # -- typed reads of the JSON -----------------------------------------------------------------------------------

    def fail(self, where: str, message: str) -> GltfError:
        return GltfError(f"{self.shown}: {where}: {message}" if where else f"{self.shown}: {message}")

    @staticmethod
    def key(where: str, key: str) -> str:
        """The key ``key`` of the object at ``where`` as messages name it (``meshes[0].mode``; top level: ``scene``)."""
        return f"{where}.{key}" if where else key

    def array(self, name: str) -> list[dict]:
        """The top-level array ``name`` (``[]`` if absent), every entry an object."""
        value = self.data.get(name, [])
        if not isinstance(value, list):
            raise self.fail(name, f"expected an array, got {shown(value)}")
        for i, entry in enumerate(value):
            if not isinstance(entry, dict):
                raise self.fail(f"{name}[{i}]", f"expected an object, got {shown(entry)}")
        return value

    def table(self, obj: dict, key: str, where: str) -> dict:
        value = obj.get(key, {})
        if not isinstance(value, dict):
            raise self.fail(self.key(where, key), f"expected an object, got {shown(value)}")
        return value

    def index(self, obj: dict, key: str, where: str, target: str) -> int:
        """``obj[key]``: an index into the top-level array ``target``."""
        return self.reference(obj.get(key), self.key(where, key), target)

    def reference(self, value: Any, where: str, target: str) -> int:
        """``value``: an index into the top-level array ``target``, or GltfError naming ``where``."""
        count = len(self.array(target))
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < count:
            raise self.fail(where, f"expected an index into {target} (0 to {count - 1}), got {shown(value)}")
        return value

    def integer(self, obj: dict, key: str, where: str, default: int | None = None, low: int = 0) -> int:
        value = obj.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise self.fail(self.key(where, key), f"expected an integer >= {low}, got {shown(value)}")
        return value

    def number(self, obj: dict, key: str, where: str, default: float | None = None, low: float = -math.inf,
               high: float = math.inf) -> float:  # fmt: skip
        """``obj[key]`` (``default`` if absent): a finite number in [low, high]."""
        return self.element(obj.get(key, default), self.key(where, key), low, high)

    def numbers(self, obj: dict, key: str, where: str, n: int, default: tuple[float, ...], low: float = -math.inf,
                high: float = math.inf) -> tuple[float, ...]:  # fmt: skip
        """``obj[key]`` (``default`` if absent): ``n`` finite numbers in [low, high]."""
        value = obj.get(key, list(default))
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(self.key(where, key), f"expected {n} numbers, got {shown(value)}")
        return tuple(self.element(v, f"{self.key(where, key)}[{i}]", low, high) for i, v in enumerate(value))

    def element(self, value: Any, where: str, low: float = -math.inf, high: float = math.inf) -> float:
        """``value``: a finite number in [low, high], or GltfError naming ``where``."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, got {shown(value)}")
        value = float(value) if abs(value) < 1e308 else math.inf
        if not (math.isfinite(value) and low <= value <= high):
            raise self.fail(where, f"expected a finite number in [{low:g}, {high:g}], got {shown(value)}")
        return value

    def item(self, name: str, index: int) -> dict:
        return self.array(name)[index]

    # -- URIs and buffers ------------------------------------------------------------------------------------------

    def uri_file(self, uri: Any, where: str) -> Path | None:
        """The file a URI names inside the model's folder, or None for a ``data:`` URI; refused otherwise."""
        if not isinstance(uri, str) or not uri:
            raise self.fail(where, f"expected a URI, got {shown(uri)}")
        if uri.startswith("data:"):
            return None
        scheme = _SCHEME.match(uri)
        if scheme:
            raise self.fail(where, f"{shown(uri)}: the scheme {shown(scheme.group(1))} is not read; a model's files "
                                   "are data: URIs or files in its folder")  # fmt: skip
        if "?" in uri or "#" in uri:
            raise self.fail(where, f"{shown(uri)}: a query or fragment is not read; a model's files are plain names")
        relative = unquote(uri)
        if "\0" in relative or not relative.strip():
            raise self.fail(where, f"{shown(uri)} is not a file name")
        if relative.startswith(("/", "\\")) or PureWindowsPath(relative).is_absolute():
            raise self.fail(where, f"{shown(uri)} is an absolute path; a model's files are in its folder")
        if ".." in re.split(r"[/\\]", relative):
            raise self.fail(where, f"{shown(uri)} leaves the model's folder ('..'); a model's files are in its folder")
        folder = self.path.parent.resolve()
        target = (folder / relative).resolve()
        if not target.is_relative_to(folder):
            raise self.fail(where, f"{shown(uri)} leads out of the model's folder (a link); a model's files are in it")
        return target

    def external_files(self) -> list[Path]:
        """The files the buffers and images refer to (each URI checked, none opened), in the file's order."""
        found = []
        for name in ("buffers", "images"):
            for i, entry in enumerate(self.array(name)):
                if "uri" in entry:
                    target = self.uri_file(entry["uri"], f"{name}[{i}].uri")
                    if target is not None and target not in found:
                        found.append(target)
        return found

    def check_uris(self) -> None:
        """Every buffer's and image's URI, checked before any is opened."""
        self.external_files()

    def buffer(self, index: int) -> bytes:
        """Buffer ``index``'s ``byteLength`` bytes: its file, its data: URI or the GLB's binary chunk."""
        if index in self._buffers:
            return self._buffers[index]
        where = f"buffers[{index}]"
        entry = self.item("buffers", index)
        length = self.integer(entry, "byteLength", where, low=1)
        uri = entry.get("uri")
        if uri is None:
            if index != 0 or self.binary is None:
                raise self.fail(where, "no uri, and only buffers[0] of a GLB file may use its binary chunk")
            data = self.binary
        else:
            target = self.uri_file(uri, f"{where}.uri")
            data = self._data_uri(uri, f"{where}.uri") if target is None else self._read_file(target, uri, where)
        if len(data) < length:
            raise self.fail(f"{where}.byteLength", f"{length} bytes, but its data holds {len(data)}")
        self._buffers[index] = data
        return data

    def _data_uri(self, uri: str, where: str) -> bytes:
        head, comma, payload = uri[len("data:") :].partition(",")
        if not comma or not head.endswith(";base64"):
            raise self.fail(where, "only base64 data: URIs are read (data:application/octet-stream;base64,...)")
        try:
            return base64.b64decode(payload, validate=True)
        except (binascii.Error, ValueError):
            raise self.fail(where, "the data: URI is not valid base64") from None

    def _read_file(self, target: Path, uri: str, where: str) -> bytes:
        try:
            if not target.is_file():
                raise self.fail(f"{where}.uri", f"no such file {shown(uri)} in the model's folder")
            if target.stat().st_size > MAX_FILE_BYTES:
                raise self.fail(f"{where}.uri", f"{shown(uri)} is larger than the limit {MAX_FILE_BYTES >> 20} MiB")
            return target.read_bytes()
        except OSError as err:
            raise self.fail(f"{where}.uri", f"cannot read {shown(uri)}: {err.strerror or 'error'}") from None

    def model_bytes(self) -> int:
        """The bytes of the file and of its buffers as they say: what an accessor without data may fill."""
        return self.size + sum(e.get("byteLength", 0) for e in self.array("buffers")
                               if isinstance(e.get("byteLength"), int))  # fmt: skip

    # -- accessors -------------------------------------------------------------------------------------------------

    def accessor(self, index: int, width: int, *, indices: bool = False) -> np.ndarray:
        """Accessor ``index``'s elements, (count, width) float64, or (count,) int64 for ``indices``."""
        where = f"accessors[{index}]"
        acc = self.item("accessors", index)
        component = acc.get("componentType")
        if component not in (INDEX_COMPONENTS if indices else COMPONENTS):
            allowed = ", ".join(str(c) for c in (INDEX_COMPONENTS if indices else COMPONENTS))
            raise self.fail(f"{where}.componentType", f"expected one of {allowed}, got {shown(component)}")
        kind = acc.get("type")
        if kind not in WIDTHS or WIDTHS[kind] != width:
            expected = next(k for k, w in WIDTHS.items() if w == width)
            raise self.fail(f"{where}.type", f"expected {shown(expected)} here, got {shown(kind)}")
        normalized = acc.get("normalized", False)
        if not isinstance(normalized, bool) or (normalized and (indices or component == 5126)):
            raise self.fail(f"{where}.normalized", f"not allowed here: {shown(normalized)}")
        count = self.integer(acc, "count", where, low=1)
        code, size, divisor = COMPONENTS[component]
        dtype = np.dtype(code)
        if "bufferView" in acc:
            view = self.index(acc, "bufferView", where, "bufferViews")
            values = self._elements(view, self.integer(acc, "byteOffset", where, 0), count, dtype, width, where, True)
        else:  # zeros (section 3.6.2.4), as many as the model's bytes could have held
            if count * width * size > self.model_bytes():
                raise self.fail(f"{where}.count", f"{count} elements without a bufferView: more than the model's "
                                                  f"{self.model_bytes()} bytes could hold")  # fmt: skip
            values = np.zeros((count, width), dtype)
        if "sparse" in acc:
            values = self._sparse(acc, values, dtype, width, where)
        if dtype.kind == "f":
            out = values.astype(np.float64)
        elif normalized:
            out = np.maximum(values.astype(np.float64) / divisor, -1.0)
        else:
            out = values.astype(np.int64 if indices else np.float64)
        return out[:, 0] if indices else out

    def _elements(self, view: int, offset: int, count: int, dtype: np.dtype, width: int, where: str,
                  strided: bool) -> np.ndarray:  # fmt: skip
        """``count`` elements of ``width`` components from bufferView ``view``, every bound checked first."""
        at = f"bufferViews[{view}]"
        entry = self.item("bufferViews", view)
        buffer = self.index(entry, "buffer", at, "buffers")
        view_offset = self.integer(entry, "byteOffset", at, 0)
        view_length = self.integer(entry, "byteLength", at, low=1)
        buffer_length = self.integer(self.item("buffers", buffer), "byteLength", f"buffers[{buffer}]", low=1)
        if view_offset + view_length > buffer_length:
            raise self.fail(at, f"byteOffset {view_offset} + byteLength {view_length} is beyond buffers[{buffer}]'s "
                                f"byteLength {buffer_length}")  # fmt: skip
        element = width * dtype.itemsize
        stride = element
        if strided and "byteStride" in entry:
            stride = self.integer(entry, "byteStride", at, low=4)
            if not element <= stride <= 252:
                raise self.fail(f"{at}.byteStride", f"must be in [{element}, 252] for elements of {element} bytes, "
                                                     f"got {stride}")  # fmt: skip
        need = offset + stride * (count - 1) + element
        if need > view_length:
            raise self.fail(where, f"count {count} x stride {stride} from byteOffset {offset} needs {need} bytes, "
                                   f"beyond {at}'s byteLength {view_length}")  # fmt: skip
        data = self.buffer(buffer)  # holds at least buffer_length bytes
        return np.ndarray((count, width), dtype, buffer=data, offset=view_offset + offset,
                          strides=(stride, dtype.itemsize)).copy()  # fmt: skip

    def _sparse(self, acc: dict, values: np.ndarray, dtype: np.dtype, width: int, where: str) -> np.ndarray:
        at = f"{where}.sparse"
        sparse = self.table(acc, "sparse", where)
        count = self.integer(sparse, "count", at, low=1)
        if count > len(values):
            raise self.fail(f"{at}.count", f"{count} is more than the accessor's count {len(values)}")
        idx, val = self.table(sparse, "indices", at), self.table(sparse, "values", at)
        component = idx.get("componentType")
        if component not in INDEX_COMPONENTS:
            raise self.fail(f"{at}.indices.componentType", f"expected 5121, 5123 or 5125, got {shown(component)}")
        positions = self._elements(self.index(idx, "bufferView", f"{at}.indices", "bufferViews"),
                                   self.integer(idx, "byteOffset", f"{at}.indices", 0), count,
                                   np.dtype(COMPONENTS[component][0]), 1, f"{at}.indices", False)[:, 0]  # fmt: skip
        positions = positions.astype(np.int64)
        if positions[-1] >= len(values) or (count > 1 and not np.all(np.diff(positions) > 0)):
            raise self.fail(f"{at}.indices", f"must increase strictly and stay below the count {len(values)}")
        replaced = self._elements(self.index(val, "bufferView", f"{at}.values", "bufferViews"),
                                  self.integer(val, "byteOffset", f"{at}.values", 0), count, dtype, width,
                                  f"{at}.values", False)  # fmt: skip
        values = values.copy()
        values[positions] = replaced
        return values


def _glb(path: Path, data: bytes, shown_name: str) -> tuple[bytes, bytes | None]:
    """A GLB file's JSON chunk and binary chunk (None if it has none)."""

    def fail(message: str) -> GltfError:
        return GltfError(f"{shown_name}: GLB {message}")

    if len(data) < 12:
        raise fail(f"header: {len(data)} bytes, fewer than the 12-byte header")
    magic, version, length = struct.unpack_from("<4sII", data)
    if magic != GLB_MAGIC:
        raise fail(f"header: the magic is {shown(magic)}, not b'glTF': not a GLB file")
    if version != GLB_VERSION:
        raise fail(f"header: version {version}, not 2")
    if length != len(data):
        raise fail(f"header: length says {length} bytes, the file has {len(data)}")
    chunks, offset = [], 12
    while offset < length:
        if offset + 8 > length:
            raise fail(f"chunk {len(chunks)}: its 8-byte header is cut short at byte {offset}")
        size, kind = struct.unpack_from("<II", data, offset)
        if size > length - offset - 8:
            raise fail(f"chunk {len(chunks)}: chunkLength {size} is beyond the end of the file")
        chunks.append((kind, data[offset + 8 : offset + 8 + size]))
        offset += 8 + size
    if not chunks or chunks[0][0] != CHUNK_JSON:
        kind = f"0x{chunks[0][0]:08X}" if chunks else "none"
        raise fail(f"chunk 0: the first chunk must be JSON (0x4E4F534A), got {kind}")
    for i, (kind, _) in enumerate(chunks[1:], start=1):
        if kind == CHUNK_JSON or (kind == CHUNK_BIN and i != 1):
            raise fail(f"chunk {i}: a second JSON chunk or a BIN chunk that is not the second")
    binary = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == CHUNK_BIN else None
    return chunks[0][1], binary


def _parse(raw: bytes, shown_name: str) -> dict:
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise GltfError(f"{shown_name}: invalid JSON: not UTF-8 text (byte {err.start})") from None
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as err:
        raise GltfError(f"{shown_name}: invalid JSON: line {err.lineno} column {err.colno}: {err.msg}") from None
    except RecursionError:
        raise GltfError(f"{shown_name}: invalid JSON: arrays or objects nested too deeply") from None
    except ValueError as err:
        raise GltfError(f"{shown_name}: invalid JSON: {err}") from None
    if not isinstance(data, dict):
        raise GltfError(f"{shown_name}: invalid glTF: the JSON is not an object")
    return data


def _check_asset(file: GltfFile) -> None:
    asset = file.data.get("asset")
    if not isinstance(asset, dict) or "version" not in asset:
        raise file.fail("asset.version", 'missing: a glTF file says its version ("2.0")')
    for key in ("version", "minVersion"):
        if key not in asset:
            continue
        match = _VERSION.fullmatch(asset[key]) if isinstance(asset[key], str) else None
        if match is None or (key == "version" and match.group(1) != "2") or (key == "minVersion" and (
                int(match.group(1)), int(match.group(2))) > (2, 0)):  # fmt: skip
            raise file.fail(f"asset.{key}", f"this reader reads glTF 2.0, got {shown(asset[key])}")
    for key in ("extensionsUsed", "extensionsRequired"):
        names = file.data.get(key, [])
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise file.fail(key, f"expected an array of names, got {shown(names)}")
    for name in file.data.get("extensionsRequired", []):
        if name not in SUPPORTED_REQUIRED and not name.startswith("KHR_materials_"):
            what = _KNOWN_UNSUPPORTED.get(name, "an extension this reader does not know")
            raise file.fail("extensionsRequired", f"{shown(name)} ({what}) is not read by this reader; export the "
                                                  "model without it")  # fmt: skip


def read_file(path: str | Path) -> GltfFile:
    """The glTF file at ``path`` (``.gltf`` or ``.glb``), its container, version, required extensions and URIs
    checked (module docstring); its JSON cached while the file is unchanged, its buffers read anew by each file
    object this returns, on first use."""
    path = Path(path)
    try:
        stat = path.stat()
        key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    except (OSError, ValueError):
        key = (str(path), 0, -1)
    cached = _read_file(path, key)
    return GltfFile(cached.path, cached.data, cached.binary, cached.size)


@lru_cache(maxsize=16)
def _read_file(path: Path, _key: tuple) -> GltfFile:
    shown_name = shown_path(path)
    raw = read_limited(path, MAX_FILE_BYTES, "glTF", GltfError)
    size = len(raw)
    binary = None
    if path.suffix.lower() == ".glb" or raw[:4] == GLB_MAGIC:
        raw, binary = _glb(path, raw, shown_name)
    file = GltfFile(path, _parse(raw, shown_name), binary, size)
    _check_asset(file)
    file.check_uris()
    return file


def referenced_files(path: str | Path) -> tuple[Path, ...]:
    """The files a glTF model refers to (external buffers, images) that exist: what its scene's hash covers."""
    return tuple(p for p in read_file(path).external_files() if p.is_file())
