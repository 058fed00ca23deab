"""Camera pose: Blender Front view at zero angles, projection, round trips, sampling, framing."""
import math

import numpy as np
import pytest

from ca2t_core.config import Config
from ca2t_core.geometry.camera import (
    UNIT_BOX_RADIUS,
    CameraPose,
    fit_distance,
    look_rotation,
    rotation_error_deg,
    rotation_errors_deg,
    sample_camera_pose,
)


def test_front_view_sits_on_minus_y_looking_plus_y_with_z_up():
    m = CameraPose(0, 0, 0, 40, 3.0).camera_to_world()
    np.testing.assert_allclose(m[:3, 3], [0, -3, 0], atol=1e-12)
    np.testing.assert_allclose(-m[:3, 2], [0, 1, 0], atol=1e-12)   # looks along local -Z
    np.testing.assert_allclose(m[:3, 1], [0, 0, 1], atol=1e-12)    # image up = world +Z
    np.testing.assert_allclose(m[:3, 0], [1, 0, 0], atol=1e-12)    # image right = world +X


def test_location_follows_the_convention_formula():
    pose = CameraPose(35, 20, 7, 40, 2.5)
    az, el = math.radians(35), math.radians(20)
    expected = 2.5 * np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    np.testing.assert_allclose(pose.location(), expected, atol=1e-12)
    # whatever the roll, the camera looks at the centre
    m = pose.camera_to_world()
    np.testing.assert_allclose(-m[:3, 2], -expected / 2.5, atol=1e-12)


def test_camera_at_positive_azimuth_sees_the_right_side():
    # az = 90: the camera is on +X (Blender's Right view), so +Y (the back) appears on the right.
    pose = CameraPose(90, 0, 0, 40, 3.0)
    np.testing.assert_allclose(pose.location(), [3, 0, 0], atol=1e-12)
    uv, _ = pose.project([[0, 0.2, 0]], 64, 64)
    assert uv[0, 0] > 32 + 1


def test_projection_of_front_view():
    pose = CameraPose(0, 0, 0, 40, 3.0)
    uv, depth = pose.project([[0, 0, 0], [0.2, 0, 0], [0, 0, 0.2], [0, -1, 0]], 200, 100)
    np.testing.assert_allclose(uv[0], [100, 50], atol=1e-9)       # centre
    assert uv[1, 0] > 100 and abs(uv[1, 1] - 50) < 1e-9           # +X right
    assert uv[2, 1] < 50 and abs(uv[2, 0] - 100) < 1e-9           # +Z above (y down)
    np.testing.assert_allclose(depth, [3, 3, 3, 2], atol=1e-12)
    # vertical fov: a point at the top edge of the frustum lands on row 0
    top = 3.0 * math.tan(math.radians(20))
    uv, _ = pose.project([[0, 0, top]], 200, 100)
    np.testing.assert_allclose(uv[0], [100, 0], atol=1e-9)


def test_positive_inplane_rotates_content_counter_clockwise():
    uv, _ = CameraPose(0, 0, 90, 40, 3.0).project([[0.2, 0, 0]], 64, 64)
    assert abs(uv[0, 0] - 32) < 1e-9 and uv[0, 1] < 32           # right of centre -> above it
    uv, _ = CameraPose(0, 0, 10, 40, 3.0).project([[0.2, 0, 0]], 64, 64)
    assert uv[0, 0] > 32 and uv[0, 1] < 32                        # small CCW turn


def test_projection_matches_opengl_matrices():
    pose = CameraPose(-40, 25, 12, 35, 2.2)
    pts = np.random.default_rng(0).uniform(-0.5, 0.5, (20, 3))
    w, h = 160, 120
    clip = np.c_[pts, np.ones(20)] @ (pose.projection_matrix(w / h) @ pose.view_matrix()).T
    ndc = clip[:, :3] / clip[:, 3:]
    uv_gl = np.stack([(ndc[:, 0] + 1) / 2 * w, (1 - ndc[:, 1]) / 2 * h], axis=1)
    uv, depth = pose.project(pts, w, h)
    np.testing.assert_allclose(uv, uv_gl, atol=1e-9)
    assert np.all((ndc[:, 2] > -1) & (ndc[:, 2] < 1))
    k = pose.intrinsics(w, h)
    pc = np.c_[pts, np.ones(20)] @ pose.view_matrix().T
    hom = (k @ np.stack([pc[:, 0], -pc[:, 1], -pc[:, 2]])).T     # OpenGL -> OpenCV camera axes
    np.testing.assert_allclose(hom[:, :2] / hom[:, 2:], uv, atol=1e-9)


def test_view_matrix_is_the_inverse():
    pose = CameraPose(120, -30, -15, 50, 1.7)
    np.testing.assert_allclose(pose.view_matrix() @ pose.camera_to_world(), np.eye(4), atol=1e-12)
    r = pose.rotation()
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_points_behind_the_camera_have_no_pixel():
    uv, depth = CameraPose(0, 0, 0, 40, 3.0).project([[0, -5, 0]], 64, 64)
    assert depth[0] < 0 and np.all(np.isnan(uv[0]))


def test_matrix_round_trip_over_training_ranges():
    rng = np.random.default_rng(1)
    for _ in range(300):
        pose = CameraPose(rng.uniform(-90, 90), rng.uniform(-45, 45), rng.uniform(-20, 20),
                          rng.uniform(20, 60), rng.uniform(1, 5))
        back = CameraPose.from_camera_to_world(pose.camera_to_world(), pose.fov)
        np.testing.assert_allclose(back.angles(), pose.angles(), atol=1e-8)
        assert back.distance == pytest.approx(pose.distance)
        assert back.fov == pose.fov


def test_matrix_round_trip_survives_scale_and_full_circle():
    pose = CameraPose(-170, 60, 150, 30, 2.0)
    m = pose.camera_to_world()
    m[:3, :3] *= 2.5     # a scaled Blender camera object
    back = CameraPose.from_camera_to_world(m, 30)
    np.testing.assert_allclose(back.angles(), pose.angles(), atol=1e-8)


@pytest.mark.parametrize("el", [90.0, -90.0, 89.99999999, -89.99999999])
def test_round_trip_near_the_poles_keeps_the_rotation(el):
    pose = CameraPose(30, el, 15, 40, 2.0)
    back = CameraPose.from_camera_to_world(pose.camera_to_world(), 40)
    assert np.all(np.isfinite(back.angles()))
    assert rotation_error_deg(pose, back) < 1e-4
    np.testing.assert_allclose(back.camera_to_world(), pose.camera_to_world(), atol=1e-6)


def test_rotation_error():
    a = CameraPose(10, 5, 0, 40, 2)
    assert rotation_error_deg(a, a) == pytest.approx(0.0, abs=1e-9)
    assert rotation_error_deg(a, CameraPose(50, 5, 0, 30, 4)) == pytest.approx(40.0)  # az only, el=5
    assert rotation_error_deg(CameraPose(0, 0, 0, 40, 2), CameraPose(0, 0, 25, 40, 2)) == pytest.approx(25.0)
    assert rotation_error_deg(CameraPose(0, 0, 0, 40, 2), CameraPose(0, 30, 0, 40, 2)) == pytest.approx(30.0)
    assert rotation_error_deg(CameraPose(0, 0, 0, 40, 2), CameraPose(180, 0, 0, 40, 2)) == pytest.approx(180.0)
    errs = rotation_errors_deg([[0, 0, 0], [0, 0, 0]], [[0, 0, 25], [359, 0, 0]])
    np.testing.assert_allclose(errs, [25.0, 1.0], atol=1e-6)


def test_look_rotation_is_vectorised():
    r = look_rotation(np.array([0.0, 30.0]), np.array([0.0, 10.0]), np.array([0.0, 5.0]))
    assert r.shape == (2, 3, 3)
    np.testing.assert_allclose(r[1], CameraPose(30, 10, 5, 40, 1).rotation())


def test_dict_round_trip_and_validation():
    pose = CameraPose(1.5, -2.5, 3.0, 45.0, 2.25)
    assert CameraPose.from_dict(pose.to_dict()) == pose
    assert set(pose.to_dict()) == {"azimuth", "elevation", "inplane", "fov", "distance"}
    with pytest.raises(ValueError):
        CameraPose(0, 0, 0, 0, 2)
    with pytest.raises(ValueError):
        CameraPose(0, 0, 0, 40, -1)
    with pytest.raises(ValueError):
        CameraPose(float("nan"), 0, 0, 40, 1)


def test_sample_camera_pose_stays_in_config_ranges_and_is_seeded():
    cfg = Config()
    poses = [sample_camera_pose(np.random.default_rng(s), cfg) for s in range(200)]
    a = np.array([[p.azimuth, p.elevation, p.inplane, p.fov] for p in poses])
    for col, rng in zip(a.T, (cfg.azimuth_range, cfg.elevation_range, cfg.inplane_range, cfg.fov_range), strict=True):
        assert col.min() >= rng[0] and col.max() <= rng[1]
        assert col.max() - col.min() > 0.8 * (rng[1] - rng[0])   # spread over the range
    assert sample_camera_pose(np.random.default_rng(7), cfg) == sample_camera_pose(np.random.default_rng(7), cfg)
    assert sample_camera_pose(np.random.default_rng(7), cfg, distance=4.0).distance == 4.0
    p = sample_camera_pose(np.random.default_rng(7), cfg, distance=lambda fov: fov / 10)
    assert p.distance == pytest.approx(p.fov / 10)


def test_fit_distance_keeps_the_box_in_frame_from_any_view():
    corners = np.array(np.meshgrid([-0.5, 0.5], [-0.5, 0.5], [-0.5, 0.5])).reshape(3, -1).T
    corners = corners * np.array([1.6, 1.0, 1.0])   # an opened door leaves the unit box
    rng = np.random.default_rng(3)
    for _ in range(50):
        fov = rng.uniform(20, 60)
        d = fit_distance(corners, fov, margin=1.0, aspect=4 / 3)
        pose = CameraPose(rng.uniform(-180, 180), rng.uniform(-90, 90), rng.uniform(-180, 180), fov, d)
        uv, depth = pose.project(corners, 160, 120)
        assert np.all(depth > 0)
        assert np.all((uv >= -1e-9) & (uv <= np.array([160, 120]) + 1e-9))
    # the sphere tangent to the frustum: exact formula
    assert fit_distance(0.5, 60, margin=1.0) == pytest.approx(1.0)
    assert fit_distance(UNIT_BOX_RADIUS, 40) == pytest.approx(UNIT_BOX_RADIUS / math.sin(math.radians(20)) * 1.1)
    with pytest.raises(ValueError):
        fit_distance(np.zeros((0, 3)), 40)


def test_blender_lens_matches_fov():
    pose = CameraPose(0, 0, 0, 40, 2)
    assert 2 * math.degrees(math.atan(0.5 * 24 / pose.lens_mm(24))) == pytest.approx(40)


def test_blender_camera_with_this_matrix_sees_the_same_pixels():
    bpy = pytest.importorskip("bpy")
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Matrix, Vector

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    scene.render.resolution_percentage = 100
    cam_data = bpy.data.cameras.new("cam")
    cam_data.sensor_fit = "VERTICAL"
    pose = CameraPose(-35, 20, 15, 38, 2.4)
    cam_data.lens = pose.lens_mm(cam_data.sensor_height)
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    cam.matrix_world = Matrix(pose.camera_to_world().tolist())
    bpy.context.view_layer.update()
    assert math.degrees(cam_data.angle_y) == pytest.approx(38.0)
    pts = np.random.default_rng(4).uniform(-0.5, 0.5, (10, 3))
    uv, depth = pose.project(pts, 160, 120)
    for p, (u, v), d in zip(pts, uv, depth, strict=True):
        x, y, z = world_to_camera_view(scene, cam, Vector(p.tolist()))
        assert (x * 160, (1 - y) * 120, z) == pytest.approx((u, v, d), abs=1e-4)
