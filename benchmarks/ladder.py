"""The success ladder: how often one click gives the right joint, and what each input costs.

    .venv/bin/python benchmarks/ladder.py --data DIR --out RESULTS_DIR [--split all|o_split]
                                          [--max-samples 200] [--jobs 2] [--rungs a,b,...]
                                          [--checkpoint CKPT] [--critic PATH]

Runs ``ca2t evaluate`` once per rung on the same samples (one thread each, ``--jobs`` at once),
keeps each rung's JSON and its per-sample lines (``<rung>.jsonl``, ``--per-sample``) in
RESULTS_DIR, and prints a Markdown table: success@1 / @3 / @10, candidate recall, Type, Axis,
Part, the moving-part mask IoU of the model's mask heads (with the label masks; "-" without
them) and the samples/s of each rung. The rungs:

    network            the network alone (--no-refine)
    render_compare     refinement ranked by the mask score, as before the critic (--critic none)
    critic             refinement ranked by the joint critic (the default)
    critic+camera      ... given the true camera (--oracle camera)
    critic+masks       ... given the renderer's label masks (--oracle masks)
    critic+part        ... given the true moving parts (--oracle part)
    critic+box         ... the photo greyed outside the true object box (--oracle box)
    critic+object      ... the photo greyed outside the true object mask (--oracle object)
    critic+camera+masks
    rc+camera+masks    the mask score with the true camera and masks: the rung that needs no
                       training (are the candidates and the search right when their inputs are?)
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNGS = {
    "network": ["--no-refine"],
    "render_compare": ["--critic", "none"],
    "critic": [],
    "critic+camera": ["--oracle", "camera"],
    "critic+masks": ["--oracle", "masks"],
    "critic+part": ["--oracle", "part"],
    "critic+box": ["--oracle", "box"],
    "critic+object": ["--oracle", "object"],
    "critic+camera+masks": ["--oracle", "camera", "--oracle", "masks"],
    "rc+camera+masks": ["--critic", "none", "--oracle", "camera", "--oracle", "masks"],
}


def run_rung(name: str, args) -> dict:
    out = Path(args.out) / f"{name}.json"
    if not out.is_file() or args.again:
        extra = list(RUNGS[name])
        if args.critic and "--critic" not in extra and name != "network":
            extra += ["--critic", args.critic]
        if args.checkpoint:
            extra += ["--checkpoint", args.checkpoint]
        cmd = [sys.executable, "-m", "ca2t_core", "evaluate", "--data", args.data, "--split", args.split,
               "--max-samples", str(args.max_samples), "--threads", "1", "--no-progress",
               "--json", str(out), "--per-sample", str(out.with_suffix(".jsonl")), *extra]
        print("+", " ".join(cmd), flush=True)
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                              env=dict(os.environ, PYTHONPATH=str(ROOT)))
        if proc.returncode != 0:
            raise SystemExit(f"{name} failed:\n{proc.stderr[-3000:]}")
    return json.loads(out.read_text())


def table(results: dict) -> str:
    head = "| rung | success@1 | @3 | @10 | candidate recall | Type | Axis | Part | part-mask IoU | n | samples/s |"
    lines = [head, "|" + "---|" * 11]
    for name, t in results.items():
        r = t["ca2t"]
        iou = r.get("part_mask_iou")
        lines.append(f"| {name} | {100 * r['success']:.1f}% | {100 * r['success_top3']:.1f}% | "
                     f"{100 * r['success_top10']:.1f}% | {100 * r['candidate_recall']:.1f}% | "
                     f"{100 * r['type_acc']:.1f}% | {r['axis_err_deg']:.1f} | {100 * r['part_acc']:.1f}% | "
                     f"{'-' if iou is None else f'{iou:.3f}'} | {r['n']} | {t['settings']['samples_per_s']} |")
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True, help="folder for the rungs' JSON files")
    p.add_argument("--split", default="all", choices=("all", "o_split", "i_split"))
    p.add_argument("--max-samples", type=int, default=200)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--rungs", default=",".join(RUNGS), help="comma-separated, from: " + ", ".join(RUNGS))
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--critic", default=None)
    p.add_argument("--again", action="store_true", help="re-run rungs whose JSON exists")
    args = p.parse_args()
    Path(args.out).mkdir(parents=True, exist_ok=True)
    names = [n for n in args.rungs.split(",") if n]
    unknown = [n for n in names if n not in RUNGS]
    if unknown:
        raise SystemExit(f"unknown rungs {unknown}; choose from {list(RUNGS)}")
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = dict(zip(names, pool.map(lambda n: run_rung(n, args), names), strict=True))
    text = table(results)
    print(text)
    (Path(args.out) / "ladder.md").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
