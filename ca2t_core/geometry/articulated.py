"""Articulated objects in memory: links with meshes and materials, joints between them.

Everything here is in the canonical object frame (``docs/conventions.md``: +Z up, front faces -Y) and in
the object's raw units (before normalization to the unit box). The PartNet-Mobility loader and
writer (``ca2t_core.formats.partnet``) and the procedural generator (``ca2t_core.data.procedural``) produce and
consume these types; the renderer and the dataset code read them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .motion import PRISMATIC, REVOLUTE, MotionParams

__all__ = ["ArticulatedObject", "JOINT_TYPES", "Joint", "Link", "Material", "Mesh"]

JOINT_TYPES = ("revolute", "continuous", "prismatic")


@dataclass
class Material:
    """A surface material as an ``.mtl`` describes it.

    ``diffuse``: Kd, RGB in [0, 1]; ``roughness``: [0, 1] (from Ns when read from an .mtl);
    ``texture``: a path relative to the object folder (``textured_objs/images/...``) or None.
    """

    name: str
    diffuse: tuple = (0.8, 0.8, 0.8)
    roughness: float = 0.5
    opacity: float = 1.0
    texture: str | None = None


@dataclass
class Mesh:
    """A triangle mesh: ``vertices`` (V, 3) float64, ``faces`` (F, 3) int64, ``material_ids``
    (F,) int32 indexing ``materials``, optional ``uvs`` (F, 3, 2) float32 per face corner."""

    vertices: np.ndarray
    faces: np.ndarray
    material_ids: np.ndarray
    materials: list = field(default_factory=list)
    uvs: np.ndarray | None = None

    @staticmethod
    def empty() -> Mesh:
        return Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int32), [])

    @staticmethod
    def concatenate(meshes: list) -> Mesh:
        """One mesh from many; materials are concatenated and re-indexed, uvs kept when all have them."""
        meshes = [m for m in meshes if len(m.faces)]
        if not meshes:
            return Mesh.empty()
        verts, faces, mids, mats, uvs = [], [], [], [], []
        v_off = 0
        for m in meshes:
            verts.append(m.vertices)
            faces.append(m.faces + v_off)
            mids.append(m.material_ids + len(mats))
            mats.extend(m.materials)
            uvs.append(m.uvs)
            v_off += len(m.vertices)
        all_uv = None if any(u is None for u in uvs) else np.concatenate(uvs).astype(np.float32)
        return Mesh(np.concatenate(verts).astype(np.float64), np.concatenate(faces).astype(np.int64),
                    np.concatenate(mids).astype(np.int32), mats, all_uv)

    def transformed(self, matrix: np.ndarray) -> Mesh:
        """This mesh with its vertices moved by a (4, 4) transform."""
        v = self.vertices @ matrix[:3, :3].T + matrix[:3, 3]
        return Mesh(v, self.faces, self.material_ids, self.materials, self.uvs)

    def area(self) -> float:
        if len(self.faces) == 0:
            return 0.0
        t = self.vertices[self.faces]
        return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


@dataclass
class Link:
    """A rigid part. ``parent`` is the link it hangs from (None for the root), after fixed joints
    were merged into their parent and joint-less helper links collapsed. ``label`` is the
    semantic name (``door``, ``drawer``, ``lid``...) from ``semantics.txt``. ``visuals``: the
    URDF visuals concatenated in ``mesh``, in face order, as ``(name, face count)`` pairs (empty
    when unknown; the PartNet-Mobility writer then writes the mesh as one visual)."""

    name: str
    mesh: Mesh
    parent: str | None = None
    label: str = ""
    visuals: list = field(default_factory=list)


@dataclass
class Joint:
    """A movable joint that moves ``child`` (and the links below it) relative to ``parent``.

    ``type``: ``revolute``, ``continuous`` or ``prismatic``; ``axis``: unit (3,) and ``origin``:
    (3,) a point on the axis, both in the canonical frame at rest; ``lower``/``upper``: limits in
    radians (revolute) or raw length units (prismatic); continuous joints have -pi..pi.
    Values are relative to the rest state the meshes are in (0 = as stored).
    """

    name: str
    type: str
    parent: str
    child: str
    axis: np.ndarray
    origin: np.ndarray
    lower: float
    upper: float

    def motion(self, value: float) -> MotionParams:
        """The motion of the child at joint value ``value``; continuous counts as revolute."""
        kind = PRISMATIC if self.type == "prismatic" else REVOLUTE
        return MotionParams(kind, self.axis, self.origin, value)


@dataclass
class ArticulatedObject:
    """An object: its links, its movable joints, its category and its folder name."""

    name: str
    category: str
    links: list
    joints: list
    meta: dict = field(default_factory=dict)

    def link(self, name: str) -> Link:
        for link in self.links:
            if link.name == name:
                return link
        raise KeyError(f"object {self.name!r} has no link {name!r}")

    def children(self, name: str) -> list:
        return [link.name for link in self.links if link.parent == name]

    def subtree(self, name: str) -> list:
        """``name`` and every link below it: what moves when ``name``'s joint moves."""
        out, stack = [], [name]
        while stack:
            n = stack.pop()
            out.append(n)
            stack.extend(self.children(n))
        return out

    def joints_of(self, child: str) -> list:
        return [j for j in self.joints if j.child == child]

    def movable_links(self) -> list:
        """Names of links that have at least one movable joint, in link order."""
        moving = {j.child for j in self.joints}
        return [link.name for link in self.links if link.name in moving]

    def mesh(self, motions: dict | None = None) -> Mesh:
        """All links in one mesh; ``motions`` maps a link name to a MotionParams applied to its
        subtree (raw units), e.g. ``{"link_2": joint.motion(0.6)}``."""
        matrices = {link.name: np.eye(4) for link in self.links}
        for name, motion in (motions or {}).items():
            m = motion.matrix()
            for n in self.subtree(name):
                matrices[n] = m @ matrices[n]
        return Mesh.concatenate([link.mesh.transformed(matrices[link.name]) for link in self.links])

    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounding box of the rest state."""
        v = np.concatenate([link.mesh.vertices for link in self.links if len(link.mesh.vertices)])
        return np.stack([v.min(0), v.max(0)])
