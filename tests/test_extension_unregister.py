"""Disabling the installed extension takes back what enabling it put into Python: every
``sys.path`` entry it added (its own site-packages, where "Install PyTorch" puts torch, and the
"Extra Site-Packages" folder of its preferences) and every module of the extension and of its
library ``ca2t_core``; enabling it again works, and so does uninstalling it after that."""
import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("bpy")

import addon_support as S  # noqa: E402

SCRIPT = r'''
import json, os, sys
import bpy
zip_path, extra, out = sys.argv[1:4]
module = "bl_ext.user_default.ca2t_articulation"
bpy.ops.wm.read_factory_settings(use_empty=True)
# The extension's own site-packages exists once "Install PyTorch" ran: make it, as that would.
own = bpy.utils.extension_path_user(module, path="site-packages", create=True)


def ours():
    """The module names of the extension and its library."""
    return sorted(n for n in sys.modules if n == module or n.startswith(module + ".")
                  or n == "ca2t_core" or n.startswith("ca2t_core."))


def snapshot():
    # Blender's own site-packages of extension wheels (extensions/.local) is Blender's: it puts
    # it on sys.path for every extension with wheels and keeps it there.
    return {"path": [p for p in sys.path if os.sep + ".local" + os.sep not in p], "modules": ours()}


report = {"before": snapshot(), "own": own}
bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
bpy.context.preferences.addons[module].preferences.site_packages = extra
report["enabled"] = dict(snapshot(), enabled=module in bpy.context.preferences.addons)
bpy.ops.preferences.addon_disable(module=module)
report["disabled"] = snapshot()
bpy.ops.preferences.addon_enable(module=module)
report["enabled_again"] = dict(snapshot(), enabled=module in bpy.context.preferences.addons,
                               registered=hasattr(bpy.types.Object, "ca2t"))
repo_index = [r.module for r in bpy.context.preferences.extensions.repos].index("user_default")
bpy.ops.extensions.package_uninstall(repo_index=repo_index, pkg_id="ca2t_articulation")
report["uninstalled"] = dict(snapshot(), enabled=module in bpy.context.preferences.addons)
json.dump(report, open(out, "w"))
'''


def test_disable_and_uninstall_leave_sys_path_and_sys_modules_as_they_were(tmp_path):
    subprocess.run([sys.executable, str(S.ROOT / "blender_addon" / "package.py"), "--out", str(tmp_path / "dist")],
                   check=True, cwd=S.ROOT, capture_output=True)
    (zip_path,) = (tmp_path / "dist").glob("*.zip")
    S.validate_extension(zip_path)  # every zip the tests build passes Blender's validator
    extra = tmp_path / "extra-site-packages"
    extra.mkdir()
    script = tmp_path / "unregister.py"
    script.write_text(SCRIPT)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    env.pop("PYTHONPATH", None)
    out = tmp_path / "report.json"
    proc = subprocess.run([sys.executable, str(script), str(zip_path), str(extra), out], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    r = json.loads(out.read_text())
    before = r["before"]
    # Enabled: both folders are on sys.path, the extension and its library are imported.
    assert r["enabled"]["enabled"]
    added = [p for p in r["enabled"]["path"] if p not in before["path"]]
    assert added == [r["own"], str(extra)]
    assert any(n.startswith("ca2t_core.") for n in r["enabled"]["modules"])
    assert "bl_ext.user_default.ca2t_articulation.operators" in r["enabled"]["modules"]
    # Disabled: exactly as before.
    assert r["disabled"]["path"] == before["path"]
    assert r["disabled"]["modules"] == before["modules"]
    # Enabled again from scratch, then uninstalled: as before once more.
    assert r["enabled_again"]["enabled"] and r["enabled_again"]["registered"]
    assert r["own"] in r["enabled_again"]["path"]
    assert not r["uninstalled"]["enabled"]
    assert r["uninstalled"]["path"] == before["path"]
    assert r["uninstalled"]["modules"] == before["modules"]
