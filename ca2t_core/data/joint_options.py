"""Every joint a moving part's geometry allows: the joint randomization of the training data.

A front panel can be a left-, right-, bottom- or top-hinged door or slide out as a drawer front;
a lid can hinge on any of its four edges or slide off; a small part (knob, dial, button) turns
about its own centre line or slides in; a deep part (a drawer) only slides. Drawing the joint of
a part from this list, independently of the category, makes the same mesh appear with different
joints, so that only the image can tell which joint it has.

:func:`allowed_joints` reads the part's axis-aligned box (its whole moving subtree, rest state)
and its given joint, which says which way the part faces out of the body (its *outward*
direction ``n``): the direction a prismatic part opens along, or the direction the centre of a
hinged part first moves. Every returned joint opens with positive values and keeps the part
clear of the body: hinges lie on the edges of the part's outer face (the face looking along
``n``), slides go along ``n`` or, for lids, along the face. numpy only (Blender's Python runs the
renderer, which swaps joints per image).
"""
from __future__ import annotations

import math

import numpy as np

from ..geometry.articulated import Joint

__all__ = ["ALIGNED_DEG", "HINGE_LIMITS_DEG", "MOTION_DEG", "PANEL_RATIO", "SMALL_RATIO", "allowed_joints",
           "outer_plane", "outward_direction", "randomize_joints"]

# A part's given axis must be this close (degrees) to an axis of the frame for the box-based
# alternatives to apply; other parts keep their own joint only.
ALIGNED_DEG = 10.0
# Parts thinner than this share of their smaller face side along n are panels (may hinge).
PANEL_RATIO = 0.6
# Parts whose largest side is under this share of the object's are small (knobs, buttons).
SMALL_RATIO = 0.18
HINGE_LIMITS_DEG = (70.0, 95.0)


# The first motion of a hinged part's centre may lean further from the outward axis (a tall
# panel's centre sits off its hinge's plane).
MOTION_DEG = 35.0


def _snap(v: np.ndarray, tolerance_deg: float = ALIGNED_DEG):
    """(index k, sign s) of the frame axis nearest to the direction ``v``, or None if ``v`` is
    more than ``tolerance_deg`` from every axis (or zero)."""
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        return None
    u = np.asarray(v, float) / n
    k = int(np.argmax(np.abs(u)))
    if abs(u[k]) < math.cos(math.radians(tolerance_deg)):
        return None
    return k, (1.0 if u[k] > 0 else -1.0)


def outer_plane(obj, link: str, k: int, s: float) -> float:
    """Coordinate along axis k of the part's outer face: of the faces looking along ``s e_k``,
    the plane holding the most area (a door's front, not the tip of its handle)."""
    planes = {}
    for name in obj.subtree(link):
        m = obj.link(name).mesh
        if not len(m.faces):
            continue
        t = m.vertices[np.asarray(m.faces).reshape(-1, 3)]
        cr = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        area = 0.5 * np.linalg.norm(cr, axis=1)
        facing = s * cr[:, k] > 0.95 * 2 * area
        for c, a in zip(np.round(t[facing, 0, k], 4), area[facing], strict=True):
            planes[c] = planes.get(c, 0.0) + a
    if not planes:
        v = np.concatenate([obj.link(n).mesh.vertices for n in obj.subtree(link)])
        return float(v[:, k].max() if s > 0 else v[:, k].min())
    return float(max(planes, key=planes.get))


def _subtree_bounds(obj, link: str) -> np.ndarray:
    v = np.concatenate([obj.link(n).mesh.vertices for n in obj.subtree(link)
                        if len(obj.link(n).mesh.vertices)])
    return np.stack([v.min(0), v.max(0)])


def outward_direction(obj, joint: Joint):
    """(k, s): the frame axis ``s * e_k`` the part of ``joint`` faces out along, or None."""
    lo, hi = _subtree_bounds(obj, joint.child)
    centre, size = (lo + hi) / 2.0, float((hi - lo).max())
    if joint.type == "prismatic":
        return _snap(joint.axis)
    if _snap(joint.axis) is None:
        return None
    v = np.cross(joint.axis, centre - joint.origin)
    if np.linalg.norm(v) > 0.15 * size:
        return _snap(v, MOTION_DEG)
    # turns about its own centre line (a knob): out along the axis, away from the body centre
    k, _ = _snap(joint.axis)
    body = obj.bounds()
    side = centre[k] - (body[0][k] + body[1][k]) / 2.0
    return k, (1.0 if side >= 0 else -1.0)


def allowed_joints(obj, joint: Joint, rng: np.random.Generator = None) -> list:
    """Joints the part of ``joint`` may have, ``joint`` itself first (canonical frame, raw
    units, same name, parent and child). ``rng`` draws the limits of the alternatives (their
    midpoints without it)."""
    def draw(lo, hi):
        return float(rng.uniform(lo, hi)) if rng is not None else 0.5 * (lo + hi)

    out = [joint]
    kn = outward_direction(obj, joint)
    if kn is None:
        return out
    k, s = kn
    n = np.zeros(3)
    n[k] = s
    lo, hi = _subtree_bounds(obj, joint.child)
    ext = hi - lo
    t1, t2 = [a for a in range(3) if a != k]
    body = obj.bounds()
    obj_size = float((body[1] - body[0]).max())
    small = float(ext.max()) < SMALL_RATIO * obj_size
    panel = ext[k] < PANEL_RATIO * min(ext[t1], ext[t2])
    outer = outer_plane(obj, joint.child, k, s)
    centre = (lo + hi) / 2.0

    def make(kind, axis, origin, upper):
        return Joint(joint.name, kind, joint.parent, joint.child, np.asarray(axis, float),
                     np.asarray(origin, float), 0.0, float(upper))

    # slide out along n (a drawer front), as far as a drawer of the part's size would; a part
    # that already slides so keeps its own
    if not (joint.type == "prismatic" and np.dot(joint.axis, n) > 0.99):
        out.append(make("prismatic", n, centre, draw(0.35, 0.7) * max(min(ext[t1], ext[t2]), ext[k])))
    if panel and not small:
        # hinge on each edge of the outer face: axis = u x n, u pointing from the edge inwards
        for other in (t2, t1):
            for at_lo in (True, False):
                origin = centre.copy()
                origin[k] = outer
                origin[other] = lo[other] if at_lo else hi[other]
                u = np.zeros(3)
                u[other] = 1.0 if at_lo else -1.0
                out.append(make("revolute", np.cross(u, n), origin,
                                math.radians(draw(*HINGE_LIMITS_DEG))))
        if k == 2:  # a lid: slide off along the face, four ways
            for t in (t1, t2):
                for sign in (1.0, -1.0):
                    d = np.zeros(3)
                    d[t] = sign
                    out.append(make("prismatic", d, centre, draw(0.4, 0.8) * ext[t]))
    if small:
        # a knob or dial turns about its centre line; a button slides in by half its depth
        out.append(make("revolute", n, centre, math.radians(draw(60.0, 170.0))))
        out.append(make("prismatic", -n, centre, 0.5 * ext[k]))
    return out


def randomize_joints(obj, rng: np.random.Generator, share: float = 1.0):
    """``obj`` with each joint of a part hanging from the root replaced, with probability
    ``share``, by one drawn uniformly from :func:`allowed_joints` (the given one included)."""
    root = obj.links[0].name
    joints = []
    for j in obj.joints:
        if j.parent == root and rng.random() < share:
            options = allowed_joints(obj, j, rng)
            j = options[int(rng.integers(len(options)))]
        joints.append(j)
    obj.joints = joints
    return obj
