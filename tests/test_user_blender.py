"""What a user does in the add-on, in a Python that has only what a user's Blender has: the
example cabinet and photo, Transfer with Refine on (the shipped weights), Next Hypothesis, Add
Joint from Photo, and the three exports (glTF, URDF, MJCF).

``python3 build.py test-user-blender`` runs this module in ``.venv-user``: bpy with numpy (what
Blender's own Python ships), exactly the packages of ``blender_addon/torch_requirements.txt``
(what Install PyTorch installs) and pytest; nothing else of the test environment. So the files
are checked here with the standard library and numpy only (the parsers and MuJoCo check them in
``test_joints.py`` and ``test_sim_export.py``). It runs in the normal suite as well.
"""
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from ca2t_core.formats.objfile import read_obj  # noqa: E402

import addon_support as S  # noqa: E402

EXAMPLES = S.ROOT / "examples"


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """The example cabinet transferred with refinement, shown at its next hypothesis, given a
    second joint from the photo, and exported three ways; what each step left."""
    from blender_addon import hypotheses
    from ca2t_headless.transfer import import_mesh
    out = tmp_path_factory.mktemp("user")
    S.fresh_blender()   # no checkpoint set: the shipped weights, as a user has them
    scene = bpy.context.scene
    assert scene.ca2t.refine, "Refine is on by default"
    body = import_mesh(bpy, str(EXAMPLES / "cabinet.obj"))
    faces = len(body.data.polygons)
    body.select_set(True)
    bpy.context.view_layer.objects.active = body
    scene.ca2t.image_path = str(EXAMPLES / "photo.png")
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    name = body.name
    hyps, shown = hypotheses.stored(body)
    usable = hypotheses.usable(body)
    assert bpy.ops.object.ca2t_next_hypothesis("EXEC_DEFAULT", True) == {"FINISHED"}
    body = bpy.data.objects[name]
    after_next = hypotheses.stored(body)[1]
    assert bpy.ops.object.ca2t_add_joint("EXEC_DEFAULT", True, image=str(EXAMPLES / "photo.png")) == {"FINISHED"}
    joints = list(body.ca2t.joints)
    assert bpy.ops.export_scene.ca2t_gltf(filepath=str(out / "cabinet.glb")) == {"FINISHED"}
    assert bpy.ops.export_scene.ca2t_urdf(directory=str(out)) == {"FINISHED"}
    assert bpy.ops.export_scene.ca2t_mjcf(directory=str(out)) == {"FINISHED"}
    return {"faces": faces, "body": body, "hyps": hyps, "shown": shown, "usable": usable,
            "after_next": after_next, "joints": joints,
            "motions": [(j.motion_type, j.magnitude) for j in joints],
            "actions": [j.part.animation_data.action.name for j in joints],
            "part_faces": [len(j.part.data.polygons) for j in joints],
            "glb": out / "cabinet.glb", "urdf": out / f"{name}_urdf" / "model.urdf",
            "mjcf": out / f"{name}_mjcf" / "model.xml"}


def test_transfer_with_refine_ranks_hypotheses_and_next_shows_the_runner_up(session):
    # refinement kept runners-up (the raw network answer alone would be one hypothesis)
    assert len(session["usable"]) >= 2 and session["shown"] == session["usable"][0]
    assert session["hyps"][0]["score"] >= max(h["score"] for h in session["hyps"][1:])
    assert session["after_next"] == session["usable"][1]


def test_add_joint_from_photo_splits_a_second_part(session):
    assert len(session["joints"]) == 2
    parts = [j.part for j in session["joints"]]
    assert parts[0] != parts[1] and len(set(session["actions"])) == 2
    assert len(session["body"].data.polygons) + sum(session["part_faces"]) == session["faces"]


def test_gltf_holds_an_animation_per_joint(session):
    gltf, _ = S.read_glb(session["glb"])
    assert sorted(a["name"] for a in gltf["animations"]) == sorted(session["actions"])
    assert all(a["channels"] for a in gltf["animations"])


def _same_motions(got, want) -> None:
    """(type, magnitude) pairs of a file's joints are the scene's, in any order."""
    got, want = sorted(got), sorted(want)
    assert [t for t, _ in got] == [t for t, _ in want]
    assert [m for _, m in got] == pytest.approx([m for _, m in want], abs=1e-6)


def _meshes_read(folder: Path, files) -> None:
    for f in files:
        mesh = read_obj(folder / f)
        assert len(mesh.faces) and np.all(np.isfinite(mesh.vertices)), f


def test_urdf_has_both_joints_with_their_limits_and_meshes(session):
    path = session["urdf"]
    root = ET.parse(path).getroot()
    moving = [j for j in root.iter("joint") if j.get("type") != "fixed"]
    _same_motions([(j.get("type"), float(j.find("limit").get("upper"))) for j in moving], session["motions"])
    for j in moving:
        assert float(j.find("limit").get("effort")) > 0 and float(j.find("limit").get("velocity")) > 0
    _meshes_read(path.parent, [m.get("filename") for m in root.iter("mesh")])


def test_mjcf_has_both_joints_with_their_ranges_and_meshes(session):
    path = session["mjcf"]
    root = ET.parse(path).getroot()
    kind = {"hinge": "revolute", "slide": "prismatic"}
    _same_motions([(kind[j.get("type")], float(j.get("range").split()[1])) for j in root.iter("joint")],
                  session["motions"])
    meshdir = path.parent / (root.find("compiler").get("meshdir", "") if root.find("compiler") is not None else "")
    _meshes_read(meshdir, [m.get("file") for m in root.iter("mesh") if m.get("file")])
