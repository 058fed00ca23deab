"""Speed of the procedural generator: objects per second in memory, and with writing the
PartNet-Mobility folders (``ca2t generate``'s work), plus the mean triangle count.

    .venv/bin/python benchmarks/generate.py [--count 200] [--seed 0]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ca2t_core.data.procedural import generate  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    t0 = time.perf_counter()
    objects = list(generate(args.count, args.seed))
    t_mem = time.perf_counter() - t0
    tris = [sum(len(link.mesh.faces) for link in o.links) for o in objects]
    print(f"in memory: {args.count} objects in {t_mem:.2f} s, mean {sum(tris) / len(tris):.0f} "
          f"triangles (max {max(tris)})")
    print(f"objects/s: {args.count / t_mem:.1f}")

    from ca2t_core.formats.partnet import write_object

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        for obj in generate(args.count, args.seed):
            write_object(obj, os.path.join(tmp, obj.name))
        t_disk = time.perf_counter() - t0
        size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(tmp) for f in fs)
    print(f"generate + write: {args.count} objects in {t_disk:.2f} s, {size / args.count / 1e3:.0f} kB each")
    print(f"objects/s: {args.count / t_disk:.1f}")


if __name__ == "__main__":
    main()
