"""Operators for bodies with several joints: Add Joint from Photo and Select Joint.

``object.ca2t_add_joint`` (Add Joint from Photo) predicts one more joint from another photo of
the same object and splits its part off the body (``joints``: prepare, predict, finish); its
steps run through ``background.PredictionInBackground`` as Transfer's do: from the UI the network
runs in a worker thread (progress, Esc cancels), from scripts and in background mode
synchronously. ``object.ca2t_select_joint`` makes a listed joint the one the panel edits. Each is
one undo step; errors are reported, never raised into the UI. The Joints panel is in ``panels``,
the MJCF export with the others in ``export``.
"""
import bpy
from bpy.props import IntProperty, StringProperty

from ca2t_core.errors import InputError

from . import apply, joints
from .background import PredictionInBackground, running_poll
from .properties import PATH_OPTIONS
from .result_poll import RESULT_NEEDED, ResultOperator


class OBJECT_OT_ca2t_add_joint(PredictionInBackground, ResultOperator, bpy.types.Operator):
    """Predict another moving part of this object from another photo (one part moved in it) and
    split it off the body; the parts found so far are left out of the candidates"""

    bl_idname = "object.ca2t_add_joint"
    bl_label = "Add Joint from Photo"
    bl_options = {"REGISTER", "UNDO"}

    image: StringProperty(name="Image", subtype="FILE_PATH", options=PATH_OPTIONS,
                          description="Photo with the new part moved; empty uses the panel's image")

    what, title = "joint prediction", "Add Joint"
    _inputs = None  # ``joints.JointInput``: the body read for the network, its baked mesh

    @classmethod
    def poll(cls, context):
        if not running_poll(cls):
            return False
        if apply.result_body(context.active_object) is None:
            cls.poll_message_set(RESULT_NEEDED)
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode first")
            return False
        return True

    # -- the steps of ``PredictionInBackground``: prepare (bpy), work (no bpy), finish (bpy) -----
    def prepare(self, context):
        """Read the photo (grey outside the scene's Object Box when it is on) and the body for the
        network (``joints.prepare_joint``: its ``arrays`` are all the worker gets); returns (body,
        (image, arrays, seed))."""
        if context.mode != "OBJECT":
            raise InputError("switch to Object Mode first")
        body = self.body(context)
        path = self.image or context.scene.ca2t.image_path
        image = apply.load_image_array(path, apply.object_box(context.scene))
        self._inputs, self._path = joints.prepare_joint(context, body), path
        return body, (image, self._inputs.arrays, context.scene.ca2t.seed)

    @staticmethod
    def work(predictor, inputs):
        image, arrays, seed = inputs
        return joints.predict_joint(predictor, image, arrays, seed)

    def finish(self, context, body, prediction):
        part = joints.finish_joint(context, body, self._inputs, prediction, self._path)
        self._inputs = None  # the split used the baked mesh
        part.select_set(True)  # the user's selection stays
        body.select_set(True)
        context.view_layer.objects.active = body
        r = body.ca2t
        self.report({"INFO"}, f"joint {len(r.joints)}: {r.motion_type} part '{part.name}' "
                              f"({len(part.data.polygons)} faces)")

    def discard(self):
        inputs, self._inputs = self._inputs, None
        if inputs is not None:
            joints.discard(inputs)


class OBJECT_OT_ca2t_select_joint(ResultOperator, bpy.types.Operator):
    """Show and edit this joint in the panel"""

    bl_idname = "object.ca2t_select_joint"
    bl_label = "Select Joint"
    bl_options = {"REGISTER", "UNDO"}

    index: IntProperty(name="Joint", min=0)

    def execute(self, context):
        body = self.body(context)
        try:
            joints.load_joint(body, self.index, context.scene)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}


classes = (OBJECT_OT_ca2t_add_joint, OBJECT_OT_ca2t_select_joint)
