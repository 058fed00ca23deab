"""Several joints on one body: the joint list, switching the edited joint, Add Joint from Photo.

The body's ``ca2t`` fields (``part``, ``axis``, ``pivot``, ...) are the joint being edited, so
every panel field and operator written for one joint works on any of them; ``ca2t.joints`` keeps
one record per joint (the same fields) and ``loaded_joint`` says which record the body's fields
currently hold. :func:`store_active` writes the fields back into their record, :func:`load_joint`
swaps another record in. Each joint's part is its own object with its own action (named
``<part>_motion``), so the glTF export holds one named animation per joint.

Add Joint from Photo predicts on the whole object at rest (the body plus the earlier parts, put
back at rest), with each earlier part one candidate that is never chosen, and splits the new part
off the body.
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


def add_joint(context, body, image, image_path: str, predictor, seed: int = 0):
    """Predict one more joint of ``body`` from ``image`` (H, W, 3) uint8 and split its part off.

    The network sees the body and every earlier part at rest; each earlier part is one candidate
    that is excluded from moving, so the new part comes from the body's faces only. Returns the
    new part object."""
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
        prediction = predictor.predict(image, np.concatenate(vertices), np.concatenate(triangles),
                                       face_parts=np.concatenate(face_parts), seed=seed)
        n_tri = len(source.triangles)
        # Earlier parts never move again: the choice is made among the body's own candidates.
        moving = plan.select_moving_parts(prediction.moving_parts[:n_body],
                                          prediction.part_probabilities[:n_body])
        prediction = dataclasses.replace(
            prediction, moving_parts=moving, face_parts=prediction.face_parts[:n_tri],
            part_probabilities=prediction.part_probabilities[:n_body],
            part_movable_share=prediction.part_movable_share[:n_body],
            point_probabilities=None)
    except BaseException:
        bpy.data.meshes.remove(source.mesh)
        raise
    # apply_prediction treats the body's current mesh as the original; the first one stays.
    original, hidden = r.original_mesh, r.hidden_modifiers
    before = body.data
    part = apply.apply_prediction(context, body, source, prediction, image_path)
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
