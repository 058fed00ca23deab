"""Rendering throughput: procedural objects, 224 x 224, Workbench, ground truth included.

    .venv/bin/python benchmarks/render.py [--objects 10] [--per-object 20] [--jobs 1 2]
        [--blender PATH | --use-bpy-module]

Generates the objects (the procedural generator, as ``ca2t generate`` does), then times
``ca2t render`` end to end for each ``--jobs`` value into a fresh folder: Blender start-up, scene
building, every image, its JSON, the per-object point files and ``splits.json``. Each set is
rendered twice, without and with the label masks (``--no-masks-ratio``: with masks only), and the
ratio of the two rates printed. Prints one ``images/s: X`` line per run. ``--repeat N`` renders
each pair N times, the order alternating (without first, then with first), and prints the median
of the N ratios too: this machine's rate drifts from one run to the next by more than the masks
cost, and alternating cancels a steady drift.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ca2t_core.data.procedural.generator import generate  # noqa: E402
from ca2t_core.formats.partnet import write_object  # noqa: E402

# Label masks may cost at most a quarter of the rate without them (same objects, same run).
MASKS_RATIO_GOAL = 0.75


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--objects", type=int, default=10)
    p.add_argument("--per-object", type=int, default=20)
    p.add_argument("--resolution", type=int, default=224)
    p.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--blender", help="a Blender binary (default: as `ca2t render` finds one)")
    p.add_argument("--use-bpy-module", action="store_true")
    p.add_argument("--masks-ratio", action=argparse.BooleanOptionalAction, default=True,
                   help="render every set twice, with and without label masks, and print the ratio")
    p.add_argument("--repeat", type=int, default=1, help="pairs of runs per --jobs value (order alternating)")
    p.add_argument("--extra", nargs=argparse.REMAINDER, default=[], help="more `ca2t render` options")
    args = p.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="ca2t_bench_") as tmp:
        objects = Path(tmp) / "objects"
        for obj in generate(args.objects, args.seed):
            write_object(obj, objects / obj.name)
        n_faces = 0
        for obj in objects.glob("*/textured_objs/*.obj"):
            n_faces += sum(1 for line in obj.open() if line.startswith("f "))
        print(f"{args.objects} procedural objects, {n_faces / args.objects:.0f} triangles each on average; "
              f"{args.per_object} images each at {args.resolution} px")
        for jobs in args.jobs:
            ratios = []
            for round_ in range(max(1, args.repeat)):
                rates = render_round(args, objects, Path(tmp) / f"round{round_}", jobs, with_first=round_ % 2 == 1)
                if rates is None:
                    return 1
                print(f"images/s / goal (30): {rates[True] / 30.0:.2f}")
                if args.masks_ratio:
                    ratios.append(rates[True] / rates[False])
                    print(f"with masks / without: {ratios[-1]:.2f} (goal >= {MASKS_RATIO_GOAL}: "
                          f"{ratios[-1] / MASKS_RATIO_GOAL:.2f} of it)")
            if len(ratios) > 1:
                median = statistics.median(ratios)
                print(f"jobs {jobs}: with masks / without over {len(ratios)} pairs: "
                      f"{', '.join(f'{r:.2f}' for r in ratios)}; median {median:.2f} "
                      f"(goal >= {MASKS_RATIO_GOAL}: {median / MASKS_RATIO_GOAL:.2f} of it)")
    return 0


def render_round(args, objects: Path, tmp: Path, jobs: int, with_first: bool = False):
    """Render the set without and with masks (with masks first when ``with_first``; with masks
    only under ``--no-masks-ratio``); print each run's rate; returns {masks: images/s}, None on
    a failure."""
    rates = {}
    order = (True, False) if with_first else (False, True)
    for masks in (order if args.masks_ratio else (True,)):
        out = tmp / f"data_{jobs}_{'masks' if masks else 'nomasks'}"
        cmd = [sys.executable, "-m", "ca2t_core", "render", "--objects", str(objects), "--out", str(out),
               "--per-object", str(args.per_object), "--seed", str(args.seed),
               "--resolution", str(args.resolution), "--jobs", str(jobs), "--quiet",
               "--objects-per-process", str(max(1, -(-args.objects // jobs)))]
        if not masks:
            cmd += ["--no-masks"]
        if args.blender:
            cmd += ["--blender", args.blender]
        if args.use_bpy_module:
            cmd += ["--use-bpy-module"]
        start = time.time()
        proc = subprocess.run(cmd + args.extra, cwd=ROOT, capture_output=True, text=True)
        seconds = time.time() - start
        if proc.returncode != 0:
            print(proc.stdout + proc.stderr, file=sys.stderr)
            return None
        images = len(list((out / "samples").glob("*.json")))
        rates[masks] = images / seconds
        print(f"jobs {jobs}, {'with' if masks else 'without'} masks: {images} images in {seconds:.1f} s")
        print(f"images/s: {images / seconds:.1f}")
    return rates


if __name__ == "__main__":
    sys.exit(main())
