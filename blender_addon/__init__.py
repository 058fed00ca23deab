"""CA2T Articulation: one photo of an object with a part moved makes its rest-state mesh move.

The Blender extension (4.2+). The 3D viewport's sidebar gets an "Articulation" tab: pick the mesh
at rest and the photo, Transfer Articulation splits the moving part off, puts its pivot on the
predicted hinge and keyframes the motion; the prediction stays editable and exports as animated
glTF, URDF or MJCF.

Modules, one per feature: ``properties`` (what is stored in the .blend), ``apply`` (the bpy
side of applying a prediction), ``operators`` (Transfer and the operators on a result),
``background`` (the predictor cache and the prediction in a worker thread that Transfer and Add
Joint share), ``result_poll`` (when a result operator may run), ``joint_operators`` with
``joints`` (several joints on one body), ``joint_fix`` (the fix buttons: snap the axis, snap to
the part's edges, pivot to a vertex, switch the joint type), ``export`` (glTF, URDF, MJCF and
their operators), ``panels`` (the sidebar), ``preferences`` (with ``installer``: the background
"Install PyTorch"), ``preview`` (still renders). The library ``ca2t_core`` (no bpy) comes with the
built extension as a wheel that Blender installs into its managed extension site-packages
(``package.py``); in a source checkout it is the repository's own package.
"""
from __future__ import annotations

import sys

import bpy

# Read only by Blender before 4.2, which installs the zip's folder as a legacy add-on: it lists
# this one add-on with "requires a newer Blender", and enabling it stops at the check below.
bl_info = {"name": "CA2T Articulation", "blender": (4, 2, 0), "category": "Animation",
           "description": "Needs Blender 4.2 or newer (install it as an extension there)"}

if bpy.app.version < (4, 2, 0):
    raise ImportError(f"CA2T Articulation needs Blender 4.2 or newer; this is Blender "
                      f"{bpy.app.version_string}. Install the zip in Blender 4.2+ "
                      "(Edit > Preferences > Get Extensions > Install from Disk)")

from . import background, export, joint_fix, joint_operators, operators, panels, preferences, properties  # noqa: E402

_classes = (*properties.classes, *preferences.classes, *operators.classes, *export.classes, *panels.classes,
            *joint_operators.classes, *joint_fix.classes)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(_classes)


def _menu_export(self, context):
    self.layout.operator("export_scene.ca2t_gltf", text="CA2T Articulated (.glb)")
    self.layout.operator("export_scene.ca2t_urdf", text="CA2T Articulated (URDF)")
    self.layout.operator("export_scene.ca2t_mjcf", text="CA2T Articulated (MJCF)")


def register():
    _register_classes()
    properties.register_properties()
    bpy.types.TOPBAR_MT_file_export.append(_menu_export)
    try:
        preferences.add_dependency_paths(preferences.get().site_packages)
    except (AttributeError, KeyError):
        preferences.add_dependency_paths()


def _forget_modules() -> None:
    """Drop this extension's modules (the package itself too) and its library from
    ``sys.modules``, so that a disabled extension leaves nothing imported behind and enabling it
    again, or a newer zip installed in the same session, imports the new code (Python would
    otherwise keep the first ``ca2t_core`` it loaded). Only for the installed extension: in a
    source checkout the library is the repository's, shared with whatever else imported it."""
    if not __package__.startswith("bl_ext."):
        return
    core = sys.modules.get("ca2t_core")
    ours = core is None or ".local" in (getattr(core, "__file__", "") or "")  # Blender's wheels put it there
    for name in list(sys.modules):
        if name == __package__ or name.startswith(__package__ + ".") or \
                (ours and (name == "ca2t_core" or name.startswith("ca2t_core."))):
            del sys.modules[name]
    parent, _, leaf = __package__.rpartition(".")
    if parent in sys.modules and getattr(sys.modules[parent], leaf, None) is not None:
        delattr(sys.modules[parent], leaf)  # the import system's link from the repository package


def unregister():
    preferences.stop_install("stopped because the add-on was disabled")
    bpy.types.TOPBAR_MT_file_export.remove(_menu_export)
    properties.unregister_properties()
    _unregister_classes()
    background._PREDICTORS.clear()
    preferences.remove_dependency_paths()  # the extension's and the extra site-packages
    _forget_modules()
