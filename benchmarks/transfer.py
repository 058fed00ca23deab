"""Time from the Transfer Articulation operator call to the keyframed result, warm model.

    .venv/bin/python benchmarks/transfer.py [--faces 10000 100000 1000000] [--checkpoint PT] [--repeat 3]

Meshes: a body and two loose fronts (door, drawer) made of fine triangle grids, scaled to the
requested face count. The model is loaded once before timing (the add-on keeps it loaded); each
timed call re-runs the operator on the same object, so it includes undoing the earlier result,
baking the evaluated mesh, the network, the split, the pivot and the keys. "predict" is the
Predictor alone on the same arrays (point sampling + network, and with refine on the snapping
and render-and-compare), "blender" the rest; each size is timed with refinement off and on.

``--batch 100 [--separate 10]``: rows per second of ``ca2t transfer --batch`` over a 100-row list
(one process, model loaded once; every row writes its glTF, JSON, URDF and MJCF) next to separate
``ca2t transfer`` processes, one per row; the separate processes are timed on ``--separate`` rows
and their rate extrapolated to the list (each is independent, so the rate holds). Both include
start-up, as a user running them would see. The mesh is a 10k-face cabinet (``--faces``' first).

Without shipped weights (``ca2t_core/weights/ca2t_net.pt``) and without ``--checkpoint`` an
untrained network of the ``cpu`` preset's size is used: the same work, arbitrary output.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


# Warm transfer goals, ms by face count, refinement off / on (on the machine they were set on).
GOALS_MS = {100_000: {False: 500.0, True: 1000.0}, 1_000_000: {False: 1000.0, True: 1500.0}}


def grid(lo, hi, n: int, axis: int):
    """A flat grid of 2 * n * n triangles spanning the box lo..hi, flat along ``axis``."""
    u = np.linspace(0.0, 1.0, n + 1)
    uu, vv = np.meshgrid(u, u, indexing="ij")
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    free = [a for a in range(3) if a != axis]
    v = np.zeros((len(u) ** 2, 3))
    v[:, free[0]] = lo[free[0]] + uu.ravel() * (hi[free[0]] - lo[free[0]])
    v[:, free[1]] = lo[free[1]] + vv.ravel() * (hi[free[1]] - lo[free[1]])
    v[:, axis] = lo[axis]
    idx = np.arange(len(u) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return v, f


def test_mesh(faces: int):
    """(vertices, faces) of about ``faces`` triangles: body 80%, door 12%, drawer 8%."""
    parts = [((-0.5, 0.3, 0.0), (0.5, 0.3, 1.2), 1, 0.8),      # back panel (the body)
             ((-0.5, -0.33, 0.4), (0.0, -0.33, 1.2), 1, 0.12),  # door
             ((0.05, -0.33, 0.05), (0.5, -0.33, 0.35), 1, 0.08)]  # drawer front
    vs, fs, off = [], [], 0
    for lo, hi, axis, share in parts:
        n = max(2, int(round(np.sqrt(faces * share / 2))))
        v, f = grid(lo, hi, n, axis)
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def untrained_checkpoint(path: Path) -> Path:
    import torch

    from ca2t_core.config import preset
    from ca2t_core.model.network import CA2TNet
    torch.manual_seed(0)
    config = preset("cpu")
    torch.save({"model": CA2TNet(config).state_dict(), "config": config.to_dict(), "baselines": None}, path)
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--faces", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    p.add_argument("--checkpoint", help="weights to time (default: shipped, else untrained 'cpu' preset)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--batch", type=int, default=0, help="rows of a batch to time against separate processes")
    p.add_argument("--separate", type=int, default=10, help="separate processes timed (then extrapolated)")
    args = p.parse_args(argv)
    if args.batch:
        return batch_vs_processes(args)

    import bpy

    # isort: split
    import addon_utils  # (only importable once bpy is)

    from ca2t_core.geometry.sampling import face_areas
    from ca2t_core.model.predictor import DEFAULT_WEIGHTS, Predictor
    tmp = Path(tempfile.mkdtemp(prefix="ca2t_bench_"))
    checkpoint = args.checkpoint or (DEFAULT_WEIGHTS if DEFAULT_WEIGHTS.is_file() else
                                     untrained_checkpoint(tmp / "untrained_cpu.pt"))
    photo = tmp / "photo.png"
    from PIL import Image
    Image.fromarray((np.random.default_rng(0).uniform(0, 255, (256, 256, 3))).astype(np.uint8)).save(photo)
    predictor = Predictor(checkpoint)
    import torch
    print(f"weights: {checkpoint} (preset {predictor.config.preset}); torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads; Blender {bpy.app.version_string}")
    print(f"{'faces':>9} {'refine':>7} {'total ms':>9} {'best ms':>8} {'predict ms':>11} {'blender ms':>11} "
          f"{'part faces':>11}")
    for n, refine in [(n, r) for n in args.faces for r in (False, True)]:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        if str(ROOT) not in sys.path:
            sys.path.insert(0, str(ROOT))
        addon_utils.enable("blender_addon", default_set=True, handle_error=None)
        from blender_addon import apply, background
        background.set_predictor(bpy.context, predictor)
        v, f = test_mesh(n)
        me = bpy.data.meshes.new("bench")
        me.vertices.add(len(v))
        me.vertices.foreach_set("co", v.astype(np.float32).ravel())
        me.loops.add(f.size)
        me.loops.foreach_set("vertex_index", f.astype(np.int32).ravel())
        me.polygons.add(len(f))
        me.polygons.foreach_set("loop_start", np.arange(0, f.size, 3, dtype=np.int32))
        me.update(calc_edges=True)
        obj = bpy.data.objects.new("bench", me)
        bpy.context.scene.collection.objects.link(obj)
        bpy.context.view_layer.objects.active = obj
        obj.select_set(True)
        bpy.context.scene.ca2t.image_path = str(photo)
        bpy.context.scene.ca2t.refine = refine  # snap + render-and-compare after the network
        image = apply.load_image_array(str(photo))
        areas = face_areas(v, f)    # the add-on hands its triangle areas to the Predictor, so this does too
        bpy.ops.object.ca2t_transfer()  # warm-up on this mesh
        totals, predicts = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
            totals.append(time.perf_counter() - t0)
            # The network part alone, on the same arrays (the object sits at the origin).
            t0 = time.perf_counter()
            predictor.predict(image, v, f, seed=0, refine=refine, face_areas=areas)
            predicts.append(time.perf_counter() - t0)
        total, pred = statistics.median(totals) * 1e3, statistics.median(predicts) * 1e3
        # total: the median of the repeats; best: the fastest (what the work costs when nothing
        # else on the machine gets in the way).
        print(f"{len(f):>9} {'on' if refine else 'off':>7} {total:>9.0f} {min(totals) * 1e3:>8.0f} {pred:>11.0f} "
              f"{max(total - pred, 0):>11.0f} {len(obj.ca2t.part.data.polygons):>11}", flush=True)
        for size, goals in GOALS_MS.items():
            if abs(len(f) - size) < 0.2 * size:
                goal = goals[refine]
                print(f"  {size // 1000}k faces, refine {'on' if refine else 'off'}: total / goal ({goal:.0f} ms): "
                      f"{total / goal:.2f}", flush=True)
    return 0


def batch_vs_processes(args) -> int:
    """Rows/s of one ``--batch`` process against one ``ca2t transfer`` process per row."""
    import subprocess

    from PIL import Image

    from ca2t_core.formats.objfile import write_obj
    from ca2t_core.geometry.articulated import Mesh
    tmp = Path(tempfile.mkdtemp(prefix="ca2t_bench_batch_"))
    v, f = test_mesh(args.faces[0])
    # OBJ files are Y up: (x, y, z) of the canonical frame is written (x, z, -y).
    write_obj(tmp / "mesh.obj", Mesh(np.stack([v[:, 0], v[:, 2], -v[:, 1]], 1), f,
                                     np.zeros(len(f), np.int32), []))
    Image.fromarray((np.random.default_rng(0).uniform(0, 255, (256, 256, 3))).astype(np.uint8)).save(tmp / "photo.png")
    (tmp / "list.csv").write_text("mesh,image\n" + "mesh.obj,photo.png\n" * args.batch)
    base = [sys.executable, "-m", "ca2t_core", "transfer"]
    ck = ["--checkpoint", args.checkpoint] if args.checkpoint else []
    t0 = time.perf_counter()
    proc = subprocess.run(base + ["--batch", str(tmp / "list.csv"), "--out", str(tmp / "batch")] + ck,
                          cwd=ROOT, capture_output=True, text=True)
    batch_s = time.perf_counter() - t0
    ok = proc.stdout.count('"status": "ok"')
    print(f"batch: {ok}/{args.batch} rows ok in {batch_s:.1f} s: {args.batch / batch_s:.2f} rows/s "
          f"(one process, {len(f)} faces per mesh)", flush=True)
    t0 = time.perf_counter()
    for k in range(args.separate):
        out = tmp / f"sep{k}"
        proc = subprocess.run(base + ["--mesh", str(tmp / "mesh.obj"), "--image", str(tmp / "photo.png"),
                                      "--out", str(out / "r.glb"), "--json", str(out / "r.json"),
                                      "--urdf", str(out / "urdf"), "--mjcf", str(out / "mjcf")] + ck,
                              cwd=ROOT, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr[-2000:]
    sep_s = (time.perf_counter() - t0) / args.separate
    print(f"separate processes: {sep_s:.2f} s each ({args.separate} timed): {1 / sep_s:.2f} rows/s, "
          f"{args.batch} rows would take {sep_s * args.batch:.0f} s", flush=True)
    print(f"batch / separate: {sep_s * args.batch / batch_s:.1f}x faster", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
