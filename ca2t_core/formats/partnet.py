"""Object folders in the SAPIEN PartNet-Mobility layout: :func:`load_object` and :func:`write_object`.

Loading (``mobility.urdf`` is the source of truth; ``docs/conventions.md``, Object folders):

* **Frame.** Forward kinematics at joint value 0 from the URDF root link (joint ``<origin xyz
  rpy>``, then visual ``<origin>``), followed by +90 degrees about Z, brings every mesh into the
  canonical frame (+Z up, front -Y). For PartNet-Mobility's root rotation
  (``rpy="1.570796326794897 0 -1.570796326794897"``) this is exactly
  :data:`ca2t_core.geometry.frame.PARTNET_TO_CANONICAL`: mesh coordinates (x, y, z) -> (x, -z, y).
* **Fixed joints** merge the child into its parent (meshes concatenated). A merged group is named
  after its top link if that has visuals, else after its first link with visuals, so PartNet's
  visual-less ``base`` gives its name to the link fixed to it (``link_1`` for the bottle).
* **Helper links** (no visuals, between two movable joints, e.g. ``link_0_helper`` of a
  ``slider+`` lid) are collapsed: their joints become joints of the visual child, outermost first,
  all with the helper's parent as ``parent`` (the bottle lid gets ``joint_2`` prismatic then
  ``joint_0`` continuous, both with child ``link_0``). A visual-less leaf link is dropped with its
  joints. A visual-less root (no link fixed to it has visuals) stays as a link with an empty mesh.
* **Joints** in the canonical frame: ``origin`` = the joint frame's origin, ``axis`` = the joint
  frame's rotation times the URDF ``<axis>`` (normalised). Limits as the URDF gives them:
  radians (revolute), raw length units (prismatic), continuous -> (-pi, pi); values are relative
  to the rest state the meshes are stored in, which may lie outside the range (PartNet sliders).
* **Labels** from ``semantics.txt`` (``link_N joint_type label``), else the ``name`` of the link's
  entry in ``mobility_v2.json``, else "". ``mobility_v2.json`` is only cross-checked: a joint kind
  that disagrees with the URDF gives a warning and the URDF wins.
* **Category** = ``meta.json``'s ``model_cat``; the other keys of ``meta.json`` go to
  ``ArticulatedObject.meta``. Users' folders vary, so a missing ``meta.json`` gives the category
  ``"unknown"`` with a warning, and a missing ``semantics.txt`` / ``mobility_v2.json`` is fine.
* ``collision`` elements, ``*_vhacd`` meshes and ``mobility_vhacd.urdf`` are not read.

Writing mirrors PartNet-Mobility: a ``base`` link, the root link fixed to it with PartNet's root
rpy, link frames that are pure translations to their joint's axis origin (joint ``<origin>`` in
the parent's frame, visuals offset back, so the ``.obj`` files hold PartNet mesh coordinates), one
``textured_objs/<link>.obj`` + ``.mtl`` per link (``<link>-<k>.obj`` when the link keeps several
named visuals), ``mobility_v2.json``, ``meta.json`` and ``semantics.txt``. See
:func:`write_object` for the naming rules.

Every malformed folder raises :class:`~ca2t_core.errors.ObjectFolderError` naming the file and
the problem; no path outside the object folder is ever read.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import InputError, ObjectFolderError
from ..geometry.articulated import ArticulatedObject, Joint, Link, Mesh
from ..geometry.frame import canonical_to_partnet
from .objfile import read_obj, resolve_inside, write_mtl, write_obj

__all__ = ["MESH_DIR", "META_JSON", "MOBILITY_JSON", "ROOT_RPY", "SAPIEN_TO_CANONICAL", "SEMANTICS", "URDF",
           "URDF_JOINT_TYPES", "link_name_map", "load_object", "rpy_matrix", "write_object"]

URDF = "mobility.urdf"
MOBILITY_JSON = "mobility_v2.json"
META_JSON = "meta.json"
SEMANTICS = "semantics.txt"
MESH_DIR = "textured_objs"

# PartNet-Mobility's root joint: mesh coordinates (Y up, front +Z) -> SAPIEN (Z up, front -X).
ROOT_RPY = "1.570796326794897 0 -1.570796326794897"
# SAPIEN frame -> canonical frame (front -Y): +90 degrees about Z.
SAPIEN_TO_CANONICAL = np.array([[0.0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])

URDF_JOINT_TYPES = ("fixed", "revolute", "continuous", "prismatic")
_LINK_NAME = re.compile(r"link_(\d+)$")


# ---- URDF parsing ---------------------------------------------------------------------------------

def _cos_sin(angle: float) -> tuple:
    # snapped so quarter turns (PartNet's root rpy) give exact 0 / +-1, not 6e-17
    c, s = math.cos(angle), math.sin(angle)
    return tuple(float(round(x)) if abs(x - round(x)) < 1e-15 else x for x in (c, s))


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(3, 3) URDF fixed-axis roll-pitch-yaw rotation (radians): ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    cr, sr = _cos_sin(roll)
    cp, sp = _cos_sin(pitch)
    cy, sy = _cos_sin(yaw)
    rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    return rz @ ry @ rx


def _vector(elem, attr: str, default, where: str, file) -> np.ndarray:
    """(3,) float64 from an attribute like ``xyz="0 1 0"``; NaN or a bad number is an error."""
    text = elem.get(attr) if elem is not None else None
    if text is None:
        return np.asarray(default, dtype=np.float64)
    try:
        v = np.array([float(t) for t in text.split()], dtype=np.float64)
    except ValueError:
        raise ObjectFolderError(file, f"{where}: {attr}={text!r} is not three numbers") from None
    if v.shape != (3,):
        raise ObjectFolderError(file, f"{where}: {attr}={text!r} is not three numbers")
    if not np.all(np.isfinite(v)):
        raise ObjectFolderError(file, f"{where}: {attr}={text!r} has a NaN or infinite value")
    return v


def _origin(elem, where: str, file) -> np.ndarray:
    """(4, 4) transform of an ``<origin xyz rpy>`` element (identity when absent)."""
    o = elem.find("origin") if elem is not None else None
    where = f"{where} <origin>"
    m = np.eye(4)
    m[:3, :3] = rpy_matrix(*_vector(o, "rpy", (0, 0, 0), where, file))
    m[:3, 3] = _vector(o, "xyz", (0, 0, 0), where, file)
    return m


def _parse_urdf(path: Path):
    """Links ``{name: [(visual name, mesh filename, (4, 4) origin, (3,) scale)]}`` in file order
    and joints ``[dict]`` in file order, with every value checked."""
    try:
        tree = ET.parse(path)
    except ET.ParseError as e:
        raise ObjectFolderError(path, f"not valid XML ({e}); re-export the URDF") from None
    except OSError as e:
        raise ObjectFolderError(path, f"cannot read ({e.strerror})") from None
    robot = tree.getroot()
    if robot.tag != "robot":
        raise ObjectFolderError(path, f"the root element is <{robot.tag}>, not <robot>")

    links: dict = {}
    for el in robot.findall("link"):
        name = el.get("name")
        if not name:
            raise ObjectFolderError(path, "a <link> without a name")
        if name in links:
            raise ObjectFolderError(path, f"link {name!r} is defined twice")
        visuals = []
        for k, vis in enumerate(el.findall("visual")):
            vname = vis.get("name") or f"{name}-{k}"
            where = f"link {name!r} visual {vname!r}"
            geom = vis.find("geometry")
            mesh = geom.find("mesh") if geom is not None else None
            if mesh is None or not mesh.get("filename"):
                kinds = [g.tag for g in geom] if geom is not None else []
                raise ObjectFolderError(path, f"{where}: geometry {kinds or 'missing'} is not a "
                                              "<mesh filename=...>; only meshes are supported")
            visuals.append((vname, mesh.get("filename"), _origin(vis, where, path),
                            _vector(mesh, "scale", (1, 1, 1), where, path)))
        links[name] = visuals

    joints = []
    for el in robot.findall("joint"):
        name = el.get("name") or f"joint#{len(joints)}"
        kind = el.get("type")
        where = f"joint {name!r}"
        if kind not in URDF_JOINT_TYPES:
            raise ObjectFolderError(path, f"{where} has type {kind!r}; supported: "
                                          f"{', '.join(URDF_JOINT_TYPES)}")
        ends = {}
        for end in ("parent", "child"):
            e = el.find(end)
            ends[end] = e.get("link") if e is not None else None
            if ends[end] not in links:
                raise ObjectFolderError(path, f"{where} refers to unknown {end} link "
                                              f"{ends[end]!r}")
        j = {"name": name, "type": kind, "parent": ends["parent"], "child": ends["child"],
             "origin": _origin(el, where, path)}
        if kind != "fixed":
            axis = _vector(el.find("axis"), "xyz", (1, 0, 0), f"{where} <axis>", path)
            if np.linalg.norm(axis) < 1e-12:
                raise ObjectFolderError(path, f"{where} has a zero-length <axis>")
            j["axis"] = axis / np.linalg.norm(axis)
        if kind in ("revolute", "prismatic"):
            lim = el.find("limit")
            if lim is None:
                raise ObjectFolderError(path, f"{where} ({kind}) has no <limit lower upper>")
            try:
                lo, hi = float(lim.get("lower", 0)), float(lim.get("upper", 0))
            except ValueError:
                raise ObjectFolderError(path, f"{where}: <limit> lower/upper are not numbers") from None
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ObjectFolderError(path, f"{where}: <limit> has a NaN or infinite value")
            if lo > hi:
                raise ObjectFolderError(path, f"{where}: <limit> lower={lo} > upper={hi}")
            j["limits"] = (lo, hi)
        elif kind == "continuous":
            j["limits"] = (-math.pi, math.pi)
        joints.append(j)
    return links, joints


def _tree(path: Path, links: dict, joints: list):
    """The root link and, per link, the joints to its children, in file order; rejects links
    with two parents, several roots and cycles."""
    parent_joint: dict = {}
    for j in joints:
        if j["child"] in parent_joint:
            raise ObjectFolderError(path, f"link {j['child']!r} is the child of two joints "
                                          f"({parent_joint[j['child']]['name']!r}, {j['name']!r})")
        parent_joint[j["child"]] = j
    in_joints = {j["parent"] for j in joints} | set(parent_joint)
    # links named in no joint and without visuals are unused declarations: ignore them
    roots = [n for n in links if n not in parent_joint and (n in in_joints or links[n])]
    if not roots:
        raise ObjectFolderError(path, "the joints form a cycle (every link has a parent)")
    if len(roots) > 1:
        raise ObjectFolderError(path, f"several root links {roots}; connect them with joints "
                                      "so one link is the root")
    children: dict = {n: [] for n in links}
    for j in joints:
        children[j["parent"]].append(j)
    seen, stack = set(), [roots[0]]
    while stack:
        n = stack.pop()
        seen.add(n)
        stack.extend(j["child"] for j in children[n] if j["child"] not in seen)
    stray = [n for n in parent_joint if n not in seen]
    if stray:
        raise ObjectFolderError(path, f"the joints form a cycle through links {sorted(stray)}")
    return roots[0], children


# ---- the other files ------------------------------------------------------------------------------

def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as e:
        raise ObjectFolderError(path, f"not valid JSON ({e})") from None
    except OSError as e:
        raise ObjectFolderError(path, f"cannot read ({e.strerror})") from None


def _read_semantics(path: Path) -> dict:
    """``{link: (joint type, label)}`` from ``link_N joint_type label`` lines."""
    out = {}
    for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) < 2:
            raise ObjectFolderError(path, f"line {n}: {line!r} is not 'link_N joint_type label'")
        out[parts[0]] = (parts[1], " ".join(parts[2:]))
    return out


def _cross_check(path: Path, entries, kinds: dict) -> dict:
    """Labels ``{link_N: name}`` from mobility_v2.json, warning where its joint kinds disagree
    with the URDF's (``kinds``: link -> its joint types after helper collapse; the URDF wins)."""
    if not isinstance(entries, list):
        warnings.warn(f"{path}: not a list of links; ignored", stacklevel=1)
        return {}
    labels = {}
    for e in entries:
        if not isinstance(e, dict) or "id" not in e:
            continue
        link = f"link_{e['id']}"
        if e.get("name"):
            labels[link] = str(e["name"])
        need = {"hinge": {"revolute", "continuous"}, "slider": {"prismatic"}}.get(e.get("joint"))
        if need and not (kinds.get(link, set()) & need):
            warnings.warn(f"{path}: {link} is a {e.get('joint')!r} here but mobility.urdf gives "
                          f"{sorted(kinds.get(link, set())) or 'no joint'}; using the URDF", stacklevel=1)
    return labels


# ---- loading --------------------------------------------------------------------------------------

def load_object(folder) -> ArticulatedObject:
    """Read a PartNet-Mobility object folder into an ArticulatedObject in the canonical frame.

    ``folder``: the object folder (``mobility.urdf``, ``textured_objs/``, ...). Units are the
    folder's own (no normalization). The object's ``name`` is the folder name. Raises
    ObjectFolderError naming the file and the problem for a malformed folder."""
    folder = Path(folder)
    urdf = folder / URDF
    if not folder.is_dir():
        raise ObjectFolderError(folder, "not a folder; pass a PartNet-Mobility object folder")
    if not urdf.is_file():
        raise ObjectFolderError(urdf, "missing; an object folder needs mobility.urdf")
    links, joints = _parse_urdf(urdf)
    if not any(links.values()):
        raise ObjectFolderError(urdf, "no link has a <visual> mesh; nothing to load")
    root, children = _tree(urdf, links, joints)

    # forward kinematics at joint value 0, top-down; `order` = links parent-first
    world = {root: SAPIEN_TO_CANONICAL.copy()}
    order, stack = [], [root]
    while stack:
        n = stack.pop(0)
        order.append(n)
        for j in children[n]:
            world[j["child"]] = world[n] @ j["origin"]
            stack.append(j["child"])

    # meshes, canonical frame
    cache: dict = {}
    link_meshes: dict = {}
    for n in order:
        meshes = []
        for vname, filename, v_origin, scale in links[n]:
            rel = resolve_inside(folder, folder, filename, urdf)
            full = folder / rel
            if not rel.lower().endswith(".obj"):
                raise ObjectFolderError(urdf, f"link {n!r} visual {vname!r}: mesh {filename!r} "
                                              "is not an .obj; convert it to Wavefront OBJ")
            if not full.is_file():
                raise ObjectFolderError(full, f"mesh file named in {URDF} (link {n!r}, visual "
                                              f"{vname!r}) does not exist")
            if rel not in cache:
                cache[rel] = read_obj(full, folder)
            m = cache[rel]
            t = world[n] @ v_origin
            t[:3, :3] = t[:3, :3] * scale[None, :]
            meshes.append((vname, m.transformed(t)))
        link_meshes[n] = meshes

    # fixed joints merge into the parent: group = top link of each rigid group
    group = {root: root}
    incoming: dict = {}            # group -> movable URDF joint into it
    for n in order:
        for j in children[n]:
            c = j["child"]
            if j["type"] == "fixed":
                group[c] = group[n]
            else:
                group[c] = c
                incoming[c] = j
    members: dict = {}
    for n in order:
        members.setdefault(group[n], []).append(n)

    def group_name(top: str) -> str:
        ms = members[top]
        with_visuals = [m for m in ms if link_meshes[m]]
        if link_meshes[top]:
            return top
        if with_visuals:
            return with_visuals[0]
        # nothing has visuals: PartNet's virtual `base` still lends its name to its fixed link
        return ms[1] if top == "base" and len(ms) > 1 else top

    # helper collapse, top-down so chains of helpers accumulate their joints
    chain: dict = {}               # surviving group -> URDF joints into it, outermost first
    parent_of: dict = {root: None}
    dropped = set()
    for top in members:            # `members` is in parent-first order
        if top == root:
            continue
        chain[top] = chain.get(top, []) + [incoming[top]]
        parent_of[top] = parent_of.get(top, group[incoming[top]["parent"]])
        has_visuals = any(link_meshes[m] for m in members[top])
        if not has_visuals:
            kids = [g for g in members if g != root and group[incoming[g]["parent"]] == top]
            for k in kids:
                chain[k] = chain[top] + chain.get(k, [])
                parent_of[k] = parent_of[top]
            if not kids:
                warnings.warn(f"{urdf}: link {top!r} has no visuals and nothing below it; "
                              "dropped with its joint", stacklevel=1)
            dropped.add(top)
    kept = [g for g in members if g not in dropped]
    names = {g: group_name(g) for g in kept}

    # labels, category, meta
    labels: dict = {}
    if (folder / MOBILITY_JSON).is_file():
        kinds = {names[g]: {j["type"] for j in chain.get(g, [])} for g in kept}
        try:
            labels.update(_cross_check(folder / MOBILITY_JSON,
                                       _read_json(folder / MOBILITY_JSON), kinds))
        except ObjectFolderError as e:    # only a cross-check: a broken one is not fatal
            warnings.warn(str(e) + "; ignored", stacklevel=1)
    if (folder / SEMANTICS).is_file():
        labels.update({k: v[1] for k, v in _read_semantics(folder / SEMANTICS).items()})
    meta: dict = {}
    category = "unknown"
    if (folder / META_JSON).is_file():
        meta = _read_json(folder / META_JSON)
        if not isinstance(meta, dict):
            raise ObjectFolderError(folder / META_JSON, "not a JSON object with 'model_cat'")
        meta = dict(meta)
        category = str(meta.pop("model_cat", "unknown"))
    else:
        warnings.warn(f"{folder / META_JSON}: missing; category set to 'unknown'", stacklevel=1)

    # links in URDF order of the link that names them; joints by child, outermost first
    file_order = {n: i for i, n in enumerate(links)}
    kept.sort(key=lambda g: file_order[names[g]])
    out_links, out_joints = [], []
    for g in kept:
        visuals = [v for m in members[g] for v in link_meshes[m] if len(v[1].faces)]
        meshes = [m for _, m in visuals]
        if any(m.uvs is not None for m in meshes):       # keep UVs when only some visuals have them
            meshes = [m if m.uvs is not None else
                      Mesh(m.vertices, m.faces, m.material_ids, m.materials,
                           np.zeros((len(m.faces), 3, 2), np.float32)) for m in meshes]
        parent = names[parent_of[g]] if parent_of.get(g) else None
        out_links.append(Link(names[g], Mesh.concatenate(meshes), parent,
                              labels.get(names[g], ""),
                              [(v, len(m.faces)) for v, m in visuals]))
        for j in chain.get(g, []):
            t = world[j["parent"]] @ j["origin"]
            axis = t[:3, :3] @ j["axis"]
            out_joints.append(Joint(j["name"], j["type"], parent, names[g],
                                    axis / np.linalg.norm(axis), t[:3, 3].copy(), *j["limits"]))
    return ArticulatedObject(folder.name, category, out_links, out_joints, meta)


# ---- writing --------------------------------------------------------------------------------------

def _clean(x: float) -> float:
    """``x`` rounded to 1e-12 (raw units or radians), without -0: rotation round-off such as
    4e-16 does not reach the files."""
    return round(float(x), 12) + 0.0


def _num(x: float, exact: bool = False) -> str:
    """Deterministic text of a float: the shortest repr of :func:`_clean` (or, ``exact``, of
    ``x`` itself: joint limits, whose degrees go to mobility_v2.json, must survive a reload
    bit for bit so that writing a loaded object gives the same bytes); "1" rather than "1.0"."""
    s = repr(float(x) + 0.0 if exact else _clean(x))
    return s[:-2] if s.endswith(".0") else s


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _attr(s: str) -> str:
    return (str(s).replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            .replace(">", "&gt;"))


def link_name_map(obj: ArticulatedObject) -> dict:
    """``{in-memory link name: written name}``. Names already all ``link_N`` (and unique) are
    kept; otherwise every link becomes ``link_<i>`` by its position in ``obj.links``."""
    names = [link.name for link in obj.links]
    if len(set(names)) == len(names) and all(_LINK_NAME.match(n) for n in names):
        return {n: n for n in names}
    return {n: f"link_{i}" for i, n in enumerate(names)}


def _check_object(obj: ArticulatedObject) -> None:
    names = [link.name for link in obj.links]
    if len(set(names)) != len(names):
        raise InputError(f"object {obj.name!r}: link names are not unique: {names}")
    known = set(names)
    roots = [link.name for link in obj.links if link.parent is None]
    if len(roots) != 1:
        raise InputError(f"object {obj.name!r}: needs exactly one root link (parent None), "
                         f"has {roots}")
    for link in obj.links:
        if link.parent is not None and link.parent not in known:
            raise InputError(f"object {obj.name!r}: link {link.name!r} hangs from unknown link "
                             f"{link.parent!r}")
    for j in obj.joints:
        if j.child not in known or j.parent not in known:
            raise InputError(f"object {obj.name!r}: joint {j.name!r} refers to unknown links")
        if obj.link(j.child).parent != j.parent:
            raise InputError(f"object {obj.name!r}: joint {j.name!r} has parent {j.parent!r} "
                             f"but link {j.child!r} hangs from {obj.link(j.child).parent!r}")
        if j.type not in ("revolute", "continuous", "prismatic"):
            raise InputError(f"object {obj.name!r}: joint {j.name!r} has type {j.type!r}")
        a = np.asarray(j.axis, np.float64)
        if not (np.all(np.isfinite(a)) and np.linalg.norm(a) > 1e-12
                and np.all(np.isfinite(j.origin))):
            raise InputError(f"object {obj.name!r}: joint {j.name!r} needs a finite non-zero "
                             "axis and a finite origin")
        if not (j.lower <= j.upper):
            raise InputError(f"object {obj.name!r}: joint {j.name!r} has lower > upper")
    # every link must reach the root (no cycles through `parent`)
    parent = {link.name: link.parent for link in obj.links}
    for n in names:
        seen = set()
        while n is not None:
            if n in seen:
                raise InputError(f"object {obj.name!r}: links form a cycle through {n!r}")
            seen.add(n)
            n = parent[n]


def _segments(link: Link) -> list:
    """The link's mesh as ``[(visual name, Mesh)]``: one per recorded visual when ``visuals``
    covers the faces exactly, else one visual named after the label (or the link)."""
    mesh = link.mesh
    counts = [int(c) for _, c in link.visuals]
    if not link.visuals or sum(counts) != len(mesh.faces):
        return [("_".join((link.label or link.name).split()), mesh)] if len(mesh.faces) else []
    out, a = [], 0
    for (vname, _), c in zip(link.visuals, counts, strict=True):
        if c:
            f = mesh.faces[a:a + c]
            used, inverse = np.unique(f, return_inverse=True)
            mids = mesh.material_ids[a:a + c]
            mused, minv = np.unique(mids, return_inverse=True)
            out.append((vname, Mesh(mesh.vertices[used], inverse.reshape(-1, 3).astype(np.int64),
                                    minv.astype(np.int32), [mesh.materials[i] for i in mused],
                                    None if mesh.uvs is None else mesh.uvs[a:a + c])))
        a += c
    return out


def _render_urdf(robot: str, links: list, joints: list) -> str:
    """URDF text. ``links``: ``[(name, [(visual name, filename, (3,) xyz)])]``; ``joints``:
    ``[(name, type, parent, child, xyz, rpy or None, axis or None, limits or None)]``."""
    out = ['<?xml version="1.0" ?>', f'<robot name="{_attr(robot)}">']
    for name, visuals in links:
        if not visuals:
            out.append(f'\t<link name="{_attr(name)}"/>')
            continue
        out.append(f'\t<link name="{_attr(name)}">')
        for tag in ("visual", "collision"):
            for vname, filename, xyz in visuals:
                head = f'\t\t<visual name="{_attr(vname)}">' if tag == "visual" else "\t\t<collision>"
                out += [head, f'\t\t\t<origin xyz="{_vec(xyz)}"/>', "\t\t\t<geometry>",
                        f'\t\t\t\t<mesh filename="{_attr(filename)}"/>', "\t\t\t</geometry>",
                        f"\t\t</{tag}>"]
        out.append("\t</link>")
    for name, kind, parent, child, xyz, rpy, axis, limits in joints:
        out.append(f'\t<joint name="{name}" type="{kind}">')
        rpy_attr = f'rpy="{rpy}" ' if rpy else ""
        out.append(f'\t\t<origin {rpy_attr}xyz="{_vec(xyz)}"/>')
        if axis is not None:
            out.append(f'\t\t<axis xyz="{_vec(axis)}"/>')
        out += [f'\t\t<child link="{_attr(child)}"/>', f'\t\t<parent link="{_attr(parent)}"/>']
        if limits is not None:
            out.append(f'\t\t<limit lower="{_num(limits[0], True)}" '
                       f'upper="{_num(limits[1], True)}"/>')
        out.append("\t</joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def _joint_data(joints: list) -> tuple:
    """PartNet-Mobility ``joint`` kind and ``jointData`` of a link's joints (outermost first)."""
    prismatic = [j for j in joints if j.type == "prismatic"]
    rotating = [j for j in joints if j.type != "prismatic"]
    main = (prismatic or rotating)[0]
    data = {"axis": {"origin": [_clean(x) for x in canonical_to_partnet(main.origin[None])[0]],
                     "direction": [_clean(x) for x in canonical_to_partnet(main.axis[None])[0]]}}
    if prismatic:
        limit = {"a": _clean(main.lower), "b": _clean(main.upper), "noLimit": False,
                 "rotates": bool(rotating)}
        if rotating:
            r = rotating[0]
            limit["noRotationLimit"] = r.type == "continuous"
            limit["rotationLimit"] = (0.0 if r.type == "continuous"
                                      else _clean(np.degrees(r.upper - r.lower)))
        data["limit"] = limit
        return "slider", data
    cont = main.type == "continuous"
    data["limit"] = {"a": -180.0 if cont else _clean(np.degrees(main.lower)),
                     "b": 180.0 if cont else _clean(np.degrees(main.upper)), "noLimit": cont}
    return "hinge", data


def write_object(obj: ArticulatedObject, folder, overwrite: bool = False, source=None) -> dict:
    """Write ``obj`` (canonical frame, raw units) as a PartNet-Mobility folder at ``folder``.

    Naming (see :func:`link_name_map`): links keep ``link_N`` names, other names are mapped to
    ``link_<position>``; ``base`` is added as the virtual root, the root link hangs from it by a
    fixed joint with PartNet's root rpy. ``joint_N`` is the joint directly above ``link_N`` (for
    the root: its fixed joint to ``base``); a link with several joints (outermost first in
    ``obj.joints``) gets helper links ``link_N_helper``, ``link_N_helper_2``... between them, and
    its outer joints are numbered after the highest link number, as PartNet does for ``slider+``.
    A non-root link without joints is written with a ``fixed`` joint (loading merges it into its
    parent). In-memory joint names are not kept; the loader reads the written ones.

    ``semantics.txt`` types: root ``free``, rigid ``static``, ``hinge``, ``slider``, ``slider+``
    (slider that also rotates); labels with spaces get underscores. Textures are copied to
    ``textured_objs/images/``: ``Material.texture`` is resolved against ``source`` (the folder
    the object was loaded from) unless it is absolute.

    Refuses to replace an existing non-empty ``folder`` unless ``overwrite``; files are written
    into a temporary sibling folder that is then renamed, so a failed write leaves nothing half
    done. The same object gives byte-identical files. Returns the link name map."""
    _check_object(obj)
    folder = Path(folder)
    _check_output_folder(folder, overwrite)
    rename = link_name_map(obj)
    index = {rename[link.name]: int(_LINK_NAME.match(rename[link.name]).group(1)) for link in obj.links}
    by_new = {rename[link.name]: link for link in obj.links}
    order = sorted(by_new, key=lambda n: index[n])
    joints_of = {n: [j for j in obj.joints if rename[j.child] == n] for n in order}
    next_joint = max(index.values()) + 1

    def p(v) -> np.ndarray:   # canonical (3,) -> PartNet mesh coordinates
        return canonical_to_partnet(np.asarray(v, np.float64)[None])[0]

    # link frames (PartNet mesh coordinates, translation only), parents before children
    frame: dict = {}
    pending = list(order)
    while pending:
        n = next(n for n in pending if by_new[n].parent is None or rename[by_new[n].parent] in frame)
        pending.remove(n)
        js = joints_of[n]
        frame[n] = p(js[-1].origin) if js else (
            np.zeros(3) if by_new[n].parent is None else frame[rename[by_new[n].parent]])

    tmp = _staging_folder(folder)
    try:
        (tmp / MESH_DIR).mkdir()
        urdf_links = [("base", [])]
        urdf_joints = []
        mobility, semantics, textures = [], [], {}
        part_id = 0
        for n in order:
            link = by_new[n]
            segs = _segments(link)
            visuals = []
            for k, (vname, mesh) in enumerate(segs):
                stem = n if len(segs) == 1 else f"{n}-{k}"
                pm = Mesh(canonical_to_partnet(mesh.vertices), mesh.faces, mesh.material_ids,
                          mesh.materials, mesh.uvs)
                tex = [_copy_texture(m.texture, source, tmp, textures, obj.name)
                       for m in mesh.materials]
                write_obj(tmp / MESH_DIR / f"{stem}.obj", pm, f"{stem}.mtl")
                write_mtl(tmp / MESH_DIR / f"{stem}.mtl", mesh.materials, tex)
                visuals.append((vname, f"{MESH_DIR}/{stem}.obj", -frame[n]))
            urdf_links.append((n, visuals))

            js = joints_of[n]
            parent = rename[link.parent] if link.parent is not None else None
            if parent is None:
                urdf_joints.append((f"joint_{index[n]}", "fixed", "base", n, np.zeros(3), ROOT_RPY,
                                    None, None))
            elif not js:
                urdf_joints.append((f"joint_{index[n]}", "fixed", parent, n, np.zeros(3), None,
                                    None, None))
            else:
                helpers = [f"{n}_helper" + ("" if i == 0 else f"_{i + 1}") for i in range(len(js) - 1)]
                chain = [parent] + helpers + [n]
                prev = frame[parent]
                for i, j in enumerate(js):
                    last = i == len(js) - 1
                    if last:
                        jname = f"joint_{index[n]}"
                    else:
                        jname, next_joint = f"joint_{next_joint}", next_joint + 1
                        urdf_links.append((chain[i + 1], []))
                    o = p(j.origin)
                    limits = None if j.type == "continuous" else (j.lower, j.upper)
                    axis = p(j.axis) / np.linalg.norm(j.axis)
                    urdf_joints.append((jname, j.type, chain[i], chain[i + 1], o - prev, None,
                                        axis, limits))
                    prev = o

            if parent is None:
                kind, data = "free", {}
            elif not js:
                kind, data = "static", {}
            else:
                kind, data = _joint_data(js)
            label = "_".join(link.label.split())
            sem_kind = kind + ("+" if kind == "slider" and data["limit"]["rotates"] else "")
            semantics.append(f"{n} {sem_kind} {label}".rstrip())
            parts = []
            for vname, _, _ in visuals:
                parts.append({"id": part_id, "name": vname, "children": []})
                part_id += 1
            mobility.append({"id": index[n], "parent": index[parent] if parent else -1,
                             "joint": kind, "name": label or n, "parts": parts, "jointData": data})

        urdf_joints.sort(key=lambda j: int(j[0].split("_")[1]))
        _write(tmp / URDF, _render_urdf(obj.name, urdf_links, urdf_joints))
        _write(tmp / MOBILITY_JSON, json.dumps(mobility, separators=(",", ":")))
        meta = {k: v for k, v in obj.meta.items() if k != "model_cat"}
        meta["model_cat"] = obj.category
        try:
            _write(tmp / META_JSON, json.dumps(meta, sort_keys=True))
        except TypeError as e:
            raise InputError(f"object {obj.name!r}: meta must be JSON-serialisable ({e})") from None
        _write(tmp / SEMANTICS, "\n".join(semantics) + "\n")
        _replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return rename


def _copy_texture(texture, source, tmp: Path, done: dict, name: str):
    """Copy one texture into ``textured_objs/images/`` (once per source file); the ``map_Kd``
    path relative to the ``.mtl``, or None."""
    if not texture:
        return None
    src = Path(texture) if os.path.isabs(texture) else (Path(source) / texture if source else None)
    if src is None or not src.is_file():
        raise InputError(f"object {name!r}: texture {texture!r} not found; pass source= the "
                         "folder the object was loaded from, or use absolute texture paths")
    key = str(src.resolve())
    if key not in done:
        stem, ext = os.path.splitext(src.name)
        taken = set(done.values())
        out, k = src.name, 0
        while out in taken:
            k += 1
            out = f"{stem}_{k}{ext}"
        (tmp / MESH_DIR / "images").mkdir(exist_ok=True)
        shutil.copyfile(src, tmp / MESH_DIR / "images" / out)
        done[key] = out
    return f"images/{done[key]}"


def _write(path: Path, text: str) -> None:
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)


def _check_output_folder(folder: Path, overwrite: bool) -> None:
    """Refuse an output ``folder`` that is a file, or holds files unless ``overwrite``."""
    if folder.exists() and not folder.is_dir():
        raise ObjectFolderError(folder, "exists and is not a folder; choose another output path")
    if folder.is_dir() and any(folder.iterdir()) and not overwrite:
        raise ObjectFolderError(folder, "exists and is not empty; choose another folder or pass "
                                        "overwrite=True")


def _staging_folder(folder: Path) -> Path:
    """A new hidden sibling of ``folder`` to write into before :func:`_replace`, with the mode a
    plain ``mkdir`` would give (mkdtemp's 0700 would otherwise become the folder's mode)."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    umask = os.umask(0o022)
    os.umask(umask)
    tmp.chmod(0o777 & ~umask)
    return tmp


def _replace(tmp: Path, folder: Path) -> None:
    """Put the finished ``tmp`` folder at ``folder``; an old folder is removed only after the
    new one is in place, and restored if the swap fails."""
    if not folder.exists():
        os.replace(tmp, folder)
        return
    if not any(folder.iterdir()):
        folder.rmdir()
        os.replace(tmp, folder)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.old.", dir=folder.parent))
    old.rmdir()
    os.replace(folder, old)
    try:
        os.replace(tmp, folder)
    except BaseException:
        os.replace(old, folder)
        raise
    shutil.rmtree(old, ignore_errors=True)
