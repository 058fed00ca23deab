"""Operators of the Articulation tab: transfer, revert, flip, reset, next hypothesis, toggle part,
match camera.

``object.ca2t_transfer`` is one undoable step: its prepare / work / finish steps run through
``background.PredictionInBackground`` (synchronously from scripts and the headless ``ca2t
transfer``, the network in a worker thread from the UI, as Add Joint from Photo does). The others
act on an existing result (``result_poll.ResultOperator``). The exports are in ``export``, the
joint operators in ``joint_operators``, the fix buttons in ``joint_fix``.
"""

import bpy
from bpy.props import StringProperty

from ca2t_core.errors import CA2TError, InputError

from . import apply, records
from .background import PredictionInBackground, running_poll
from .properties import PATH_OPTIONS
from .result_poll import ResultOperator, objects_in_object_mode


def _candidate_objects(context):
    """The mesh objects the user means: the active one, plus, when the scene's "Selected Meshes
    as Parts" is on, the other selected meshes (each one candidate part). Parts and arrows of an
    earlier result count as their body."""
    active = apply.result_body(context.active_object) or context.active_object
    selected = []
    if not context.scene.ca2t.use_selected:
        return active, selected
    for obj in context.selected_objects:
        obj = apply.result_body(obj) or obj
        if obj.type == "MESH" and obj not in selected and obj != active:
            selected.append(obj)
    return active, selected


class OBJECT_OT_ca2t_transfer(PredictionInBackground, bpy.types.Operator):
    """Predict from the reference image how a part of the mesh moves, split it off, put its
    pivot on the hinge and keyframe the motion"""

    bl_idname = "object.ca2t_transfer"
    bl_label = "Transfer Articulation"
    bl_options = {"REGISTER", "UNDO"}

    image: StringProperty(name="Image", subtype="FILE_PATH", options=PATH_OPTIONS,
                          description="Reference image; empty uses the one set in the panel")

    what, title = "transfer", "Transfer"
    _source = None  # the baked mesh and its arrays (``apply.SourceMesh``) until the split uses it
    _others = ()

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if not running_poll(cls):
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode first")
            return False
        if obj is None or (obj.type != "MESH" and apply.result_body(obj) is None):
            cls.poll_message_set("Select the mesh object to animate (the object at rest) and make "
                                 "it active")
            return False
        problem = apply.not_editable(apply.result_body(obj) or obj)
        if problem is not None:
            cls.poll_message_set(problem[0].upper() + problem[1:])
            return False
        return True

    # -- the steps of ``PredictionInBackground``: prepare (bpy), work (no bpy), finish (bpy) ---------
    def prepare(self, context):
        """Check the inputs, read the photo (grey outside the scene's Object Box when it is on),
        bake the mesh (an earlier result stays until the new one is ready); returns (body, (image,
        vertices, triangles, face areas, candidate parts, seed, refine)) and keeps the baked mesh,
        the other parts and the photo's path."""
        active, others = _candidate_objects(context)
        if active is None or active.type != "MESH":
            raise InputError("select the mesh object to animate (the object at rest) and make it active")
        for obj in [active, *others]:  # refused before any work: nothing is read or changed
            problem = apply.not_editable(obj)
            if problem is not None:
                raise InputError(problem)
        path = self.image or context.scene.ca2t.image_path
        image = apply.load_image_array(path, apply.object_box(context.scene))
        if len(active.data.polygons) == 0 and active.ca2t.role != "BODY":
            raise InputError(f"'{active.name}' has no faces; transfer needs a surface mesh")
        # An earlier result stays until the new one is ready: the rest state is baked with the
        # original meshes shown for the moment. Other selected meshes are candidate parts:
        # copies are joined, the objects stay as they are.
        with apply.at_rest([active, *others]):
            source = apply.read_source(active, context.evaluated_depsgraph_get(), others, context)
        self._source, self._path, self._others = source, path, others
        self._read = apply.rest_state([active, *others])
        s = context.scene.ca2t
        return active, (image, source.vertices, source.triangles, source.tri_area, source.candidates,
                        s.seed, bool(s.refine))

    @staticmethod
    def work(predictor, inputs):
        image, vertices, triangles, areas, candidates, seed, refine = inputs
        return predictor.predict(image, vertices, triangles, face_areas=areas, face_parts=candidates,
                                 seed=seed, refine=refine)

    def applies_to(self, body):
        return [body, *self._others]

    def finish(self, context, body, prediction):
        source, path = self._source, self._path
        others = [o for o in self._others if o.name in bpy.data.objects]
        if not objects_in_object_mode([body, *others]):
            raise InputError("switch to Object Mode first: the result cannot be applied to a mesh "
                             "in Edit Mode")
        if apply.rest_state([body, *others]) != getattr(self, "_read", None):
            raise InputError(f"'{body.name}' changed while the transfer ran (its mesh, modifiers or "
                             "result were edited); nothing was changed: run Transfer again")
        split = apply.plan_split(source, prediction)  # refuses a bad prediction before any change
        # The new result replaces the earlier one only now, and only when it stands: a failure
        # on the way puts the earlier one back as it was.
        aside = []
        try:
            for obj in [body, *others]:
                aside.append(apply.set_aside(obj))
            part = apply.apply_prediction(context, body, source, prediction, path, split=split)
            apply.hide_merged(body, others)
        except BaseException:
            for earlier in reversed(aside):
                apply.put_back(earlier)
            raise
        for earlier in aside:
            apply.discard_aside(earlier)
        # The user's selection stays (the objects the result hid cannot be selected); the part
        # and the body join it, the body active.
        part.select_set(True)
        context.view_layer.objects.active = body
        body.select_set(True)
        r = body.ca2t
        unit = "rad" if r.motion_type == "revolute" else "units"
        self.report({"INFO"}, f"{r.motion_type} part '{part.name}' ({len(part.data.polygons)} "
                              f"faces), magnitude {r.magnitude:.3f} {unit}")

    def discard(self):
        source, self._source = self._source, None
        try:
            if source is not None and source.mesh.users == 0:
                bpy.data.meshes.remove(source.mesh)  # the baked copy, if the split did not use it
        except ReferenceError:
            pass  # already consumed by the split


class OBJECT_OT_ca2t_revert(ResultOperator, bpy.types.Operator):
    """Rejoin the part: delete the split-off part and its arrow, restore the original mesh"""

    bl_idname = "object.ca2t_revert"
    bl_label = "Revert"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        body = self.body(context)
        part = body.ca2t.part.name if body.ca2t.part is not None else "the part"
        apply.revert(body)
        context.view_layer.objects.active = body
        body.select_set(True)
        self.report({"INFO"}, f"'{body.name}' is back as it was before Transfer ({part} rejoined)")
        return {"FINISHED"}


class OBJECT_OT_ca2t_flip(ResultOperator, bpy.types.Operator):
    """Make the part move the other way (reverse the axis)"""

    bl_idname = "object.ca2t_flip"
    bl_label = "Flip Direction"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        body = self.body(context)
        r = body.ca2t
        if r.part is None:
            self.report({"ERROR"}, f"the part of '{body.name}' was deleted: Revert, then run Transfer again")
            return {"CANCELLED"}
        r.axis = [-a for a in r.axis]  # the update callback re-keys
        self.report({"INFO"}, f"'{r.part.name}' now moves the other way (axis "
                              f"{tuple(round(a, 3) for a in r.axis)})")
        return {"FINISHED"}


class OBJECT_OT_ca2t_reset(ResultOperator, bpy.types.Operator):
    """Put back the motion the network predicted (undo manual edits)"""

    bl_idname = "object.ca2t_reset"
    bl_label = "Reset to Prediction"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        import json

        import numpy as np

        from ca2t_core.editing import articulation_plan as plan
        from ca2t_core.geometry.motion import MotionParams
        body = self.body(context)
        r = body.ca2t
        part = r.part
        if part is None:  # deleted by hand since Transfer
            self.report({"ERROR"}, f"the part of '{body.name}' was deleted: Revert, then run Transfer again")
            return {"CANCELLED"}
        motion = MotionParams.from_dict(json.loads(r.prediction_json)["motion"]).canonical()
        edited = (r.motion_type != motion.type or not np.allclose(r.axis, motion.axis, atol=1e-6)
                  or not np.isclose(r.magnitude, motion.magnitude))
        # The pivot goes back to the point of the predicted axis next to the part.
        local = np.array([v.co for v in part.data.vertices]) + np.array(r.mesh_pivot)
        with records.suspended_updates():
            r.motion_type, r.axis, r.magnitude = motion.type, motion.axis, motion.magnitude
            r.pivot = plan.pivot_point(motion, local)
        apply.rekey(body, context.scene)
        self.report({"INFO"}, f"'{part.name}' has the predicted motion again" +
                    (" (your edits are undone)" if edited else " (it was not edited)"))
        return {"FINISHED"}


class OBJECT_OT_ca2t_next_hypothesis(ResultOperator, bpy.types.Operator):
    """Show the next of the hypotheses refinement ranked (the runners-up of the answer): the
    part, pivot, keys and axis arrow follow"""

    bl_idname = "object.ca2t_next_hypothesis"
    bl_label = "Next Hypothesis"
    bl_options = {"REGISTER", "UNDO"}

    index: bpy.props.IntProperty(name="Hypothesis", default=-1, min=-1,
                                 description="The hypothesis to show (-1: the one after the shown one)")

    def execute(self, context):
        from . import hypotheses
        body = self.body(context)
        try:
            index = hypotheses.next_index(body) if self.index < 0 else self.index
            h = hypotheses.use_hypothesis(context, body, index)
        except (CA2TError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        context.view_layer.objects.active = body
        hyps = hypotheses.stored(body)[0]
        self.report({"INFO"}, f"hypothesis {hypotheses.ranked(hyps).index(index) + 1} of {len(hyps)}: "
                              f"{hypotheses.row_label(h)}, {hypotheses.score_text(h)}")
        return {"FINISHED"}


class OBJECT_OT_ca2t_toggle_part(ResultOperator, bpy.types.Operator):
    """Move this candidate part with the others, or leave it on the body (splits again, keeps the
    motion)"""

    bl_idname = "object.ca2t_toggle_part"
    bl_label = "Toggle Part"
    bl_options = {"REGISTER", "UNDO"}

    index: bpy.props.IntProperty(name="Part", min=0)

    def execute(self, context):
        body = self.body(context)
        if len(body.ca2t.joints) > 1:
            self.report({"ERROR"}, "Toggle Part works on a result with one joint; Revert and "
                                   "transfer again to choose other parts")
            return {"CANCELLED"}
        moving = [item.moving for item in body.ca2t.parts]
        if self.index >= len(moving):
            self.report({"ERROR"}, f"there is no candidate part {self.index}")
            return {"CANCELLED"}
        moving[self.index] = not moving[self.index]
        if not any(moving) or all(moving):
            self.report({"ERROR"}, "at least one part must move and one must stay with the body")
            return {"CANCELLED"}
        try:
            apply.resplit(context, body, moving)
        except (CA2TError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        context.view_layer.objects.active = body
        return {"FINISHED"}


class OBJECT_OT_ca2t_match_camera(ResultOperator, bpy.types.Operator):
    """Add a camera at the predicted pose and field of view with the reference image as its
    background, and look through it"""

    bl_idname = "object.ca2t_match_camera"
    bl_label = "Match Camera"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from . import photo_camera
        body = self.body(context)
        cam = apply.match_camera(context, body)
        for area in (context.screen.areas if context.screen else []):
            if area.type == "VIEW_3D":
                area.spaces.active.region_3d.view_perspective = "CAMERA"
        path = bpy.path.abspath(body.ca2t.image_path or context.scene.ca2t.image_path)
        if path and photo_camera.exif_orientation(path) != 1:
            self.report({"WARNING"}, f"camera '{cam.name}' matches the predicted view of the upright "
                                     "photo, but Blender draws the background as the file stores it "
                                     "(its EXIF orientation ignored): save the photo upright to see it "
                                     "over the object")
            return {"FINISHED"}
        self.report({"INFO"}, f"camera '{cam.name}' matches the predicted view")
        return {"FINISHED"}


classes = (OBJECT_OT_ca2t_transfer, OBJECT_OT_ca2t_revert, OBJECT_OT_ca2t_flip,
           OBJECT_OT_ca2t_reset, OBJECT_OT_ca2t_next_hypothesis, OBJECT_OT_ca2t_toggle_part,
           OBJECT_OT_ca2t_match_camera)
