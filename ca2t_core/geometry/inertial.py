"""Mass properties of a link for simulator exports (URDF ``<inertial>``, MJCF ``<inertial>``).

A transferred part is a surface mesh of unknown material, so the numbers are a stated, plausible
guess rather than a measurement: scene units are taken as metres; a closed mesh (every edge shared
by exactly two triangles) weighs :data:`DENSITY` kg/m^3 times its enclosed volume, an open one
:data:`SHEET_DENSITY` kg/m^2 times its area (a 1 cm board of the same material); the inertia is
that of a solid box filling the link's axis-aligned bounding box, about the box centre, which is
also the centre of mass. Simulators need positive, consistent numbers more than exact ones, and a
box's principal moments always satisfy the triangle inequality.

Only numpy: Blender's own Python imports this module.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DENSITY", "Inertial", "MIN_EXTENT", "MIN_MASS", "SHEET_DENSITY", "enclosed_volume", "is_closed",
           "link_inertial", "surface_area"]

DENSITY = 600.0        # kg/m^3 (wood)
SHEET_DENSITY = 6.0    # kg/m^2 (1 cm of the same)
MIN_MASS = 1e-3        # kg: a tiny part still gets a mass a solver can invert
MIN_EXTENT = 1e-3      # m: a flat part still gets a box with three positive moments


@dataclass(frozen=True)
class Inertial:
    """``mass`` (kg), ``center`` (3,) centre of mass in the mesh's frame (m), ``diagonal`` (3,)
    principal moments (kg m^2) about ``center`` along the frame's axes."""

    mass: float
    center: np.ndarray
    diagonal: np.ndarray


def is_closed(faces) -> bool:
    """True when every undirected edge of ``faces`` (F, 3) int is used by exactly two faces."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0:
        return False
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def enclosed_volume(vertices, faces) -> float:
    """|signed volume| (m^3) of a closed triangle mesh, by the divergence theorem."""
    t = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]
    return float(abs(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum()) / 6.0)


def surface_area(vertices, faces) -> float:
    t = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64).reshape(-1, 3)]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def link_inertial(vertices, faces, density: float = DENSITY,
                  sheet_density: float = SHEET_DENSITY) -> Inertial:
    """The :class:`Inertial` of one link's mesh, ``vertices`` (V, 3) in metres, ``faces`` (F, 3).

    A link without geometry (a helper between two joints) gets :data:`MIN_MASS` in a
    :data:`MIN_EXTENT` box at the frame origin."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) == 0 or len(v) == 0:
        d = MIN_MASS * 2 * MIN_EXTENT ** 2 / 12.0
        return Inertial(MIN_MASS, np.zeros(3), np.full(3, d))
    volume = enclosed_volume(v, f) if is_closed(f) else 0.0
    mass = density * volume if volume > 0 else sheet_density * surface_area(v, f)
    mass = max(float(mass), MIN_MASS)
    lo, hi = v[f.ravel()].min(0), v[f.ravel()].max(0)
    x, y, z = np.maximum(hi - lo, MIN_EXTENT)
    diagonal = mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])
    return Inertial(mass, (lo + hi) / 2.0, diagonal)
