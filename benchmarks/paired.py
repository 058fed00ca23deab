"""Two configurations on the same images: is the difference in success real?

    .venv/bin/python benchmarks/paired.py A.jsonl B.jsonl [--json OUT.json]

Reads two ``ca2t evaluate --per-sample`` files (the same set and ``--max-samples``, so the same
images) and prints, per rank k of 1, 3 and 10: success@k of each, the images only A gets right
and only B gets right, and the two-sided exact sign test (McNemar's exact test) on those
discordant images: the chance of a split at least that uneven if A and B were equally good.
Only the discordant images carry information, which is why small sets decide so little:
a +4 point gain on 120 images is often 9 against 4.
"""
from __future__ import annotations

import argparse
import json
import math
import sys


def read(path: str) -> dict:
    """id -> rank of the first successful hypothesis (None: none of them) of one per-sample file."""
    out = {}
    with open(path) as f:
        for line in f:
            if line.strip():
                row = json.loads(line)
                out[row["id"]] = row.get("first_success")
    return out


def sign_test(wins: int, losses: int) -> float:
    """Two-sided exact binomial test of ``wins`` against ``losses`` at p = 1/2."""
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n
    return min(1.0, 2 * tail)


def compare(a: dict, b: dict, ranks=(1, 3, 10)) -> dict:
    shared = sorted(set(a) & set(b))
    if not shared:
        raise SystemExit("the two files share no sample ids: evaluate the same set with the same --max-samples")
    rows = {}
    for k in ranks:
        ok_a = [a[i] is not None and a[i] <= k for i in shared]
        ok_b = [b[i] is not None and b[i] <= k for i in shared]
        only_a = sum(x and not y for x, y in zip(ok_a, ok_b, strict=True))
        only_b = sum(y and not x for x, y in zip(ok_a, ok_b, strict=True))
        rows[f"@{k}"] = {"a": sum(ok_a) / len(shared), "b": sum(ok_b) / len(shared), "only_a": only_a,
                         "only_b": only_b, "p": sign_test(only_a, only_b)}
    return {"images": len(shared), "ranks": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    result = compare(read(args.a), read(args.b))
    result.update({"a_file": args.a, "b_file": args.b})
    print(f"{result['images']} images; A = {args.a}, B = {args.b}")
    print(f"{'rank':>5s} {'A':>7s} {'B':>7s} {'B - A':>7s} {'only A':>7s} {'only B':>7s} {'p':>7s}")
    for k, r in result["ranks"].items():
        print(f"{k:>5s} {100 * r['a']:6.1f}% {100 * r['b']:6.1f}% {100 * (r['b'] - r['a']):+6.1f} "
              f"{r['only_a']:7d} {r['only_b']:7d} {r['p']:7.3f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
