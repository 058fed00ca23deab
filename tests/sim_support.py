"""Shared by the export tests: read a URDF with two independent parsers and a MuJoCo model, and
give a link's vertices as each program places them (the files as a simulator sees them)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def parse_urdf(path):
    """The URDF at ``path`` loaded by yourdfpy (meshes too, ``validate()`` must pass) and by ROS's
    ``urdf_parser_py`` (strict about ``<limit effort velocity>``); returns (yourdfpy robot,
    urdf_parser_py robot)."""
    import yourdfpy
    from urdf_parser_py.urdf import URDF
    path = Path(path)
    robot = yourdfpy.URDF.load(str(path), mesh_dir=str(path.parent), build_collision_scene_graph=True,
                               load_collision_meshes=True)
    assert robot.validate(), f"yourdfpy: {path} does not validate"
    ros = URDF.from_xml_string(path.read_text())  # raises on a missing required attribute
    for joint in ros.joints:
        if joint.type in ("revolute", "prismatic"):
            assert joint.limit is not None and joint.limit.effort > 0 and joint.limit.velocity > 0
    for link in ros.links:
        if link.visuals:
            assert link.inertial is not None and link.inertial.mass > 0, link.name
    return robot, ros


def urdf_link_vertices(robot, link: str, cfg: dict) -> np.ndarray:
    """(N, 3) world vertices of ``link``'s visual meshes with the joints at ``cfg`` (yourdfpy's
    forward kinematics, the file's own mesh)."""
    from ca2t_core.formats.objfile import read_obj
    robot.update_cfg(cfg)
    world = robot.get_transform(frame_to=link, frame_from=robot.base_link)
    out = []
    for visual in robot.link_map[link].visuals:
        mesh = read_obj(Path(robot._filename_handler(visual.geometry.mesh.filename)))
        m = world @ (visual.origin if visual.origin is not None else np.eye(4))
        out.append(mesh.vertices @ m[:3, :3].T + m[:3, 3])
    return np.concatenate(out)


def mujoco_body_vertices(model, data, body: str) -> np.ndarray:
    """(N, 3) world vertices of the mesh geoms of ``body`` as MuJoCo placed them in ``data``."""
    import mujoco
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    out = []
    for g in np.flatnonzero(model.geom_bodyid == b):
        mesh = model.geom_dataid[g]
        adr, n = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        local = model.mesh_vert[adr:adr + n].astype(np.float64)
        out.append(data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T)
    return np.concatenate(out)


def set_joint(model, data, joint: str, value: float) -> None:
    import mujoco
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    data.qpos[model.jnt_qposadr[j]] = value
