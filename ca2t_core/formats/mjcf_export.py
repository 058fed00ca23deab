"""MJCF (MuJoCo's XML) export of an articulated object: :func:`write_mjcf`.

``model.xml`` and ``meshes/<link>.obj``: the root link is a body welded to the world, every other
link a child body placed at its joint's axis point with a ``hinge`` (revolute), ``slide``
(prismatic) or unlimited ``hinge`` (continuous) joint, the joint's range as its ``range``, an
explicit ``<inertial>`` (:mod:`ca2t_core.geometry.inertial`) and the link's mesh as a geom, coloured by its
first material. The frame is Blender's world (+Z up, front -Y, one unit = 1 m), as MuJoCo's own
(+Z up, gravity along -Z). Meshes are read with ``inertia="shell"`` so open surface meshes (a
door panel, a lid) compile; the mass properties come from the ``<inertial>`` elements.

Joints are damped (:data:`DAMPING`) so a stepped model settles. Contacts between a link and its
parent are excluded explicitly (``<contact><exclude>``): MuJoCo's parent filter does not apply to
a root welded to the world, and its collision shapes are convex hulls, so a door flush with a
hollow cabinet would otherwise jam against the cabinet's hull.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from ..geometry import inertial as inertia
from ..geometry.articulated import ArticulatedObject, Mesh
from .urdf_export import _num, _translation, _vec, _xml, link_frames

__all__ = ["DAMPING", "MESH_DIR", "MIN_RANGE", "MJCF_NAME", "write_mjcf"]

MJCF_NAME = "model.xml"
MESH_DIR = "meshes"
DAMPING = 1.0   # N m s/rad or N s/m
MIN_RANGE = 1e-6  # rad or m


def write_mjcf(obj: ArticulatedObject, folder, overwrite: bool = False,
               density: float = inertia.DENSITY) -> Path:
    """Write ``obj`` (canonical frame, raw units taken as metres) as an MJCF folder at ``folder``.

    Refuses a non-empty ``folder`` unless ``overwrite``; the folder appears whole or not at all.
    A link with several joints (a screw lid) gets them all in its body, outermost first, at the
    innermost joint's axis point. Returns the path of ``model.xml``."""
    from .partnet import _check_object, _check_output_folder, _replace, _staging_folder
    _check_object(obj)
    folder = Path(folder)
    _check_output_folder(folder, overwrite)
    tmp = _staging_folder(folder)
    try:
        (tmp / MESH_DIR).mkdir()
        with open(tmp / MJCF_NAME, "w", encoding="utf-8", newline="\n") as f:
            f.write(_mjcf(obj, tmp, density))
        _replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder / MJCF_NAME


def _mjcf(obj: ArticulatedObject, tmp: Path, density: float) -> str:
    from .objfile import write_obj
    frames = link_frames(obj)
    names = {link.name: "_".join(link.name.split()) for link in obj.links}
    meshes, materials = [], []
    for link in obj.links:
        mesh = link.mesh.transformed(_translation(-frames[link.name]))
        if len(mesh.faces):
            # Geometry only: MuJoCo colours geoms by <material>, not by .mtl files.
            write_obj(tmp / MESH_DIR / f"{names[link.name]}.obj",
                      Mesh(mesh.vertices, mesh.faces, np.zeros(len(mesh.faces), np.int32), []))
            meshes.append(names[link.name])
            rgb = mesh.materials[0].diffuse if mesh.materials else (0.8, 0.8, 0.8)
            materials.append(f'\t\t<material name="{_xml(names[link.name])}" rgba="{_vec(rgb)} 1"/>')

    def body(link, ind: str) -> list:
        n = names[link.name]
        parent = link.parent
        pos = frames[link.name] - (frames[parent] if parent is not None else 0.0)
        lines = [f'{ind}<body name="{_xml(n)}" pos="{_vec(pos)}">']
        mesh = link.mesh.transformed(_translation(-frames[link.name]))
        info = inertia.link_inertial(mesh.vertices, mesh.faces, density)
        lines.append(f'{ind}\t<inertial pos="{_vec(info.center)}" mass="{_num(info.mass)}" '
                     f'diaginertia="{_vec(info.diagonal)}"/>')
        for j in obj.joints_of(link.name):
            kind = "slide" if j.type == "prismatic" else "hinge"
            jpos = np.asarray(j.origin, np.float64) - frames[link.name]
            limited = j.type != "continuous"
            # MuJoCo needs lower < upper; a joint predicted not to move keeps a hair of range.
            upper = max(float(j.upper), float(j.lower) + MIN_RANGE)
            rng = f' range="{_num(j.lower)} {_num(upper)}"' if limited else ""
            lines.append(f'{ind}\t<joint name="{_xml(j.name)}" type="{kind}" pos="{_vec(jpos)}" '
                         f'axis="{_vec(np.asarray(j.axis) / np.linalg.norm(j.axis))}" '
                         f'limited="{str(limited).lower()}"{rng} damping="{_num(DAMPING)}"/>')
        if n in meshes:
            lines.append(f'{ind}\t<geom name="{_xml(n)}" type="mesh" mesh="{_xml(n)}" '
                         f'material="{_xml(n)}"/>')
        for child in obj.children(link.name):
            lines += body(obj.link(child), ind + "\t")
        lines.append(f"{ind}</body>")
        return lines

    root = next(link for link in obj.links if link.parent is None)
    out = [f'<mujoco model="{_xml(obj.name)}">',
           f'\t<compiler angle="radian" meshdir="{MESH_DIR}" inertiafromgeom="false"/>',
           '\t<option gravity="0 0 -9.81"/>', "\t<asset>",
           *[f'\t\t<mesh name="{_xml(m)}" file="{_xml(m)}.obj" inertia="shell"/>' for m in meshes],
           *materials, "\t</asset>", "\t<worldbody>", *body(root, "\t\t"), "\t</worldbody>"]
    pairs = [(names[link.parent], names[link.name]) for link in obj.links if link.parent is not None]
    if pairs:
        out += ["\t<contact>", *[f'\t\t<exclude body1="{_xml(a)}" body2="{_xml(b)}"/>' for a, b in pairs],
                "\t</contact>"]
    out.append("</mujoco>")
    return "\n".join(out) + "\n"
