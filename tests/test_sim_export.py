"""URDF and MJCF exports of an articulated object, read by the programs that use them: yourdfpy
(``validate``) and ROS's urdf_parser_py for the URDF, MuJoCo for the MJCF; each link ends where
the project's own motion puts it at every joint value."""
import numpy as np
import pytest

from ca2t_core.formats.mjcf_export import write_mjcf
from ca2t_core.formats.urdf_export import write_urdf
from ca2t_core.geometry.motion import apply_motion

import addon_support as S
import sim_support as sim


@pytest.fixture(scope="module")
def cabinet():
    return S.cabinet()


@pytest.mark.parametrize("frame", ["blender", "partnet"])
def test_urdf_is_accepted_by_both_parsers_and_moves_as_the_joint(cabinet, tmp_path, frame):
    path = write_urdf(cabinet, tmp_path / "u", frame=frame)
    robot, ros = sim.parse_urdf(path)
    assert sorted(robot.actuated_joint_names) == ["joint_1", "joint_2"]
    # Joint limits and types as the object's joints.
    for j in cabinet.joints:
        (rj,) = [x for x in ros.joints if x.name == j.name]
        assert rj.type == j.type and (rj.limit.lower, rj.limit.upper) == pytest.approx((j.lower, j.upper))
    # PartNet's URDF world is Blender's turned -90 degrees about Z; ours is Blender's.
    to_blender = np.eye(3) if frame == "blender" else np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    for j in cabinet.joints:
        for value in np.linspace(j.lower, j.upper, 3):
            got = sim.urdf_link_vertices(robot, j.child, {j.name: value}) @ to_blender.T
            want = apply_motion(cabinet.link(j.child).mesh.vertices, j.motion(value))
            assert S.same_point_sets(got, want, atol=1e-5)


def test_urdf_in_the_partnet_layout_still_reads_back(cabinet, tmp_path):
    from ca2t_core.formats.partnet import load_object
    write_urdf(cabinet, tmp_path / "u", frame="partnet")
    back = load_object(tmp_path / "u")
    assert [(j.type, j.lower, j.upper) for j in back.joints] == \
        [(j.type, j.lower, j.upper) for j in cabinet.joints]


def test_mjcf_loads_in_mujoco_and_its_joints_move_the_parts(cabinet, tmp_path):
    import mujoco
    model = mujoco.MjModel.from_xml_path(str(write_mjcf(cabinet, tmp_path / "m")))
    data = mujoco.MjData(model)
    assert model.njnt == 2 and model.nbody == 4  # world, body, door, drawer
    for j in cabinet.joints:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j.name)
        assert tuple(model.jnt_range[jid]) == pytest.approx((j.lower, j.upper))
        for value in np.linspace(j.lower, j.upper, 4):
            mujoco.mj_resetData(model, data)
            sim.set_joint(model, data, j.name, value)
            mujoco.mj_forward(model, data)
            got = sim.mujoco_body_vertices(model, data, j.child)
            want = apply_motion(cabinet.link(j.child).mesh.vertices, j.motion(value))
            assert S.same_point_sets(got, want, atol=1e-5)
    # Simulated: pushed, each joint moves and stays inside its range (limits are on).
    mujoco.mj_resetData(model, data)
    model.opt.gravity[:] = 0
    data.qfrc_applied[:] = [20.0, 20.0]
    for _ in range(2000):
        mujoco.mj_step(model, data)
    for k, j in enumerate(cabinet.joints):
        assert j.lower - 0.02 <= data.qpos[k] <= j.upper + 0.02
        assert data.qpos[k] > 0.5 * j.upper  # it did move towards the pushed end
