"""``ca2t calibrate``: the confidence calibrator (``refinement.confidence``) fitted on the lines of
``ca2t evaluate --per-sample``.

    ca2t evaluate --data TRAIN --split o_split --per-sample VAL.jsonl --json VAL.json
    ca2t calibrate --per-sample VAL.jsonl --out ca2t_core/weights/confidence.json
                   [--per-sample MORE.jsonl] [--fit-set TEXT] [--l2 L]

Each line's ``confidence_features`` are the inputs and ``first_success == 1`` (the first answer
a success) the outcome; lines without features (the network alone, no critic) are left out and
counted. The penalty, unless ``--l2`` gives it, is the one of ``L2_GRID`` with the least
cross-validated log loss on the lines (``refinement.confidence.choose_l2``). Fit on images whose
objects the network never trained on (the O-split's val images), then check the file on another
set with ``ca2t evaluate --confidence FILE``. The file records the feature names, the
coefficients, the penalty, the set (``--fit-set``, default the files' names) and its size.
numpy only: no torch.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from ..refinement.confidence import FOLDS, L2_GRID, calibration_report, fit_calibrator, format_report

__all__ = ["add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--per-sample", action="append", required=True, metavar="FILE.jsonl",
                   help="`ca2t evaluate --per-sample` lines to fit on (repeatable): refinement on, with the "
                   "critic, on images the network never trained on (the O-split's val images)")
    p.add_argument("--out", required=True,
                   help="write the calibration here (the shipped one: ca2t_core/weights/confidence.json)")
    p.add_argument("--fit-set", default=None, metavar="TEXT",
                   help="what the lines are, recorded in the file (default: the files' names)")
    p.add_argument("--l2", type=float, default=None,
                   help="penalty on the standardized coefficients (default: the one of "
                   f"{', '.join(map(str, L2_GRID))} with the least {FOLDS}-fold cross-validated log loss)")


def _records(names) -> list:
    from ..errors import InputError
    records = []
    for name in names:
        try:
            lines = Path(name).read_text().splitlines()
        except OSError as exc:
            raise InputError(f"--per-sample {name}: {exc.strerror or exc}") from None
        try:
            records.extend(json.loads(line) for line in lines if line.strip())
        except ValueError as exc:
            raise InputError(f"--per-sample {name}: not JSON lines ({exc})") from None
    return records


def run(args) -> int:
    from ..errors import InputError
    from ..formats.outputs import OutputPlan
    if args.l2 is not None and not (math.isfinite(args.l2) and args.l2 >= 0):
        raise InputError(f"--l2 {args.l2}: must be 0 or more")
    plan = OutputPlan({f"--per-sample {name}": name for name in args.per_sample})
    with plan:
        out = plan.file("--out", args.out)
        records = _records(args.per_sample)
        files = [Path(name).name for name in args.per_sample]
        cal = fit_calibrator(records, l2=args.l2, fit={"set": args.fit_set or ", ".join(files), "files": files})
        out.write_text(json.dumps(cal.to_dict(), indent=1) + "\n")
        plan.commit()
    used = [r for r in records if cal.probability(r.get("confidence_features")) is not None]
    print(f"fitted on {cal.fit['n']} answers ({cal.fit['successes']} right at the first answer; "
          f"{cal.fit['left_out']} lines without features left out): {cal.fit['set']}")
    w, b = cal.raw_coefficients()
    print(f"  {'feature':18s} {'per sd':>8s} {'per unit':>10s}")
    for name, c, r in zip(cal.features, cal.coefficients, w, strict=True):
        print(f"  {name:18s} {c:+8.3f} {r:+10.4f}")
    print(f"  {'intercept':18s} {cal.intercept:+8.3f} {b:+10.4f}")
    chosen = cal.fit.get("l2_chosen_by")
    print(f"  L2 penalty {cal.l2:g}" + (f" (least {chosen['folds']}-fold cross-validated log loss: "
                                        + ", ".join(f"{k} {v:.3f}" for k, v in chosen["cv_log_loss"].items()) + ")"
                                        if chosen else " (given)"))
    report = calibration_report([cal.probability(r["confidence_features"]) for r in used],
                                [float(r.get("first_success") == 1) for r in used])
    print("on the fit set itself: " + format_report(report))
    print(f"calibration: {args.out}")
    return 0
