"""The triangle rasterizer behind the label masks: coverage by pixel centres, the nearest surface
wins whatever the order, depth is the true perspective depth, and label masks of a rendered
sample keep their meaning (hidden parts unlabelled)."""
import numpy as np
import pytest

from ca2t_core.geometry.camera import CameraPose
from ca2t_core.geometry.raster import nearest_samples, rasterize_labels

FRONT = CameraPose(0.0, 0.0, 0.0, 40.0, 3.0)  # on -Y looking towards +Y, +Z up


def _square(x0, x1, z0, z1, y, tilt=0.0):
    """Two triangles of the rectangle x0..x1, z0..z1 at depth plane y (+ tilt * x)."""
    corners = np.array([[x, y + tilt * x, z] for x, z in ((x0, z0), (x1, z0), (x1, z1), (x0, z1))])
    return np.stack([corners[[0, 1, 2]], corners[[0, 2, 3]]])


def _centres_inside(poly_uv, size):
    """Pixel centres inside a convex polygon (image coordinates), by half-planes: the reference."""
    ys, xs = np.mgrid[0:size, 0:size] + 0.5
    inside = np.ones((size, size), bool)
    n = len(poly_uv)
    sign = np.sign(np.cross(poly_uv[1] - poly_uv[0], poly_uv[2] - poly_uv[0]))
    for i in range(n):
        a, b = poly_uv[i], poly_uv[(i + 1) % n]
        inside &= sign * ((b[0] - a[0]) * (ys - a[1]) - (b[1] - a[1]) * (xs - a[0])) >= 0
    return inside


def test_a_rectangle_covers_exactly_the_pixel_centres_inside_it():
    tris = _square(-0.41, 0.37, -0.23, 0.52, 0.0, tilt=0.3)
    labels, depth = rasterize_labels(tris, np.array([2, 2], np.uint8), FRONT, 48)
    corners = np.concatenate([tris[0], tris[1][2:]])
    uv, _ = FRONT.project(corners, 48, 48)
    expected = _centres_inside(uv, 48)
    assert expected.sum() > 150
    np.testing.assert_array_equal(labels == 2, expected)
    assert np.isinf(depth[~expected]).all() and (labels[~expected] == 0).all()


def test_depth_is_the_perspective_depth_of_the_surface():
    tris = _square(-0.5, 0.5, -0.5, 0.5, 0.2, tilt=0.6)  # plane y = 0.2 + 0.6 x
    _, depth = rasterize_labels(tris, np.array([1, 1], np.uint8), FRONT, 32)
    rows, cols = np.nonzero(np.isfinite(depth))
    # The ray through each pixel centre meets the plane at the depth the rasterizer reports.
    rotation = FRONT.view_matrix()[:3, :3].T
    origin = FRONT.location()
    f = FRONT.focal_px(32)
    for r, c in list(zip(rows, cols, strict=True))[::17]:
        d_cam = np.array([(c + 0.5 - 16) / f, -(r + 0.5 - 16) / f, -1.0])  # depth 1 along -Z
        d = rotation @ d_cam
        # origin + t d on y - 0.6 x = 0.2
        t = (0.2 - origin[1] + 0.6 * origin[0]) / (d[1] - 0.6 * d[0])
        assert depth[r, c] == pytest.approx(t, rel=1e-6)


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_the_nearest_surface_wins_whatever_the_order(order):
    near = _square(-0.3, 0.3, -0.3, 0.3, -0.2)
    far = _square(-0.5, 0.5, -0.5, 0.5, 0.3)
    groups = [(near, 2), (far, 1)]
    tris = np.concatenate([groups[i][0] for i in order])
    labels = np.concatenate([np.full(2, groups[i][1], np.uint8) for i in order])
    out, _ = rasterize_labels(tris, labels, FRONT, 40)
    assert out[20, 20] == 2 and out[20, 13] == 1 and out[1, 1] == 0
    alone, _ = rasterize_labels(near, np.full(2, 2, np.uint8), FRONT, 40)
    np.testing.assert_array_equal(out == 2, alone == 2)  # the far square never shows through


def test_triangles_behind_the_camera_or_edge_on_draw_nothing():
    behind = _square(-0.3, 0.3, -0.3, 0.3, -3.5)         # the camera sits at y = -3
    edge_on = np.array([[[0.0, -0.5, -0.5], [0.0, 0.5, -0.5], [0.0, 0.5, 0.5]]])  # in the plane x = 0
    out, _ = rasterize_labels(np.concatenate([behind, edge_on]), np.full(3, 1, np.uint8), FRONT, 24)
    assert not out.any()


def test_subsamples_let_a_thin_front_part_show_in_the_pixels_it_partly_covers():
    back = _square(-0.5, 0.5, -0.5, 0.5, 0.2)
    strip = _square(-0.02, 0.02, -0.4, 0.4, -0.1)  # 0.6 px wide at 32 px, between two pixel centres
    tris, labels = np.concatenate([back, strip]), np.array([1, 1, 2, 2], np.uint8)
    centre, _ = rasterize_labels(tris, labels, FRONT, 32)
    sub, _ = rasterize_labels(tris, labels, FRONT, 32, subsamples=4)
    assert (centre == 2).sum() == 0 and (sub == 2).sum() >= 10
    assert ((centre == 2) <= (sub == 2)).all()


@pytest.mark.parametrize("k", [2, 3])
def test_a_pixel_takes_its_nearest_sample_and_the_first_of_equals(k):
    """The k x k reduction against an argmin over each pixel's samples in row-major order, on
    depths drawn from a few values (many ties) with background (inf) among them."""
    rng = np.random.default_rng(k)
    size = 12
    depth = rng.choice([1.0, 2.0, 3.0, np.inf], size=(size * k, size * k))
    labels = rng.integers(0, 200, size=(size * k, size * k)).astype(np.uint8)
    label, near = nearest_samples(labels, depth, k)
    by_pixel = depth.reshape(size, k, size, k).transpose(0, 2, 1, 3).reshape(size, size, k * k)
    labels_by_pixel = labels.reshape(size, k, size, k).transpose(0, 2, 1, 3).reshape(size, size, k * k)
    first = np.argmin(by_pixel, axis=2)[..., None]
    assert np.array_equal(label, np.take_along_axis(labels_by_pixel, first, 2)[..., 0])
    assert np.array_equal(near, np.take_along_axis(by_pixel, first, 2)[..., 0])
    assert not np.shares_memory(label, labels) and label.dtype == np.uint8


def test_label_masks_of_a_rendered_sample_keep_their_meaning():
    """0 background, 1 static, 2 moving part; a part behind the body is not labelled."""
    from ca2t_core.config import Config
    from ca2t_core.data import render_plan as rp

    import addon_support as S
    prepared = rp.PreparedObject.from_object(S.cabinet())
    plan = rp.plan_sample(prepared, 0, 3, Config(), resolution=64)
    mask = rp.label_mask(prepared, plan)
    assert set(np.unique(mask)) <= {0, 1, 2} and (mask == 1).any()
    # the same camera from behind the cabinet: its front doors are hidden by the back panel
    behind = rp.SamplePlan(**{**plan.__dict__, "pose": CameraPose(180.0, 5.0, 0.0, plan.pose.fov,
                                                                  plan.pose.distance)})
    hidden = rp.label_mask(prepared, behind)
    front = rp.label_mask(prepared, rp.SamplePlan(**{**plan.__dict__, "pose": CameraPose(
        0.0, 5.0, 0.0, plan.pose.fov, plan.pose.distance)}))
    assert (front == 2).sum() > 20
    assert (hidden == 2).sum() < 0.2 * (front == 2).sum()


def _box(lo, hi):
    """A closed box of 12 outward (counter-clockwise seen from outside) triangles, split vertices
    per face as the generator writes them."""
    from ca2t_core.data.procedural import primitives as P
    from ca2t_core.geometry.articulated import Material
    mesh = P.box(lo, hi, Material("m", (0.5, 0.5, 0.5), 0.5))
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def test_closed_outward_surfaces_are_told_from_open_or_inward_ones():
    from ca2t_core.geometry.raster import closed_and_outward
    v, f = _box((0, 0, 0), (1, 2, 3))
    assert closed_and_outward(v, f)
    assert not closed_and_outward(v, f[:, ::-1])        # wound inward
    assert not closed_and_outward(v, f[:-1])            # a face missing: open


def test_culling_the_back_of_closed_surfaces_changes_no_label():
    """A door (closed box) in front of a body (closed box), seen from many sides: the labels are
    the same with and without the back faces, and culling drops the back faces' samples."""
    vb, fb = _box((-0.5, -0.3, -0.5), (0.5, 0.3, 0.5))
    vd, fd = _box((-0.4, -0.36, -0.4), (0.1, -0.31, 0.4))
    tris = np.concatenate([vb[fb], vd[fd]])
    labels = np.concatenate([np.full(len(fb), 1), np.full(len(fd), 2)]).astype(np.uint8)
    for az, el in ((0, 0), (35, 20), (-60, -15), (150, 40), (90, 5)):
        pose = CameraPose(az, el, 10.0, 40.0, 3.0)
        full, depth_full = rasterize_labels(tris, labels, pose, 48, subsamples=2)
        culled, depth_culled = rasterize_labels(tris, labels, pose, 48, subsamples=2,
                                                cull=np.ones(len(tris), bool))
        np.testing.assert_array_equal(full, culled)
        np.testing.assert_allclose(depth_full, depth_culled)
        # the negative control: the same surfaces wound inward but marked closed lose their
        # front faces: what is left is their far side
        _, depth_inward = rasterize_labels(tris[:, ::-1], labels, pose, 48, subsamples=2,
                                           cull=np.ones(len(tris), bool))
        seen = np.isfinite(depth_full)
        farther = depth_inward[seen] - depth_full[seen]
        assert (farther > 0).all() and np.median(farther) > 0.04
