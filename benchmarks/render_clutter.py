"""Rendering rate in a room (``ca2t render --clutter``) against plain backgrounds, same objects.

    .venv/bin/python benchmarks/render_clutter.py [--objects 10] [--per-object 10] [--resolution 128]
        [--repeat 2] [--blender PATH | --use-bpy-module] [--extra --engine cycles --samples 16 --photo]

Generates the objects (as ``ca2t generate`` does), then times ``ca2t render`` end to end (Blender
start-up, every image, its JSON and label mask, the point files, ``splits.json``), once without
and once with ``--clutter``, ``--repeat`` times with the order alternating (this machine's rate
drifts between runs). Prints each run's rate and, per pair, clutter / plain.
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


def rate(args, objects: Path, out: Path, clutter: bool):
    """images/s of one ``ca2t render`` run, None on a failure (its output printed)."""
    cmd = [sys.executable, "-m", "ca2t_core", "render", "--objects", str(objects), "--out", str(out),
           "--per-object", str(args.per_object), "--seed", str(args.seed), "--resolution", str(args.resolution),
           "--quiet", "--objects-per-process", str(args.objects)]
    if clutter:
        cmd += ["--clutter"]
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
    print(f"{'clutter' if clutter else 'plain'}: {images} images in {seconds:.1f} s, images/s: {images / seconds:.2f}")
    return images / seconds


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--objects", type=int, default=10)
    p.add_argument("--per-object", type=int, default=10)
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeat", type=int, default=2, help="pairs of runs (order alternating)")
    p.add_argument("--blender", help="a Blender binary (default: as `ca2t render` finds one)")
    p.add_argument("--use-bpy-module", action="store_true")
    p.add_argument("--extra", nargs=argparse.REMAINDER, default=[], help="more `ca2t render` options")
    args = p.parse_args(argv)
    ratios = []
    with tempfile.TemporaryDirectory(prefix="ca2t_bench_") as tmp:
        objects = Path(tmp) / "objects"
        for obj in generate(args.objects, args.seed):
            write_object(obj, objects / obj.name)
        print(f"{args.objects} procedural objects x {args.per_object} images at {args.resolution} px, "
              f"options: {' '.join(args.extra) or '(Workbench)'}")
        for k in range(max(1, args.repeat)):
            rates = {}
            for clutter in ((True, False) if k % 2 else (False, True)):
                r = rate(args, objects, Path(tmp) / f"run{k}_{int(clutter)}", clutter)
                if r is None:
                    return 1
                rates[clutter] = r
            ratios.append(rates[True] / rates[False])
            print(f"clutter / plain: {ratios[-1]:.2f}")
    if len(ratios) > 1:
        print(f"clutter / plain over {len(ratios)} pairs: {', '.join(f'{r:.2f}' for r in ratios)}; "
              f"median {statistics.median(ratios):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
