"""Selected Meshes as Parts keeps the active mesh as the body: its own loose parts stay
candidates (as when it is transferred alone), each other selected mesh is one candidate more, and
the active mesh's largest loose part is never split off, whatever the network says."""
import dataclasses

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("selected_parts")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


@pytest.fixture
def body_moves(files):
    """A predictor that says only candidate 0 (the largest part) moves."""
    from blender_addon import background
    from ca2t_core.model.predictor import Predictor

    class BodyMoves(Predictor):
        def predict(self, *args, **kwargs):
            p = super().predict(*args, **kwargs)
            moving = np.zeros(len(p.moving_parts), bool)
            moving[0] = True
            return dataclasses.replace(p, moving_parts=moving)

    S.fresh_blender(files["checkpoint"])
    background.set_predictor(bpy.context, BodyMoves(files["checkpoint"]))
    yield
    background._PREDICTORS.clear()


def test_the_active_mesh_stays_the_body_and_keeps_its_loose_parts(files, body_moves):
    from ca2t_core.geometry.pseudo_parts import pseudo_parts
    scene = bpy.context.scene
    scene.ca2t.image_path = str(files["photo"])
    mesh = S.cabinet().mesh()
    cabinet = S.mesh_object(bpy, mesh)
    bpy.ops.mesh.primitive_cube_add(size=0.2, location=(0.9, 0.0, 0.5))
    cube = bpy.context.active_object
    n_loose = int(pseudo_parts(mesh.vertices, mesh.faces).max()) + 1
    assert n_loose == 3  # the cabinet's box, door and drawer
    for o in (cabinet, cube):
        o.select_set(True)
    bpy.context.view_layer.objects.active = cabinet
    scene.ca2t.use_selected = True
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    r = cabinet.ca2t
    assert r.role == "BODY" and cube.ca2t.role == "NONE"
    assert len(r.parts) == n_loose + 1  # the cabinet's loose parts, then the cube
    assert [p.faces for p in r.parts][-1] == len(cube.data.polygons)
    assert not r.parts[0].moving  # the box stays: the active mesh is the body
    assert any(p.moving for p in r.parts)
    box_faces = int(np.sum(pseudo_parts(mesh.vertices, mesh.faces) == 0))
    assert len(cabinet.data.polygons) >= box_faces
