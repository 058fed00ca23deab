"""URDF export of an articulated object for simulators and ROS tools: :func:`write_urdf`.

Two frames (``frame=``):

* ``"blender"`` (the default): the URDF's world is Blender's world frame, +Z up, the object's
  front facing -Y, one unit = 1 m. ``model.urdf`` with ``meshes/<link>.obj`` (+ ``.mtl``); every
  link frame is a pure translation to its joint's axis point, so joint ``<axis>`` values read as
  Blender axes (a vertical hinge is ``0 0 1``).
* ``"partnet"``: the PartNet-Mobility layout of :func:`ca2t_core.formats.partnet.write_object`
  (``mobility.urdf``, Y-up ``textured_objs/*.obj``, a ``base`` link with PartNet's root rotation,
  so the URDF's world is Blender's turned -90 degrees about Z), which the project's loader and
  SAPIEN read.

Both carry what strict parsers (ROS's ``urdf_parser_py``, ``yourdfpy``'s ``validate``) and
simulators ask for: ``<limit effort velocity>`` on every moving joint (:data:`EFFORT`,
:data:`VELOCITY`), and an ``<inertial>`` on every link with geometry
(:mod:`ca2t_core.geometry.inertial`: stated density, the inertia of the link's bounding box). Joint limits
are the object's ``Joint.lower`` / ``upper``: for a transfer result, 0 to the predicted magnitude.
"""
from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..geometry import inertial as inertia
from ..geometry.articulated import ArticulatedObject, Mesh
from ..geometry.frame import CANONICAL_TO_PARTNET
from .objfile import unique_material_names, write_mtl, write_obj

__all__ = ["EFFORT", "FRAMES", "MESH_DIR", "URDF_NAME", "VELOCITY", "link_frames", "urdf_path", "write_urdf"]

FRAMES = ("blender", "partnet")
URDF_NAME = "model.urdf"   # the Blender-frame file; the PartNet layout keeps mobility.urdf
MESH_DIR = "meshes"
EFFORT = 100.0     # N m (revolute) or N (prismatic): a household hinge or slide, not a motor spec
VELOCITY = 1.0     # rad/s or m/s


def urdf_path(folder, frame: str = "blender") -> Path:
    """The URDF file :func:`write_urdf` writes in ``folder`` for ``frame``."""
    return Path(folder) / (URDF_NAME if frame == "blender" else "mobility.urdf")


def write_urdf(obj: ArticulatedObject, folder, frame: str = "blender", overwrite: bool = False,
               density: float = inertia.DENSITY, source=None) -> Path:
    """Write ``obj`` (canonical frame, raw units taken as metres) as a URDF folder at ``folder``.

    ``frame``: ``"blender"`` or ``"partnet"`` (see the module docstring). Refuses a non-empty
    ``folder`` unless ``overwrite``; the folder appears whole or not at all. ``source``: where
    relative texture paths are resolved (the folder ``obj`` was loaded from). Returns the URDF path.
    """
    from .partnet import _check_object, _check_output_folder, _staging_folder, write_object
    if frame not in FRAMES:
        raise ValueError(f"URDF frame must be one of {FRAMES}, not {frame!r}")
    _check_object(obj)
    folder = Path(folder)
    if frame == "partnet":
        write_object(obj, folder, overwrite=overwrite, source=source)
        _add_simulation_tags(folder / "mobility.urdf", obj, density)
        return folder / "mobility.urdf"
    _check_output_folder(folder, overwrite)
    tmp = _staging_folder(folder)
    try:
        (tmp / MESH_DIR).mkdir()
        text = _blender_urdf(obj, tmp, density, source)
        with open(tmp / URDF_NAME, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
        from .partnet import _replace
        _replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder / URDF_NAME


# ---- writing ------------------------------------------------------------------------------------


def _num(x: float) -> str:
    x = float(x) + 0.0
    return "0" if x == 0 else repr(round(x, 9))


def _vec(v) -> str:
    return " ".join(_num(x) for x in np.asarray(v, dtype=np.float64).reshape(-1))


def link_frames(obj: ArticulatedObject) -> dict:
    """{link name: (3,) origin of its URDF frame}: its innermost joint's axis point, the parent's
    frame for a link without joints, the world origin for the root."""
    frames: dict = {}
    pending = [link.name for link in obj.links]
    while pending:
        n = next(n for n in pending if obj.link(n).parent is None or obj.link(n).parent in frames)
        pending.remove(n)
        js = obj.joints_of(n)
        parent = obj.link(n).parent
        frames[n] = np.asarray(js[-1].origin, np.float64) if js else (
            np.zeros(3) if parent is None else frames[parent])
    return frames


def _inertial_xml(ind: str, mesh: Mesh, offset, density: float, rotation=None) -> list:
    """``<inertial>`` lines of ``mesh`` (canonical coordinates), its centre moved by ``offset``
    and its axes by ``rotation`` (3, 3) into the link frame."""
    info = inertia.link_inertial(mesh.vertices, mesh.faces, density)
    center, diag = info.center + np.asarray(offset), info.diagonal
    tensor = np.diag(diag)
    if rotation is not None:
        center = rotation @ info.center + np.asarray(offset)
        tensor = rotation @ tensor @ rotation.T
    return [f"{ind}<inertial>", f'{ind}\t<origin xyz="{_vec(center)}" rpy="0 0 0"/>',
            f'{ind}\t<mass value="{_num(info.mass)}"/>',
            f'{ind}\t<inertia ixx="{_num(tensor[0, 0])}" ixy="{_num(tensor[0, 1])}" '
            f'ixz="{_num(tensor[0, 2])}" iyy="{_num(tensor[1, 1])}" iyz="{_num(tensor[1, 2])}" '
            f'izz="{_num(tensor[2, 2])}"/>', f"{ind}</inertial>"]


def _copy_textures(materials, source, tmp: Path) -> list:
    out = []
    for m in materials:
        tex = m.texture
        src = None
        if tex:
            src = Path(tex) if os.path.isabs(tex) else (Path(source) / tex if source else None)
        if src is not None and src.is_file():
            (tmp / MESH_DIR / "images").mkdir(exist_ok=True)
            shutil.copyfile(src, tmp / MESH_DIR / "images" / src.name)
            out.append(f"images/{src.name}")
        else:
            out.append(None)
    return out


def _blender_urdf(obj: ArticulatedObject, tmp: Path, density: float, source) -> str:
    frames = link_frames(obj)
    names = {link.name: "_".join(link.name.split()) for link in obj.links}
    out = ['<?xml version="1.0" ?>', f'<robot name="{_xml(obj.name)}">']
    joints = []
    for link in obj.links:
        n = names[link.name]
        mesh = link.mesh.transformed(_translation(-frames[link.name]))
        out.append(f'\t<link name="{_xml(n)}">')
        if len(mesh.faces):
            write_obj(tmp / MESH_DIR / f"{n}.obj", mesh, f"{n}.mtl")
            write_mtl(tmp / MESH_DIR / f"{n}.mtl", mesh.materials,
                      _copy_textures(mesh.materials, source, tmp))
            out += _inertial_xml("\t\t", mesh, np.zeros(3), density)
            color = mesh.materials[0].diffuse if mesh.materials else (0.8, 0.8, 0.8)
            material = unique_material_names(mesh.materials)[0] if mesh.materials else "default"
            for tag in ("visual", "collision"):
                out += [f"\t\t<{tag}>", '\t\t\t<origin xyz="0 0 0" rpy="0 0 0"/>', "\t\t\t<geometry>",
                        f'\t\t\t\t<mesh filename="{MESH_DIR}/{_xml(n)}.obj"/>', "\t\t\t</geometry>"]
                if tag == "visual":
                    out += [f'\t\t\t<material name="{_xml(n)}_{_xml(material)}">',
                            f'\t\t\t\t<color rgba="{_vec(color)} 1"/>', "\t\t\t</material>"]
                out.append(f"\t\t</{tag}>")
        out.append("\t</link>")
        js = obj.joints_of(link.name)
        if link.parent is None or not js:
            if link.parent is not None:
                joints.append((f"{n}_fixed", "fixed", names[link.parent], n,
                               frames[link.name] - frames[link.parent], None, None))
            continue
        chain = [names[link.parent]] + [f"{n}_helper" + ("" if i == 0 else f"_{i + 1}")
                                        for i in range(len(js) - 1)] + [n]
        prev = frames[link.parent]
        for i, j in enumerate(js):
            if i < len(js) - 1:  # a link between two joints: no geometry, a tiny mass
                out += [f'\t<link name="{_xml(chain[i + 1])}">',
                        *_inertial_xml("\t\t", Mesh.empty(), np.zeros(3), density), "\t</link>"]
            limits = None if j.type == "continuous" else (j.lower, j.upper)
            joints.append((_xml(j.name), j.type, chain[i], chain[i + 1], j.origin - prev,
                           np.asarray(j.axis) / np.linalg.norm(j.axis), limits))
            prev = np.asarray(j.origin, np.float64)
    for name, kind, parent, child, xyz, axis, limits in joints:
        out += [f'\t<joint name="{name}" type="{kind}">', f'\t\t<origin xyz="{_vec(xyz)}" rpy="0 0 0"/>',
                f'\t\t<parent link="{_xml(parent)}"/>', f'\t\t<child link="{_xml(child)}"/>']
        if axis is not None:
            out.append(f'\t\t<axis xyz="{_vec(axis)}"/>')
        if kind != "fixed":
            bounds = "" if limits is None else f'lower="{_num(limits[0])}" upper="{_num(limits[1])}" '
            out.append(f'\t\t<limit {bounds}effort="{_num(EFFORT)}" velocity="{_num(VELOCITY)}"/>')
        out.append("\t</joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def _translation(t) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m


def _xml(s: str) -> str:
    return (str(s).replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            .replace(">", "&gt;"))


# ---- the PartNet-Mobility layout, made strict-parser ready ----------------------------------------


def _add_simulation_tags(path: Path, obj: ArticulatedObject, density: float) -> None:
    """Add effort/velocity to every ``<limit>`` (and a ``<limit>`` to continuous joints) and an
    ``<inertial>`` to every link with visuals of the PartNet-Mobility URDF at ``path``.

    The writer's link frames are translations in PartNet mesh coordinates, its visuals offset by
    ``-frame``, so a link's inertial is its canonical-frame inertial turned into mesh coordinates
    and moved by the visual offset."""
    from .partnet import link_name_map
    rename = link_name_map(obj)
    meshes = {rename[link.name]: link.mesh for link in obj.links}
    tree = ET.parse(path)
    root = tree.getroot()
    rot = CANONICAL_TO_PARTNET[:3, :3]
    for link in root.findall("link"):
        visual = link.find("visual")
        mesh = meshes.get(link.get("name"))
        if visual is None or mesh is None or not len(mesh.faces):
            continue
        offset = np.array([float(x) for x in visual.find("origin").get("xyz").split()])
        lines = _inertial_xml("", mesh, offset, density, rotation=rot)
        element = ET.fromstring("".join(lines))
        element.text, element.tail = "\n\t\t\t", "\n\t\t"
        for k, child in enumerate(element):
            child.tail = "\n\t\t\t" if k < len(element) - 1 else "\n\t\t"
        link.insert(0, element)
        link.text = "\n\t\t"
    for joint in root.findall("joint"):
        if joint.get("type") == "fixed":
            continue
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit")
            limit.tail = "\n\t"
        limit.set("effort", _num(EFFORT))
        limit.set("velocity", _num(VELOCITY))
    tree.write(path, encoding="utf-8", xml_declaration=True)
