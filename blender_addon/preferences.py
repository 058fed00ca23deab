"""Add-on preferences: where torch comes from, which weights, device and inference settings.

torch is not part of Blender. It is found, in this order, in the extension's own user folder
(``bpy.utils.extension_path_user(__package__, path="site-packages")``, where "Install PyTorch"
puts it and where Blender puts wheels bundled in the extension), in an extra site-packages folder
the user names (an existing Python 3.11 environment), then on Blender's own path.
"""

import importlib
import importlib.util
import os
import sys
import time

import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from ca2t_core.editing.articulation_plan import MOVABLE_THRESHOLD

from . import installer
from .properties import PATH_OPTIONS

ADDON = __package__


def user_site_packages(create: bool = False) -> str:
    """The extension's own site-packages folder (empty string outside an extension install)."""
    try:
        return bpy.utils.extension_path_user(ADDON, path="site-packages", create=create)
    except (ValueError, AttributeError):
        return ""  # registered as a plain package (development, tests): no extension folder


_ADDED_PATHS: list = []  # the sys.path entries this add-on put there, in order


def add_dependency_paths(extra: str = "") -> None:
    """Put the extension's site-packages and the user's extra folder on ``sys.path`` (each one
    recorded, so that :func:`remove_dependency_paths` takes off exactly what was added)."""
    for path in (user_site_packages(), bpy.path.abspath(extra) if extra else ""):
        if path and os.path.isdir(path) and path not in sys.path:
            sys.path.append(path)
            _ADDED_PATHS.append(path)
    importlib.invalidate_caches()


def remove_dependency_paths(keep=()) -> None:
    """Take the entries :func:`add_dependency_paths` put on ``sys.path`` off again, but those in
    ``keep`` (unregister; a changed Extra Site-Packages). Entries that were there before the
    add-on stay. Modules already imported from them (torch) stay loaded: Python cannot unload
    a compiled extension."""
    for path in [p for p in _ADDED_PATHS if p not in keep]:
        while path in sys.path:
            sys.path.remove(path)
        sys.path_importer_cache.pop(path, None)
        _ADDED_PATHS.remove(path)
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
# What "Install PyTorch" installs: the CPU build of the torch the project pins, and Pillow, with
# their dependencies, each wheel checked against its sha256: TORCH_REQUIREMENTS (made from the
# tested environment by `python3 build.py torch-requirements`) pins them all.
PINNED = ("torch==2.13.0", "pillow==13.0.0")
TORCH_REQUIREMENTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "torch_requirements.txt")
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
    remove_dependency_paths(keep=(user_site_packages(),))  # the folder named before goes off
    add_dependency_paths(self.site_packages)


class CA2T_AddonPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    site_packages: StringProperty(
        name="Extra Site-Packages", subtype="DIR_PATH", update=_paths_changed, options=PATH_OPTIONS,
        description="A Python 3.11 site-packages folder that already holds torch")
    checkpoint: StringProperty(
        name="Checkpoint", subtype="FILE_PATH", options=PATH_OPTIONS,
        description="CA2T-Net weights (.pt); empty uses the weights shipped with the add-on")
    device: EnumProperty(name="Device", items=_DEVICES, default="cpu")
    threads: IntProperty(
        name="CPU Threads", default=default_threads(), min=1, max=max(1, os.cpu_count() or 1),
        description="Threads torch may use for the network inside Blender (default: half the "
                    "cores, at most 4)")
    points_per_part: IntProperty(
        name="Points per Part", default=0, min=0, max=4096,
        description="Points sampled per candidate part (0: the value the weights were trained with)")
    threshold: FloatProperty(
        name="Movable Threshold", default=MOVABLE_THRESHOLD, min=0.0, max=1.0, subtype="FACTOR",
        description="A part moves when more than this share of its points is predicted movable")

    def draw(self, context):
        layout = self.layout
        box = layout.box()
        box.label(text=torch_status(), icon="INFO")
        draw_install(box)
        box.label(text=INSTALL_NOTE, icon="LOCKED")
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
    threshold = MOVABLE_THRESHOLD


def get(context=None):
    """The add-on preferences, or their defaults."""
    context = context or bpy.context
    addon = context.preferences.addons.get(ADDON)
    return addon.preferences if addon is not None else _Defaults()


def online_access() -> bool:
    """Blender's Allow Online Access (Preferences > System > Network), as Blender started with it."""
    return bool(getattr(bpy.app, "online_access", True))


INSTALL_NOTE = ("Installs torch 2.13.0 (CPU), Pillow 13.0.0 and their dependencies as pinned and "
                "hash-checked in torch_requirements.txt")


def install_commands(target: str) -> list:
    """The commands "Install PyTorch" runs (tests put a stand-in for pip here)."""
    return installer.pip_commands(sys.executable, target, TORCH_REQUIREMENTS, TORCH_INDEX,
                                  "https://pypi.org/simple")


_INSTALL: dict = {"runner": None}  # the install running or last run in this session


def install_runner():
    """The ``CommandRunner`` of the install running or last run (None before the first)."""
    return _INSTALL["runner"]


def start_install(target: str):
    """Start the install of ``TORCH_REQUIREMENTS`` into ``target`` in the background; returns its
    runner."""
    runner = installer.CommandRunner(install_commands(target), weights=(1, 19), optional={0})
    _INSTALL["runner"] = runner
    _INSTALL["target"] = target
    return runner.start()


def stop_install(reason: str = "cancelled") -> bool:
    """Terminate a running install (Cancel, the add-on disabled); False when none runs."""
    runner = install_runner()
    return runner is not None and runner.cancel(reason)


def finish_install(runner) -> tuple:
    """``(report level, message)`` of a run that is over; on success the new folder goes on
    ``sys.path`` and the status line is read again."""
    target = _INSTALL.get("target", "")
    if runner.state == "done":
        add_dependency_paths()
        _STATUS["time"] = -1e9  # show the new state at the next redraw
        return "INFO", f"PyTorch installed into {target}"
    if runner.state == "cancelled":
        return "WARNING", f"Installing PyTorch cancelled: {runner.message}; nothing more is installed"
    if any("DO NOT MATCH THE HASHES" in line for line in runner.lines):
        return "ERROR", ("Installing PyTorch failed: a downloaded wheel does not match its sha256 in "
                         "torch_requirements.txt (another platform's wheel, or a changed file); nothing "
                         "was installed. Set 'Extra Site-Packages' to an environment with torch instead")
    return "ERROR", (f"Installing PyTorch failed ({runner.message}). Check the internet connection, "
                     "or set 'Extra Site-Packages' to an environment with torch")


def _tag_redraw(context) -> None:
    for window in context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "PREFERENCES":
                area.tag_redraw()


class WM_OT_ca2t_install_torch(bpy.types.Operator):
    """Install PyTorch (CPU) and Pillow, pinned and hash-checked, into this extension's own
    folder with pip, in the background (needs the internet)"""

    bl_idname = "wm.ca2t_install_torch"
    bl_label = "Install PyTorch"

    _timer = None
    _runner = None

    @classmethod
    def poll(cls, context):
        runner = install_runner()
        if runner is not None and runner.running:
            cls.poll_message_set("The install is running: wait for it, or Cancel it")
            return False
        return True

    def _start(self):
        """The started runner (it may have failed to start), or None after reporting why the
        install may not run."""
        if not online_access():
            self.report({"ERROR"}, "Online access is off (Preferences > System > Network > Allow "
                                   "Online Access): turn it on to install PyTorch, or set 'Extra "
                                   "Site-Packages' to an environment with torch")
            return None
        target = user_site_packages(create=True)
        if not target:
            self.report({"ERROR"}, "The add-on is not installed as an extension; install torch into "
                                   "a Python 3.11 environment and set 'Extra Site-Packages'")
            return None
        return start_install(target)

    def _end(self, runner):
        level, message = finish_install(runner)
        self.report({level}, message)
        return {"FINISHED"} if runner.state == "done" else {"CANCELLED"}

    # -- scripts and background mode: the same runner, waited for -------------------------------
    def execute(self, context):
        runner = self._start()
        if runner is None:
            return {"CANCELLED"}
        runner.wait()
        return self._end(runner)

    # -- the button: a modal timer polls the runner, Blender stays responsive -------------------
    def invoke(self, context, event):
        if context.window is None:  # no event loop (background mode)
            return self.execute(context)
        runner = self._start()
        if runner is None:
            return {"CANCELLED"}
        if not runner.running:  # pip could not even start
            return self._end(runner)
        self._runner = runner
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.25, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        state = self._runner.poll()
        _tag_redraw(context)
        if state == "running":
            return {"PASS_THROUGH"}
        context.window_manager.event_timer_remove(self._timer)
        self._timer = None
        return self._end(self._runner)

    def cancel(self, context):
        """Blender ends the operator (its window closed, another file loaded): pip stops too."""
        stop_install("stopped because Blender ended the install")
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None


class WM_OT_ca2t_install_cancel(bpy.types.Operator):
    """Stop the running PyTorch install (terminates pip)"""

    bl_idname = "wm.ca2t_install_cancel"
    bl_label = "Cancel Install"

    @classmethod
    def poll(cls, context):
        runner = install_runner()
        if runner is None or not runner.running:
            cls.poll_message_set("No install is running")
            return False
        return True

    def execute(self, context):
        if not stop_install():
            self.report({"INFO"}, "No install is running")
            return {"CANCELLED"}
        self.report({"WARNING"}, f"Installing PyTorch cancelled: {install_runner().message}")
        return {"FINISHED"}


def draw_install(layout) -> None:
    """The install row: the button, or while it runs the progress and Cancel, then the outcome."""
    runner = install_runner()
    row = layout.row()
    if runner is not None and runner.running:
        text = f"{runner.status} ({runner.elapsed():.0f} s)"
        if hasattr(layout, "progress"):
            row.progress(factor=runner.fraction, type="BAR", text=text)
        else:
            row.label(text=f"{100 * runner.fraction:.0f}%: {text}", icon="TIME")
        row.operator("wm.ca2t_install_cancel", icon="CANCEL")
        return
    row.operator("wm.ca2t_install_torch", icon="IMPORT")
    if runner is not None:
        icon = {"done": "CHECKMARK", "cancelled": "CANCEL"}.get(runner.state, "ERROR")
        layout.label(text=f"Last install: {runner.state}, {runner.message}", icon=icon)


classes = (CA2T_AddonPreferences, WM_OT_ca2t_install_torch, WM_OT_ca2t_install_cancel)
