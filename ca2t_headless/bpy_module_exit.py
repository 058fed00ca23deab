"""Exit cleanly from a process that imported Blender 4.2's ``bpy`` module.

With bpy 4.2.x (tested: 4.2.23) a process segfaults at exit as soon as any RNA property with an
``update=`` callback was registered (the add-on has them), even after unregistering it: six
lines reproduce it (register a PropertyGroup with ``FloatProperty(update=f)``, return). Python
atexit handlers still run normally, but the crash comes after them, in Blender's C-level
teardown, which frees the callbacks' Python data once the interpreter is gone; keeping an extra
reference to the callback does not help. bpy 5.0.1 exits cleanly. The process's exit status is
lost (139), so ``ca2t transfer`` and pytest report failure after a success.

The workaround: once the work is done and every Python atexit handler has run, flush stdio and
leave with ``os._exit(status)``, skipping Blender's teardown (nothing is left to write by then).

- ``finish(status)``: do that now (``ca2t`` calls it after a Blender-side command).
- ``install()``: do it at exit in any process, with the status of ``sys.exit`` or 1 after an
  uncaught exception (the bpy 4.2 test environment runs it from a ``.pth`` file;
  ``set_status`` lets pytest give its own status).

Only when ``bpy`` is loaded and older than 4.3; otherwise nothing changes.
"""
from __future__ import annotations

import atexit
import os
import sys

_status = [0]
_installed = [False]


def needed() -> bool:
    bpy = sys.modules.get("bpy")
    app = getattr(bpy, "app", None)
    return app is not None and tuple(app.version) < (4, 3, 0)


def _as_status(code) -> int:
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)
    return 1


def set_status(code) -> None:
    _status[0] = _as_status(code)


def finish(status: int) -> None:
    """Leave now with ``status`` when bpy 4.2 is loaded (see the module docstring)."""
    if needed():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(int(status))


def _at_exit() -> None:
    finish(_status[0])


def install() -> None:
    """Record the exit status (``sys.exit``, uncaught exceptions) and leave with it at exit."""
    if _installed[0]:
        return
    _installed[0] = True
    real_exit, real_hook = sys.exit, sys.excepthook

    def exit(code=0):
        _status[0] = 1 if isinstance(code, str) else _as_status(code)
        real_exit(code)

    def excepthook(kind, value, tb):
        _status[0] = 1
        real_hook(kind, value, tb)

    sys.exit, sys.excepthook = exit, excepthook
    atexit.register(_at_exit)  # registered first, so it runs after every other handler
