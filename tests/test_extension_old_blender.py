"""A zip installed on a Blender older than 4.2 (Debian's 3.4 here) is one add-on that says it
needs 4.2, not the extension's modules installed loose as broken add-ons."""
import json
import shutil
import subprocess
import sys

import pytest

import addon_support as S

pytestmark = [pytest.mark.blender_binary,
              pytest.mark.skipif(shutil.which("blender") is None, reason="needs a blender binary")]

SCRIPT = r'''
import json, sys
import addon_utils, bpy
zip_path, out = sys.argv[sys.argv.index("--") + 1:]
before = {m.__name__ for m in addon_utils.modules(refresh=True)}
bpy.ops.preferences.addon_install(filepath=zip_path)
added = sorted({m.__name__ for m in addon_utils.modules(refresh=True)} - before)
errors = []
addon_utils.enable("ca2t_articulation", default_set=True, handle_error=lambda ex: errors.append(str(ex)))
json.dump({"version": bpy.app.version_string, "added": added, "errors": errors,
           "enabled": "ca2t_articulation" in bpy.context.preferences.addons}, open(out, "w"))
'''


def test_old_blender_sees_one_add_on_that_asks_for_4_2(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, str(S.ROOT / "blender_addon" / "package.py"), "--out", str(dist)],
                   check=True, cwd=S.ROOT, capture_output=True)
    (zip_path,) = dist.glob("*.zip")
    script = tmp_path / "install.py"
    script.write_text(SCRIPT)
    out = tmp_path / "report.json"
    from ca2t_core.data.render_driver import blender_environment
    env = blender_environment(shutil.which("blender"))  # Debian's Blender finds its own Python
    env.update(BLENDER_USER_SCRIPTS=str(tmp_path / "scripts"), BLENDER_USER_CONFIG=str(tmp_path / "config"))
    env.pop("PYTHONPATH", None)
    proc = subprocess.run(["blender", "-b", "--factory-startup", "-noaudio", "--python-exit-code", "1",
                           "-P", str(script), "--", str(zip_path), str(out)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    r = json.loads(out.read_text())
    if tuple(int(x) for x in r["version"].split(".")[:2]) >= (4, 2):
        pytest.skip(f"this blender is {r['version']}, not older than 4.2")
    assert r["added"] == ["ca2t_articulation"]  # one add-on, not its modules loose
    assert not r["enabled"]
    assert any("needs Blender 4.2 or newer" in e for e in r["errors"]), r["errors"]
