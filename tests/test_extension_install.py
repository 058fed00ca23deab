"""The built extension follows Blender's extension rules for its library: ``ca2t_core`` ships as a
wheel listed in the manifest, which Blender installs into its managed site-packages (no add-on
puts a folder on ``sys.path``); installing a newer zip in the same session runs the new library;
uninstalling leaves neither the library nor a path behind."""
import json
import os
import shutil
import subprocess
import sys

import pytest

pytest.importorskip("bpy")

import addon_support as S  # noqa: E402

SCRIPT = r'''
import json, os, sys
import bpy
zip1, zip2, out = sys.argv[1:4]
report = {}
bpy.ops.wm.read_factory_settings(use_empty=True)
paths_before = list(sys.path)
module = "bl_ext.user_default.ca2t_articulation"
bpy.ops.extensions.package_install_files(filepath=zip1, repo="user_default", enable_on_install=True)
import ca2t_core
report["first"] = {"file": ca2t_core.__file__, "marker": getattr(ca2t_core, "BUILD_MARKER", None),
                   "enabled": module in bpy.context.preferences.addons,
                   "new_paths": [p for p in sys.path if p not in paths_before]}
bpy.ops.extensions.package_install_files(filepath=zip2, repo="user_default", enable_on_install=True)
import ca2t_core
report["second"] = {"file": ca2t_core.__file__, "marker": getattr(ca2t_core, "BUILD_MARKER", None),
                    "enabled": module in bpy.context.preferences.addons}
site = os.path.dirname(os.path.dirname(ca2t_core.__file__))
repo_index = [r.module for r in bpy.context.preferences.extensions.repos].index("user_default")
bpy.ops.extensions.package_uninstall(repo_index=repo_index, pkg_id="ca2t_articulation")
report["after_uninstall"] = {
    "enabled": module in bpy.context.preferences.addons,
    "library_left": sorted(n for n in os.listdir(site) if n.startswith("ca2t_core")) if os.path.isdir(site) else [],
    "paths_naming_the_extension": [p for p in sys.path if "ca2t" in p and "__editable__" not in p],
}
json.dump(report, open(out, "w"))
'''


def _build(root, out):
    subprocess.run([sys.executable, str(root / "blender_addon" / "package.py"), "--out", str(out)],
                   check=True, cwd=root, capture_output=True)
    (zip_path,) = out.glob("*.zip")
    S.validate_extension(zip_path)
    return zip_path


def test_library_is_a_managed_wheel_replaced_by_a_newer_zip_and_removed_on_uninstall(tmp_path):
    zip1 = _build(S.ROOT, tmp_path / "dist1")
    # A newer build: the same sources with one library change.
    copy = tmp_path / "src"
    for name in ("blender_addon", "ca2t_core"):
        shutil.copytree(S.ROOT / name, copy / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(S.ROOT / "pyproject.toml", copy / "pyproject.toml")
    init = copy / "ca2t_core" / "__init__.py"
    init.write_text(init.read_text() + "\nBUILD_MARKER = 2\n")
    zip2 = _build(copy, tmp_path / "dist2")
    script = tmp_path / "install.py"
    script.write_text(SCRIPT)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    env.pop("PYTHONPATH", None)
    out = tmp_path / "report.json"
    proc = subprocess.run([sys.executable, str(script), str(zip1), str(zip2), str(out)], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    r = json.loads(out.read_text())
    user = str(tmp_path / "user")
    assert r["first"]["enabled"] and r["first"]["file"].startswith(user)
    assert "site-packages" in r["first"]["file"] and r["first"]["marker"] is None
    # Only Blender's own extension site-packages may appear on sys.path, no add-on folder.
    assert all(p.endswith("site-packages") and ".local" in p for p in r["first"]["new_paths"])
    assert r["second"]["enabled"] and r["second"]["marker"] == 2  # the newer library runs
    assert not r["after_uninstall"]["enabled"]
    assert r["after_uninstall"]["library_left"] == []
    assert r["after_uninstall"]["paths_naming_the_extension"] == []
