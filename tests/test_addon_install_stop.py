""""Install PyTorch" never leaves pip running behind the user's back: disabling the add-on stops
it, and so does closing the Preferences window the install runs from (Blender then calls the
install operator's ``cancel``). A stand-in script plays a pip that takes long (no network).

Closing a window needs a window: in background mode ``bpy.ops`` runs ``execute`` (which waits
for the install) instead of ``invoke``, and an operator instance cannot be made from Python. So
the close test runs the operator's own ``invoke`` / ``modal`` / ``cancel`` on a plain object
with ``bpy.context`` plus a stand-in window and window manager, and calls ``cancel`` as Blender
does when it removes the modal handlers of a closing window (``WM_event_remove_handlers``). The
install, its child process and ``poll`` are the real ones."""
import os
import sys
import time
from types import SimpleNamespace

import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402

SLOW_PIP = '''
import time
print("Looking in indexes: https://download.pytorch.org/whl/cpu", flush=True)
print("Collecting torch==2.13.0", flush=True)
time.sleep(120)
print("Successfully installed torch-2.13.0+cpu", flush=True)
'''


@pytest.fixture
def install(tmp_path, monkeypatch):
    """The add-on enabled, its install pointed at the slow stand-in pip and a folder under
    tmp_path; yields its preferences module."""
    S.fresh_blender()
    from blender_addon import preferences
    script = tmp_path / "slow_pip.py"
    script.write_text(SLOW_PIP)
    target = tmp_path / "site-packages"
    target.mkdir()
    monkeypatch.setattr(preferences, "user_site_packages", lambda create=False: str(target))
    monkeypatch.setattr(preferences, "online_access", lambda: True)
    monkeypatch.setattr(preferences, "install_commands", lambda t: [[sys.executable, str(script)]])
    yield preferences
    preferences.stop_install()
    preferences._INSTALL["runner"] = None


def _collecting(runner, timeout=30.0):
    """Poll until the stand-in pip printed its "Collecting" line (it is running)."""
    end = time.monotonic() + timeout
    while "Collecting" not in runner.status and time.monotonic() < end:
        runner.poll()
        time.sleep(0.02)
    assert runner.running and "Collecting" in runner.status, runner.status
    return runner.pid


def _gone(pid) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True   # stopped and reaped
    return False


def test_disabling_the_addon_stops_pip(install):
    import addon_utils
    runner = install.start_install("unused")
    pid = _collecting(runner)
    addon_utils.disable("blender_addon", default_set=True)
    assert "blender_addon" not in bpy.context.preferences.addons
    assert runner.state == "cancelled" and _gone(pid)
    assert runner.message == f"stopped because the add-on was disabled (process {pid} stopped)"
    assert runner.returncode is not None and runner.returncode != 0   # terminated, not finished


def test_closing_preferences_stops_pip(install):
    op, context = S.operator_as_object(install.WM_OT_ca2t_install_torch), S.UiContext("the Preferences window")
    assert op.invoke(context, None) == {"RUNNING_MODAL"}
    runner = install.install_runner()
    assert context.window_manager.handlers == [op] and len(context.window_manager.timers) == 1
    pid = _collecting(runner)
    assert op.modal(context, SimpleNamespace(type="TIMER")) == {"PASS_THROUGH"}   # still running
    assert not bpy.ops.wm.ca2t_install_torch.poll()
    op.cancel(context)   # the window closes: Blender cancels the modal operator
    assert runner.state == "cancelled" and _gone(pid)
    assert runner.message == f"stopped because Blender ended the install (process {pid} stopped)"
    assert context.window_manager.timers == []
    assert bpy.ops.wm.ca2t_install_torch.poll(), "the button is available again"
    level, message = install.finish_install(runner)
    assert level == "WARNING" and "cancelled" in message
