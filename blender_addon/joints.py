"""Several joints on one body: the joint list, switching the edited joint, Add Joint from Photo.

The body's ``ca2t`` fields (``part``, ``axis``, ``pivot``, ...) are the joint being edited, so
every panel field and operator written for one joint works on any of them; ``ca2t.joints`` keeps
one record per joint (the same fields) and ``loaded_joint`` says which record the body's fields
currently hold. :func:`store_active` writes the fields back into their record, :func:`load_joint`
swaps another record in. Each joint's part is its own object with its own action (named
``<part>_motion``), so the glTF export holds one named animation per joint.

Add Joint from Photo predicts on the whole object at rest (the body plus the earlier parts, put
back at rest), with each earlier part one candidate that is never chosen, and splits the new part
off the body, in three steps: :func:`prepare_joint` (bpy: reads the meshes into arrays),
:func:`predict_joint` (no bpy: the network, in the operator's worker thread from the UI) and
:func:`finish_joint` (bpy: the split); :func:`add_joint` runs them in a row.
"""
from __future__ import annotations

import dataclasses

import bpy
import numpy as np

from ca2t_core.editing import articulation_plan as plan
from ca2t_core.errors import InputError

from . import apply
from .records import copy_record, store_active, suspended_updates


def load_joint(body, index: int, scene) -> None:
    """Make joint ``index`` the one the panel edits (its keys are untouched)."""
    r = body.ca2t
    if not 0 <= index < len(r.joints):
        raise InputError(f"there is no joint {index + 1}; the object has {len(r.joints)}")
    store_active(body)
    with suspended_updates():
        copy_record(r.joints[index], r)
        r.loaded_joint = r.active_joint = index
    apply.rekey(body, scene)


def joint_records(body) -> list:
    """Every joint record of ``body``, the edited one up to date."""
    store_active(body)
    return list(body.ca2t.joints)


def parts(body) -> list:
    """The part objects of every joint of ``body``."""
    r = body.ca2t
    out = [j.part for j in r.joints if j.part is not None]
    if r.part is not None and r.part not in out:
        out.insert(0, r.part)
    return out


def _rest_vertices(body, part) -> np.ndarray:
    """(V, 3) world vertices of ``part`` at rest (its keys ignored)."""
    r_pivot = np.array(_record_of(body, part).mesh_pivot)
    co = np.empty(len(part.data.vertices) * 3, np.float32)
    part.data.vertices.foreach_get("co", co)
    m = np.array(body.matrix_world) @ np.array(part.matrix_parent_inverse)
    return plan.transform_points(m, co.reshape(-1, 3).astype(np.float64) + r_pivot)


def _record_of(body, part):
    for j in body.ca2t.joints:
        if j.part == part:
            return j
    raise InputError(f"'{part.name}' is not a joint of '{body.name}'")


def _triangles_of(mesh) -> np.ndarray:
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, np.int32)
    mesh.loop_triangles.foreach_get("vertices", tris)
    return tris.reshape(-1, 3).astype(np.int64)


@dataclasses.dataclass(frozen=True)
class JointArrays:
    """What the network reads for one more joint, as plain arrays (no bpy: the interactive Add
    Joint hands them to its worker thread). ``vertices`` (V, 3) float64 world, ``triangles``
    (T, 3) int64 of the body at rest followed by every earlier part at rest, ``face_parts`` (T,)
    int64 candidate part of each triangle: the body's own candidates ``0 .. n_body - 1``, then
    one per earlier part; ``n_body_triangles``: the body's triangles come first."""

    vertices: np.ndarray
    triangles: np.ndarray
    face_parts: np.ndarray
    n_body: int
    n_body_triangles: int


@dataclasses.dataclass
class JointInput:
    """:func:`prepare_joint`'s reading of the body: the baked ``source`` (a new mesh datablock,
    removed by :func:`discard` when the joint is not made), the ``arrays`` for the network and
    what the body held then (``n_joints``, ``n_polygons``), so that :func:`finish_joint` refuses
    a body changed meanwhile."""

    source: apply.SourceMesh
    arrays: JointArrays
    n_joints: int
    n_polygons: int


def prepare_joint(context, body) -> JointInput:
    """Step 1 of :func:`add_joint` (bpy, main thread): read the body and its earlier parts at
    rest. Raises ``InputError`` (leaving nothing behind) when the body cannot take a joint."""
    from ca2t_core.geometry.pseudo_parts import pseudo_parts

    r = body.ca2t
    if r.role != "BODY" or r.part is None:
        raise InputError("run Transfer Articulation first; Add Joint adds a part to its result")
    store_active(body)
    source = apply.read_source(body, context.evaluated_depsgraph_get())
    try:
        body_parts = source.candidates if source.candidates is not None else \
            pseudo_parts(source.vertices, source.triangles)
        n_body = int(body_parts.max()) + 1 if len(body_parts) else 0
        if n_body < 2:
            raise InputError(f"'{body.name}' has one piece left; Add Joint needs the new part as a "
                             "loose part of the body (split the mesh into loose parts first)")
        vertices, triangles, face_parts = [source.vertices], [source.triangles], [body_parts]
        offset = len(source.vertices)
        for k, part in enumerate(parts(body)):
            v = _rest_vertices(body, part)
            t = _triangles_of(part.data)
            vertices.append(v)
            triangles.append(t + offset)
            face_parts.append(np.full(len(t), n_body + k, np.int64))
            offset += len(v)
        arrays = JointArrays(np.concatenate(vertices), np.concatenate(triangles),
                             np.concatenate(face_parts).astype(np.int64), n_body, len(source.triangles))
    except BaseException:
        bpy.data.meshes.remove(source.mesh)
        raise
    return JointInput(source, arrays, len(r.joints), len(body.data.polygons))


def predict_joint(predictor, image, arrays: JointArrays, seed: int = 0):
    """Step 2 (no bpy: runs in the worker thread): the network on ``arrays`` and ``image``
    (S, S, 3) uint8; returns the ``Prediction`` on the body's own triangles, its moving parts
    chosen among the body's candidates only (earlier parts never move again)."""
    n_body, n_tri = arrays.n_body, arrays.n_body_triangles
    prediction = predictor.predict(image, arrays.vertices, arrays.triangles, face_parts=arrays.face_parts,
                                   seed=seed)
    moving = plan.select_moving_parts(prediction.moving_parts[:n_body], prediction.part_probabilities[:n_body])
    return dataclasses.replace(
        prediction, moving_parts=moving, face_parts=prediction.face_parts[:n_tri],
        part_probabilities=prediction.part_probabilities[:n_body],
        part_movable_share=prediction.part_movable_share[:n_body],
        point_probabilities=None)


def discard(inputs: JointInput) -> None:
    """Remove the baked mesh of a joint that is not made (failed, cancelled)."""
    try:
        if inputs.source.mesh.users == 0:
            bpy.data.meshes.remove(inputs.source.mesh)
    except ReferenceError:
        pass  # already gone (the split used it, or undo rebuilt the file)


def finish_joint(context, body, inputs: JointInput, prediction, image_path: str):
    """Step 3 (bpy, main thread): split the predicted part off ``body``; returns the part.
    Refuses (``InputError``, nothing changed) when the body changed since :func:`prepare_joint`."""
    r = body.ca2t
    if r.role != "BODY" or r.part is None or len(r.joints) != inputs.n_joints \
            or len(body.data.polygons) != inputs.n_polygons:
        raise InputError(f"'{body.name}' changed while Add Joint ran (reverted, transferred again or "
                         "edited); nothing was added: run Add Joint from Photo again")
    # apply_prediction treats the body's current mesh as the original; the first one stays.
    original, hidden = r.original_mesh, r.hidden_modifiers
    before = body.data
    part = apply.apply_prediction(context, body, inputs.source, prediction, image_path)
    with suspended_updates():
        r.original_mesh, r.hidden_modifiers = original, hidden
    if before is not original:
        before.use_fake_user = False
        if before.users == 0:
            bpy.data.meshes.remove(before)
    part.name = f"{body.name}_part_{len(r.joints)}"
    part.data.name = f"{body.name}.ca2t_part_{len(r.joints)}"
    if r.arrow is not None:
        r.arrow.name = f"{body.name}_axis_{len(r.joints)}"
    apply.rekey(body, context.scene)  # the action is named after the renamed part
    store_active(body)
    return part


def add_joint(context, body, image, image_path: str, predictor, seed: int = 0):
    """Predict one more joint of ``body`` from ``image`` (S, S, 3) uint8 and split its part off
    (the three steps in a row: scripts, background mode).

    The network sees the body and every earlier part at rest; each earlier part is one candidate
    that is excluded from moving, so the new part comes from the body's faces only. Returns the
    new part object."""
    inputs = prepare_joint(context, body)
    try:
        prediction = predict_joint(predictor, image, inputs.arrays, seed)
        return finish_joint(context, body, inputs, prediction, image_path)
    except BaseException:
        discard(inputs)
        raise
