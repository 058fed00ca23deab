"""A two-door, three-drawer cabinet from five photos rendered by the project's renderer (each with
one part moved): ``ca2t transfer`` with five ``--image`` gives one object with five joints, and
the glTF (five named animations), the URDF (both parsers) and the MJCF (MuJoCo) agree on every
part at rest and at the end of its motion. The network is tiny and untrained, so which part each
photo moves is arbitrary: the checks are the counts and the agreement between the files."""
import json
import sys
import tempfile
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from ca2t_core.geometry.motion import MotionParams, apply_motion  # noqa: E402

import addon_support as S  # noqa: E402
import sim_support as sim  # noqa: E402


def two_door_three_drawer_cabinet():
    from ca2t_core.data.procedural.primitives import box
    from ca2t_core.geometry.articulated import ArticulatedObject, Joint, Link, Material
    wood, paint = Material("wood", (0.55, 0.35, 0.2), 0.6), Material("paint", (0.2, 0.4, 0.7), 0.4)
    links = [Link("link_0", box([-0.5, -0.3, 0.0], [0.5, 0.3, 1.2], wood))]
    joints = []
    fronts = [("door", [-0.5, -0.33, 0.62], [-0.01, -0.305, 1.2], [0, 0, -1.0], [-0.5, -0.33, 0]),
              ("door", [0.01, -0.33, 0.62], [0.5, -0.305, 1.2], [0, 0, 1.0], [0.5, -0.33, 0])]
    fronts += [("drawer", [-0.5, -0.33, z], [0.5, -0.305, z + 0.18], [0, -1.0, 0], [0, 0, 0])
               for z in (0.02, 0.22, 0.42)]
    for k, (label, lo, hi, axis, origin) in enumerate(fronts, start=1):
        links.append(Link(f"link_{k}", box(lo, hi, paint), "link_0", label))
        kind, upper = ("revolute", 1.5) if label == "door" else ("prismatic", 0.3)
        joints.append(Joint(f"joint_{k}", kind, "link_0", f"link_{k}", np.array(axis),
                            np.array(origin, float), 0.0, upper))
    return ArticulatedObject("cabinet5", "StorageFurniture", links, joints)


def render_photos(obj, folder, size: int = 80) -> list:
    """One Workbench photo per joint, that joint at 70% of its range, with the project's scene
    and renderer (``render_scripts``)."""
    from PIL import Image

    from ca2t_core.geometry.camera import CameraPose
    from ca2t_core.geometry.frame import Normalization
    sys.path.insert(0, str(S.ROOT / "render_scripts"))
    import renderer
    import scene as scene_mod
    scene_mod.reset_blender()
    scene = bpy.context.scene
    norm = Normalization.from_points(np.concatenate([link.mesh.vertices for link in obj.links]))
    prepared = SimpleNamespace(obj=obj, vertices=[norm.apply(link.mesh.vertices) for link in obj.links])
    objects = scene_mod.ObjectScene(scene, prepared)
    for link, mats in zip(obj.links, objects.materials, strict=True):
        for mat in mats:
            mat.diffuse_color = (*link.mesh.materials[0].diffuse, 1.0)
    scene_mod.Camera(scene).set_pose(CameraPose(25.0, 20.0, 0.0, 40.0, 2.2))
    renderer.configure(scene, "workbench", size, 1, "FXAA")
    paths = []
    with tempfile.TemporaryDirectory() as tmp:
        for j in obj.joints:
            moved = norm.motion_to_normalized(j.motion(0.7 * j.upper))
            objects.set_motion(obj.subtree(j.child), moved.matrix())
            rgba = renderer.render_rgba(scene, tmp).astype(np.float64)
            a = rgba[..., 3:] / 255.0
            rgb = rgba[..., :3] * a + 200.0 * (1 - a)  # on a light grey background
            paths.append(folder / f"{j.child}.png")
            Image.fromarray(rgb.round().astype(np.uint8)).save(paths[-1])
    return paths


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    from ca2t_core.formats.objfile import write_mtl, write_obj
    from ca2t_core.geometry.articulated import Mesh
    from ca2t_core.geometry.frame import canonical_to_partnet
    from ca2t_core.model.predictor import Predictor
    from ca2t_headless.transfer import transfer
    d = tmp_path_factory.mktemp("five")
    obj = two_door_three_drawer_cabinet()
    photos = render_photos(obj, d)
    mesh = obj.mesh()
    write_obj(d / "cabinet.obj", Mesh(canonical_to_partnet(mesh.vertices), mesh.faces,
                                      mesh.material_ids, mesh.materials), "cabinet.mtl")
    write_mtl(d / "cabinet.mtl", mesh.materials)
    predictor = Predictor(S.tiny_checkpoint(d / "tiny.pt", seed=5))
    out = d / "out"
    summary = transfer(d / "cabinet.obj", photos, out / "cabinet.glb", json_path=out / "cabinet.json",
                       urdf=out / "urdf", mjcf=out / "mjcf", predictor=predictor)
    return {"obj": obj, "photos": photos, "summary": summary, "glb": out / "cabinet.glb",
            "json": json.loads((out / "cabinet.json").read_text()), "urdf": out / "urdf" / "model.urdf",
            "mjcf": out / "mjcf" / "model.xml"}


def test_the_photos_show_each_part_moved(result):
    from PIL import Image
    images = [np.asarray(Image.open(p), dtype=np.float64) for p in result["photos"]]
    assert len(images) == 5 and images[0].shape == (80, 80, 3)
    for a in range(5):
        for b in range(a + 1, 5):
            assert np.abs(images[a] - images[b]).max() > 30  # another part moved in each


def test_five_photos_give_five_joints_in_every_file(result):
    joints = result["json"]["joints"]
    assert len(joints) == 5 and len({j["part"] for j in joints}) == 5
    gltf, _ = S.read_glb(result["glb"])
    assert len(gltf["animations"]) == 5
    animated = {ch["target"]["node"] for a in gltf["animations"] for ch in a["channels"]}
    assert {gltf["nodes"][i]["name"] for i in animated} == {j["part"] for j in joints}
    robot, ros = sim.parse_urdf(result["urdf"])
    assert len(robot.actuated_joint_names) == 5
    assert [x.type for x in sorted(ros.joints, key=lambda x: x.name)] == [j["motion"]["type"] for j in joints]
    import mujoco
    model = mujoco.MjModel.from_xml_path(str(result["mjcf"]))
    assert model.njnt == 5


def test_every_part_moves_the_same_in_gltf_urdf_and_mujoco(result):
    import mujoco
    robot, _ = sim.parse_urdf(result["urdf"])
    model = mujoco.MjModel.from_xml_path(str(result["mjcf"]))
    data = mujoco.MjData(model)
    for k, j in enumerate(result["json"]["joints"], start=1):
        motion = MotionParams.from_dict(j["motion"])
        rest = sim.urdf_link_vertices(robot, f"link_{k}", {f"joint_{k}": 0.0})
        want = apply_motion(rest, motion)
        assert S.same_point_sets(S.glb_node_vertices_at_end(result["glb"], j["part"]), want, atol=1e-4)
        at_limit = sim.urdf_link_vertices(robot, f"link_{k}", {f"joint_{k}": motion.magnitude})
        assert S.same_point_sets(at_limit, want, atol=1e-4)
        for share in (0.0, 0.5, 1.0):  # MuJoCo steps the joint through its range
            mujoco.mj_resetData(model, data)
            sim.set_joint(model, data, f"joint_{k}", share * motion.magnitude)
            mujoco.mj_forward(model, data)
            partial = MotionParams(motion.type, motion.axis, motion.origin, share * motion.magnitude)
            assert S.same_point_sets(sim.mujoco_body_vertices(model, data, f"link_{k}"),
                                     apply_motion(rest, partial), atol=1e-4)
