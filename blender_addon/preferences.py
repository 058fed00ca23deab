"""Add-on preferences: where torch comes from, which weights, device and inference settings.

torch is not part of Blender. It is found, in this order, in the extension's own user folder
(``bpy.utils.extension_path_user(__package__, path="site-packages")``, where "Install PyTorch"
puts it and where Blender puts wheels bundled in the extension), in an extra site-packages folder
the user names (an existing Python 3.11 environment), then on Blender's own path.
"""

import importlib
import importlib.util
import os
import subprocess
import sys
import time

import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

ADDON = __package__


def user_site_packages(create: bool = False) -> str:
    """The extension's own site-packages folder (empty string outside an extension install)."""
    try:
        return bpy.utils.extension_path_user(ADDON, path="site-packages", create=create)
    except (ValueError, AttributeError):
        return ""  # registered as a plain package (development, tests): no extension folder


def add_dependency_paths(extra: str = "") -> None:
    """Put the extension's site-packages and the user's extra folder on ``sys.path``."""
    for path in (user_site_packages(), bpy.path.abspath(extra) if extra else ""):
        if path and os.path.isdir(path) and path not in sys.path:
            sys.path.append(path)
    importlib.invalidate_caches()


_STATUS = {"time": -1e9, "text": ""}


def torch_status() -> str:
    """One line saying whether torch can be imported; cheap (no import unless already loaded,
    the path scan cached for a few seconds since panels call it on every redraw)."""
    now = time.monotonic()
    if now - _STATUS["time"] > 5.0:
        _STATUS["time"], _STATUS["text"] = now, _torch_status()
    return _STATUS["text"]


# Every module the add-on imports that Blender does not ship.
DEPENDENCIES = ("torch", "PIL")
# What "Install PyTorch" installs: the CPU build of the torch the project pins, and Pillow.
PINNED = ("torch==2.13.0", "pillow==13.0.0")
TORCH_INDEX = "https://download.pytorch.org/whl/cpu"


def missing_dependencies() -> list:
    """The modules of ``DEPENDENCIES`` that cannot be imported (no import, only a path scan)."""
    return [m for m in DEPENDENCIES if m not in sys.modules and importlib.util.find_spec(m) is None]


def _torch_status() -> str:
    missing = missing_dependencies()
    if missing:
        names = ", ".join("Pillow" if m == "PIL" else "PyTorch" for m in missing)
        return f"{names} not found: install below or point to a site-packages folder"
    torch = sys.modules.get("torch")
    if torch is not None:
        cuda = " + CUDA" if torch.cuda.is_available() else ""
        return f"PyTorch {torch.__version__} loaded (CPU{cuda}), Pillow found"
    spec = importlib.util.find_spec("torch")
    return f"PyTorch found at {os.path.dirname(os.path.dirname(spec.origin or ''))}, Pillow found"


# Fixed items: a dynamic list (CUDA only once torch is loaded) made a saved CUDA choice come back
# empty after a restart. Whether CUDA is usable is checked when the model loads.
_DEVICES = [("cpu", "CPU", "Run the network on the CPU"),
            ("cuda", "CUDA", "Run the network on the GPU (needs a CUDA build of torch and a GPU)")]


def default_threads() -> int:
    """Torch threads inside Blender: half the cores, 1 to 4 (more threads than free cores made a
    prediction several times slower on a loaded machine)."""
    return max(1, min(4, (os.cpu_count() or 2) // 2))


def _paths_changed(self, context):
    add_dependency_paths(self.site_packages)


class CA2T_AddonPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    site_packages: StringProperty(
        name="Extra site-packages", subtype="DIR_PATH", update=_paths_changed,
        description="A Python 3.11 site-packages folder that already holds torch")
    checkpoint: StringProperty(
        name="Checkpoint", subtype="FILE_PATH",
        description="CA2T-Net weights (.pt); empty uses the weights shipped with the add-on")
    device: EnumProperty(name="Device", items=_DEVICES, default="cpu")
    threads: IntProperty(
        name="CPU threads", default=default_threads(), min=1, max=max(1, os.cpu_count() or 1),
        description="Threads torch may use for the network inside Blender (default: half the "
                    "cores, at most 4)")
    points_per_part: IntProperty(
        name="Points per part", default=0, min=0, max=4096,
        description="Points sampled per candidate part (0: the value the weights were trained with)")
    threshold: FloatProperty(
        name="Movable threshold", default=0.5, min=0.0, max=1.0, subtype="FACTOR",
        description="A part moves when more than this share of its points is predicted movable")

    def draw(self, context):
        layout = self.layout
        box = layout.box()
        box.label(text=torch_status(), icon="INFO")
        row = box.row()
        row.operator("wm.ca2t_install_torch", icon="IMPORT")
        box.prop(self, "site_packages")
        layout.prop(self, "checkpoint")
        layout.prop(self, "device")
        layout.prop(self, "threads")
        layout.prop(self, "points_per_part")
        layout.prop(self, "threshold")


class _Defaults:
    """Preference values when the add-on is registered without being enabled (scripts, tests)."""

    site_packages = ""
    checkpoint = ""
    device = "cpu"
    threads = default_threads()
    points_per_part = 0
    threshold = 0.5


def get(context=None):
    """The add-on preferences, or their defaults."""
    context = context or bpy.context
    addon = context.preferences.addons.get(ADDON)
    return addon.preferences if addon is not None else _Defaults()


class WM_OT_ca2t_install_torch(bpy.types.Operator):
    """Install PyTorch (CPU) and Pillow into this extension's own folder with pip (needs the
    internet)"""

    bl_idname = "wm.ca2t_install_torch"
    bl_label = "Install PyTorch"

    def execute(self, context):
        if not getattr(bpy.app, "online_access", True):
            self.report({"ERROR"}, "Online access is off (Preferences > System > Network > Allow "
                                   "Online Access): turn it on to install PyTorch, or set 'Extra "
                                   "site-packages' to an environment with torch")
            return {"CANCELLED"}
        target = user_site_packages(create=True)
        if not target:
            self.report({"ERROR"}, "The add-on is not installed as an extension; install torch into "
                                   "a Python 3.11 environment and set 'Extra site-packages'")
            return {"CANCELLED"}
        py = sys.executable
        wm = context.window_manager
        wm.progress_begin(0, 2)
        try:
            subprocess.run([py, "-m", "ensurepip"], check=False, capture_output=True)
            wm.progress_update(1)
            proc = subprocess.run([py, "-m", "pip", "install", "--upgrade", "--target", target,
                                   "--index-url", TORCH_INDEX,
                                   "--extra-index-url", "https://pypi.org/simple", *PINNED],
                                  capture_output=True, text=True)
        finally:
            wm.progress_end()
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["pip failed"]
            self.report({"ERROR"}, f"Installing PyTorch failed: {tail[0]}. Check the internet "
                                   "connection, or set 'Extra site-packages' to an environment with torch")
            return {"CANCELLED"}
        add_dependency_paths()
        _STATUS["time"] = -1e9  # show the new state at the next redraw
        self.report({"INFO"}, f"PyTorch installed into {target}")
        return {"FINISHED"}


classes = (CA2T_AddonPreferences, WM_OT_ca2t_install_torch)
