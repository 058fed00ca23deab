"""The prediction stored on the object is compact: the candidate part of each face is one packed
array, not a JSON list of face indices per part (652 KB at 95k faces before), and it unpacks to
the same per-part face lists that ``ca2t transfer`` writes."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


def test_stored_prediction_is_compact_and_unpacks_to_every_face(tmp_path):
    S.fresh_blender(S.tiny_checkpoint(tmp_path / "tiny.pt"))
    bpy.context.scene.ca2t.image_path = str(S.write_photo(tmp_path / "photo.png"))
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    sub = obj.modifiers.new("subdivide", "SUBSURF")
    sub.levels = sub.render_levels = 5
    sub.subdivision_type = "SIMPLE"
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    r = obj.ca2t
    n = len(r.part.data.polygons) + len(obj.data.polygons)
    assert n > 10_000
    assert len(r.prediction_json) < 10_000  # the face lists alone were about 7 bytes a face
    from blender_addon import apply
    d = apply.unpack_prediction(r.prediction_json)
    faces = np.sort(np.concatenate([p["faces"] for p in d["parts"]]))
    np.testing.assert_array_equal(faces, np.arange(n))
    # and packing is lossless
    assert apply.unpack_prediction(apply.pack_prediction(d)) == d
