"""Meshes that are one piece, or far from the origin: a one-piece mesh the network cannot split
gets a message that says what to do; a mesh a million units from the origin transfers as well as
one at the origin (the arithmetic is float64 until normalized)."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from ca2t_core.editing import articulation_plan as plan  # noqa: E402

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("mesh_cases")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


def _fresh(files):
    S.fresh_blender(files["checkpoint"])
    bpy.context.scene.ca2t.image_path = str(files["photo"])


def test_one_piece_mesh_says_how_to_split_it():
    with pytest.raises(ValueError, match="Separate > By Loose Parts"):
        plan.select_moving_parts([True], [0.2])


def test_one_piece_cube_in_blender_reports_what_to_do(files):
    _fresh(files)
    bpy.ops.mesh.primitive_cube_add()
    before = sorted(o.name for o in bpy.data.objects)
    try:
        result = bpy.ops.object.ca2t_transfer()
    except RuntimeError as exc:
        assert "Separate" in str(exc) and "Traceback" not in str(exc)
    else:  # the network split it per face: a part came off
        assert result == {"FINISHED"} and bpy.context.active_object.ca2t.part is not None
        return
    assert sorted(o.name for o in bpy.data.objects) == before


def _transfer_at(files, offset):
    _fresh(files)
    obj = S.mesh_object(bpy, S.cabinet().mesh())
    obj.location = (offset, -offset, 0.5 * offset)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    r = obj.ca2t
    bpy.context.scene.frame_set(bpy.context.scene.ca2t.frame_start)
    part = r.part
    world = plan.transform_points(np.array(part.matrix_world, dtype=np.float64),
                                  np.array([v.co for v in part.data.vertices], dtype=np.float64))
    return {"type": r.motion_type, "axis": np.array(r.axis), "magnitude": r.magnitude,
            "pivot": np.array(r.pivot) - np.array(obj.location), "faces": len(part.data.polygons),
            "rest": world - np.array(obj.location)}


def test_far_from_the_origin_transfers_like_at_the_origin(files):
    near, far = _transfer_at(files, 0.0), _transfer_at(files, 1e6)
    # The same prediction: the offset is gone once the mesh is normalized (float64 until then).
    assert far["type"] == near["type"] and far["faces"] == near["faces"]
    np.testing.assert_allclose(far["axis"], near["axis"], atol=1e-4)
    np.testing.assert_allclose(far["magnitude"], near["magnitude"], rtol=1e-3, atol=1e-4)
    # Blender keeps object transforms in float32: a million units out, its own spacing is 0.0625.
    tol = 2 * float(np.spacing(np.float32(1e6)))
    np.testing.assert_allclose(far["pivot"], near["pivot"], atol=tol)
    assert S.same_point_sets(far["rest"], near["rest"], atol=tol)
