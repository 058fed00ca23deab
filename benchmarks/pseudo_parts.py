"""Time of ``pseudo_parts`` (the mesh's candidate parts: connected components, tiny pieces
merged) on a million faces: 83,334 separate split-vertex boxes, 3M vertices.

    .venv/bin/python benchmarks/pseudo_parts.py [--faces 1000000] [--repeats 3]

Prints the median time and the ratio to the 5 s goal (the bound a test once held).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
GOAL_S = 5.0


def main() -> int:
    import numpy as np

    from ca2t_core.geometry.pseudo_parts import pseudo_parts
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--faces", type=int, default=1_000_000)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    n = args.faces // 12 + 1
    lo, hi = np.zeros(3), np.full(3, 0.1)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * (hi - lo) + lo
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    v0 = np.concatenate([corners[q] for q in quads])                      # split vertices: 24
    f0 = np.concatenate([[[4 * k, 4 * k + 1, 4 * k + 2], [4 * k, 4 * k + 2, 4 * k + 3]] for k in range(6)])
    offsets = np.random.default_rng(0).uniform(0, 100, (n, 3))
    v = (v0[None] + offsets[:, None]).reshape(-1, 3)
    f = (f0[None] + len(v0) * np.arange(n)[:, None, None]).reshape(-1, 3)
    times = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        parts = pseudo_parts(v, f, min_area_share=0.0)
        times.append(time.perf_counter() - t)
    med = float(np.median(times))
    print(f"pseudo_parts: {len(f):,} faces, {len(v):,} vertices, {parts.max() + 1:,} parts: "
          f"median {med:.2f} s of {args.repeats} (goal {GOAL_S:.0f} s: {med / GOAL_S:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
