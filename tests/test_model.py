"""CA2T-Net's network and losses (paper appendix A, Sec. 3.2)."""
import numpy as np
import pytest
import torch

from ca2t_core.config import preset
from ca2t_core.model.losses import ca2t_loss
from ca2t_core.model.network import (
    BasicBlock,
    CA2TNet,
    ResNet18,
    SplitLinear,
    decode,
    fourier_features,
    part_pooled_features,
)

torch.set_num_threads(1)


def batch_for(cfg, groups=3, views=2, parts=3, seed=0):
    rng = np.random.default_rng(seed)
    b = groups * views
    def t(a):
        return torch.from_numpy(np.asarray(a))
    return {
        "images": torch.rand(b, 3, cfg.resolution, cfg.resolution, generator=torch.Generator().manual_seed(seed)),
        "shape_points": t(rng.uniform(-0.5, 0.5, (groups, cfg.shape_points, 3)).astype(np.float32)),
        "shape_labels": t(rng.integers(0, parts, (groups, cfg.shape_points))),
        "image_object": t(np.repeat(np.arange(groups), views)),
        "query_points": t(rng.uniform(-0.5, 0.5, (b, cfg.seg_points, 3)).astype(np.float32)),
        "query_labels": t(rng.integers(0, parts, (b, cfg.seg_points))),
        "seg": t(rng.integers(0, 2, (b, cfg.seg_points))),
        "pose_bins": t(np.stack([rng.integers(0, 24, b), rng.integers(0, 12, b), rng.integers(0, 24, b)], 1)),
        "pose_offsets": t(rng.uniform(-0.5, 0.5, (b, 3)).astype(np.float32)),
        "motion_type": t(np.arange(b) % 2),
        "axis": t(np.tile([[0.0, 0.0, 1.0]], (b, 1)).astype(np.float32)),
        "origin": t(rng.uniform(-0.5, 0.5, (b, 3)).astype(np.float32)),
        "magnitude": t(rng.uniform(0.2, 1.5, b).astype(np.float32)),
    }


def run(model, b):
    return model(b["images"], b["shape_points"], b["shape_labels"], b["image_object"],
                 b["query_points"], b["query_labels"])


def test_paper_sizes():
    cfg = preset("paper")
    net = CA2TNet(cfg)
    resnet = net.image_encoder
    blocks = [m for m in resnet.modules() if isinstance(m, BasicBlock)]
    assert len(blocks) == 8                                   # ResNet-18: 4 stages x 2 blocks
    assert [s[0].conv1.out_channels for s in resnet.stages] == [64, 128, 256, 512]
    assert resnet.fc.out_features == 256 and net.shape_encoder.head[-1].out_features == 256
    fc = [m for m in net.pose.f_compress if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in fc] == [(512, 800), (800, 400), (400, 200)]
    assert [r.out_features for r in net.pose.bin_readouts] == [24, 12, 24]
    assert [r.out_features for r in net.pose.offset_readouts] == [24, 12, 24]
    assert (net.motion.motion_type.out_features, net.motion.axis.out_features,
            net.motion.origin.out_features, net.motion.magnitude.out_features) == (2, 3, 3, 1)
    seg = net.segmentation
    assert (seg.compress1.u.in_features + seg.compress1.v.in_features, seg.compress1.u.out_features) == (512 + 3, 256)
    assert seg.seg1.u.in_features + seg.seg1.v.in_features == 512 + 3 + 256
    assert seg.seg3.out_features == 2
    assert ResNet18(width=32).fc.in_features == 256


def test_forward_shapes_and_non_negative_magnitude():
    cfg = preset("tiny")
    net = CA2TNet(cfg)
    with torch.no_grad():
        net.motion.magnitude.bias.fill_(-20.0)           # strongly negative pre-activation
    b = batch_for(cfg)
    out = run(net, b)
    B = len(b["images"])
    assert [o.shape for o in out["bins"]] == [(B, 24), (B, 12), (B, 24)]
    assert out["type"].shape == (B, 2) and out["axis"].shape == (B, 3) and out["origin"].shape == (B, 3)
    assert out["seg"].shape == (B, cfg.seg_points, 2)
    assert (out["magnitude"] >= 0).all()


def test_split_linear_equals_linear_on_the_concatenation():
    torch.manual_seed(0)
    layer = SplitLinear(5, 4, 6)
    u, v = torch.randn(2, 5), torch.randn(2, 7, 4)
    full = torch.nn.Linear(9, 6)
    with torch.no_grad():
        full.weight.copy_(torch.cat([layer.u.weight, layer.v.weight], 1))
        full.bias.copy_(layer.u.bias)
    concat = torch.cat([u[:, None].expand(-1, 7, -1), v], 2)
    assert torch.allclose(layer(u, v), full(concat), atol=1e-6)


@pytest.mark.parametrize("encoding,part", [("xyz", False), ("fourier", True)])
def test_shape_encoded_once_per_object_gives_the_same_outputs(encoding, part):
    cfg = preset("tiny")
    cfg.seg_point_encoding, cfg.seg_part_feature = encoding, part
    torch.manual_seed(0)
    net = CA2TNet(cfg).eval()
    b = batch_for(cfg)
    grouped = run(net, b)
    rows = b["image_object"]
    flat = dict(b, shape_points=b["shape_points"][rows], shape_labels=b["shape_labels"][rows],
                image_object=torch.arange(len(rows)))
    single = run(net, flat)
    for k in ("type", "axis", "origin", "magnitude", "seg"):
        assert torch.allclose(grouped[k], single[k], atol=1e-5), k


def test_part_pooled_features_match_a_loop():
    torch.manual_seed(0)
    f = torch.rand(2, 50, 4)
    labels = torch.randint(0, 3, (2, 50))
    out = part_pooled_features(f, labels, 4)
    for o in range(2):
        for p in range(4):
            m = labels[o] == p
            expect = f[o][m].max(0).values if m.any() else torch.zeros(4)
            assert torch.allclose(out[o, p, :4], expect)
            assert out[o, p, 4] == pytest.approx(m.float().mean().item())


def test_fourier_features_shape_and_values():
    x = torch.tensor([[0.25, -0.5, 0.0]])
    e = fourier_features(x, 2)
    assert e.shape == (1, 3 + 12)
    assert torch.allclose(e[0, :3], x[0])
    assert torch.allclose(e[0, 3:6], torch.sin(torch.pi * x[0]), atol=1e-6)


def test_origin_loss_only_for_revolute_samples():
    cfg = preset("tiny")
    torch.manual_seed(0)
    net = CA2TNet(cfg)
    b = batch_for(cfg)
    out = run(net, b)
    base, parts = ca2t_loss(out, b, cfg)
    moved = dict(b, origin=b["origin"].clone())
    prismatic = b["motion_type"] == 1
    moved["origin"][prismatic] += 5.0
    assert ca2t_loss(out, moved, cfg)[0].item() == pytest.approx(base.item())
    moved["origin"][~prismatic] += 5.0
    assert ca2t_loss(out, moved, cfg)[0].item() > base.item() + 1.0
    assert set(parts) >= {"total", "pose", "type", "motion", "seg"}


def test_training_steps_fit_one_batch():
    cfg = preset("tiny")
    torch.manual_seed(0)
    net = CA2TNet(cfg)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    b = batch_for(cfg)
    first = None
    for _ in range(60):
        loss, parts = ca2t_loss(run(net, b), b, cfg)
        first = first or parts
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert parts["total"] < 0.5 * first["total"]
    assert parts["seg"] < 0.8 * first["seg"]
    assert parts["type"] < 0.5 * first["type"]


def test_decode_units():
    cfg = preset("tiny")
    torch.manual_seed(0)
    net = CA2TNet(cfg).eval()
    b = batch_for(cfg)
    out = run(net, b)
    d = decode(out, cfg)
    assert np.allclose(np.linalg.norm(d["axis"], axis=1), 1.0)
    scale = np.where(d["type"] == 0, cfg.revolute_magnitude_scale, cfg.prismatic_magnitude_scale)
    assert np.allclose(d["magnitude"] * scale, out["magnitude"].detach().numpy(), atol=1e-6)
    assert d["seg_prob"].shape == (len(b["images"]), cfg.seg_points)
    assert np.all((d["angles"][:, 1] >= -90) & (d["angles"][:, 1] <= 90))


def test_part_choice_loss_rewards_picking_the_moving_part():
    from ca2t_core.model.losses import part_choice_loss
    labels = torch.tensor([[0, 0, 1, 1, 2, 2]])
    target = torch.tensor([[0, 0, 1, 1, 0, 0]])               # part 1 moves
    right = torch.zeros(1, 6, 2)
    right[0, 2:4, 1] = 3.0                                      # part 1's points called movable
    wrong = torch.zeros(1, 6, 2)
    wrong[0, 4:6, 1] = 3.0                                      # part 2's points called movable
    assert part_choice_loss(right, labels, target) < 0.2 < part_choice_loss(wrong, labels, target)
    # parts absent from the query points do not take part
    assert torch.isfinite(part_choice_loss(right, torch.tensor([[0, 0, 1, 1, 5, 5]]), target))


# ---- pixel-aligned features ------------------------------------------------------------------
def test_camera_matrices_project_like_the_camera_pose():
    from ca2t_core.data.dataset import camera_matrix_np
    from ca2t_core.geometry.camera import CameraPose
    from ca2t_core.model.network import camera_matrices, project_points
    rng = np.random.default_rng(4)
    pts = rng.uniform(-0.5, 0.5, (64, 3))
    for _ in range(6):
        pose = CameraPose(rng.uniform(-90, 90), rng.uniform(-45, 45), rng.uniform(-20, 20),
                          rng.uniform(20, 60), rng.uniform(1.5, 3.0))
        uv, depth = pose.project(pts, 128, 96)
        cam = camera_matrices(torch.tensor(pose.angles()[None]), torch.tensor([pose.fov]),
                              torch.tensor([pose.distance]))
        assert np.allclose(cam[0].numpy(), camera_matrix_np(pose.angles(), pose.fov, pose.distance), atol=1e-5)
        g, w = project_points(cam, torch.tensor(pts[None], dtype=torch.float32))
        # grid x spans the width, grid y the height (vertical fov): same pixels as project()
        expect = np.stack([uv[:, 0] / 128 * 2 - 1, uv[:, 1] / 96 * 2 - 1], 1)
        assert np.allclose(g[0, :, 1].numpy(), expect[:, 1], atol=1e-5)
        assert np.allclose(g[0, :, 0].numpy() * 96 / 128, expect[:, 0], atol=1e-5)
        assert np.allclose(w[0].numpy(), depth, atol=1e-5)


def test_pixel_aligned_network_warm_started_from_a_plain_one_starts_as_it():
    """The new inputs enter through zero-initialised layers: same outputs as the plain network."""
    from ca2t_core.model.train import warm_start
    cfg = preset("tiny")
    torch.manual_seed(0)
    plain = CA2TNet(cfg).eval()
    cfg_pix = preset("tiny")
    cfg_pix.pixel_aligned = True
    pixel = CA2TNet(cfg_pix).eval()
    import os
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "plain.pt")
        torch.save({"model": plain.state_dict()}, path)
        fresh = warm_start(pixel, path)
    assert fresh and all(k.startswith(("pixel.", "fuse.", "seg_part_pixel.", "seg_query_pixel.")) for k in fresh)
    b = batch_for(cfg)
    with torch.no_grad():
        a, p = run(plain, b), run(pixel, b)
    for k in ("type", "axis", "origin", "magnitude", "seg"):
        assert torch.allclose(a[k], p[k], atol=1e-5), k
    assert p["masks"].shape[1] == 2


def test_mask_decoder_starts_as_the_stride_8_heads_and_doubles_the_mask_size():
    """Weights without the stride-4 decoder load into a network with it and give the same
    masks (bilinearly upsampled) and the same heads; the masks come out at a quarter of the
    input size, and the decoder's correction does change them once its last layer is not zero."""
    import torch.nn.functional as F

    from ca2t_core.model.train import warm_start
    cfg = preset("tiny")
    cfg.pixel_aligned = True
    torch.manual_seed(0)
    coarse = CA2TNet(cfg).eval()
    cfg4 = preset("tiny")
    cfg4.pixel_aligned, cfg4.mask_decoder = True, True
    fine = CA2TNet(cfg4).eval()
    import os
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "coarse.pt")
        torch.save({"model": coarse.state_dict()}, path)
        fresh = warm_start(fine, path)
    assert fresh and all(k.startswith("pixel.mask_decoder.") for k in fresh)
    b = batch_for(cfg)
    with torch.no_grad():
        a, f = run(coarse, b), run(fine, b)
    for k in ("type", "axis", "origin", "magnitude", "seg"):
        assert torch.allclose(a[k], f[k], atol=1e-5), k
    r = cfg.resolution
    assert a["masks"].shape[-1] == r // 8 and f["masks"].shape[-1] == r // 4
    up = F.interpolate(a["masks"], size=f["masks"].shape[-2:], mode="bilinear", align_corners=False)
    assert torch.allclose(up, f["masks"], atol=1e-5)
    with torch.no_grad():
        fine.pixel.mask_decoder[-1].weight.normal_()
        g = run(fine, b)
    assert not torch.allclose(g["masks"], f["masks"], atol=1e-3)


def test_pixel_aligned_segmentation_reads_the_image_where_the_part_is():
    """With trained weights replaced by a probe, the query points' pixel features change when
    only the pixels under their projection change, and not when pixels elsewhere change."""
    from ca2t_core.model.network import camera_matrices, project_points, sample_map
    cam = camera_matrices(torch.tensor([[0.0, 0.0, 0.0]]), torch.tensor([40.0]), torch.tensor([2.0]))
    fmap = torch.zeros(1, 1, 16, 16)
    fmap[0, 0, :, :8] = 1.0  # left half of the image lit
    left = torch.tensor([[[-0.3, 0.0, 0.0]]])   # object's -X is image left seen from the front
    right = torch.tensor([[[0.3, 0.0, 0.0]]])
    gl, _ = project_points(cam, left)
    gr, _ = project_points(cam, right)
    assert sample_map(fmap, gl).item() > 0.9 and sample_map(fmap, gr).item() < 0.1


def test_mask_loss_ignores_samples_without_masks_and_rewards_the_right_mask():
    from ca2t_core.model.losses import mask_loss
    labels = torch.zeros(2, 8, 8, dtype=torch.uint8)
    labels[:, 2:6, 2:6] = 1
    labels[:, 2:6, 4:6] = 2
    labels[1] = 255
    good = torch.full((2, 2, 4, 4), -8.0)
    good[:, 0, 1:3, 1:3] = 8.0
    good[:, 1, 1:3, 2:3] = 8.0
    bad = -good
    assert mask_loss(good, labels) < 0.1 < mask_loss(bad, labels)
    assert mask_loss(good, torch.full((2, 8, 8), 255, dtype=torch.uint8)) == 0
