"""Wavefront OBJ / MTL reading and writing for object folders (numpy + stdlib only).

Blender's own Python imports this module, so it uses nothing but numpy and the standard library.
Reading is built for thousands of small PartNet-Mobility files: lines are sorted by keyword once,
numbers are parsed in bulk by numpy, and polygons are fan-triangulated with array arithmetic.

What is read: ``v`` (first three components; extra ones such as vertex colours are ignored),
``vt`` (u, v), ``f`` in the forms ``v``, ``v/vt``, ``v//vn``, ``v/vt/vn`` with 1-based or negative
(relative) indices, ``usemtl`` and ``mtllib``. Normals, groups and smoothing are not kept: the
renderer recomputes normals. From ``.mtl``: ``Kd`` -> ``diffuse``, ``Ns`` -> ``roughness``,
``d`` (or ``Tr`` = 1 - d) -> ``opacity``, ``map_Kd`` -> ``texture``.

Roughness <-> Ns uses the mapping of Blender's own OBJ importer and exporter, so an object looks
the same whether Blender imports the ``.obj`` or the renderer builds it from these materials::

    roughness = 1 - sqrt(clip(Ns, 0, 1000) / 1000)        Ns = 1000 * (1 - roughness) ** 2

Writing is deterministic: fixed float formats (``%.6f``), materials in list order, texture
coordinates de-duplicated with a sorted ``np.unique``; the same mesh gives byte-identical files.

Paths (``mtllib``, ``map_Kd``) are resolved relative to the file that names them and must stay in
the object folder ``root``; an absolute path or one that climbs out with ``..`` raises
:class:`~ca2t_core.errors.ObjectFolderError`, as does any file that cannot be parsed.
"""
from __future__ import annotations

import math
import os
import posixpath
import re
import warnings

import numpy as np

from ..errors import ObjectFolderError
from ..geometry.articulated import Material, Mesh

__all__ = ["check_obj_numbers", "ns_to_roughness", "read_mtl", "read_obj", "resolve_inside",
           "roughness_to_ns", "unique_material_names", "write_mtl", "write_obj"]

_DEFAULT_MATERIAL = "default"


# ---- paths ------------------------------------------------------------------------------------

def resolve_inside(root, base_dir, ref: str, named_in) -> str:
    """The path ``ref`` (as written in file ``named_in``, relative to ``base_dir``) as a
    root-relative POSIX path; raises ObjectFolderError if it is absolute or leaves ``root``.

    The check is lexical (``..`` and absolute forms), so a folder that the user links in with a
    symlink still works; what a path may not do is name something outside the folder."""
    r = ref.strip().replace("\\", "/")
    if not r:
        raise ObjectFolderError(named_in, "an empty file path")
    if r.startswith("/") or (len(r) > 1 and r[1] == ":") or "://" in r:
        raise ObjectFolderError(named_in, f"path {ref!r} is absolute and leaves the object folder; "
                                          "use a path relative to the object folder")
    base_rel = os.path.relpath(os.path.abspath(base_dir), os.path.abspath(root)).replace(os.sep, "/")
    joined = posixpath.normpath(posixpath.join(base_rel, r))
    if joined == ".." or joined.startswith("../") or base_rel.startswith(".."):
        raise ObjectFolderError(named_in, f"path {ref!r} leaves the object folder; "
                                          "keep meshes and textures inside it")
    return joined


# ---- MTL ----------------------------------------------------------------------------------------

def ns_to_roughness(ns: float) -> float:
    """Blender's OBJ importer mapping: specular exponent Ns in [0, 1000] -> roughness in [0, 1]."""
    return float(1.0 - np.sqrt(np.clip(ns, 0.0, 1000.0) / 1000.0))


def roughness_to_ns(roughness: float) -> float:
    """Inverse of :func:`ns_to_roughness` (Blender's OBJ exporter mapping)."""
    return float(1000.0 * (1.0 - np.clip(roughness, 0.0, 1.0)) ** 2)


def _read_text(path: str, what: str) -> str:
    """The text of ``path``; an ObjectFolderError naming the file when it cannot be read."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            return f.read()
    except OSError as e:
        raise ObjectFolderError(path, f"cannot read the {what} ({e.strerror})") from None


def read_mtl(path, root=None) -> dict:
    """Materials of an ``.mtl`` file: ``{name: Material}`` in file order.

    ``texture`` is relative to ``root`` (the object folder; default: the file's folder). A texture
    that does not exist is dropped with a warning (the material keeps its diffuse colour)."""
    path = os.fspath(path)
    root = os.path.dirname(path) if root is None else os.fspath(root)
    text = _read_text(path, "material file")
    materials: dict = {}
    cur = None
    for n, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        key, args = parts[0], parts[1:]
        try:
            if key == "newmtl":
                cur = Material(" ".join(args) or _DEFAULT_MATERIAL)
                materials[cur.name] = cur
            elif cur is None:
                continue
            elif key == "Kd" and args:
                rgb = [float(a) for a in args[:3]]
                rgb += [rgb[-1]] * (3 - len(rgb))   # "Kd g" means grey
                cur.diffuse = tuple(float(np.clip(c, 0.0, 1.0)) for c in rgb)
            elif key == "Ns" and args:
                cur.roughness = ns_to_roughness(float(args[0]))
            elif key == "d" and args:
                cur.opacity = float(np.clip(float(args[-1]), 0.0, 1.0))
            elif key == "Tr" and args:
                cur.opacity = float(np.clip(1.0 - float(args[-1]), 0.0, 1.0))
            elif key == "map_Kd" and args:
                # options (-s 1 1 1, -bm 0.5 ...) come before the file name; the name is last
                tex = resolve_inside(root, os.path.dirname(path), args[-1], path)
                if os.path.isfile(os.path.join(root, tex)):
                    cur.texture = tex
                else:
                    warnings.warn(f"{path}: texture {args[-1]!r} not found; using the diffuse colour", stacklevel=1)
        except ValueError:
            raise ObjectFolderError(path, f"line {n}: cannot parse {line.strip()!r}") from None
    return materials


def unique_material_names(materials: list) -> list:
    """One name per material, unique and whitespace-free (an ``.mtl`` needs both); repeated names
    get ``_1``, ``_2``... in list order, so the result depends only on the list."""
    out, seen = [], set()
    for m in materials:
        base = "_".join(str(m.name).split()) or _DEFAULT_MATERIAL
        name, k = base, 0
        while name in seen:
            k += 1
            name = f"{base}_{k}"
        seen.add(name)
        out.append(name)
    return out


def write_mtl(path, materials: list, texture_paths: list | None = None) -> None:
    """Write ``materials`` (list of Material) as an ``.mtl``.

    ``texture_paths``: per material, the ``map_Kd`` path to write (relative to the ``.mtl``), or
    None; default: each material's ``texture`` as is. Names go through
    :func:`unique_material_names`, the same as :func:`write_obj` uses."""
    names = unique_material_names(materials)
    if texture_paths is None:
        texture_paths = [m.texture for m in materials]
    lines = []
    for m, name, tex in zip(materials, names, texture_paths, strict=True):
        r, g, b = (float(c) for c in m.diffuse)
        lines += [f"newmtl {name}",
                  f"Kd {r:.6f} {g:.6f} {b:.6f}",
                  f"Ns {roughness_to_ns(m.roughness):.6f}",
                  f"d {float(m.opacity):.6f}"]
        if tex:
            lines.append(f"map_Kd {tex}")
        lines.append("")
    _write_text(path, "\n".join(lines))


# ---- OBJ ----------------------------------------------------------------------------------------

# "\n<key> " patterns (no re.M, no lazy groups) let the regex engine jump between lines at C
# speed; read_obj puts a "\n" before the text so the first line matches too.
_V = re.compile(r"\nv +([^\n]*)")
_VT = re.compile(r"\nvt +([^\n]*)")
_F = re.compile(r"\nf +([^\n]*)")
_USEMTL = re.compile(r"\nusemtl([^\n]*)")
_MTLLIB = re.compile(r"\nmtllib +([^\n]*)")
_TWO_SLASHES = re.compile(r"/[^ /\n]*/")


def _parse_numbers(text: str, dtype) -> np.ndarray:
    """Whitespace-separated numbers in one numpy call (stops early on a bad token)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)   # "could not be read to its end"
        return np.fromstring(text, dtype=dtype, sep=" ")


def _rows(payloads: list, width: int, path, what: str) -> np.ndarray:
    """(len(payloads), width) float64 from lines' values ``"a b c ..."`` (extra values, such as
    vertex colours after x y z, are dropped). Fast path: one parse when every line is
    single-spaced with the same count; otherwise line by line."""
    n = len(payloads)
    if n == 0:
        return np.zeros((0, width))
    text = "\n".join(payloads)
    if text.endswith(" ") or " \n" in text:         # trailing spaces would break the count check
        payloads = [p.rstrip() for p in payloads]
        text = "\n".join(payloads)
    vals = _parse_numbers(text, np.float64)
    per = vals.size // n
    if per >= width and vals.size == per * n and text.count(" ") == (per - 1) * n:
        return vals.reshape(n, per)[:, :width]
    try:
        rows = [p.split() for p in payloads]
        if any(len(r) < width for r in rows):
            raise ValueError
        return np.array([r[:width] for r in rows], dtype=np.float64)
    except ValueError:
        raise ObjectFolderError(path, f"malformed '{what}' line (needs {width} numbers)") from None


def _face_corners(payloads: list, path):
    """Corners of the ``f`` lines: polygon sizes (L,) and, per corner, the vertex and texture
    indices as written (two (C,) int64, texture 0 where a corner has none). Corner forms ``v``,
    ``v/vt``, ``v//vn``, ``v/vt/vn``."""
    n = len(payloads)
    text = "\n".join(payloads)
    if text.endswith(" ") or " \n" in text:
        payloads = [p.rstrip() for p in payloads]
        text = "\n".join(payloads)
    first = payloads[0].split(None, 1)[0] if payloads[0] else ""
    s, dbl = first.count("/"), "//" in first
    per = 1 if s == 0 else (2 if dbl else s + 1)
    nc = 3 * n
    # Fast path: all triangles, single-spaced, every corner of the first corner's form.
    uniform = (text.count(" ") == 2 * n and text.count("/") == s * nc
               and text.count("//") == (nc if dbl else 0)
               and (s != 1 or _TWO_SLASHES.search(text) is None))
    if uniform:
        vals = _parse_numbers(text.replace("//", " ") if dbl else text.replace("/", " "), np.int64)
        if vals.size == per * nc:
            vals = vals.reshape(nc, per)
            t = vals[:, 1] if (per > 1 and not dbl) else np.zeros(nc, np.int64)
            return np.full(n, 3, np.int64), vals[:, 0].copy(), t.copy()
    try:
        tokens = [p.split() for p in payloads]
        sizes = np.fromiter((len(t) for t in tokens), dtype=np.int64, count=n)
        flat = [tok.split("/") for t in tokens for tok in t]
        v = np.array([int(p[0]) for p in flat], dtype=np.int64)
        t = np.array([int(p[1]) if len(p) > 1 and p[1] else 0 for p in flat], dtype=np.int64)
        return sizes, v, t
    except ValueError:
        raise ObjectFolderError(path, "malformed 'f' line (face corners must be v, v/vt, v//vn "
                                      "or v/vt/vn integers)") from None


def read_obj(path, root=None) -> Mesh:
    """Read a Wavefront ``.obj`` (and the ``.mtl`` its ``mtllib`` names) as a triangle Mesh.

    ``root``: the object folder that every referenced path must stay in (default: the file's
    folder); textures come back relative to it. Polygons are fan-triangulated. Faces before any
    ``usemtl`` (or naming a material the ``.mtl`` lacks) get a default grey Material of that
    name. ``uvs`` is (F, 3, 2) when the file has texture coordinates (corners without one get
    (0, 0)), else None. Coordinates are returned as stored (PartNet-Mobility mesh coordinates
    for object-folder meshes). Raises ObjectFolderError naming the file when it cannot be read."""
    path = os.fspath(path)
    root = os.path.dirname(path) if root is None else os.fspath(root)
    text = _read_text(path, "mesh file")
    if "\t" in text or "\r" in text:
        text = text.replace("\t", " ").replace("\r\n", "\n").replace("\r", "\n")
    text = "\n" + text

    # Lines are picked out by keyword with compiled regexes (C speed, no per-line Python).
    vertices = _rows(_V.findall(text), 3, path, "v")
    uv_table = _rows(_VT.findall(text), 2, path, "vt").astype(np.float32)
    pieces = _USEMTL.split(text)            # [before any usemtl, name1, chunk1, name2, ...]
    mat_names: list = []                    # usemtl names in order of first use
    f_payloads, line_mat = [], []
    for i in range(0, len(pieces), 2):
        found = _F.findall(pieces[i])
        if not found:
            continue
        if i == 0:
            m = -1
        else:
            name = (pieces[i - 1] or "").strip() or _DEFAULT_MATERIAL
            if name not in mat_names:
                mat_names.append(name)
            m = mat_names.index(name)
        f_payloads += found
        line_mat.append(np.full(len(found), m, np.int64))

    # ---- faces: corners, polygon sizes, fan triangulation --------------------------------
    if f_payloads:
        sizes, vi, ti = _face_corners(f_payloads, path)
    else:
        sizes, vi, ti = (np.zeros(0, np.int64),) * 3
    if len(sizes) and sizes.min() < 3:
        raise ObjectFolderError(path, "a face with fewer than 3 corners")
    has_t = ti != 0
    if (vi < 0).any() or (ti < 0).any():
        # relative indices count back from the vertices / uvs written before the face line
        f_pos = np.array([m.start() for m in _F.finditer(text)], np.int64)
        nv = np.searchsorted([m.start() for m in _V.finditer(text)], f_pos)
        nvt = np.searchsorted([m.start() for m in _VT.finditer(text)], f_pos)
        vi = np.where(vi < 0, vi + np.repeat(nv, sizes) + 1, vi)
        ti = np.where(ti < 0, ti + np.repeat(nvt, sizes) + 1, ti)
    vi, ti = vi - 1, ti - 1
    if len(vi) and (vi.min() < 0 or vi.max() >= len(vertices)):
        raise ObjectFolderError(path, f"a face refers to a vertex that does not exist "
                                      f"(the file has {len(vertices)} vertices)")
    if has_t.any() and (ti[has_t].min() < 0 or ti[has_t].max() >= len(uv_table)):
        raise ObjectFolderError(path, "a face refers to a texture coordinate that does not exist")

    # fan: polygon (c0, c1, ..., ck) -> (c0, c1, c2), (c0, c2, c3), ...
    ntri = sizes - 2
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    first = np.repeat(starts, ntri)
    k = np.arange(int(ntri.sum())) - np.repeat(np.cumsum(ntri) - ntri, ntri) + 1
    corners = np.stack([first, first + k, first + k + 1], axis=1)   # (F, 3) into the corner list
    faces = vi[corners].reshape(-1, 3)
    uvs = None
    if len(uv_table) and has_t.any():
        corner_uv = np.where(has_t[:, None], uv_table[np.clip(ti, 0, None)], 0.0)
        uvs = corner_uv[corners].reshape(-1, 3, 2).astype(np.float32)

    # ---- materials ------------------------------------------------------------------------
    library: dict = {}
    for lib in (x.strip() for x in _MTLLIB.findall(text)):
        # "mtllib a.mtl b.mtl" names several files; a single name may also contain spaces
        names = lib.split()
        if len(names) > 1 and os.path.isfile(
                os.path.join(root, resolve_inside(root, os.path.dirname(path), lib, path))):
            names = [lib]
        for name in names:
            full = os.path.join(root, resolve_inside(root, os.path.dirname(path), name, path))
            if os.path.isfile(full):
                for mname, mat in read_mtl(full, root).items():
                    library.setdefault(mname, mat)
            else:
                warnings.warn(f"{path}: material library {name!r} not found; using grey materials", stacklevel=1)
    face_mat = np.repeat(np.concatenate(line_mat) if line_mat else np.zeros(0, np.int64), ntri)
    if (face_mat < 0).any():
        # faces before any usemtl: one extra default material at the end
        face_mat = np.where(face_mat < 0, len(mat_names), face_mat)
        mat_names = mat_names + [_DEFAULT_MATERIAL]
    # a fresh Material per mesh, so editing one object's material never changes another's
    materials = []
    for n in mat_names:
        m = library.get(n) or Material(n)
        materials.append(Material(m.name, tuple(m.diffuse), m.roughness, m.opacity, m.texture))
    return Mesh(vertices, faces.astype(np.int64), face_mat.astype(np.int32), materials, uvs)


def _write_text(path, text: str) -> None:
    # newline="\n": the same bytes on every platform
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)


def write_obj(path, mesh: Mesh, mtl_name: str | None = None) -> None:
    """Write ``mesh`` as a triangle ``.obj``, vertices as stored (``%.6f``).

    ``mtl_name``: the ``.mtl`` file name written in ``mtllib`` (next to the ``.obj``), or None for
    no material library; ``usemtl`` names follow :func:`unique_material_names`. UVs (when the mesh
    has them) are de-duplicated and written as ``vt``; faces as ``f v/vt`` or ``f v``."""
    out = []
    if mtl_name:
        out.append(f"mtllib {mtl_name}\n")
    v = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3) + 0.0   # + 0.0: no "-0.000000" from -0
    if len(v):
        out.append(("v %.6f %.6f %.6f\n" * len(v)) % tuple(v.ravel()))
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3) + 1
    uv_idx = None
    if mesh.uvs is not None and len(faces):
        corner_uv = np.round(np.asarray(mesh.uvs, dtype=np.float64).reshape(-1, 2), 6) + 0.0
        table, inverse = np.unique(corner_uv, axis=0, return_inverse=True)
        out.append(("vt %.6f %.6f\n" * len(table)) % tuple(table.ravel()))
        uv_idx = inverse.reshape(-1, 3) + 1
    names = unique_material_names(mesh.materials)
    mids = np.asarray(mesh.material_ids, dtype=np.int64).reshape(-1)
    if len(faces):
        # one usemtl per run of equal material ids, faces kept in their order
        cuts = np.flatnonzero(np.diff(mids)) + 1
        bounds = np.concatenate([[0], cuts, [len(faces)]])
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            if names and 0 <= mids[a] < len(names):
                out.append(f"usemtl {names[mids[a]]}\n")
            if uv_idx is None:
                out.append(("f %d %d %d\n" * (b - a)) % tuple(faces[a:b].ravel()))
            else:
                inter = np.stack([faces[a:b], uv_idx[a:b]], axis=2).ravel()
                out.append(("f %d/%d %d/%d %d/%d\n" * (b - a)) % tuple(inter))
    _write_text(path, "".join(out))


def check_obj_numbers(path) -> None:
    """Raise ``ObjectFolderError(path, "line N: ...")`` at the first vertex with a NaN or an
    infinite coordinate, or the first face corner whose vertex index is 0 or names a vertex that
    does not exist (negative indices count back from the vertices defined so far).

    Blender's OBJ importer reads such a vertex as (0, 0, 0) and drops such a face, which shifts
    every later face index; this check runs before it. One pass over the text, line by line.
    """
    text = _read_text(str(path), "mesh file")
    count, late = 0, (0, 0)   # late: (line, index) of the highest forward reference
    for n, line in enumerate(text.splitlines(), 1):
        if line.startswith("v "):
            count += 1
            try:
                xyz = [float(a) for a in line.split()[1:4]]
            except ValueError:
                raise ObjectFolderError(path, f"line {n}: cannot parse {line.strip()!r}") from None
            if len(xyz) < 3 or not all(math.isfinite(a) for a in xyz):
                raise ObjectFolderError(path, f"line {n}: vertex {count} is {line.strip()!r}; every "
                                              "vertex needs three finite coordinates")
        elif line.startswith(("f ", "l ")):
            for corner in line.split()[1:]:
                try:
                    i = int(corner.split("/", 1)[0])
                except ValueError:
                    raise ObjectFolderError(path, f"line {n}: cannot parse {line.strip()!r}") from None
                if i == 0 or -i > count:
                    raise ObjectFolderError(path, f"line {n}: face corner {corner!r} names no vertex "
                                                  "(OBJ vertex indices start at 1)")
                if i > count and i > late[1]:
                    late = (n, i)
    if late[1] > count:
        raise ObjectFolderError(path, f"line {late[0]}: a face names vertex {late[1]}, but the file "
                                      f"has {count} vertices")
