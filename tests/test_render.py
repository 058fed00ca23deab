"""The renderer end to end, in real Blender: the ``bpy`` module and, when installed, Debian's
``blender`` binary.

Objects: two procedural ones (``generate_object``), two hand-built ones whose moving part travels
well clear of everything else (``lift``: a block sliding up off a plate; ``flap``: a panel folding
back off a plate), so the geometric check can also be seen to fail on the rest state, and one
malformed folder that must be skipped and reported.
"""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ca2t_core.data.procedural.generator import generate_object
from ca2t_core.formats.partnet import write_object
from ca2t_core.geometry.articulated import ArticulatedObject, Joint, Link, Material, Mesh
from ca2t_core.geometry.camera import CameraPose
from ca2t_core.geometry.motion import MotionParams, apply_motion

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "render_scripts" / "render_dataset.py"
PER_OBJECT = 3
SEED = 11

pytestmark = pytest.mark.slow


def box(lo, hi, colour):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return Mesh(v, f, np.zeros(len(f), np.int32), [Material("m", colour, 0.5)])


def lift_object():
    plate = Link("link_0", box([-0.2, -0.2, 0.0], [0.2, 0.2, 0.05], (0.6, 0.6, 0.6)))
    block = Link("link_1", box([-0.15, -0.15, 0.05], [0.15, 0.15, 0.35], (0.8, 0.2, 0.1)),
                 parent="link_0", label="block")
    joint = Joint("joint_1", "prismatic", "link_0", "link_1", np.array([0, 0, 1.0]), np.zeros(3), 0.0, 1.2)
    return ArticulatedObject("lift", "Test", [plate, block], [joint])


def flap_object():
    plate = Link("link_0", box([-0.25, -0.25, 0.0], [0.25, 0.25, 0.05], (0.6, 0.6, 0.6)))
    panel = Link("link_1", box([-0.25, 0.15, 0.05], [0.25, 0.25, 0.55], (0.1, 0.3, 0.8)),
                 parent="link_0", label="flap")
    # Hinge along the back edge; about -X the panel folds backwards, away from the plate.
    joint = Joint("joint_1", "revolute", "link_0", "link_1", np.array([-1.0, 0, 0]),
                  np.array([0, 0.25, 0.05]), 0.0, 3.0)
    return ArticulatedObject("flap", "Test", [plate, panel], [joint])


@pytest.fixture(scope="module")
def objects_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("objects")
    for i, category in enumerate(("DrawerChest", "Microwave")):
        name = f"proc{i}"
        write_object(generate_object(category, np.random.default_rng(i), name), root / name)
    write_object(lift_object(), root / "lift")
    write_object(flap_object(), root / "flap")
    broken = root / "broken"
    broken.mkdir()
    (broken / "mobility.urdf").write_text("<robot name='x'><link name='base'>")  # truncated XML
    return root


def ca2t_render(objects, out, *extra, swap="0"):
    # joints as the objects store them (the negative control below needs the lift's own slide);
    # the swapped joints have their own test
    return subprocess.run([sys.executable, "-m", "ca2t_core", "render", "--objects", str(objects),
                           "--out", str(out), "--per-object", str(PER_OBJECT), "--seed", str(SEED),
                           "--masks", "--magnitude-range", "0.6", "1.0", "--joint-swap", swap, *extra],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def bpy_dataset(objects_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("bpy_set")
    proc = ca2t_render(objects_dir, out, "--use-bpy-module")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, proc


def files_of(out) -> dict:
    """{relative path: bytes} of every file of a dataset."""
    out = Path(out)
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def moving_points(out, gt, articulated=True):
    """The moving links' seg points of sample ``gt`` (articulated by the GT motion, or at rest)."""
    pts = np.load(Path(out) / "objects" / gt["object"] / "points.npz")
    names = [str(n) for n in pts["link_names"]]
    sel = np.isin(pts["seg_labels"], [names.index(n) for n in gt["moving_links"]])
    p = pts["seg_points"][sel].astype(np.float64)
    return apply_motion(p, MotionParams.from_dict(gt["motion"])) if articulated else p


def share_on_mask(out, gt, points) -> float:
    """Share of ``points`` whose projection with the GT camera lands on object pixels (mask
    alpha > 0, grown by one pixel for points on silhouette edges)."""
    mask = np.asarray(Image.open(Path(out) / "samples" / f"{gt['id']}_mask.png")) > 0
    grown = mask.copy()
    grown[1:] |= mask[:-1]
    grown[:-1] |= mask[1:]
    grown[:, 1:] |= grown[:, :-1].copy()
    grown[:, :-1] |= grown[:, 1:].copy()
    h, w = mask.shape
    uv, depth = CameraPose.from_dict(gt["pose"]).project(points, w, h)
    ij = np.floor(uv).astype(int)
    inside = (depth > 0) & (ij[:, 0] >= 0) & (ij[:, 0] < w) & (ij[:, 1] >= 0) & (ij[:, 1] < h)
    hit = np.zeros(len(points), bool)
    hit[inside] = grown[ij[inside, 1], ij[inside, 0]]
    return float(hit.mean())


def samples(out):
    return [json.loads(p.read_text()) for p in sorted((Path(out) / "samples").glob("*.json"))]


def test_bpy_module_renders_the_dataset_layout(bpy_dataset, objects_dir):
    out, proc = bpy_dataset
    names = sorted(p.name for p in objects_dir.iterdir() if p.name != "broken")
    gts = samples(out)
    assert sorted({g["object"] for g in gts}) == names
    assert len(gts) == len(names) * PER_OBJECT
    for g in gts:
        img = Image.open(out / "samples" / f"{g['id']}.png")
        assert img.mode == "RGB" and img.size == (224, 224)
        a = np.asarray(img).astype(float)
        assert a.std() > 3, "an image without content"
        mask = np.asarray(Image.open(out / "samples" / f"{g['id']}_mask.png"))
        assert 0.01 < (mask > 0).mean() < 0.9, "the object should fill part of the frame"
        assert 0.6 <= g["magnitude_share"] <= 1.0
        assert g["render"]["engine"] == "workbench"
    for name in names:
        assert (out / "objects" / name / "points.npz").is_file()
        rec = json.loads((out / "objects" / name / "object.json").read_text())
        assert rec["object"] == name and rec["joints"]
    splits = json.loads((out / "splits.json").read_text())
    ids = sorted(g["id"] for g in gts)
    assert sorted(splits["i_split"]["train"] + splits["i_split"]["val"]) == ids
    val_objects = {i.rsplit("_", 1)[0] for i in splits["o_split"]["val"]}
    assert val_objects and not val_objects & {i.rsplit("_", 1)[0] for i in splits["o_split"]["train"]}
    # no temporaries left behind
    assert not [p for p in (out / "samples").iterdir() if p.name.startswith(".")]


def test_malformed_folder_is_skipped_and_reported(bpy_dataset):
    out, proc = bpy_dataset
    assert "broken" in proc.stderr and "mobility.urdf" in proc.stderr
    assert not list((out / "samples").glob("broken_*"))


def test_moving_part_lands_on_the_rendered_object(bpy_dataset):
    """Frames and signs: the GT motion applied to the moving link's rest points, projected with the
    GT camera, falls on the rendered object; the rest-state points of a large motion do not."""
    out, _ = bpy_dataset
    by_type = {}
    for g in samples(out):
        on = share_on_mask(out, g, moving_points(out, g))
        assert on >= 0.95, f"{g['id']} ({g['motion']['type']}): only {on:.0%} of the moved part on the object"
        by_type.setdefault(g["motion"]["type"], []).append(g)
    assert set(by_type) == {"revolute", "prismatic"}
    for g in samples(out):
        if g["object"] in ("lift", "flap"):
            rest = share_on_mask(out, g, moving_points(out, g, articulated=False))
            assert rest < 0.9, f"{g['id']}: the rest-state part projects onto the object too ({rest:.0%})"


def test_swapped_joints_and_label_masks_agree_with_the_image(objects_dir, tmp_path):
    """Every image with another joint than the object's own: the ground truth says which, its
    moving part lands on the rendered object, and the mask's moving-part pixels are where that
    part projects (frames and signs of the swapped joints and of the masks)."""
    out = tmp_path / "swap"
    proc = ca2t_render(objects_dir, out, "--use-bpy-module", swap="1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    stored = {}
    for name in ("lift", "flap", "proc0", "proc1"):
        rec = json.loads((out / "objects" / name / "object.json").read_text())
        stored[name] = {j["child"]: j for j in rec["joints"]}
    changed = 0
    for g in samples(out):
        own = stored[g["object"]][g["link"]]
        changed += not (own["type"] == g["motion"]["type"] and np.allclose(own["axis"], g["motion"]["axis"], atol=1e-4))
        assert share_on_mask(out, g, moving_points(out, g)) >= 0.95, g["id"]
        labels = np.asarray(Image.open(out / "samples" / f"{g['id']}_mask.png"))
        assert set(np.unique(labels)) <= {0, 1, 2} and (labels == 2).any(), g["id"]
        # the part's projected points cover the pixels labelled moving (within a pixel)
        uv, _ = CameraPose.from_dict(g["pose"]).project(moving_points(out, g), *labels.shape[::-1])
        hit = np.zeros_like(labels, bool)
        ij = np.floor(uv[np.isfinite(uv).all(1)]).astype(int)
        ij = ij[(ij[:, 0] >= 0) & (ij[:, 0] < labels.shape[1]) & (ij[:, 1] >= 0) & (ij[:, 1] < labels.shape[0])]
        hit[ij[:, 1], ij[:, 0]] = True
        for _ in range(2):  # the stored points are sparser than the pixels: grow them by two
            for axis in (0, 1):
                hit |= np.roll(hit, 1, axis) | np.roll(hit, -1, axis)
        # (a frame or sign error puts the part elsewhere: near 0 then)
        assert hit[labels == 2].mean() > 0.75, g["id"]
    # the lift and the drawer chest's drawers can only slide as they do; the flap and the
    # microwave door have five other joints each
    assert changed >= 3, "images show other joints than the stored ones"


@pytest.mark.blender_binary
@pytest.mark.skipif(shutil.which("blender") is None, reason="no `blender` binary on PATH")
def test_blender_binary_gives_the_same_ground_truth(bpy_dataset, objects_dir, tmp_path):
    out_bpy, _ = bpy_dataset
    proc = ca2t_render(objects_dir, tmp_path, "--blender", shutil.which("blender"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    a, b = samples(out_bpy), samples(tmp_path)
    assert [g["id"] for g in a] == [g["id"] for g in b]
    assert a == b  # numpy planning: the same JSON whichever Blender renders it
    for g in b:
        assert share_on_mask(tmp_path, g, moving_points(tmp_path, g)) >= 0.95, g["id"]


def run_script(objects, out, *extra, kill_after=None):
    """The render script in the bpy module; with ``kill_after`` the process is killed after that
    many finished samples (somewhere inside the next one)."""
    cmd = [sys.executable, str(SCRIPT), "--", "--objects", str(objects), "--out", str(out),
           "--per-object", "4", "--seed", str(SEED), "--masks", *extra]
    if kill_after is None:
        subprocess.run(cmd, check=True, cwd=ROOT, capture_output=True, timeout=300)
        return
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    done = 0
    for line in proc.stdout:
        done += line.startswith("@ca2t done")
        if done >= kill_after:
            proc.kill()
            break
    proc.wait()


def test_interrupted_sharded_run_resumes_to_the_same_dataset(tmp_path):
    objects = tmp_path / "objects"
    for make in (lift_object, flap_object):
        write_object(make(), objects / make().name)
    reference = tmp_path / "reference"
    run_script(objects, reference)

    resumed = tmp_path / "resumed"
    run_script(objects, resumed, "--shard", "0/2", kill_after=2)
    partial = list((resumed / "samples").glob("*.json"))
    assert 0 < len(partial) < 8
    run_script(objects, resumed, "--shard", "0/2")
    run_script(objects, resumed, "--shard", "1/2")
    # lose one finished sample's JSON: the rerun redoes exactly that one
    (resumed / "samples" / "lift_0002.json").unlink()
    run_script(objects, resumed)
    a, b = files_of(reference), files_of(resumed)
    assert sorted(a) == sorted(b)
    assert all(a[k] == b[k] for k in a if k.endswith(".json") or k.endswith(".npz")), \
        [k for k in a if a[k] != b[k]]
    # the pixels too, but allow a rasterizer that is not bit-exact across processes
    for k in a:
        if k.endswith(".png"):
            x = np.asarray(Image.open(reference / k)).astype(int)
            y = np.asarray(Image.open(resumed / k)).astype(int)
            assert np.abs(x - y).mean() < 0.5, k

    other = tmp_path / "other_seed"
    run_script(objects, other, "--seed", str(SEED + 1))
    assert (other / "samples" / "lift_0000.json").read_bytes() != a["samples/lift_0000.json"]
