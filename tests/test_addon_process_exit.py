"""A process that enabled the add-on exits with its own status, on every supported Blender:
bpy 4.2 segfaults in its teardown once an ``update=`` callback was registered, which turned a
successful ``ca2t transfer`` into exit 139 (see ``ca2t_headless/bpy_module_exit.py``). Run by
both ``build.py test`` (bpy 5.0) and ``build.py test-bpy42``."""
import subprocess
import sys

import pytest

pytest.importorskip("bpy")

import addon_support as S  # noqa: E402

ENABLE = ("import sys, bpy, addon_utils; bpy.ops.wm.read_factory_settings(use_empty=True); "
          "addon_utils.enable('blender_addon', default_set=True, handle_error=None); "
          "assert 'blender_addon' in bpy.context.preferences.addons; ")


@pytest.mark.parametrize("ending, status", [("sys.exit(0)", 0), ("sys.exit(4)", 4),
                                            ("raise ValueError('x')", 1)])
def test_a_process_that_enabled_the_add_on_keeps_its_exit_status(ending, status):
    proc = subprocess.run([sys.executable, "-c", ENABLE + ending], cwd=S.ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == status, proc.stderr[-1500:]


def test_ca2t_transfer_keeps_its_exit_status(tmp_path):
    ck, photo = S.tiny_checkpoint(tmp_path / "tiny.pt"), S.write_photo(tmp_path / "photo.png")
    import trimesh
    m = S.cabinet().mesh()
    trimesh.Trimesh(m.vertices, m.faces, process=False).export(tmp_path / "c.ply")
    ok = subprocess.run([sys.executable, "-m", "ca2t_core", "transfer", "--mesh", str(tmp_path / "c.ply"),
                         "--image", str(photo), "--out", str(tmp_path / "o.glb"), "--checkpoint", str(ck)],
                        cwd=S.ROOT, capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr[-1500:]
    assert (tmp_path / "o.glb").stat().st_size > 0 and "wrote" in ok.stdout
