"""Assembling one procedural object: a body (the root link) and moving parts hung from it.

Joint conventions (canonical frame, +Z up, front faces -Y): a positive joint value opens the
part. Revolute parts turn about the outer edge of their outer face (the face that looks the way
the part opens: the front face of a door, the top face of a lid), which keeps an opening part
clear of the body and of its neighbours at any angle:

=====================  =============  ==========================================
hinge                  axis           origin
=====================  =============  ==========================================
left edge of a front   (0, 0, -1)     front face, left edge
right edge of a front  (0, 0, 1)      front face, right edge
bottom edge of front   (1, 0, 0)      front face, bottom edge (oven, dishwasher)
top edge of a front    (-1, 0, 0)     front face, top edge (awning window, flap)
back edge of a lid     (-1, 0, 0)     top face, back edge (box, laptop, toilet)
=====================  =============  ==========================================

Prismatic parts slide along an axis that points out of the body: (0, -1, 0) for drawers.
"""
from __future__ import annotations

import numpy as np

from ...config import Config
from ...geometry.articulated import ArticulatedObject, Joint, Link, Mesh
from .primitives import merge

__all__ = ["DEG", "GenerationError", "ObjectBuilder", "ROOT", "bottom_hinge", "lid_hinge", "side_hinge",
           "top_hinge"]

DEG = np.pi / 180.0
# the body is link_0 and part k is link_k above joint_k, the names PartNet-Mobility folders use
ROOT = "link_0"


class GenerationError(RuntimeError):
    """A drawn object breaks a rule (e.g. no part with 5% of the area); the generator redraws."""


def side_hinge(lo, hi, side: str):
    """(axis, origin) of a front part (bounds ``lo``/``hi`` (3,)) hinged on its ``side`` edge
    ('left' or 'right'), opening outward towards -Y."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if side == "left":
        return np.array([0.0, 0.0, -1.0]), np.array([lo[0], lo[1], lo[2]])
    return np.array([0.0, 0.0, 1.0]), np.array([hi[0], lo[1], lo[2]])


def bottom_hinge(lo, hi):
    """(axis, origin) of a front part hinged on its bottom edge; its top falls towards -Y."""
    return np.array([1.0, 0.0, 0.0]), np.array([lo[0], lo[1], lo[2]])


def top_hinge(lo, hi):
    """(axis, origin) of a front part hinged on its top edge; its bottom swings out to -Y."""
    return np.array([-1.0, 0.0, 0.0]), np.array([lo[0], lo[1], hi[2]])


def lid_hinge(lo, hi, at: str = "top"):
    """(axis, origin) of a lid on top hinged at its back edge; its front rises (+Z). The axis
    runs along the back edge of the lid's top face, or of its bottom (``at="bottom"``: lids
    with a skirt hanging over the body, or domed lids)."""
    return np.array([-1.0, 0.0, 0.0]), np.array([lo[0], hi[1], hi[2] if at == "top" else lo[2]])


class ObjectBuilder:
    """Collects the body pieces and the moving parts of one object, then checks and builds it."""

    def __init__(self, name: str, category: str, body_label: str = "body"):
        self.name = name
        self.category = category
        self.body_label = body_label
        self.body: list = []
        self.parts: list = []  # (label, mesh, joint kwargs, parent)

    def add_body(self, *meshes: Mesh) -> None:
        self.body.extend(meshes)

    def add_part(self, label: str, mesh: Mesh, joint_type: str, axis, origin, lower: float,
                 upper: float, parent: str = ROOT) -> str:
        """Add a moving part; returns its link name (``link_<k>``, k >= 1). Limits in radians
        (revolute) or metres (prismatic); the rest state must lie within them."""
        if not lower <= 0.0 <= upper or not lower < upper:
            raise ValueError(f"joint limits {lower}..{upper} must contain the rest state 0")
        name = f"link_{len(self.parts) + 1}"
        self.parts.append((label, mesh, {"type": joint_type, "axis": np.asarray(axis, float),
                                         "origin": np.asarray(origin, float),
                                         "lower": float(lower), "upper": float(upper)}, parent))
        return name

    def build(self, min_part_area: float = Config().min_part_area) -> ArticulatedObject:
        """The object; raises GenerationError when it has no moving part or none covers
        ``min_part_area`` of the total surface area (the paper's filter)."""
        if not self.parts:
            raise GenerationError(f"{self.category}: no moving part")
        links = [Link(ROOT, merge(self.body), None, self.body_label)]
        joints = []
        for k, (label, mesh, j, parent) in enumerate(self.parts, start=1):
            links.append(Link(f"link_{k}", merge([mesh]), parent, label))
            axis = j["axis"] / np.linalg.norm(j["axis"])
            joints.append(Joint(f"joint_{k}", j["type"], parent, f"link_{k}", axis, j["origin"],
                                j["lower"], j["upper"]))
        areas = np.array([link.mesh.area() for link in links])
        if areas[1:].max() < min_part_area * areas.sum():
            raise GenerationError(f"{self.category}: largest moving part covers "
                                  f"{areas[1:].max() / areas.sum():.1%} of the area")
        return ArticulatedObject(self.name, self.category, links, joints,
                                 meta={"generator": "ca2t_core.procedural"})  # the tag of the format, kept
