"""The animated glTF is right when the body has an unapplied non-uniform scale: the part's
parent space then carries a shear that glTF's translation / rotation / scale nodes cannot hold
(the re-imported part was 0.086 off at the moved frame), so the export gives each part a node of
its own for the joint's frame. Checked by importing the file back into Blender and comparing the
part's world vertices at three frames with the scene's."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402

FRAMES = (1, 24, 48)


def _off(a, b) -> float:
    """How far the point sets ``a`` and ``b`` are apart (the larger nearest-point distance)."""
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return float(max(d.min(1).max(), d.min(0).max()))


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("gltf_scale")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


@pytest.mark.parametrize("scale", [(1.0, 2.0, 0.5), (1.3, 1.3, 1.3)], ids=["non-uniform", "uniform"])
def test_reimported_part_moves_as_in_the_scene(files, tmp_path, scale):
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.location, obj.rotation_euler, obj.scale = (0.4, -1.0, 0.3), (0.1, 0.0, 0.7), scale
    bpy.context.view_layer.update()
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    r = obj.ca2t
    r.motion_type = "revolute"  # a turn shows the shear; the network's type is arbitrary
    r.magnitude = 1.2
    name, body_name = r.part.name, obj.name
    expected = {f: S.part_world_vertices(r.part, f) for f in FRAMES}
    body_world = S.part_world_vertices(obj, 1)
    objects = sorted(o.name for o in bpy.data.objects)
    path = tmp_path / "result.glb"
    assert bpy.ops.export_scene.ca2t_gltf(filepath=str(path)) == {"FINISHED"}
    assert sorted(o.name for o in bpy.data.objects) == objects  # nothing left behind
    assert r.part.parent == obj
    S.fresh_blender()
    bpy.ops.import_scene.gltf(filepath=str(path))
    part, body = bpy.data.objects[name], bpy.data.objects[body_name]
    for f in FRAMES:
        got = S.part_world_vertices(part, f)
        assert _off(got, expected[f]) < 1e-4, (f, _off(got, expected[f]))
    assert _off(S.part_world_vertices(body, 1), body_world) < 1e-4
