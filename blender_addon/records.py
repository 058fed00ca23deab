"""What a result keeps on its body: the joint records, and property writes that do not re-key.

Below both ``apply`` (which records the joint a transfer made) and ``joints`` (which switches
between records), so neither imports the other. The body's ``ca2t`` fields are the joint being
edited; ``ca2t.joints`` holds one record per joint (the same fields), ``loaded_joint`` says which
record the fields currently hold.
"""
from __future__ import annotations

import contextlib
import math

import bpy

__all__ = ["JOINT_FIELDS", "PART_FIELDS", "add_record", "copy_record", "pose_angles", "store_active",
           "stored_pose", "suspended_updates", "updates_suspended"]

_suspend = 0


def updates_suspended() -> bool:
    return _suspend > 0


@contextlib.contextmanager
def suspended_updates():
    """Property writes inside do not re-key (we set many at once and re-key once)."""
    global _suspend
    _suspend += 1
    try:
        yield
    finally:
        _suspend -= 1


# The per-joint fields of CA2T_Result (and of CA2T_Joint); ``parts`` is copied item by item.
JOINT_FIELDS = ("part", "arrow", "mesh_pivot", "motion_type", "axis", "pivot", "magnitude",
                "image_path", "prediction_json", "mask_preview", "azimuth", "elevation", "inplane", "fov",
                "cam_distance", "norm_center", "norm_scale")
PART_FIELDS = ("index", "probability", "movable_share", "moving", "faces", "name")


def pose_angles(pose) -> tuple:
    """(azimuth, elevation, inplane) of a ``CameraPose`` (degrees) in radians, as the result's
    angle properties hold them (``subtype='ANGLE'``: Blender keeps angles in radians and shows
    them in the scene's rotation unit)."""
    return math.radians(pose.azimuth), math.radians(pose.elevation), math.radians(pose.inplane)


def stored_pose(record):
    """The ``CameraPose`` (degrees) a result or a joint record holds."""
    from ca2t_core.geometry.camera import CameraPose
    return CameraPose(math.degrees(record.azimuth), math.degrees(record.elevation),
                      math.degrees(record.inplane), record.fov, record.cam_distance)


def copy_record(src, dst) -> None:
    for name in JOINT_FIELDS:
        value = getattr(src, name)
        if not isinstance(value, (str, int, float, bpy.types.ID)) and value is not None:
            value = tuple(value)
        setattr(dst, name, value)
    dst.parts.clear()
    for item in src.parts:
        new = dst.parts.add()
        for name in PART_FIELDS:
            setattr(new, name, getattr(item, name))


def store_active(body) -> None:
    """Write the body's edited joint back into its record (adding the record of a result made
    before joints were listed)."""
    r = body.ca2t
    if r.part is None:
        return
    with suspended_updates():
        if not len(r.joints):
            r.joints.add()
            r.loaded_joint = r.active_joint = 0
        copy_record(r, r.joints[min(r.loaded_joint, len(r.joints) - 1)])


def add_record(body) -> None:
    """Record the body's fields (a part just split off) as a new joint and make it the edited one."""
    r = body.ca2t
    with suspended_updates():
        item = r.joints.add()
        copy_record(r, item)
        item.name = f"joint_{len(r.joints)}"
        r.loaded_joint = r.active_joint = len(r.joints) - 1
