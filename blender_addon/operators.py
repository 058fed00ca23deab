"""Operators of the Articulation tab: transfer, revert, flip, reset, next hypothesis, match
camera, export.

``object.ca2t_transfer`` is one undoable step. Run from a script (``EXEC_DEFAULT``, the headless
``ca2t transfer``) it predicts and applies synchronously; run from the UI (``INVOKE_DEFAULT``) the
network runs in a worker thread while a modal timer keeps Blender responsive, shows progress and
lets Esc cancel (``start_in_background`` / ``background_modal``, which Add Joint from Photo
shares). Both paths share ``_prepare`` and ``_finish``.

The predictor (torch model) is loaded once per (checkpoint, device, points, threshold) and kept.
"""

import sys
import threading
import traceback

import bpy
from bpy.props import StringProperty
from bpy_extras.io_utils import ExportHelper

from ca2t_core.errors import CA2TError, InputError

from . import apply, export, preferences, records
from .properties import PATH_OPTIONS

_PREDICTORS: dict = {}


_RUNNING: list = []  # the transfer running in the background (at most one)


def predictor_key(context) -> tuple:
    """``(key, threads)`` of the predictor the current preferences ask for (main thread)."""
    prefs = preferences.get(context)
    preferences.add_dependency_paths(prefs.site_packages)
    key = (bpy.path.abspath(prefs.checkpoint) if prefs.checkpoint else "", prefs.device,
           int(prefs.points_per_part), round(float(prefs.threshold), 6))
    return key, int(prefs.threads)


def get_predictor(context):
    """The cached ``Predictor`` for the current preferences (loads the weights once)."""
    return load_predictor(*predictor_key(context))


def load_predictor(key: tuple, threads: int):
    """The cached ``Predictor`` for ``key``, loaded (torch import, weights) when needed. No bpy:
    the interactive transfer calls it from its worker thread, so the UI does not freeze."""
    if key not in _PREDICTORS:
        try:
            import torch  # noqa: F401  (a clear message when it is missing)
        except ImportError:
            raise InputError("PyTorch is not available in Blender's Python: open Edit > "
                             "Preferences > Add-ons > CA2T Articulation and click 'Install "
                             "PyTorch', or set 'Extra Site-Packages' to a Python 3.11 environment "
                             "that has torch") from None
        if key[1] == "cuda" and not torch.cuda.is_available():
            raise InputError("the device preference is CUDA, but this torch sees no CUDA GPU: choose "
                             "CPU in the add-on preferences")
        from ca2t_core.model.predictor import Predictor
        _PREDICTORS.clear()  # one model in memory at a time
        _PREDICTORS[key] = Predictor(checkpoint=key[0] or None, device=key[1],
                                     points_per_part=key[2] or None, threshold=key[3])
    set_threads(threads)
    return _PREDICTORS[key]


def set_threads(threads: int) -> None:
    """Bound torch's threads to the preference (torch's default, every core, fights Blender and
    whatever else runs for them)."""
    torch = sys.modules.get("torch")
    if torch is not None and torch.get_num_threads() != int(threads):
        torch.set_num_threads(int(threads))


def set_predictor(context, predictor) -> None:
    """Use ``predictor`` for the current preferences (benchmarks, tests with other weights)."""
    prefs = preferences.get(context)
    key = (bpy.path.abspath(prefs.checkpoint) if prefs.checkpoint else "", prefs.device,
           int(prefs.points_per_part), round(float(prefs.threshold), 6))
    _PREDICTORS.clear()
    _PREDICTORS[key] = predictor
    set_threads(prefs.threads)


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


# ---- the network in a worker thread (Transfer, Add Joint from Photo) ---------------------------
# From the UI the prediction runs in a worker thread that gets only arrays and the predictor's key
# (no bpy in it), while a modal timer keeps Blender responsive and shows progress; Esc cancels,
# and a body deleted (or the step undone) meanwhile ends the run with a message. One such run at
# a time: ``_RUNNING`` greys out both operators while it goes. The operator keeps ``_thread``,
# ``_timer``, ``_ticks``, ``_body`` and ``_outcome`` (the worker's ``value`` or ``error``).


def running_poll(cls) -> bool:
    """False, with the poll message set, while a prediction runs in the background."""
    if _RUNNING:
        cls.poll_message_set("A prediction is running: wait for it, or press Esc to cancel it")
        return False
    return True


def start_in_background(op, context, body, work) -> set:
    """Start ``work()`` (no bpy) in a worker thread and ``op``'s modal timer; ``body`` is the
    object the result goes on. Returns ``{'RUNNING_MODAL'}``."""
    op._body, op._outcome = body, {}

    def run():
        try:
            op._outcome["value"] = work()
        except Exception as exc:  # reported in the main thread
            op._outcome["error"] = exc

    op._thread = threading.Thread(target=run, daemon=True)
    op._thread.start()
    wm = context.window_manager
    op._timer = wm.event_timer_add(0.1, window=context.window)
    op._ticks = 0
    wm.progress_begin(0, 100)
    wm.modal_handler_add(op)
    context.workspace.status_text_set("CA2T: predicting the articulation... (Esc to cancel)")
    _RUNNING.append(op)  # Transfer and Add Joint are greyed out until this run ends
    return {"RUNNING_MODAL"}


def end_in_background(op, context) -> None:
    """The run is over: not running any more, timer removed, progress and status ended."""
    if op in _RUNNING:
        _RUNNING.remove(op)
    wm = context.window_manager
    if op._timer is not None:
        wm.event_timer_remove(op._timer)
        op._timer = None
    wm.progress_end()
    if context.workspace is not None:
        context.workspace.status_text_set(None)


def background_modal(op, context, event, what: str, complete, fail, discard) -> set:
    """One modal event of a run started with :func:`start_in_background`. ``what`` names the run
    in messages ("transfer"); ``complete(value)`` applies the worker's result (main thread),
    ``fail(exc)`` reports a failure, drops what was prepared and returns ``{'CANCELLED'}``,
    ``discard()`` only drops it."""
    if event.type == "ESC":
        end_in_background(op, context)  # the thread finishes on its own; its result is dropped
        discard()
        op.report({"INFO"}, f"{what} cancelled")  # the user's choice, not an error
        return {"CANCELLED"}
    if event.type != "TIMER":
        return {"PASS_THROUGH"}
    op._ticks += 1
    context.window_manager.progress_update(min(95, op._ticks))
    body = op._body
    if not (apply._alive(body) and body.name in context.scene.objects):
        # The body was deleted, or the step undone (undo rebuilds every datablock).
        end_in_background(op, context)
        discard()
        op.report({"ERROR"}, f"the object went away while the {what} ran (deleted or undone); "
                             "nothing was changed")
        return {"CANCELLED"}
    if op._thread.is_alive():
        return {"RUNNING_MODAL"}
    if "error" not in op._outcome and not objects_in_object_mode([body, *getattr(op, "_others", ())]):
        # Edit Mode holds its own copy of the mesh and writes it back on leaving: a result
        # applied now would be half overwritten (a door left twice). It waits for Object Mode.
        if context.workspace is not None:
            context.workspace.status_text_set(f"CA2T: the {what} is ready: leave Edit Mode to apply "
                                              "it (Esc drops it)")
        return {"RUNNING_MODAL"}
    end_in_background(op, context)
    if "error" in op._outcome:
        # A user error keeps its message; anything else is a bug, reported as one with its
        # traceback in the console (not as a weights problem: a fault in refinement is not
        # cured by replacing good weights).
        return fail(op._outcome["error"])
    try:
        complete(op._outcome["value"])
    except Exception as exc:  # noqa: BLE001 - every failure is reported, never a traceback
        return fail(exc)
    return {"FINISHED"}


def report_failure(op, exc, what: str) -> set:
    """Report ``exc``: a user error (``CA2TError``) with its message, anything else (a
    ``ValueError`` from inside the predictor included) as a bug of CA2T, its traceback in the
    console. Returns ``{'CANCELLED'}``."""
    if not isinstance(exc, CA2TError):
        # the worker thread's exception carries its own traceback
        traceback.print_exception(type(exc), exc, exc.__traceback__)
        exc = f"{what} failed, a bug in CA2T ({type(exc).__name__}: {exc}); the console has the details"
    op.report({"ERROR"}, str(exc))
    return {"CANCELLED"}


class OBJECT_OT_ca2t_transfer(bpy.types.Operator):
    """Predict from the reference image how a part of the mesh moves, split it off, put its
    pivot on the hinge and keyframe the motion"""

    bl_idname = "object.ca2t_transfer"
    bl_label = "Transfer Articulation"
    bl_options = {"REGISTER", "UNDO"}

    image: StringProperty(name="Image", subtype="FILE_PATH", options=PATH_OPTIONS,
                          description="Reference image; empty uses the one set in the panel")

    _thread = None
    _timer = None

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

    # -- shared steps ---------------------------------------------------------------------------
    def _prepare(self, context, load=True):
        """Check the inputs, undo an earlier result, bake the mesh; returns (body, source,
        image array, image path, predictor); with ``load=False`` the predictor's
        ``predictor_key`` instead, for the worker thread to load."""
        active, others = _candidate_objects(context)
        if active is None or active.type != "MESH":
            raise InputError("select the mesh object to animate (the object at rest) and make it active")
        for obj in [active, *others]:  # refused before any work: nothing is read or changed
            problem = apply.not_editable(obj)
            if problem is not None:
                raise InputError(problem)
        path = self.image or context.scene.ca2t.image_path
        image = apply.load_image_array(path)
        if len(active.data.polygons) == 0 and active.ca2t.role != "BODY":
            raise InputError(f"'{active.name}' has no faces; transfer needs a surface mesh")
        predictor = get_predictor(context) if load else predictor_key(context)
        # An earlier result stays until the new one is ready: the rest state is baked with the
        # original meshes shown for the moment. Other selected meshes are candidate parts:
        # copies are joined, the objects stay as they are.
        with apply.at_rest([active, *others]):
            source = apply.read_source(active, context.evaluated_depsgraph_get(), others, context)
        self._others = others
        self._read = apply.rest_state([active, *others])
        return active, source, image, path, predictor

    @staticmethod
    def _predict(predictor, image, source, seed, refine=True):
        return predictor.predict(image, source.vertices, source.triangles, face_areas=source.tri_area,
                                 face_parts=source.candidates, seed=seed, refine=bool(refine))

    def _finish(self, context, body, source, prediction, path):
        others = [o for o in getattr(self, "_others", ()) if o.name in bpy.data.objects]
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

    @staticmethod
    def _discard(source) -> None:
        try:
            if source is not None and source.mesh.users == 0:
                bpy.data.meshes.remove(source.mesh)  # the baked copy, if the split did not use it
        except ReferenceError:
            pass  # already consumed by the split

    def _fail(self, exc, source=None):
        self._discard(source)
        return report_failure(self, exc, "Transfer")

    # -- synchronous path (scripts, headless) ---------------------------------------------------
    def execute(self, context):
        wm = context.window_manager
        wm.progress_begin(0, 3)
        source = None
        try:
            body, source, image, path, predictor = self._prepare(context)
            wm.progress_update(1)
            prediction = self._predict(predictor, image, source, context.scene.ca2t.seed,
                                       context.scene.ca2t.refine)
            wm.progress_update(2)
            self._finish(context, body, source, prediction, path)
        except Exception as exc:  # noqa: BLE001 - every failure is reported, never a traceback
            return self._fail(exc, source)
        finally:
            wm.progress_end()
        return {"FINISHED"}

    # -- interactive path: the network in a worker thread ---------------------------------------
    def invoke(self, context, event):
        if context.window is None:  # no event loop (background mode): nothing to keep responsive
            return self.execute(context)
        try:
            self._state = self._prepare(context, load=False)
        except Exception as exc:  # noqa: BLE001 - reported: a user error, or a bug as a bug
            return self._fail(exc)
        body, source, image, path, key = self._state
        seed, refine = context.scene.ca2t.seed, context.scene.ca2t.refine

        def work():  # no bpy in here: the arrays and the preferences were read in the main thread
            predictor = load_predictor(*key)  # torch and the weights load here, off the UI
            return self._predict(predictor, image, source, seed, refine)

        return start_in_background(self, context, body, work)

    def modal(self, context, event):
        body, source, image, path, key = self._state
        return background_modal(self, context, event, "transfer",
                                complete=lambda prediction: self._finish(context, body, source, prediction, path),
                                fail=lambda exc: self._fail(exc, source), discard=lambda: self._discard(source))

    def cancel(self, context):
        """Blender ends the run (another file loaded, the window closed): Transfer is not left
        greyed out."""
        if self in _RUNNING:
            end_in_background(self, context)


# Why an operator on a result is greyed out when the active object holds none.
RESULT_NEEDED = ("Make a transferred object active (its body, part or axis arrow): run Transfer "
                 "Articulation first")


# Why an operator on a result is greyed out outside Object Mode.
OBJECT_MODE_NEEDED = ("Switch to Object Mode first (Tab): in Edit Mode the mesh being edited would "
                      "overwrite the result")


def objects_in_object_mode(objects) -> bool:
    """True when none of ``objects`` (and of the result objects of those that hold one) is in
    Edit Mode or another mode."""
    result = []
    for obj in objects:
        if apply._alive(obj):
            result.extend(apply.result_objects(apply.result_body(obj) or obj))
    return all(getattr(o, "mode", "OBJECT") == "OBJECT" for o in result)


def in_object_mode(context, body=None) -> bool:
    """True when the scene is in Object Mode and neither ``body`` nor any of its parts is in
    another mode. A result changed in Edit Mode would be undone half-way when Edit Mode writes
    its copy of the mesh back (a reverted body losing the part's faces)."""
    if context.mode != "OBJECT":
        return False
    return body is None or objects_in_object_mode([body])


class _ResultOperator:
    """Operators that act on an existing transfer result (the active object's body), in Object
    Mode only: they swap and split meshes, which Edit Mode would overwrite."""

    @classmethod
    def poll(cls, context):
        body = apply.result_body(context.active_object)
        if body is None:
            cls.poll_message_set(RESULT_NEEDED)
            return False
        if not in_object_mode(context, body):
            cls.poll_message_set(OBJECT_MODE_NEEDED)
            return False
        return True

    def body(self, context):
        return apply.result_body(context.active_object)


class OBJECT_OT_ca2t_revert(_ResultOperator, bpy.types.Operator):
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


class OBJECT_OT_ca2t_flip(_ResultOperator, bpy.types.Operator):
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


class OBJECT_OT_ca2t_reset(_ResultOperator, bpy.types.Operator):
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


class OBJECT_OT_ca2t_next_hypothesis(_ResultOperator, bpy.types.Operator):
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


class OBJECT_OT_ca2t_toggle_part(_ResultOperator, bpy.types.Operator):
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


class OBJECT_OT_ca2t_match_camera(_ResultOperator, bpy.types.Operator):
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


class EXPORT_SCENE_OT_ca2t_gltf(_ResultOperator, bpy.types.Operator, ExportHelper):
    """Export the body and its animated part as glTF binary (.glb)"""

    bl_idname = "export_scene.ca2t_gltf"
    bl_label = "Export Animated glTF"
    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb", options={"HIDDEN"})

    def execute(self, context):
        try:
            export.export_gltf(context, self.body(context), self.filepath)
        except (CA2TError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {self.filepath}")
        return {"FINISHED"}


class EXPORT_SCENE_OT_ca2t_urdf(_ResultOperator, bpy.types.Operator):
    """Export the result as a URDF folder <object>_urdf in the chosen folder with every joint,
    limits from rest to the predicted magnitude, inertials and effort/velocity limits"""

    bl_idname = "export_scene.ca2t_urdf"
    bl_label = "Export URDF"

    directory: StringProperty(name="Folder", subtype="DIR_PATH", options=PATH_OPTIONS)
    frame: bpy.props.EnumProperty(
        name="Frame", default="blender",
        items=[("blender", "Blender", "model.urdf in Blender's frame: +Z up, front -Y"),
               ("partnet", "PartNet-Mobility", "mobility.urdf in the PartNet-Mobility layout "
                                              "(Y-up meshes; the URDF world is turned 90 degrees)")])

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        if not self.directory:
            self.report({"ERROR"}, "choose a folder to write the URDF into")
            return {"CANCELLED"}
        try:
            body = self.body(context)
            folder, overwrite = export.urdf_folder_in(self.directory, body)
            folder = export.export_urdf(context, body, folder, overwrite=overwrite, frame=self.frame)
        except (CA2TError, OSError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {folder}")
        return {"FINISHED"}


classes = (OBJECT_OT_ca2t_transfer, OBJECT_OT_ca2t_revert, OBJECT_OT_ca2t_flip,
           OBJECT_OT_ca2t_reset, OBJECT_OT_ca2t_next_hypothesis, OBJECT_OT_ca2t_toggle_part,
           OBJECT_OT_ca2t_match_camera,
           EXPORT_SCENE_OT_ca2t_gltf, EXPORT_SCENE_OT_ca2t_urdf)
