"""What applying a prediction to a mesh means, without Blender.

The add-on (``blender_addon/apply.py``) moves data between ``bpy`` and these functions; everything
that can be computed on arrays is here and unit-tested in plain Python:

- which polygons of the user's mesh go to the moving part (from per-triangle predictions),
- where the part's pivot goes (a point on the predicted axis, next to the part),
- the keyframes (rest at the first frame, the predicted magnitude at the last, optional loop back
  and extrapolation),
- the part object's transform at a given motion value (location + axis-angle), which is what the
  keyframes hold,
- the Blender camera of a predicted pose, the axis arrow's placement,
- the frame changes between world space and an object's space,
- the articulated object (body + part + predicted joint) that becomes the URDF export.

Frames: "world" is Blender's world frame (the canonical frame, +Z up, front -Y). The add-on
predicts on world-space vertices, so a prediction's ``motion`` is in world coordinates and world
units (radians for revolute, scene units for prismatic). Only numpy and ca2t_core types are used,
so Blender's own Python can import this module.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..errors import InputError
from ..geometry.articulated import ArticulatedObject, Joint, Link, Mesh
from ..geometry.motion import PRISMATIC, REVOLUTE, MotionParams, rotation_matrix
from ..geometry.sampling import face_areas

__all__ = ["MOVABLE_THRESHOLD", "MOVED_FRAME", "REST_FRAME", "KeyframeSettings",
           "articulated_joints", "articulated_result", "axis_arrow_matrix",
           "camera_matrix_world", "joint_limits", "keyframes", "motion_in_frame", "moving_triangles",
           "part_transform", "pivot_point", "polygon_parts", "polygon_selection", "predicted_limits",
           "select_moving_parts", "similarity_scale", "transform_matrix", "transform_points",
           "triangle_areas", "value_at_frame"]

# The defaults of the add-on's panel and preferences and of ``ca2t transfer``: the part moves when
# more than this share of its points is called movable (the paper's inference value, which the
# model's ``Config`` holds and checkpoints carry), and the animation rests at REST_FRAME and
# reaches the predicted motion at MOVED_FRAME.
MOVABLE_THRESHOLD = Config.movable_threshold
REST_FRAME, MOVED_FRAME = 1, 48

# ---- which faces move ------------------------------------------------------------------------


def moving_triangles(face_parts, moving_parts) -> np.ndarray:
    """(T,) bool: triangle t moves when its candidate part ``face_parts[t]`` is predicted moving.

    ``face_parts``: (T,) int candidate part per triangle; ``moving_parts``: (P,) bool per part.
    """
    face_parts = np.asarray(face_parts, dtype=np.int64)
    moving_parts = np.asarray(moving_parts, dtype=bool)
    if len(face_parts) and (face_parts.min() < 0 or face_parts.max() >= len(moving_parts)):
        raise ValueError(f"face_parts index parts 0..{len(moving_parts) - 1}, got "
                         f"{face_parts.min()}..{face_parts.max()}")
    return moving_parts[face_parts]


def select_moving_parts(moving_parts, part_probabilities) -> np.ndarray:
    """(P,) bool: the candidate parts that go to the moving part object.

    The prediction's ``moving_parts`` as they are, with two repairs so there is always something
    to split off and something left: no part predicted moving -> the most probable one moves;
    every part moving -> the least probable one stays as the body. One candidate only cannot be
    split (the predictor splits a one-piece mesh per face before this point).
    """
    moving = np.asarray(moving_parts, dtype=bool).copy()
    prob = np.asarray(part_probabilities, dtype=np.float64)
    if len(moving) < 2:
        raise InputError("the mesh is one piece and none of its faces was predicted to move, so "
                         "there is nothing to split off: separate the moving part first (Edit Mode > "
                         "Mesh > Separate > By Loose Parts, or select the part's faces and Separate > "
                         "Selection), then select both objects, tick Selected Meshes as Parts and run Transfer again")
    if not moving.any():
        moving[int(np.argmax(prob))] = True
    if moving.all():
        moving[int(np.argmin(prob))] = False
    return moving


def polygon_parts(tri_polygon, tri_parts, tri_area, n_polygons: int) -> np.ndarray:
    """(n_polygons,) int: the candidate part of each polygon, the part of its largest triangle."""
    tri_polygon = np.asarray(tri_polygon, dtype=np.int64)
    if len(tri_polygon) == n_polygons and np.array_equal(tri_polygon, np.arange(n_polygons)):
        return np.asarray(tri_parts, dtype=np.int64).copy()  # a triangle mesh: nothing to vote
    order = np.lexsort((np.asarray(tri_area, dtype=np.float64), tri_polygon))
    # After sorting by (polygon, area) the last triangle of each polygon is its largest.
    out = np.full(n_polygons, -1, dtype=np.int64)
    out[tri_polygon[order]] = np.asarray(tri_parts, dtype=np.int64)[order]
    return out


def polygon_selection(tri_polygon, tri_moving, tri_area, n_polygons: int) -> np.ndarray:
    """(n_polygons,) bool: the polygons that go to the moving part.

    Blender meshes hold n-gons; the network sees their triangles. A polygon moves when more than
    half of its area is on moving triangles (one vote per polygon, so an n-gon is never torn
    apart; with loose parts as candidates all its triangles agree anyway).

    ``tri_polygon``: (T,) int polygon of each triangle; ``tri_moving``: (T,) bool;
    ``tri_area``: (T,) float, any unit.
    """
    tri_polygon = np.asarray(tri_polygon, dtype=np.int64)
    area = np.asarray(tri_area, dtype=np.float64)
    # Degenerate (zero-area) triangles still vote, with a tiny weight.
    w = np.maximum(area, 1e-30)
    moving_w = np.bincount(tri_polygon, weights=w * np.asarray(tri_moving, bool), minlength=n_polygons)
    total_w = np.bincount(tri_polygon, weights=w, minlength=n_polygons)
    return moving_w > 0.5 * total_w


def triangle_areas(vertices, triangles) -> np.ndarray:
    """(T,) float64 areas of ``triangles`` (T, 3) int over ``vertices`` (V, 3)
    (``geometry.sampling.face_areas``)."""
    return face_areas(vertices, triangles)


# ---- pivot, keyframes, part transform --------------------------------------------------------


def pivot_point(motion: MotionParams, part_points) -> np.ndarray:
    """(3,) where the part object's origin goes, in the frame of ``motion`` and ``part_points``.

    Revolute: the point of the predicted axis closest to the centre of the part's bounding box
    (any point on the axis is a valid hinge; this one keeps the pivot and its arrow at the part).
    Prismatic: the centre of the part's bounding box (the origin does not affect a slide).
    ``part_points``: (N, 3) vertices of the part.
    """
    p = np.asarray(part_points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        raise ValueError("the moving part has no vertices")
    centre = (p.min(0) + p.max(0)) / 2.0
    if motion.type == PRISMATIC:
        return centre
    a = motion.axis
    return motion.origin + a * float(np.dot(centre - motion.origin, a))


@dataclass(frozen=True)
class KeyframeSettings:
    """The animation of a transferred motion: rest (0) at ``frame_start``, ``extrapolate`` times the
    predicted magnitude at ``frame_end``; with ``loop`` back to rest at
    ``2 * frame_end - frame_start``. ``extrapolate`` < 1 interpolates (the paper's
    interpolation), > 1 extrapolates."""

    frame_start: int = REST_FRAME
    frame_end: int = MOVED_FRAME
    loop: bool = False
    extrapolate: float = 1.0

    def __post_init__(self):
        if int(self.frame_end) <= int(self.frame_start):
            raise ValueError(f"the end frame ({self.frame_end}) must come after the start frame "
                             f"({self.frame_start})")
        if not np.isfinite(self.extrapolate):
            raise ValueError("the extrapolation factor must be finite")

    @property
    def last_frame(self) -> int:
        """The last keyed frame (the end of the loop when looping)."""
        return 2 * self.frame_end - self.frame_start if self.loop else self.frame_end


def keyframes(magnitude: float, settings: KeyframeSettings) -> list:
    """[(frame, motion value)] for linear keys: (start, 0), (end, extrapolate * magnitude)
    [, (2 end - start, 0) when looping]. Values in the unit of ``magnitude``."""
    end = float(magnitude) * float(settings.extrapolate)
    keys = [(int(settings.frame_start), 0.0), (int(settings.frame_end), end)]
    if settings.loop:
        keys.append((settings.last_frame, 0.0))
    return keys


def value_at_frame(magnitude: float, settings: KeyframeSettings, frame: float) -> float:
    """The motion value linear keys give at ``frame`` (held constant outside the keyed range)."""
    keys = keyframes(magnitude, settings)
    frames = np.array([k[0] for k in keys], dtype=np.float64)
    values = np.array([k[1] for k in keys], dtype=np.float64)
    return float(np.interp(frame, frames, values))


def part_transform(motion_type: str, axis, pivot, value: float):
    """The part object's transform at motion value ``value``, as Blender keys it.

    The part's mesh is stored relative to its origin at ``pivot`` (3,), with no rotation or
    scale, so its transform is ``location`` (3,) and ``rotation_axis_angle`` (4,) = (angle, x, y, z).
    Revolute: location = pivot, angle = ``value`` (radians) about ``axis``. Prismatic: location =
    pivot + ``value`` * axis, no rotation (the axis is still stored so the channel is defined).
    """
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    pivot = np.asarray(pivot, dtype=np.float64)
    if motion_type == REVOLUTE:
        return pivot.copy(), np.array([float(value), *axis])
    if motion_type == PRISMATIC:
        return pivot + float(value) * axis, np.array([0.0, *axis])
    raise ValueError(f"unknown motion type {motion_type!r}")


def transform_matrix(location, axis_angle) -> np.ndarray:
    """(4, 4) of a location (3,) and an axis-angle (4,) (angle radians, then the axis)."""
    m = np.eye(4)
    angle, axis = float(axis_angle[0]), np.asarray(axis_angle[1:], dtype=np.float64)
    if np.linalg.norm(axis) > 1e-12:
        m[:3, :3] = rotation_matrix(axis, angle)
    m[:3, 3] = location
    return m


# ---- frames ----------------------------------------------------------------------------------


def transform_points(matrix, points) -> np.ndarray:
    """(N, 3) points moved by a (4, 4) affine ``matrix`` (object -> world with matrix_world)."""
    m = np.asarray(matrix, dtype=np.float64)
    return np.asarray(points, dtype=np.float64).reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


def similarity_scale(matrix, tolerance: float = 1e-5) -> float:
    """The uniform scale of a (4, 4) rotation * uniform scale + translation, or ValueError."""
    lin = np.asarray(matrix, dtype=np.float64)[:3, :3]
    s = np.linalg.norm(lin, axis=0)
    gram = lin.T @ lin
    if s.min() <= 0 or np.abs(gram - np.eye(3) * s.mean() ** 2).max() > tolerance * s.mean() ** 2:
        raise ValueError("the transform has non-uniform scale or shear; a rigid motion in one "
                         "frame is not rigid in the other (apply the object's scale first)")
    return float(s.mean())


def motion_in_frame(motion: MotionParams, matrix) -> MotionParams:
    """``motion`` given in frame A expressed in frame B, where ``matrix`` (4, 4) takes A points to
    B points (e.g. an object's ``matrix_world`` takes object-space motions to world space).

    Rigid motions stay rigid only under rotation + uniform scale + translation; other matrices raise
    ValueError. Prismatic magnitudes scale with the length unit, revolute ones do not.
    """
    m = np.asarray(matrix, dtype=np.float64)
    s = similarity_scale(m)
    r = m[:3, :3] / s
    mag = motion.magnitude * s if motion.type == PRISMATIC else motion.magnitude
    origin = m[:3, :3] @ motion.origin + m[:3, 3]
    return MotionParams(motion.type, r @ motion.axis, origin, mag)


def camera_matrix_world(pose, normalization) -> np.ndarray:
    """(4, 4) Blender ``camera.matrix_world`` of a predicted ``pose`` (a ``CameraPose``, whose
    location is in the normalized frame of ``normalization``) in the frame the mesh was given in.

    The rotation is unchanged by normalization (a translation and a uniform scale); the location
    maps like a point: ``raw = normalized / scale + center``.
    """
    m = pose.camera_to_world().copy()
    m[:3, 3] = normalization.invert(m[:3, 3][None])[0]
    return m


def axis_arrow_matrix(axis, pivot, size: float) -> np.ndarray:
    """(4, 4) for an Empty displayed as a single arrow (+Z) of length ``size`` along ``axis`` at
    ``pivot``: a rotation taking +Z to the axis, uniform scale ``size``, translation ``pivot``."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, a))
    if c > 1.0 - 1e-12:
        r = np.eye(3)
    elif c < -1.0 + 1e-12:
        r = rotation_matrix([1.0, 0.0, 0.0], np.pi)
    else:
        k = np.cross(z, a)
        r = rotation_matrix(k, float(np.arctan2(np.linalg.norm(k), c)))
    m = np.eye(4)
    m[:3, :3] = r * float(size)
    m[:3, 3] = pivot
    return m


# ---- URDF export -----------------------------------------------------------------------------


def joint_limits(magnitude: float, settings: KeyframeSettings) -> tuple:
    """(lower, upper) of the keyed range of motion values (always includes the rest state 0)."""
    values = [v for _, v in keyframes(magnitude, settings)]
    return float(min(values)), float(max(values))


def predicted_limits(magnitude: float) -> tuple:
    """(lower, upper) of a joint whose full motion is the prediction: from rest (0) to the
    predicted ``magnitude``, whatever the animation's Amount or loop (the exports' limits)."""
    return float(min(0.0, magnitude)), float(max(0.0, magnitude))


def articulated_joints(name: str, body: Mesh, parts: list, category: str = "transferred"):
    """The body and its moving parts as an ``ArticulatedObject``, one joint per part.

    ``parts``: ``[(mesh, motion, lower, upper)]``, meshes at rest and motions in the body's frame
    (the magnitude is not used: the limits carry the range). Links ``link_0`` (the body, the root),
    ``link_1``...; joints ``joint_1``..., each part hanging from the body."""
    links = [Link("link_0", body, None, "body")]
    joints = []
    for k, (mesh, motion, lower, upper) in enumerate(parts, start=1):
        kind = "revolute" if motion.type == REVOLUTE else "prismatic"
        links.append(Link(f"link_{k}", mesh, "link_0", "part"))
        joints.append(Joint(f"joint_{k}", kind, "link_0", f"link_{k}", motion.axis.copy(),
                            motion.origin.copy(), float(lower), float(upper)))
    return ArticulatedObject(name, category, links, joints, meta={"model_cat": category})


def articulated_result(name: str, body: Mesh, part: Mesh, motion: MotionParams, lower: float,
                       upper: float, category: str = "transferred", label: str = "part"):
    """The body and the moving part as an ``ArticulatedObject`` with one predicted joint.

    ``body``/``part``: meshes at rest in world coordinates; ``motion``: the joint in the same frame
    (its axis and origin; the magnitude is not used, the limits carry the range); ``lower``/``upper``:
    the joint limits (radians or length units). Links are ``link_0`` (the body, the root) and
    ``link_1`` (the part), the joint ``joint_1``, the names the PartNet-Mobility writer keeps.
    """
    kind = "revolute" if motion.type == REVOLUTE else "prismatic"
    links = [Link("link_0", body, None, "body"), Link("link_1", part, "link_0", label)]
    joints = [Joint("joint_1", kind, "link_0", "link_1", motion.axis.copy(), motion.origin.copy(),
                    float(lower), float(upper))]
    return ArticulatedObject(name, category, links, joints, meta={"model_cat": category})
