"""Where refinement's time goes: the Predictor's snap + render-and-compare + critic, without Blender.

    .venv/bin/python benchmarks/refine.py [--faces 100000] [--photos 3] [--repeat 3] [--threads 2]

The mesh is ``benchmarks/transfer.py``'s (a body and two loose fronts), the photos random noise
plus the bundled example's photo on its own mesh; each refinement runs once to warm up, then
``--repeat`` times. Prints the median ms per refinement and, per step, the median ms spent in it:
the joint candidates, the screening (every hypothesis' magnitude sweep), the finalists' searches,
the critic's drawings and the critic's network (the steps are timed by wrapping the functions
``refinement.refine`` calls, so the figures add up to a little less than the total).
Refinement costs the same at any mesh size (it works on 4,096 surface samples), so this is the
part of ``benchmarks/transfer.py``'s refined figures that no mesh work can take away.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

# refinement.refine's names for the steps, as the module calls them: the step of each call of a
# refinement in turn (the last repeats). The first magnitude sweeps are the screening, the second
# the finalists'; score_views is called once, for the finalists at the network's magnitude.
STEPS = {"joint_candidates": ("candidates",), "initial_margins": ("screening",),
         "magnitude_sweeps": ("screening", "finalists' searches"), "score_views": ("finalists' searches",),
         "refine_views": ("finalists' searches",), "draw_hypotheses": ("critic drawings",)}
NAMES = ("candidates", "screening", "finalists' searches", "critic drawings", "critic network")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--faces", type=int, default=100_000)
    p.add_argument("--photos", type=int, default=3, help="random photos of the benchmark mesh")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--threads", type=int, default=2, help="torch threads (the critic's network)")
    args = p.parse_args(argv)

    import torch
    torch.set_num_threads(args.threads)
    from transfer import test_mesh

    from ca2t_core.formats.image_io import load_photo
    from ca2t_core.formats.objfile import read_obj
    from ca2t_core.model import critic as critic_module
    from ca2t_core.model.predictor import Predictor
    from ca2t_core.refinement import hypothesis_view
    from ca2t_core.refinement import refine as refine_module

    spent, calls = defaultdict(float), defaultdict(int)

    def timed(owner, name, steps):
        inner = getattr(owner, name)

        def wrapper(*a, **k):
            step = steps[min(calls[name], len(steps) - 1)]
            calls[name] += 1
            t0 = time.perf_counter()
            try:
                return inner(*a, **k)
            finally:
                spent[step] += time.perf_counter() - t0
        setattr(owner, name, wrapper)
    for name, steps in STEPS.items():
        timed(hypothesis_view if name == "draw_hypotheses" else refine_module, name, steps)
    timed(critic_module.Critic, "score", ("critic network",))

    predictor = Predictor()
    v, f = test_mesh(args.faces)
    rng = np.random.default_rng(0)
    cases = [(rng.uniform(0, 255, (256, 256, 3)).astype(np.uint8), v, f) for _ in range(args.photos)]
    example = read_obj(ROOT / "examples" / "cabinet.obj")
    cases.append((load_photo(ROOT / "examples" / "photo.png"), example.vertices, example.faces))
    print(f"torch {torch.__version__}, {args.threads} threads; {len(cases)} photos "
          f"({args.photos} of a {len(f):,}-face mesh, the example's), {args.repeat} repeats")
    totals, per_step = [], defaultdict(list)
    for image, verts, faces in cases:
        predictor.predict(image, verts, faces, refine=True)          # warm-up
        for _ in range(args.repeat):
            spent.clear()
            calls.clear()
            t0 = time.perf_counter()
            predictor.predict(image, verts, faces, refine=True)
            full = time.perf_counter() - t0
            t0 = time.perf_counter()
            predictor.predict(image, verts, faces, refine=False)
            totals.append(full - (time.perf_counter() - t0))
            for step in NAMES:
                per_step[step].append(spent[step])
    print(f"refinement: {statistics.median(totals) * 1e3:.0f} ms per photo (median; refined less raw prediction)")
    for step in NAMES:
        print(f"  {step:<20} {statistics.median(per_step[step]) * 1e3:6.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
