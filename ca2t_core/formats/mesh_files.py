"""What a mesh file given to ``ca2t transfer`` reads besides itself, and whether its vertices
are numbers: checked before Blender imports it (Blender reads a NaN coordinate as 0).

    from ca2t_core.formats.mesh_files import check_mesh_numbers, side_files
    check_mesh_numbers("part.ply")        # ObjectFolderError naming the file and the vertex
    side_files("cabinet.obj")             # [cabinet.mtl, images/wood.png, ...] that exist

Formats: OBJ (``objfile.check_obj_numbers``: line numbers), PLY (ASCII and binary, the
``vertex`` element's ``x y z``), STL (ASCII and binary), glTF / GLB (every ``POSITION``
accessor of a float type, from the GLB's binary chunk, a ``data:`` URI or a ``.bin`` beside it).
Side files: an OBJ's ``mtllib`` files and the textures (``map_*``) they name, a glTF's buffers
and images; what ``ca2t transfer`` must never write over. numpy and the standard library only.
"""
from __future__ import annotations

import base64
import json
import os
import re
import struct
from pathlib import Path

import numpy as np

from ..errors import ObjectFolderError

__all__ = ["check_mesh_numbers", "side_files"]

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
_GLTF_COMPONENTS = {5126: "f4"}   # POSITION of a float type; quantized (integer) positions are finite


def _bad_vertex(path, index: int, xyz) -> ObjectFolderError:
    shown = " ".join(repr(float(a)) for a in xyz)
    return ObjectFolderError(path, f"vertex {index + 1} is ({shown}); every vertex needs three finite "
                                   "coordinates (Blender would read it as 0): fix or re-export the mesh")


def _check_array(path, xyz: np.ndarray) -> None:
    """Raise at the first row of ``xyz`` (N, 3) with a NaN or an infinite value."""
    bad = ~np.isfinite(xyz).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise _bad_vertex(path, k, xyz[k])


def check_mesh_numbers(path) -> None:
    """Raise :class:`ObjectFolderError` (the file and the vertex) when a vertex of the mesh file
    ``path`` has a NaN or an infinite coordinate, or the file cannot be parsed as its format."""
    suffix = Path(path).suffix.lower()
    if suffix == ".obj":
        from .objfile import check_obj_numbers
        check_obj_numbers(path)
    elif suffix == ".ply":
        _check_ply(path)
    elif suffix == ".stl":
        _check_stl(path)
    elif suffix in (".glb", ".gltf"):
        _check_gltf(path)


# ---- PLY ------------------------------------------------------------------------------------
def _ply_header(data: bytes, path):
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ObjectFolderError(path, "not a PLY file (no 'ply' ... 'end_header' header)")
    body = data.index(b"\n", end) + 1 if b"\n" in data[end:] else len(data)
    fmt, elements = None, []   # [(name, count, [(property, type, list types or None)])]
    for line in data[:end].decode("ascii", "replace").splitlines():
        words = line.split()
        if not words:
            continue
        if words[0] == "format" and len(words) > 1:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3:
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            if words[1] == "list" and len(words) == 5:
                elements[-1][2].append((words[4], words[3], words[2]))
            elif len(words) == 3:
                elements[-1][2].append((words[2], words[1], None))
    return fmt, elements, body


def _check_ply(path) -> None:
    data = Path(path).read_bytes()
    try:
        fmt, elements, body = _ply_header(data, path)
    except ValueError:
        raise ObjectFolderError(path, "cannot parse the PLY header") from None
    names = [e[0] for e in elements]
    if "vertex" not in names:
        return
    if fmt == "ascii":
        lines = data[body:].decode("ascii", "replace").splitlines()
        row = sum(count for name, count, _ in elements[:names.index("vertex")])
        _, count, props = elements[names.index("vertex")]
        columns = [p[0] for p in props]
        if not {"x", "y", "z"} <= set(columns) or any(p[2] for p in props):
            return
        at = [columns.index(c) for c in "xyz"]
        for k, line in enumerate(lines[row:row + count]):
            try:
                xyz = [float(line.split()[j]) for j in at]
            except (ValueError, IndexError):
                raise ObjectFolderError(path, f"vertex {k + 1}: cannot parse {line.strip()!r}") from None
            if not np.isfinite(xyz).all():
                raise _bad_vertex(path, k, xyz)
        return
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
    if order is None:
        raise ObjectFolderError(path, f"unknown PLY format {fmt!r}")
    offset = body
    for name, count, props in elements:
        if any(p[2] for p in props):
            return   # a list property before or in the vertices: its size needs a full parse
        dtype = np.dtype([(p[0], order + _PLY_TYPES.get(p[1], "f4")) for p in props])
        if name == "vertex":
            if not {"x", "y", "z"} <= set(dtype.names or ()):
                return
            rows = np.frombuffer(data, dtype, count=count, offset=offset) \
                if offset + count * dtype.itemsize <= len(data) else None
            if rows is None:
                raise ObjectFolderError(path, f"the file ends before its {count} vertices")
            _check_array(path, np.stack([rows[c].astype(np.float64) for c in "xyz"], axis=1))
            return
        offset += count * dtype.itemsize


# ---- STL ------------------------------------------------------------------------------------
def _check_stl(path) -> None:
    data = Path(path).read_bytes()
    n = struct.unpack("<I", data[80:84])[0] if len(data) >= 84 else -1
    if n >= 0 and len(data) == 84 + 50 * n:
        tris = np.frombuffer(data, np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")]),
                             count=n, offset=84)
        _check_array(path, tris["v"].reshape(-1, 3).astype(np.float64))
        return
    numbers = re.findall(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)", data)
    for k, row in enumerate(numbers):
        try:
            xyz = [float(a) for a in row]
        except ValueError:
            raise ObjectFolderError(path, f"vertex {k + 1}: cannot parse {b' '.join(row)!r}") from None
        if not np.isfinite(xyz).all():
            raise _bad_vertex(path, k, xyz)


# ---- glTF -----------------------------------------------------------------------------------
def _gltf_parts(path):
    """(the JSON dict, the GLB binary chunk or None)."""
    data = Path(path).read_bytes()
    if data[:4] == b"glTF":
        try:
            length = struct.unpack("<I", data[12:16])[0]
            doc = json.loads(data[20:20 + length].decode("utf-8"))
            rest = data[20 + length:]
            binary = rest[8:8 + struct.unpack("<I", rest[:4])[0]] if len(rest) >= 8 and rest[4:8] == b"BIN\0" \
                else None
        except (ValueError, struct.error, UnicodeDecodeError):
            raise ObjectFolderError(path, "cannot parse the GLB file") from None
        return doc, binary
    try:
        return json.loads(data.decode("utf-8")), None
    except (ValueError, UnicodeDecodeError):
        raise ObjectFolderError(path, "cannot parse the glTF file (not JSON)") from None


def _buffer(path, doc: dict, binary, k: int):
    buffers = doc.get("buffers") or []
    if not 0 <= k < len(buffers):
        return None
    uri = buffers[k].get("uri")
    if uri is None:
        return binary
    if uri.startswith("data:"):
        try:
            return base64.b64decode(uri.split(",", 1)[1])
        except (ValueError, IndexError):
            raise ObjectFolderError(path, f"buffer {k}: cannot decode its data URI") from None
    full = Path(path).parent / _unquote(uri)
    return full.read_bytes() if full.is_file() else None


def _unquote(uri: str) -> str:
    from urllib.parse import unquote
    return unquote(uri)


def _check_gltf(path) -> None:
    doc, binary = _gltf_parts(path)
    accessors, views = doc.get("accessors") or [], doc.get("bufferViews") or []
    cache, seen = {}, set()
    for mesh in doc.get("meshes") or []:
        for prim in mesh.get("primitives") or []:
            a = (prim.get("attributes") or {}).get("POSITION")
            if not isinstance(a, int) or a in seen or not 0 <= a < len(accessors):
                continue
            seen.add(a)
            acc = accessors[a]
            kind = _GLTF_COMPONENTS.get(acc.get("componentType"))
            if kind is None or acc.get("type") != "VEC3" or "bufferView" not in acc:
                continue
            view = views[acc["bufferView"]] if 0 <= acc["bufferView"] < len(views) else None
            if view is None:
                continue
            b = view.get("buffer", 0)
            if b not in cache:
                cache[b] = _buffer(path, doc, binary, b)
            buf = cache[b]
            if buf is None:
                continue
            count = int(acc.get("count", 0))
            stride = int(view.get("byteStride") or 12)
            start = int(view.get("byteOffset", 0)) + int(acc.get("byteOffset", 0))
            if count <= 0 or start + (count - 1) * stride + 12 > len(buf):
                raise ObjectFolderError(path, f"accessor {a}: its {count} positions run past the end "
                                              "of their buffer")
            xyz = np.ndarray((count, 3), "<f4", buffer=buf, offset=start, strides=(stride, 4))
            _check_array(path, xyz.astype(np.float64))


# ---- side files -----------------------------------------------------------------------------
def side_files(path) -> list:
    """The files besides ``path`` that importing it reads (those that exist), as Paths: an OBJ's
    ``mtllib`` files and the ``map_*`` textures they name, a glTF's buffers and images."""
    path = Path(path)
    suffix = path.suffix.lower()
    found = []
    try:
        if suffix == ".obj":
            text = path.read_text(encoding="utf-8", errors="replace")
            for lib in re.findall(r"^mtllib[ \t]+(.+)$", text, re.M):
                candidates = [lib.strip()] + lib.split()
                for name in candidates:
                    mtl = path.parent / name
                    if mtl.is_file() and mtl not in found:
                        found.append(mtl)
                        found += _mtl_textures(mtl)
        elif suffix in (".gltf", ".glb"):
            doc, _ = _gltf_parts(path)
            for item in (doc.get("buffers") or []) + (doc.get("images") or []):
                uri = item.get("uri") if isinstance(item, dict) else None
                if uri and not uri.startswith("data:"):
                    f = path.parent / _unquote(uri)
                    if f.is_file():
                        found.append(f)
    except (OSError, ObjectFolderError):
        pass   # an unreadable file is refused by the check that reads it
    return found


def _mtl_textures(mtl: Path) -> list:
    out = []
    for line in mtl.read_text(encoding="utf-8", errors="replace").splitlines():
        words = line.split()
        if words and (words[0].startswith("map_") or words[0] in ("bump", "disp", "decal", "refl")):
            name = words[-1]
            for candidate in (mtl.parent / name, mtl.parent / " ".join(words[1:])):
                if candidate.is_file():
                    out.append(candidate)
                    break
    return [Path(os.path.normpath(p)) for p in out]
