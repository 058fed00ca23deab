""""Install PyTorch" in the background: the runner goes running -> done with progress from what
pip prints, Cancel terminates the child and says so, a failure reports pip's last line, and Allow
Online Access off still refuses. A stand-in script plays pip (no network)."""
import os
import sys
import time
from types import SimpleNamespace

import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402

FAKE_PIP = '''
import os, sys, time
mode, pause = sys.argv[1], float(sys.argv[2])
gate = sys.argv[3] if len(sys.argv) > 3 else None   # go on only once the test creates this file
print("Looking in indexes: https://download.pytorch.org/whl/cpu", flush=True)
print("Collecting torch==2.13.0", flush=True)
time.sleep(0.2)
print("  Downloading torch-2.13.0+cpu-cp311-cp311-manylinux_2_28_x86_64.whl (190.0 MB)", flush=True)
if gate:
    end = time.monotonic() + 300
    while not os.path.exists(gate) and time.monotonic() < end:
        time.sleep(0.01)
else:
    time.sleep(pause)
if mode == "fail":
    print("ERROR: No matching distribution found for torch==2.13.0", flush=True)
    sys.exit(1)
print("Installing collected packages: torch, pillow", flush=True)
print("Successfully installed pillow-13.0.0 torch-2.13.0+cpu", flush=True)
'''


@pytest.fixture
def install(tmp_path, monkeypatch):
    """The add-on enabled (``prefs``: its preferences module), its install pointed at a stand-in
    pip and a folder under tmp_path; ``use(mode, pause)`` picks what the stand-in does."""
    S.fresh_blender()
    from blender_addon import preferences
    script = tmp_path / "fake_pip.py"
    script.write_text(FAKE_PIP)
    target = tmp_path / "site-packages"
    target.mkdir()
    monkeypatch.setattr(preferences, "user_site_packages", lambda create=False: str(target))
    monkeypatch.setattr(preferences, "online_access", lambda: True)

    def use(mode="ok", pause=0.2, gate=None):
        # ensurepip's place: a step that fails and is passed over, as ensurepip may
        monkeypatch.setattr(preferences, "install_commands", lambda t: [
            [sys.executable, "-c", "import sys; sys.exit(3)"],
            [sys.executable, str(script), mode, str(pause)] + ([str(gate)] if gate else [])])

    use()
    yield SimpleNamespace(prefs=preferences, use=use)
    preferences.stop_install()
    preferences._INSTALL["runner"] = None


def _poll_until(runner, predicate, timeout=20.0):
    end = time.monotonic() + timeout
    while not predicate(runner) and time.monotonic() < end:
        runner.poll()
        time.sleep(0.02)
    return predicate(runner)


def test_runner_goes_from_running_to_done_with_progress(install, tmp_path):
    # The stand-in pip holds after "Downloading" until the test lets it go: the running state is
    # looked at while pip is certainly there, however slow the machine.
    gate = tmp_path / "go"
    install.use("ok", gate=gate)
    runner = install.prefs.start_install("unused")
    assert runner.poll() == "running" and runner.pid is not None
    assert _poll_until(runner, lambda r: "Downloading" in r.status, timeout=120)
    assert runner.running and 0.0 < runner.fraction < 1.0
    seen_fraction = runner.fraction
    assert not bpy.ops.wm.ca2t_install_torch.poll(), "a second install cannot start while one runs"
    gate.touch()
    assert _poll_until(runner, lambda r: not r.running, timeout=120)
    assert runner.state == "done" and runner.returncode == 0
    assert runner.fraction == 1.0 > seen_fraction
    assert runner.status.startswith("Successfully installed")
    assert bpy.ops.wm.ca2t_install_torch.poll()


def test_install_operator_runs_the_installer_and_reports(install, tmp_path):
    assert bpy.ops.wm.ca2t_install_torch() == {"FINISHED"}
    runner = install.prefs.install_runner()
    assert runner.state == "done"
    target = tmp_path / "site-packages"
    assert install.prefs.finish_install(runner) == ("INFO", f"PyTorch installed into {target}")
    install.use("fail")
    with pytest.raises(RuntimeError, match="Installing PyTorch failed.*No matching distribution"):
        bpy.ops.wm.ca2t_install_torch()
    assert install.prefs.install_runner().state == "failed"
    assert install.prefs.install_runner().returncode == 1


def test_cancel_terminates_pip_and_reports(install):
    install.use("ok", pause=60)
    runner = install.prefs.start_install("unused")
    assert _poll_until(runner, lambda r: "Downloading" in r.status)
    pid = runner.pid
    assert bpy.ops.wm.ca2t_install_cancel.poll()
    assert bpy.ops.wm.ca2t_install_cancel() == {"FINISHED"}
    with pytest.raises(ProcessLookupError):   # pip is gone (and reaped), not left running
        os.kill(pid, 0)
    assert runner.state == "cancelled" and f"process {pid} stopped" in runner.message
    assert runner.returncode is not None and runner.returncode != 0  # terminated, not finished
    level, message = install.prefs.finish_install(runner)
    assert level == "WARNING" and "cancelled" in message
    assert not bpy.ops.wm.ca2t_install_cancel.poll()
    assert runner.poll() == "cancelled"  # nothing more happens after a cancel


def test_online_access_off_still_refuses(install, monkeypatch):
    monkeypatch.setattr(install.prefs, "online_access", lambda: False)
    with pytest.raises(RuntimeError, match="Allow Online Access"):
        bpy.ops.wm.ca2t_install_torch()
    assert install.prefs.install_runner() is None, "nothing was started"
    monkeypatch.undo()  # Blender's own setting and the real pip commands again
    assert not bpy.app.online_access  # Blender's own setting: the refusal reads it
    with pytest.raises(RuntimeError, match="Allow Online Access"):
        bpy.ops.wm.ca2t_install_torch("INVOKE_DEFAULT")  # the button's way in: refused the same
    assert install.prefs.install_runner() is None
    ensurepip, pip = install.prefs.install_commands("/target")
    assert ensurepip[1:] == ["-m", "ensurepip"]
    assert pip[pip.index("--target") + 1] == "/target"
    assert pip[pip.index("--index-url") + 1] == install.prefs.TORCH_INDEX
    assert pip[-2:] == ["-r", install.prefs.TORCH_REQUIREMENTS]   # which pins PINNED (below)


class _Layout:
    """Records what a draw function asks of a UILayout."""

    def __init__(self, calls):
        self.calls = calls

    def row(self):
        return self

    def progress(self, factor, type, text):
        self.calls.append(("progress", round(factor, 2), text))

    def label(self, text, icon="NONE"):
        self.calls.append(("label", text, icon))

    def operator(self, idname, icon="NONE"):
        self.calls.append(("operator", idname))


def test_panel_shows_progress_and_cancel_then_the_outcome(install):
    install.use("ok", pause=60)
    runner = install.prefs.start_install("unused")
    assert _poll_until(runner, lambda r: "Downloading" in r.status)
    calls = []
    install.prefs.draw_install(_Layout(calls))
    kinds = [c[0] for c in calls]
    assert kinds == ["progress", "operator"] and calls[1] == ("operator", "wm.ca2t_install_cancel")
    assert "Downloading torch-2.13.0" in calls[0][2] and 0 < calls[0][1] < 1
    runner.cancel()
    calls.clear()
    install.prefs.draw_install(_Layout(calls))
    assert calls[0] == ("operator", "wm.ca2t_install_torch")
    assert calls[1][0] == "label" and "cancelled" in calls[1][1] and calls[1][2] == "CANCEL"


def _requirements(path):
    """``{name: (version, [sha256, ...])}`` of a hash-checking requirements file; every line
    that is not a comment must pin ``==`` and give at least one sha256."""
    import re
    text = open(path).read().replace("\\\n", " ")
    out = {}
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r"([A-Za-z0-9._-]+)==([^\s]+)((?:\s+--hash=sha256:[0-9a-f]{64})+)", line)
        assert m, f"not pinned with == and --hash: {line!r}"
        out[m.group(1).lower()] = (m.group(2), re.findall(r"sha256:([0-9a-f]{64})", m.group(3)))
    return out


def test_install_is_pinned_and_hash_checked_from_the_tested_environment(tmp_path):
    """pip runs in hash-checking mode on the file the extension ships: torch, Pillow and all of
    torch's dependencies, each at the version installed here and with a sha256; the
    preferences say so."""
    import re
    import zipfile
    from importlib import metadata

    from blender_addon import preferences
    _, pip = preferences.install_commands("/target")
    assert "--require-hashes" in pip and "--only-binary=:all:" in pip
    assert pip[pip.index("-r") + 1] == preferences.TORCH_REQUIREMENTS
    assert preferences.TORCH_REQUIREMENTS == str(S.ROOT / "blender_addon" / "torch_requirements.txt")
    pinned = _requirements(preferences.TORCH_REQUIREMENTS)
    for spec in preferences.PINNED:
        name, version = spec.split("==")
        assert pinned[name][0] == version
    # Every dependency torch has in the tested environment (the site-packages torch comes from;
    # .venv-bpy42 has a setuptools of its own first on its path), at the version installed there.
    site = str(metadata.distribution("torch").locate_file(""))
    todo, seen = ["torch", "pillow"], set()
    while todo:
        name = re.sub(r"[-_.]+", "-", todo.pop()).lower()
        if name in seen:
            continue
        seen.add(name)
        dist = next(iter(metadata.distributions(name=name, path=[site])))
        assert pinned[name][0] == dist.version.split("+")[0], name
        for req in dist.requires or []:
            if "extra ==" not in req:
                todo.append(re.match(r"[A-Za-z0-9._-]+", req).group(0))
    assert set(pinned) == seen, "the file pins exactly torch, Pillow and their dependencies"
    # The extension zip carries the file next to the preferences module that names it.
    import subprocess
    subprocess.run([sys.executable, str(S.ROOT / "blender_addon" / "package.py"), "--out", str(tmp_path)],
                   check=True, capture_output=True)
    (zip_path,) = tmp_path.glob("*.zip")
    with zipfile.ZipFile(zip_path) as z:
        shipped = z.read("ca2t_articulation/torch_requirements.txt").decode()
    assert shipped == open(preferences.TORCH_REQUIREMENTS).read()
    assert "hash-checked in torch_requirements.txt" in preferences.INSTALL_NOTE


def test_a_wheel_that_does_not_match_its_hash_is_reported_as_such(install, tmp_path, monkeypatch):
    script = tmp_path / "mismatch.py"
    script.write_text("import sys\nprint('ERROR: THESE PACKAGES DO NOT MATCH THE HASHES FROM THE REQUIREMENTS "
                      "FILE.')\nprint('    Got 0000')\nsys.exit(1)\n")
    monkeypatch.setattr(install.prefs, "install_commands", lambda t: [  # ensurepip's place, then pip
        [sys.executable, "-c", "pass"], [sys.executable, str(script)]])
    runner = install.prefs.start_install("unused")
    runner.wait(30)
    level, message = install.prefs.finish_install(runner)
    assert level == "ERROR" and "does not match its sha256 in torch_requirements.txt" in message
