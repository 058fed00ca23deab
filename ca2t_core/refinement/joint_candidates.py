"""Joint candidates from geometry: where a moving part can hinge or slide, given its body.

A person fixing a predicted joint does not think in free numbers: a door hinges on one of its
edges, a drawer slides along one of its box axes, a knob turns about its own centre, and the part
never passes through the body. This module turns that into a finite list of joints for one part:

- :func:`oriented_box`: the part's box in the normalized frame; the object's own axes when the
  part is (nearly) aligned with them (procedural and most modelled furniture), else its PCA box.
- :class:`BodyGrid`: a voxel grid of the rest-state object (body and part together, so the part
  closes the opening it covers) with the cells inside the closed shell (flood fill from outside)
  and the cells next to the body's surface.
- :func:`joint_candidates`: revolute about each of the box's 12 edge lines, the 4 edges of its main
  face plane (:func:`slab_edge_lines`: a door's own edges when a handle or a lip widens its box),
  the 3 lines through where it meets the body (:func:`attachment_lines`: levers, spouts), the
  edges of the frame a panel hangs in (:func:`frame_edge_lines`: a door whose hinge sits on its
  frame's face, off the door's own box), the 4 edges of a thick part's mid-section
  (:func:`mid_plane_lines`: a domed lid hinged at its rim) and the 3 lines through its centre
  (dials, knobs), prismatic along each box axis (small parts may be pressed into their
  housing); every one in both directions,
  each with the share of the part's points the motion drives into the body (:meth:`BodyGrid.penetration`)
  and, for edges, how much of the edge lies along the body (``contact``).

Points only (the rest-state surface samples the network already uses), so the same code serves a
user's mesh and a rendered dataset's stored points. numpy only; one grid is a few milliseconds.
The tuning values are the fields of :class:`CandidateSettings` (defaults: the constants below),
which ``RefineSettings.candidates`` carries.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.motion import PRISMATIC, REVOLUTE, MotionParams, apply_motion
from ..geometry.neighbours import within

__all__ = ["ATTACH_RADIUS", "BodyGrid", "CandidateSettings", "DEFAULT_CANDIDATES", "DEFAULT_MAGNITUDE", "EDGE_KINDS",
           "EXTRA_LINE_MERGE", "FRAME_ALIGNED_SLACK", "FRAME_INSET", "FRAME_MIN_POINTS", "FRAME_PROUD", "FRAME_REACH",
           "GRID_CELLS", "GRID_PAD", "JointCandidate", "MID_PLANE_MIN_HALF", "PANEL_SHARE", "PENETRATION_FRACTIONS",
           "PENETRATION_LIMIT", "PENETRATION_POINTS", "PLANE_BIN", "PLANE_MIN_SHARE", "PartBox", "SAME_LINE",
           "SLIDE_PENETRATION_LIMIT", "SMALL_PART", "attachment_lines", "frame_edge_lines", "joint_candidates",
           "mid_plane_lines", "oriented_box",
           "slab_edge_lines"]

GRID_CELLS = 28              # cells along the grid's longest side (object + margin): about 0.08 in the
                             # unit box, coarse enough that a few thousand samples close the shell
GRID_PAD = 0.6               # grid margin around the object, normalized units (parts leave it when moved)
FRAME_ALIGNED_SLACK = 1.3    # keep the frame-aligned box unless the PCA box is this much smaller
PENETRATION_FRACTIONS = (0.25, 0.5, 0.75, 1.0)  # shares of the magnitude at which the part is tested
PENETRATION_LIMIT = 0.08     # a candidate driving more than this share of points into the body is dropped
# ... for a slide (tested against the body's own cells, sliding along a surface allowed): on 300
# held-out procedural images (generator seed 424242, true magnitudes) 0.15 keeps 98.7% of the
# true slides (0.08: 91.7%; the proximity test of before kept 84%) and still blocks 25% of the
# reversed ones; the critic sorts out the rest.
SLIDE_PENETRATION_LIMIT = 0.15
SMALL_PART = 0.18            # parts whose largest side is under this (normalized) are buttons, knobs:
                             # a slide may press them into their housing (joint_options.SMALL_RATIO)
PLANE_BIN = 0.01             # bin (normalized units) of the histogram that finds a part's main face plane
PLANE_MIN_SHARE = 0.2        # the main plane must hold this share of the part's points
ATTACH_RADIUS = 0.03         # part points this close to the body are where the part is attached
PENETRATION_POINTS = 192     # part points tested (evenly strided), enough for a share of a few percent
DEFAULT_MAGNITUDE = {REVOLUTE: np.radians(60.0), PRISMATIC: 0.25}  # when the prediction is of the other type
SAME_LINE = 0.01             # lines of one direction closer than this (normalized units) are listed once
# A panel (a door, a lid): its thinnest box side is under this share of its next thinnest
# (joint_options.PANEL_RATIO). Its frame: body points up to FRAME_REACH beyond a side of the panel's
# box (or FRAME_INSET inside it: a frame the door overlaps), at least FRAME_MIN_POINTS of them; a
# frame face standing more than FRAME_PROUD in front of (or behind) the panel's face there gives
# the line along its edge nearest the panel, where an inset door's hinge sits.
PANEL_SHARE = 0.6
FRAME_REACH = 0.12
FRAME_INSET = 0.03
FRAME_MIN_POINTS = 10
FRAME_PROUD = 0.02
# A part thicker than twice this (normalized) also gets the edges of its mid-section: the box's
# edges are further than this from a hinge at the middle of its side.
MID_PLANE_MIN_HALF = 0.04
# A frame or mid-section line this close to an earlier line of the same direction adds nothing a
# hinge within the success tolerance (0.05) would need, only work: it is left out.
EXTRA_LINE_MERGE = 0.03
# Kinds of hinge lines whose contact with the body is measured (``JointCandidate.contact``).
EDGE_KINDS = ("edge", "slab", "frame", "mid")


@dataclass(frozen=True)
class CandidateSettings:
    """The tuning values of :func:`joint_candidates`, one field per constant above (same
    meaning and unit): the grid (``grid_cells``, ``grid_pad``), the box (``frame_aligned_slack``),
    the penetration test (``penetration_fractions``, ``penetration_points``, ``penetration_limit``,
    ``slide_penetration_limit``, ``small_part``), the slab and attachment lines (``plane_bin``,
    ``plane_min_share``, ``attach_radius``), the magnitudes tested for the type the prediction is
    not (``default_revolute`` radians, ``default_prismatic`` normalized units), ``same_line``, and the
    frame and mid-section lines (``panel_share``, ``frame_reach``, ``frame_inset``,
    ``frame_min_points``, ``frame_proud``, ``mid_plane_min_half``, ``extra_line_merge``)."""

    grid_cells: int = GRID_CELLS
    grid_pad: float = GRID_PAD
    frame_aligned_slack: float = FRAME_ALIGNED_SLACK
    penetration_fractions: tuple = PENETRATION_FRACTIONS
    penetration_points: int = PENETRATION_POINTS
    penetration_limit: float = PENETRATION_LIMIT
    slide_penetration_limit: float = SLIDE_PENETRATION_LIMIT
    small_part: float = SMALL_PART
    plane_bin: float = PLANE_BIN
    plane_min_share: float = PLANE_MIN_SHARE
    attach_radius: float = ATTACH_RADIUS
    default_revolute: float = float(DEFAULT_MAGNITUDE[REVOLUTE])
    default_prismatic: float = float(DEFAULT_MAGNITUDE[PRISMATIC])
    same_line: float = SAME_LINE
    panel_share: float = PANEL_SHARE
    frame_reach: float = FRAME_REACH
    frame_inset: float = FRAME_INSET
    frame_min_points: int = FRAME_MIN_POINTS
    frame_proud: float = FRAME_PROUD
    mid_plane_min_half: float = MID_PLANE_MIN_HALF
    extra_line_merge: float = EXTRA_LINE_MERGE


DEFAULT_CANDIDATES = CandidateSettings()


@dataclass(frozen=True)
class PartBox:
    """An oriented box: ``center`` (3,), ``axes`` (3, 3) one unit axis per row, ``half`` (3,) half
    extents along them; normalized units."""

    center: np.ndarray
    axes: np.ndarray
    half: np.ndarray

    def edge_lines(self):
        """The 12 edges as (point (3,), direction (3,), half length) triples: 4 per box axis."""
        out = []
        for k in range(3):
            i, j = [a for a in range(3) if a != k]
            for si in (-1.0, 1.0):
                for sj in (-1.0, 1.0):
                    p = self.center + si * self.half[i] * self.axes[i] + sj * self.half[j] * self.axes[j]
                    out.append((p, self.axes[k].copy(), float(self.half[k])))
        return out


def oriented_box(points, slack: float = FRAME_ALIGNED_SLACK) -> PartBox:
    """The box of (N, 3) points: frame-aligned unless the PCA box is clearly tighter.

    Volumes are compared with a small thickness floor (a flat door has zero volume).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lo, hi = p.min(0), p.max(0)
    aligned = PartBox((lo + hi) / 2.0, np.eye(3), (hi - lo) / 2.0)
    if len(p) < 4:
        return aligned
    _, _, vt = np.linalg.svd(p - p.mean(0), full_matrices=False)
    local = p @ vt.T
    llo, lhi = local.min(0), local.max(0)
    floor = 0.01

    def volume(half):
        return float(np.prod(np.maximum(2.0 * half, floor)))
    pca = PartBox(((llo + lhi) / 2.0) @ vt, vt, (lhi - llo) / 2.0)
    return pca if volume(pca.half) * slack < volume(aligned.half) else aligned


_SHELLS = {}   # (cells, pad, point count, hash of the sorted points) -> (lo, h, shape, inside)


class BodyGrid:
    """Voxel occupancy of the rest-state object around one moving part.

    ``body_points`` (B, 3) and ``part_points`` (M, 3), normalized frame. ``inside``: cells enclosed
    by the object's shell (not reachable from the grid's border through empty cells), minus the
    shell itself; ``near_body``: cells holding a body point or next to one. Calibrated on
    procedural objects: 1% of true joints exceed :data:`PENETRATION_LIMIT`, half of the
    reversed ones do.
    """

    def __init__(self, body_points, part_points, cells: int = GRID_CELLS, pad: float = GRID_PAD):
        body = np.asarray(body_points, dtype=np.float64).reshape(-1, 3)
        part = np.asarray(part_points, dtype=np.float64).reshape(-1, 3)
        allp = np.concatenate([body, part])
        # The shell and its inside depend on all the points only, not on which are the part:
        # refinement asks for one grid per candidate part set of the same object.
        key = (cells, pad, len(allp), hash(np.sort(allp, axis=0).tobytes()))
        if key not in _SHELLS:
            lo = allp.min(0) - pad
            h = float((allp.max(0) + pad - lo).max()) / cells
            shape = tuple(np.ceil((allp.max(0) + pad - lo) / h).astype(int) + 1)
            self.lo, self.h, self.shape = lo, h, shape
            shell = _dilate(self._occupancy(allp), 1)
            if len(_SHELLS) >= 8:
                _SHELLS.pop(next(iter(_SHELLS)))
            _SHELLS[key] = (lo, h, shape, ~_outside(shell) & ~shell)
        self.lo, self.h, self.shape, self.inside = _SHELLS[key]
        self.body = self._occupancy(body) if len(body) else np.zeros(self.shape, bool)
        self.body_points = body
        self._normals = None
        self.near_body = _dilate(self.body, 1)

    def _cells(self, points):
        idx = np.floor((np.asarray(points, dtype=np.float64) - self.lo) / self.h).astype(np.int64)
        ok = np.all((idx >= 0) & (idx < np.array(self.shape)), axis=1)
        return idx, ok

    def _occupancy(self, points) -> np.ndarray:
        g = np.zeros(self.shape, bool)
        idx, ok = self._cells(points)
        g[idx[ok, 0], idx[ok, 1], idx[ok, 2]] = True
        return g

    def lookup(self, grid: np.ndarray, points) -> np.ndarray:
        """(N,) bool: ``grid`` at the cells of (N, 3) points (False outside the grid)."""
        idx, ok = self._cells(points)
        out = np.zeros(len(idx), bool)
        out[ok] = grid[idx[ok, 0], idx[ok, 1], idx[ok, 2]]
        return out

    def penetration(self, part_points, motion: MotionParams, fractions=PENETRATION_FRACTIONS) -> float:
        """Largest share, over ``fractions`` of the magnitude, of the part's (M, 3) points that the
        motion takes into the body: into the enclosed inside when they were not inside at rest,
        or next to the body's surface when they were not at rest. A slide is tested against the
        body's own cells, not the cells next to them: a sash or a lid slides along the frame or
        the top it touches, and only crossing a surface (or entering the closed inside) blocks it."""
        p = np.asarray(part_points, dtype=np.float64).reshape(-1, 3)
        if len(p) == 0:
            return 0.0
        surface = self.body if motion.type == PRISMATIC else self.near_body
        inside0 = self.lookup(self.inside, p)
        near0 = self.lookup(surface, p)
        # every fraction in one lookup: (F * M, 3)
        q = np.concatenate([apply_motion(p, motion, t) for t in fractions])
        hit = self.lookup(surface, q) & ~np.tile(near0, len(fractions))
        if motion.type == PRISMATIC and hit.any():
            hit[hit] = ~self.along_surface(q[hit], motion.axis)
        bad = (self.lookup(self.inside, q) & ~np.tile(inside0, len(fractions))) | hit
        return float(bad.reshape(len(fractions), -1).mean(1).max())

    def along_surface(self, points, direction) -> np.ndarray:
        """(N,) bool: the body's surface in the cell of each of (N, 3) ``points`` is parallel to
        ``direction`` (its normal at over 60 degrees to it): a slide there runs along the
        surface, as a sash along its frame or over the pane beside it, and crosses nothing."""
        if self._normals is None:
            self._normals = self._cell_normals()
        idx, ok = self._cells(points)
        out = np.zeros(len(idx), bool)
        n = self._normals[idx[ok, 0], idx[ok, 1], idx[ok, 2]]
        out[ok] = np.abs(n @ np.asarray(direction, dtype=np.float64)) < 0.5
        return out

    def _cell_normals(self) -> np.ndarray:
        """(X, Y, Z, 3) the body's surface normal in each cell: the least-spread direction of its
        points in the cell and the 26 around it (zero where fewer than 4)."""
        idx, ok = self._cells(self.body_points)
        p, idx = self.body_points[ok], idx[ok]
        flat = np.ravel_multi_index(idx.T, self.shape)
        size = int(np.prod(self.shape))
        n = np.bincount(flat, minlength=size).astype(np.float64)
        s1 = np.stack([np.bincount(flat, p[:, a], size) for a in range(3)], -1)
        s2 = np.stack([np.bincount(flat, p[:, a] * p[:, b], size) for a in range(3) for b in range(3)], -1)
        grids = [g.reshape(self.shape + g.shape[1:]) for g in (n, s1, s2)]
        summed = []
        for g in grids:   # box-sum over the 3x3x3 neighbourhood
            acc = g.copy()
            for axis in range(3):
                shifted = np.zeros_like(acc)
                sl = [slice(None)] * acc.ndim
                a, b = list(sl), list(sl)
                a[axis], b[axis] = slice(1, None), slice(None, -1)
                shifted[tuple(a)] += acc[tuple(b)]
                shifted[tuple(b)] += acc[tuple(a)]
                acc = acc + shifted
            summed.append(acc)
        cnt, m1, m2 = summed
        safe = np.maximum(cnt, 1.0)[..., None]
        mean = m1 / safe
        cov = m2.reshape(self.shape + (3, 3)) / safe[..., None] - mean[..., :, None] * mean[..., None, :]
        normals = np.zeros(self.shape + (3,))
        has = cnt >= 4
        if has.any():
            _, vec = np.linalg.eigh(cov[has])
            normals[has] = vec[:, :, 0]
        return normals


def _dilate(g: np.ndarray, steps: int) -> np.ndarray:
    """6-neighbour dilation of a bool grid ``steps`` times."""
    out = g.copy()
    for _ in range(steps):
        d = out.copy()
        d[1:] |= out[:-1]
        d[:-1] |= out[1:]
        d[:, 1:] |= out[:, :-1]
        d[:, :-1] |= out[:, 1:]
        d[:, :, 1:] |= out[:, :, :-1]
        d[:, :, :-1] |= out[:, :, 1:]
        out = d
    return out


def _outside(shell: np.ndarray) -> np.ndarray:
    """(X, Y, Z) bool: the empty cells of a bool grid that the grid's border reaches in steps
    between 6-neighbours that are both empty; the rest is the shell and what it encloses (what
    ``scipy.ndimage.binary_fill_holes`` fills, the same cells).

    Reached cells spread along each axis in turn, a whole run of empty cells between two shell
    cells at once, until a round of the three axes reaches nothing new: a few rounds for a
    furniture shell, where a cell-by-cell flood takes as many steps as the grid is wide."""
    free = ~shell
    reach = np.zeros_like(free)
    for axis in range(3):
        for end in (0, -1):
            face = [slice(None)] * 3
            face[axis] = end
            reach[tuple(face)] = free[tuple(face)]
    runs = []   # per axis: (X, Y, Z) id of each cell's run of empty cells along it, and the id count
    for axis in range(3):
        along = np.moveaxis(shell, axis, -1)
        ids = np.cumsum(along, axis=-1, dtype=np.int64)    # a shell cell starts the next run
        ids += np.arange(along[..., 0].size, dtype=np.int64).reshape(along.shape[:-1] + (1,)) * (along.shape[-1] + 1)
        runs.append((np.moveaxis(ids, -1, axis), along[..., 0].size * (along.shape[-1] + 1)))
    count = int(reach.sum())
    while True:
        for ids, n in runs:
            reached = np.zeros(n, bool)
            reached[ids[reach]] = True
            reach = reached[ids] & free
        new = int(reach.sum())
        if new == count:
            return reach
        count = new


@dataclass(frozen=True)
class JointCandidate:
    """One geometric joint of a part. ``motion``: axis in the direction whose positive magnitude
    is tested, origin on the line, magnitude the one tested; ``kind``: "edge", "centre" or
    "slide" ("slab": an edge of the part's main face plane; "attach": a line through where the
    part meets the body; "frame": an edge of the frame a panel hangs in; "mid": an edge of a
    thick part's mid-section); ``contact``: share of an edge's length along the body (0 for the
    others); ``penetration``: :meth:`BodyGrid.penetration` of the motion, ``limit`` the share
    above which it is blocked."""

    motion: MotionParams
    kind: str
    contact: float
    penetration: float
    limit: float = PENETRATION_LIMIT

    @property
    def blocked(self) -> bool:
        return self.penetration > self.limit


def joint_candidates(part_points, body_points, magnitudes=None, grid: BodyGrid = None,
                     settings: CandidateSettings = DEFAULT_CANDIDATES) -> list:
    """Every candidate joint of a part, in both directions, with its penetration and contact.

    ``part_points`` (M, 3), ``body_points`` (B, 3): rest-state samples in the normalized frame.
    ``magnitudes``: {type: magnitude} tested per type (radians, normalized units; positive),
    default ``settings.default_revolute`` / ``default_prismatic``. Lines closer than
    ``settings.same_line`` to an earlier one with the same direction (a flat part's coincident
    edges) are listed once, frame and mid-section lines closer than ``settings.extra_line_merge``
    to an earlier one left out. Returns 76 revolute + 6 prismatic candidates at most, blocked ones
    included (see :attr:`JointCandidate.blocked`). ``settings``: :class:`CandidateSettings` (a
    given ``grid`` keeps its own cells and pad).
    """
    part = np.asarray(part_points, dtype=np.float64).reshape(-1, 3)
    tested = part[::max(1, len(part) // settings.penetration_points)]
    mags = {REVOLUTE: settings.default_revolute, PRISMATIC: settings.default_prismatic}
    mags.update({k: abs(float(v)) for k, v in (magnitudes or {}).items() if v and np.isfinite(v)})
    grid = grid or BodyGrid(body_points, part, settings.grid_cells, settings.grid_pad)
    box = oriented_box(part, settings.frame_aligned_slack)
    lines = [(p, d, hl, "edge") for p, d, hl in box.edge_lines()]
    lines += [(box.center.copy(), box.axes[k].copy(), float(box.half[k]), "centre") for k in range(3)]
    lines += [(p, d, hl, "slab") for p, d, hl in slab_edge_lines(part, box, settings.plane_bin,
                                                                 settings.plane_min_share)]
    lines += [(p, d, hl, "attach") for p, d, hl in attachment_lines(part, body_points, box, settings.attach_radius)]
    lines += [(p, d, hl, "frame") for p, d, hl in frame_edge_lines(part, body_points, box, settings)]
    lines += [(p, d, hl, "mid") for p, d, hl in mid_plane_lines(box, settings)]
    kept = []
    for p, d, hl, kind in lines:
        merge = settings.extra_line_merge if kind in ("frame", "mid") else settings.same_line
        if any(abs(abs(d @ d2) - 1.0) < 1e-9 and np.linalg.norm(np.cross(p - p2, d)) < merge
               for p2, d2, _, _ in kept):
            continue
        kept.append((p, d, hl, kind))
    out = []
    for p, d, hl, kind in kept:
        contact = 0.0
        if kind in EDGE_KINDS:
            along = p[None] + np.linspace(-hl, hl, 9)[:, None] * d[None]
            contact = float(grid.lookup(grid.near_body, along).mean())
        for sign in (1.0, -1.0):
            m = MotionParams(REVOLUTE, sign * d, p, mags[REVOLUTE])
            out.append(JointCandidate(m, kind, contact, grid.penetration(tested, m, settings.penetration_fractions),
                                      settings.penetration_limit))
    slide_limit = 1.0 if 2.0 * float(box.half.max()) < settings.small_part else settings.slide_penetration_limit
    for k in range(3):
        for sign in (1.0, -1.0):
            m = MotionParams(PRISMATIC, sign * box.axes[k], box.center, mags[PRISMATIC])
            out.append(JointCandidate(m, "slide", 0.0, grid.penetration(tested, m, settings.penetration_fractions),
                                      slide_limit))
    return out


def frame_edge_lines(part_points, body_points, box: PartBox, settings: CandidateSettings = DEFAULT_CANDIDATES) -> list:
    """Hinge lines on the frame a panel hangs in, as (point, direction, half length) triples.

    For a panel (its thinnest box axis ``k`` under :data:`PANEL_SHARE` of the next), each of the
    4 sides of its box: the body points beside that side over the panel's length (up to
    :data:`FRAME_REACH` beyond it, :data:`FRAME_INSET` inside) are its frame; where the frame's
    face on either side of the panel stands more than :data:`FRAME_PROUD` and at most
    :data:`FRAME_REACH` beyond the panel's own face at that side, the line along the side
    through the frame face's edge nearest the panel (an inset door hinged where it meets its
    frame: its hinge lies off the door's own box, which the box and slab edges cannot reach). A
    body that goes on past the reach there (a cabinet's side wall behind its door) has no face
    and gives nothing. At most 8 lines; none for a part that is no panel or whose frame is flush
    with it."""
    part = np.asarray(part_points, dtype=np.float64).reshape(-1, 3)
    body = np.asarray(body_points, dtype=np.float64).reshape(-1, 3)
    if len(part) < 20 or len(body) < settings.frame_min_points:
        return []
    half = box.half
    k = int(np.argmin(half))
    i, j = [a for a in range(3) if a != k]
    if half[k] >= settings.panel_share * min(half[i], half[j]):
        return []
    lp = (part - box.center) @ box.axes.T
    lb = (body - box.center) @ box.axes.T
    out = []
    for along, across in ((i, j), (j, i)):
        for s in (-1.0, 1.0):
            beyond = s * lb[:, across] - half[across]
            # (looked for up to twice the reach along k: a body that goes on past the reach, a
            # cabinet's side wall behind its door, has no face there)
            frame = (np.abs(lb[:, along]) <= half[along]) & (beyond >= -settings.frame_inset) \
                & (beyond <= settings.frame_reach) & (np.abs(lb[:, k]) <= half[k] + 2.0 * settings.frame_reach)
            side = s * lp[:, across] >= half[across] - 2.0 * settings.frame_proud   # the panel's points at that side
            if frame.sum() < settings.frame_min_points or not side.any():
                continue
            for t in (-1.0, 1.0):
                face = float((t * lp[side, k]).max())
                depth = t * lb[frame, k]
                front = float(depth.max())
                if front <= face + settings.frame_proud or front > face + settings.frame_reach:
                    continue
                rim = depth >= front - settings.plane_bin
                q = np.zeros(3)
                q[k], q[across] = t * front, s * float((s * lb[frame][rim, across]).min())
                out.append((box.center + q @ box.axes, box.axes[along].copy(), float(half[along])))
    return out


def mid_plane_lines(box: PartBox, settings: CandidateSettings = DEFAULT_CANDIDATES) -> list:
    """The 4 edges of a panel's mid-section across its thinnest axis, as (point, direction, half
    length) triples, when that axis' half extent exceeds :data:`MID_PLANE_MIN_HALF` (a thick lid,
    a domed one, hinged at the middle of its rim's height: the box's edges are that half extent
    away). Empty for thin panels, whose box edges are near every such line already, and for
    parts that are no panel (thinnest side over :data:`PANEL_SHARE` of the next: a drawer, a
    knob), which hinge at their box's edges or not at all."""
    k = int(np.argmin(box.half))
    others = np.delete(box.half, k)
    if box.half[k] <= settings.mid_plane_min_half or box.half[k] >= settings.panel_share * float(others.min()):
        return []
    i, j = [a for a in range(3) if a != k]
    out = []
    for along, across in ((i, j), (j, i)):
        for s in (-1.0, 1.0):
            out.append((box.center + s * box.half[across] * box.axes[across], box.axes[along].copy(),
                        float(box.half[along])))
    return out


def slab_edge_lines(part_points, box: PartBox, plane_bin: float = PLANE_BIN,
                    min_share: float = PLANE_MIN_SHARE) -> list:
    """The edges of the part's main face planes, as (point, direction, half length) triples.

    A face plane is a histogram bin (:data:`PLANE_BIN`) along a box axis that holds at least
    :data:`PLANE_MIN_SHARE` of the points (a door's front and back, where points are spread by
    area); the axis is the one whose fullest bin holds most. Each such plane gives 4 edges: the
    extents of the points within a bin of it along the other two box axes. A handle, a lip or a
    frame of the part lies off those planes, so these edges are the panel's own where the box's
    edges are not. Empty when no plane holds enough of the points."""
    p = np.asarray(part_points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 20:
        return []
    local = (p - box.center) @ box.axes.T
    best = None
    for k in range(3):
        x = local[:, k]
        n_bins = max(1, int(np.ceil((x.max() - x.min()) / plane_bin)))
        counts, edges = np.histogram(x, bins=n_bins)
        if best is None or counts.max() > best[1].max():
            best = (k, counts, edges)
    k, counts, edges = best
    i, j = [a for a in range(3) if a != k]
    out = []
    for b in np.flatnonzero(counts >= min_share * len(p))[:2]:
        c = 0.5 * (edges[b] + edges[b + 1])
        on = np.abs(local[:, k] - c) <= plane_bin
        lo, hi = local[on].min(0), local[on].max(0)
        for along, across in ((i, j), (j, i)):
            mid = 0.5 * (lo[along] + hi[along])
            for end in (lo[across], hi[across]):
                q = np.zeros(3)
                q[k], q[along], q[across] = c, mid, end
                out.append((box.center + q @ box.axes, box.axes[along].copy(), 0.5 * float(hi[along] - lo[along])))
    return out


def attachment_lines(part_points, body_points, box: PartBox, radius: float = ATTACH_RADIUS) -> list:
    """Lines along the 3 box axes through the centroid of the part's points within
    :data:`ATTACH_RADIUS` of the body: a lever, a spout or a handle turns about where it meets
    the body, not about its box. Empty when the part touches the body nowhere."""
    body = np.asarray(body_points, dtype=np.float64).reshape(-1, 3)
    part = np.asarray(part_points, dtype=np.float64).reshape(-1, 3)
    if len(body) == 0 or len(part) == 0:
        return []
    touching = part[within(part, body, radius)]
    if len(touching) < 3:
        return []
    c = touching.mean(0)
    return [(c.copy(), box.axes[k].copy(), float(box.half[k])) for k in range(3)]
