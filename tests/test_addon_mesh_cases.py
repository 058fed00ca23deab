"""Meshes that are one piece, or far from the origin: a one-piece mesh is split per face where the
network calls faces movable, and when it calls none it gets a message that says what to do; a
mesh a million units from the origin transfers as well as one at the origin (the arithmetic is
float64 until normalized)."""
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
    from ca2t_core.errors import InputError
    with pytest.raises(InputError, match="Separate > By Loose Parts"):  # the user's to fix
        plan.select_moving_parts([True], [0.2])


@pytest.fixture
def steered(files):
    """``use(rule)``: the add-on's predictor (the tiny checkpoint, no refinement) with P(movable)
    of each query point given by ``rule(normalized points) -> (Q,)``; the cache is emptied after,
    so later tests load the plain one."""
    from blender_addon import background
    from ca2t_core.model.predictor import Predictor

    def use(rule):
        bpy.context.scene.ca2t.refine = False  # the network's decision as it is
        p = Predictor(files["checkpoint"], refine="raw")
        real = p.predict_points

        def predict_points(image, shape_points, shape_labels, query_points, query_labels):
            pp = real(image, shape_points, shape_labels, query_points, query_labels)
            pp.point_probabilities = np.asarray(rule(np.asarray(query_points)), float)
            return pp

        p.predict_points = predict_points
        background.set_predictor(bpy.context, p)

    yield use
    background._PREDICTORS.clear()


def _one_piece_cube(files):
    _fresh(files)
    bpy.ops.mesh.primitive_cube_add()  # one piece: a single candidate part for the predictor
    cube = bpy.context.active_object
    cube.select_set(True)
    return cube


def test_one_piece_cube_in_blender_reports_what_to_do(files, steered):
    """No face of a one-piece mesh called movable: the whole mesh would move, so Transfer refuses
    with how to separate the part, and the scene stays as it was."""
    cube = _one_piece_cube(files)
    steered(lambda q: np.full(len(q), 0.2))
    objects, meshes = sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes)
    with pytest.raises(RuntimeError) as err:
        bpy.ops.object.ca2t_transfer()
    message = str(err.value)
    assert "the mesh is one piece and none of its faces was predicted to move" in message
    assert "Separate > By Loose Parts" in message and "Traceback" not in message
    assert sorted(o.name for o in bpy.data.objects) == objects
    assert sorted(m.name for m in bpy.data.meshes) == meshes       # no baked copy left behind
    assert cube.ca2t.role == "NONE" and cube.ca2t.part is None
    assert len(cube.data.polygons) == 6 and cube.visible_get()


def test_one_piece_cube_in_blender_is_split_where_faces_are_movable(files, steered):
    """Faces of a one-piece mesh called movable (here its top): they come off as the part."""
    cube = _one_piece_cube(files)
    steered(lambda q: np.where(q[:, 2] > 0.4, 0.9, 0.1))   # the top face's two triangles
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    part = cube.ca2t.part
    assert part is not None and len(part.data.polygons) == 1 and len(cube.data.polygons) == 5
    bpy.context.scene.frame_set(bpy.context.scene.ca2t.frame_start)
    top = np.array([part.matrix_world @ v.co for v in part.data.vertices])
    np.testing.assert_allclose(top[:, 2], 1.0, atol=1e-5)        # the primitive's top is at z = 1
    assert all(p.center.z < 1 - 1e-5 for p in cube.data.polygons)  # the body keeps the rest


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


@pytest.mark.parametrize("quads", [False, True])
def test_the_array_split_keeps_each_kept_polygon_corner_for_corner(quads):
    """The split's array path (a direct corner list for triangle meshes, whole-row gathers of
    positions and edges) against the source mesh: the kept polygons, in order, with the same
    corner positions, every edge joining two corners of the part, and no stray vertices."""
    from blender_addon import apply
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=12, y_subdivisions=9, size=2.0)
    mesh = bpy.context.active_object.data
    if not quads:
        mesh.polygons.foreach_set("select", np.ones(len(mesh.polygons), bool))
        bpy.ops.object.mode_set(mode="EDIT")
        bpy.ops.mesh.select_all(action="SELECT")
        bpy.ops.mesh.quads_convert_to_tris()
        bpy.ops.object.mode_set(mode="OBJECT")
        mesh = bpy.context.active_object.data
    keep = np.random.default_rng(4).random(len(mesh.polygons)) < 0.4
    part = apply._mesh_subset_arrays(mesh, keep, "part")
    kept = [p for p, k in zip(mesh.polygons, keep, strict=True) if k]
    assert len(part.polygons) == len(kept)
    for p, q in zip(kept, part.polygons, strict=True):
        assert [tuple(mesh.vertices[i].co) for i in p.vertices] == [tuple(part.vertices[i].co) for i in q.vertices]
    used = {i for q in part.polygons for i in q.vertices}
    assert used == set(range(len(part.vertices)))
    polygon_edges = {frozenset(e) for q in part.polygons for e in q.edge_keys}
    assert {frozenset(e.vertices) for e in part.edges} == polygon_edges
    bpy.data.meshes.remove(part)
