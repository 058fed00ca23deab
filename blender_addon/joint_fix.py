"""Fixing a wrong joint by hand, one click each: the fix buttons of the Prediction panel.

``object.ca2t_snap_axis`` puts the axis on the object's X, Y or Z; ``object.ca2t_snap_edge`` puts
the joint on the nearest line of the part's box (hinge edges and centre lines, or the box axes
for a slide), the next press on the next line, always in a direction that does not drive the
part into the body; ``object.ca2t_pivot_to_vertex`` moves the pivot onto the selected vertex of
the part or the body (Edit Mode, or the selection kept on the mesh); ``object.ca2t_switch_type``
turns a hinge into a slide along the same axis and back, the magnitude converted. Each is one
undo step and acts on the joint the panel edits: pivot, keys and axis arrow follow
(``apply.rekey``), like Flip and Reset. What the new joint is comes from
``ca2t_core.editing.joint_edit``; this module only reads the meshes and writes the fields.

Frames: the joint fields are in the part's parent space (the world frame at Transfer time,
``apply``'s docstring); every point read here is brought into that frame first.
"""
from __future__ import annotations

import bpy
import numpy as np
from bpy.props import EnumProperty

from ca2t_core.editing import articulation_plan as plan
from ca2t_core.editing import joint_edit
from ca2t_core.errors import CA2TError, InputError
from ca2t_core.geometry.motion import MotionParams

from . import apply, joints, records
from .result_poll import OBJECT_MODE_NEEDED, RESULT_NEEDED, in_object_mode

EDGE_SAMPLES = 4000  # surface samples of the body for the penetration test (the part gets a quarter)
BODY_VERTICES = 20000  # at most about this many of the body's vertices join them


def _parent_space(body, part) -> np.ndarray:
    """(4, 4) world -> the frame the joint fields of ``part``'s joint are in."""
    return np.linalg.inv(np.array(body.matrix_world) @ np.array(part.matrix_parent_inverse))


def _mesh_vertices(mesh) -> np.ndarray:
    return apply._get(mesh.attributes["position"].data, "vector", len(mesh.vertices), 3,
                      np.float32).astype(np.float64)


def _part_rest(body) -> np.ndarray:
    """(V, 3) vertices of the edited part at rest, parent space."""
    r = body.ca2t
    return _mesh_vertices(r.part.data) + np.array(r.mesh_pivot)


def _world_rest_matrix(body, obj) -> np.ndarray:
    """(4, 4) mesh -> world of ``obj`` (the body or one of its parts) at rest (keys ignored)."""
    if obj == body:
        return np.array(body.matrix_world)
    r = body.ca2t
    pivot = r.mesh_pivot if obj == r.part else next(
        (j.mesh_pivot for j in r.joints if j.part == obj), None)
    if pivot is None:
        raise InputError(f"'{obj.name}' is not a part of '{body.name}'")
    to_pivot = np.eye(4)
    to_pivot[:3, 3] = pivot
    return np.array(body.matrix_world) @ np.array(obj.matrix_parent_inverse) @ to_pivot


def _store(body, scene, motion: MotionParams, pivot) -> None:
    """Write ``motion`` (parent space) and ``pivot`` into the edited joint and re-key once."""
    r = body.ca2t
    with records.suspended_updates():
        r.motion_type, r.axis, r.magnitude = motion.type, motion.axis, motion.magnitude
        r.pivot = np.asarray(pivot, dtype=np.float64)
    apply.rekey(body, scene)
    records.store_active(body)


def _fmt(v) -> str:
    return "(" + ", ".join(f"{float(a):.3g}" for a in v) + ")"


class _FixOperator:
    """Acts on the joint the panel edits, in Object Mode (the part's mesh moves with its pivot)."""

    bl_options = {"REGISTER", "UNDO"}
    needs_object_mode = True

    @classmethod
    def poll(cls, context):
        if apply.result_body(context.active_object) is None:
            cls.poll_message_set(RESULT_NEEDED)
            return False
        if cls.needs_object_mode and not in_object_mode(context, apply.result_body(context.active_object)):
            cls.poll_message_set(OBJECT_MODE_NEEDED)
            return False
        return True

    def execute(self, context):
        """:meth:`fix` on the edited joint; its message is reported, an error cancels (nothing
        changed: every fix stores the joint only at its end)."""
        try:
            body = apply.result_body(context.active_object)
            if body.ca2t.part is None:
                raise InputError(f"the part of '{body.name}' was deleted: Revert, then run Transfer again")
            message = self.fix(context, body)
        except (CA2TError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, message)
        return {"FINISHED"}

    def fix(self, context, body) -> str:
        """Change the joint of ``body`` (stored with :func:`_store`); returns the report line."""
        raise NotImplementedError


class OBJECT_OT_ca2t_snap_axis(_FixOperator, bpy.types.Operator):
    """Put the motion axis on the object's own X, Y or Z axis (the world's when the object is not
    rotated), keeping the direction the part moves and the hinge through the pivot"""

    bl_idname = "object.ca2t_snap_axis"
    bl_label = "Snap Axis"

    axis: EnumProperty(name="Axis", default="Z",
                       items=[("X", "X", "The object's X axis"), ("Y", "Y", "The object's Y axis"),
                              ("Z", "Z", "The object's Z axis")])

    def fix(self, context, body) -> str:
        r = body.ca2t
        # The body's own axes in the joint's frame: the body sat at its Transfer-time world
        # matrix in that frame, whatever it was moved to since.
        frame = np.linalg.inv(np.array(r.part.matrix_parent_inverse))[:3, :3]
        direction = frame[:, "XYZ".index(self.axis)]
        motion = joint_edit.snap_axis(apply.current_motion(body), direction)
        pivot = plan.pivot_point(motion, _part_rest(body))
        _store(body, context.scene, motion, pivot)
        verb = "turns about" if motion.type == "revolute" else "slides along"
        return f"'{r.part.name}' {verb} the object's {self.axis} axis {_fmt(r.axis)} through {_fmt(r.pivot)}"


class OBJECT_OT_ca2t_snap_edge(_FixOperator, bpy.types.Operator):
    """Put the joint on the nearest line of the part's box (a hinge edge or centre line; a box
    axis for a slide); press again for the next line. The direction is one that does not drive
    the part into the body"""

    bl_idname = "object.ca2t_snap_edge"
    bl_label = "Snap to Part Edge"

    def fix(self, context, body) -> str:
        from ca2t_core.geometry.frame import Normalization
        from ca2t_core.geometry.sampling import sample_surface
        r = body.ca2t
        to_frame = _parent_space(body, r.part)
        part_v = _part_rest(body)
        part_t = joints._triangles_of(r.part.data)
        body_v, body_t = [], []
        for obj in [body, *(p for p in joints.parts(body) if p != r.part)]:
            if len(obj.data.polygons) == 0:
                continue
            m = to_frame @ _world_rest_matrix(body, obj)
            body_v.append(plan.transform_points(m, _mesh_vertices(obj.data)))
            body_t.append(joints._triangles_of(obj.data))
        if not body_v:
            raise InputError(f"'{body.name}' has no faces left to test the part against")
        rng = np.random.default_rng(0)  # the same samples on every press: cycling is stable
        # Corners and samples of the body; a big mesh's vertices strided (the grid is coarse).
        body_pts = np.concatenate([np.concatenate([v[::max(1, len(v) // BODY_VERTICES)],
                                                   sample_surface(v, t, EDGE_SAMPLES, rng)[0]])
                                   for v, t in zip(body_v, body_t, strict=True)])
        part_pts = np.concatenate([part_v, sample_surface(part_v, part_t, EDGE_SAMPLES // 4, rng)[0]])
        norm = Normalization.from_points(np.concatenate([body_pts, part_pts]))
        current = norm.motion_to_normalized(apply.current_motion(body))
        lines = joint_edit.edge_joints(norm.apply(part_pts), norm.apply(body_pts), current)
        k = joint_edit.next_edge(lines, current)
        motion = norm.motion_from_normalized(joint_edit.snapped(lines[k], current))
        pivot = plan.pivot_point(motion, part_v)
        _store(body, context.scene, motion, pivot)
        c = lines[k]
        what = {"edge": "edge", "slab": "panel edge", "centre": "centre line", "attach": "line where it meets the body",
                "frame": "frame edge", "mid": "middle of a side", "slide": "box axis"}.get(c.kind, c.kind)
        note = "" if not c.blocked else " (every line drives it into the body a little)"
        return (f"'{r.part.name}' on {what} {k + 1} of {len(lines)}, axis {_fmt(r.axis)} through "
                f"{_fmt(r.pivot)}{note}")


class OBJECT_OT_ca2t_pivot_to_vertex(_FixOperator, bpy.types.Operator):
    """Move the pivot (the hinge) onto the selected vertex of the part or the body: the active
    vertex in Edit Mode, else the centre of the selected vertices. Leaves Edit Mode"""

    bl_idname = "object.ca2t_pivot_to_vertex"
    bl_label = "Pivot to Selected Vertex"
    needs_object_mode = False

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if apply.result_body(obj) is None or obj.type != "MESH":
            cls.poll_message_set("Make the part or the body active and select a vertex of it")
            return False
        if context.mode not in ("OBJECT", "EDIT_MESH"):
            cls.poll_message_set("Select the vertex in Edit Mode (or go back to Object Mode)")
            return False
        return True

    @staticmethod
    def _selected_edit(obj):
        """(point (3,) mesh space, how it was chosen) from the edit mesh."""
        import bmesh
        bm = bmesh.from_edit_mesh(obj.data)
        active = bm.select_history.active
        if isinstance(active, bmesh.types.BMVert) and active.select:
            return np.array(active.co, dtype=np.float64), "the active vertex"
        co = [v.co[:] for v in bm.verts if v.select]
        if not co:
            return None, ""
        return np.mean(co, axis=0), "the vertex" if len(co) == 1 else f"the centre of {len(co)} vertices"

    @staticmethod
    def _selected_stored(obj):
        """(point (3,) mesh space, how it was chosen) from the selection kept on the mesh."""
        mesh = obj.data
        sel = np.zeros(len(mesh.vertices), bool)
        mesh.vertices.foreach_get("select", sel)
        n = int(sel.sum())
        if n == 0 or (n == len(sel) and n > 2):
            return None, ""  # nothing picked (a whole selected mesh is no pick either)
        point = _mesh_vertices(mesh)[sel].mean(0)
        return point, "the vertex" if n == 1 else f"the centre of {n} vertices"

    def fix(self, context, body) -> str:
        obj = context.active_object
        r = body.ca2t
        if context.mode == "EDIT_MESH":
            point, how = self._selected_edit(obj)
            # The part's mesh moves with its pivot, and an undo step of Edit Mode would not
            # hold the keys: the edit happens in Object Mode.
            bpy.ops.object.mode_set(mode="OBJECT")
        else:
            point, how = self._selected_stored(obj)
        if point is None:
            raise InputError(f"no vertex of '{obj.name}' is selected: select one in Edit Mode "
                             "(Tab), then press Pivot to Selected Vertex")
        world = plan.transform_points(_world_rest_matrix(body, obj), point[None])
        pivot = plan.transform_points(_parent_space(body, r.part), world)[0]
        motion = joint_edit.move_pivot(apply.current_motion(body), pivot)
        _store(body, context.scene, motion, pivot)
        return f"the pivot of '{r.part.name}' is on {how} of '{obj.name}' {_fmt(r.pivot)}"


class OBJECT_OT_ca2t_switch_type(_FixOperator, bpy.types.Operator):
    """Make a hinge a slide along the same axis, or a slide a hinge about it (through the pivot);
    the part's farthest point moves as far as before"""

    bl_idname = "object.ca2t_switch_type"
    bl_label = "Switch Joint Type"

    def fix(self, context, body) -> str:
        r = body.ca2t
        before = apply.current_motion(body)
        motion = joint_edit.switch_type(before, _part_rest(body))
        _store(body, context.scene, motion, r.pivot)
        if motion.type == "prismatic":
            what = f"slides {motion.magnitude:.3g} units (it turned {before.magnitude:.3g} rad)"
        else:
            what = f"turns {motion.magnitude:.3g} rad (it slid {before.magnitude:.3g} units)"
        return f"'{r.part.name}' is {motion.type} now: {what}"


def draw_buttons(layout, r) -> None:
    """The fix buttons, drawn into the Prediction panel."""
    col = layout.column(align=True)
    row = col.row(align=True)
    row.label(text="Snap Axis", icon="ORIENTATION_LOCAL")
    for k in "XYZ":
        row.operator("object.ca2t_snap_axis", text=k).axis = k
    col.operator("object.ca2t_snap_edge", icon="SNAP_EDGE")
    col.operator("object.ca2t_pivot_to_vertex", icon="SNAP_VERTEX")
    other = "Prismatic" if r.motion_type == "revolute" else "Revolute"
    icon = "CON_TRANSLIKE" if other == "Prismatic" else "CON_ROTLIKE"  # not Transfer's CON_PIVOT
    col.operator("object.ca2t_switch_type", text=f"Make {other}", icon=icon)


classes = (OBJECT_OT_ca2t_snap_axis, OBJECT_OT_ca2t_snap_edge, OBJECT_OT_ca2t_pivot_to_vertex,
           OBJECT_OT_ca2t_switch_type)
