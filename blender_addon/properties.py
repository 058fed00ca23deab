"""What the add-on stores in the .blend file: the inputs on the scene, the result on the object.

``Scene.ca2t`` (``CA2T_SceneSettings``): the reference image and the animation settings.
``Object.ca2t`` (``CA2T_Result``): on the body (the object the user ran Transfer on), the link to
the split-off part, the axis arrow, the original mesh (for Revert), the prediction (editable:
type, axis, pivot, magnitude, camera) and the per-part probabilities. On the part and the arrow,
only ``role`` and ``body``.

Coordinates: the motion (axis, pivot, prismatic magnitude) is in the world frame as it was when
Transfer ran; the part and the arrow are parented to the body with that frame as their parent
space, so they follow the body when it is moved later.

Editing the motion or the animation settings calls ``apply.rekey`` through the update callbacks,
so the keyframes always show what the panel says.
"""

import math

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    IntVectorProperty,
    PointerProperty,
    StringProperty,
)

from ca2t_core.editing.articulation_plan import MOVED_FRAME, REST_FRAME

from . import apply, records

# File and folder properties take paths relative to the .blend file ("//photo.png"); Blender 5.0
# warns about such a path in a property that does not say so (the option is new in 4.5).
PATH_OPTIONS = ({"PATH_SUPPORTS_BLEND_RELATIVE"}
                if "is_path_supports_blend_relative" in bpy.types.Property.bl_rna.properties else set())


def _rekey(self, context):
    body = self.id_data
    if records.updates_suspended() or self.role != "BODY":
        return
    apply.rekey(body, context.scene)


def _rekey_scene(self, context):
    if records.updates_suspended():
        return
    for obj in context.scene.objects:
        if obj.ca2t.role == "BODY":
            apply.rekey(obj, context.scene)


PHOTO_TAG = "ca2t_photo"   # custom property of the image datablock the panel loaded for its preview


def _load_image(self, context):
    """Load the picked image once (here, not in draw()) so the panel can show its preview.

    A file the project's loader cannot read adds no datablock (Transfer reports it with what to
    do); the photo's datablock keeps a fake user, so it is saved with the .blend and its preview
    is there after reopening, and the one of the photo picked before is removed when nothing
    else uses it."""
    path = bpy.path.abspath(self.image_path)
    if not path:
        return
    try:
        from ca2t_core.formats.image_io import check_size, read_image
        check_size(read_image(path), path)
    except Exception:  # noqa: BLE001 - unreadable: leave no trace, Transfer says what is wrong
        return
    try:
        image = bpy.data.images.load(path, check_existing=True)
    except RuntimeError:
        return
    for old in [i for i in bpy.data.images if i.get(PHOTO_TAG) and i != image]:
        if old.users <= (1 if old.use_fake_user else 0):
            bpy.data.images.remove(old)
    image[PHOTO_TAG] = True
    image.use_fake_user = True
    image.preview_ensure()


class CA2T_PartProbability(bpy.types.PropertyGroup):
    """One candidate part of the prediction."""

    index: IntProperty(name="Part")
    probability: FloatProperty(name="Probability", min=0.0, max=1.0, subtype="FACTOR")
    movable_share: FloatProperty(name="Movable Share", min=0.0, max=1.0, subtype="FACTOR")
    moving: BoolProperty(name="Moving")
    faces: IntProperty(name="Faces")


def _switch_joint(self, context):
    """Picking another joint in the list loads it into the fields the panel edits."""
    if records.updates_suspended() or self.role != "BODY":
        return
    from . import joints
    joints.load_joint(self.id_data, self.active_joint, context.scene)


class CA2T_MergedObject(bpy.types.PropertyGroup):
    """Another selected mesh whose faces (a copy) the transfer took as candidate parts: hidden
    while the result stands, shown again as it was by Revert."""

    obj: PointerProperty(type=bpy.types.Object, name="Object")
    hidden: BoolProperty()
    hide_viewport: BoolProperty()
    hide_render: BoolProperty()


class CA2T_Joint(bpy.types.PropertyGroup):
    """One joint of a body with several (``joints.py``): the per-joint fields of CA2T_Result."""

    part: PointerProperty(type=bpy.types.Object, name="Part")
    arrow: PointerProperty(type=bpy.types.Object, name="Axis Arrow")
    mesh_pivot: FloatVectorProperty(size=3, subtype="TRANSLATION")
    motion_type: StringProperty(name="Type", default="revolute")
    axis: FloatVectorProperty(name="Axis", size=3, default=(0.0, 0.0, 1.0))
    pivot: FloatVectorProperty(name="Pivot", size=3, subtype="TRANSLATION")
    magnitude: FloatProperty(name="Magnitude")
    image_path: StringProperty(name="Image", subtype="FILE_PATH", options=PATH_OPTIONS)
    prediction_json: StringProperty()
    mask_preview: PointerProperty(type=bpy.types.Image, name="Mask Overlay")
    azimuth: FloatProperty(subtype="ANGLE")
    elevation: FloatProperty(subtype="ANGLE")
    inplane: FloatProperty(subtype="ANGLE")
    fov: FloatProperty(default=40.0)
    cam_distance: FloatProperty(default=2.0)
    norm_center: FloatVectorProperty(size=3)
    norm_scale: FloatProperty(default=1.0)
    parts: CollectionProperty(type=CA2T_PartProbability)


def _get_fov(self):
    return math.radians(self.fov)


def _set_fov(self, value):
    self.fov = math.degrees(value)


def _get_angle(self):
    return self.magnitude


def _set_angle(self, value):
    self.magnitude = value


class CA2T_Result(bpy.types.PropertyGroup):
    role: EnumProperty(name="Role", items=[("NONE", "None", "Not part of a transfer"),
                                           ("BODY", "Body", "The object Transfer ran on"),
                                           ("PART", "Part", "The split-off moving part"),
                                           ("ARROW", "Arrow", "The axis arrow")], default="NONE")
    body: PointerProperty(type=bpy.types.Object, name="Body")
    part: PointerProperty(type=bpy.types.Object, name="Part")
    arrow: PointerProperty(type=bpy.types.Object, name="Axis Arrow")
    camera: PointerProperty(type=bpy.types.Object, name="Camera")
    original_mesh: PointerProperty(type=bpy.types.Mesh, name="Original Mesh",
                                   description="The mesh before Transfer; Revert puts it back")
    hidden_modifiers: StringProperty(
        name="Hidden Modifiers",
        description="JSON list of modifiers baked into the split mesh and hidden; Revert shows them again")
    merged: CollectionProperty(type=CA2T_MergedObject,
                               description="Other selected meshes taken as candidate parts (hidden)")
    mesh_pivot: FloatVectorProperty(size=3, subtype="TRANSLATION",
                                    description="Where the part's mesh origin is now (internal)")

    motion_type: EnumProperty(name="Type", items=[("revolute", "Revolute", "Rotates about the axis"),
                                                  ("prismatic", "Prismatic", "Slides along the axis")],
                              update=_rekey)
    axis: FloatVectorProperty(name="Axis", size=3, default=(0.0, 0.0, 1.0), subtype="XYZ",
                              description="Motion axis in world space (normalized when keyed)",
                              update=_rekey)
    pivot: FloatVectorProperty(name="Pivot", size=3, subtype="TRANSLATION",
                               description="The part's origin on the hinge, world space",
                               update=_rekey)
    magnitude: FloatProperty(name="Magnitude", update=_rekey,
                             description="Radians (revolute) or scene units (prismatic), "
                                         "right-hand rule about the axis")
    # The same value shown in the scene's angle / length unit.
    angle: FloatProperty(name="Angle", subtype="ANGLE", get=_get_angle, set=_set_angle,
                         description="How far the part turns, right-hand rule about the axis")
    distance: FloatProperty(name="Slide Distance", subtype="DISTANCE", unit="LENGTH", get=_get_angle,
                            set=_set_angle, description="How far the part slides along the axis")

    # Angles as Blender keeps them: radians, shown in the scene's rotation unit. ca2t_core's
    # CameraPose is in degrees: records.pose_angles / records.stored_pose convert.
    azimuth: FloatProperty(name="Azimuth", subtype="ANGLE",
                           description="Predicted camera: angle about the vertical from Blender's Front "
                                       "view (positive: seen from the right)")
    elevation: FloatProperty(name="Elevation", subtype="ANGLE",
                             description="Predicted camera: angle above the object's centre")
    inplane: FloatProperty(name="In-Plane", subtype="ANGLE",
                           description="Predicted camera roll about its viewing direction (positive: "
                                       "the picture turns counter-clockwise)")
    fov: FloatProperty(name="FOV (Degrees)", default=40.0, min=1.0, max=179.0,
                       description="Predicted field of view across the photo's longer side, degrees "
                                   "(stored; the panel shows Field of View)")
    # The field of view as the panel shows it: an angle in the scene's rotation unit.
    field_of_view: FloatProperty(name="Field of View", subtype="ANGLE", get=_get_fov, set=_set_fov,
                                 min=math.radians(1.0), max=math.radians(179.0),
                                 description="Predicted field of view across the photo's longer side")
    cam_distance: FloatProperty(name="Camera Distance", default=2.0, min=1e-4,
                                description="Predicted camera distance, normalized units")
    norm_center: FloatVectorProperty(size=3, description="Normalization centre (world)")
    norm_scale: FloatProperty(default=1.0, description="Normalization scale (1 / largest extent)")

    parts: CollectionProperty(type=CA2T_PartProbability)
    image_path: StringProperty(name="Image", subtype="FILE_PATH", options=PATH_OPTIONS)
    prediction_json: StringProperty(description="The prediction as the predictor returned it")
    mask_preview: PointerProperty(type=bpy.types.Image, name="Mask Overlay",
                                  description="The photo with the masks refinement scored against (packed "
                                              "into the .blend; mask_overlay.mask_overlay_image)")
    # Several joints: one record each; the fields above hold joint ``loaded_joint`` (joints.py).
    joints: CollectionProperty(type=CA2T_Joint)
    active_joint: IntProperty(name="Joint", min=0, update=_switch_joint,
                              description="The joint the panel shows and edits")
    loaded_joint: IntProperty(description="The joint the fields above hold (internal)")


class CA2T_SceneSettings(bpy.types.PropertyGroup):
    image_path: StringProperty(name="Reference Image", subtype="FILE_PATH", options=PATH_OPTIONS,
                               description="Photo of the object with its part moved",
                               update=_load_image)
    use_object_box: BoolProperty(name="Object Box", default=False,
                                 description="Tell where the object is in a busy photo: the network "
                                             "reads the photo grey outside the box (and a small margin)")
    object_box: IntVectorProperty(name="Object Box", size=4, min=0, default=(0, 0, 0, 0),
                                  description="The object's box in the photo's pixels, the photo upright: "
                                              "X0 Y0 (the top-left corner), X1 Y1 (one past the last "
                                              "column and row); Transfer and Add Joint from Photo refuse "
                                              "a box outside the photo or with no area")
    frame_start: IntProperty(name="Rest Frame", default=REST_FRAME, update=_rekey_scene,
                             description="Frame where the part is at rest")
    frame_end: IntProperty(name="Moved Frame", default=MOVED_FRAME, update=_rekey_scene,
                           description="Frame where the part reaches the predicted motion")
    loop: BoolProperty(name="Loop Back", default=False, update=_rekey_scene,
                       description="Go back to rest after the moved frame (as many frames again)")
    extrapolate: FloatProperty(name="Amount", default=1.0, min=-10.0, max=10.0, update=_rekey_scene,
                               description="Share of the predicted magnitude reached at the moved "
                                           "frame: < 1 interpolates, > 1 extrapolates")
    seed: IntProperty(name="Seed", default=0, min=0, description="Seed of the point sampling")
    refine: BoolProperty(name="Refine", default=True,
                         description="Snap the predicted joint to the part's geometry and check the "
                                     "hypotheses against the photo (render and compare)")
    use_selected: BoolProperty(name="Selected Meshes as Parts", default=False,
                               description="Also use the other selected meshes, each one as a candidate "
                                           "part; the active mesh stays the body and its own loose parts "
                                           "stay candidates (copies are joined; the objects stay as they "
                                           "are). Off: only the active mesh is transferred")


classes = (CA2T_PartProbability, CA2T_MergedObject, CA2T_Joint, CA2T_Result, CA2T_SceneSettings)


def register_properties():
    bpy.types.Object.ca2t = PointerProperty(type=CA2T_Result)
    bpy.types.Scene.ca2t = PointerProperty(type=CA2T_SceneSettings)


def unregister_properties():
    del bpy.types.Scene.ca2t
    del bpy.types.Object.ca2t
