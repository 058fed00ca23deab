"""``ca2t generate --out DIR --count N --seed S``: write procedural articulated objects.

One folder per object, ``DIR/p<seed>_<index:05d>``, in the PartNet-Mobility layout
(:func:`ca2t_core.formats.partnet.write_object`). Existing object folders are never replaced silently:
the command stops before writing anything unless ``--skip-existing`` (keep them, write the rest:
resuming an interrupted run, as objects are deterministic) or ``--overwrite`` (replace them).
At the end it prints how many objects, parts and joints of each category and type it wrote.
"""
from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

from ...errors import InputError
from .generator import CATEGORIES, JOINT_SHARE, category_of, generate_object, object_name, object_rng

__all__ = ["add_arguments", "run", "similar_parts", "summary"]


def add_arguments(parser) -> None:
    parser.add_argument("--out", required=True, help="folder that receives one folder per object")
    parser.add_argument("--count", type=int, required=True, help="number of objects")
    parser.add_argument("--seed", type=int, required=True, help="seed; the same seed gives the same objects")
    parser.add_argument("--start", type=int, default=0, help="index of the first object (default 0)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--overwrite", action="store_true", help="replace object folders that exist")
    group.add_argument("--skip-existing", action="store_true",
                       help="keep object folders that exist and write only the missing ones")
    parser.add_argument("--joint-share", type=float, default=JOINT_SHARE, metavar="P",
                        help="share of the category objects' parts whose joint is redrawn from every "
                        f"joint the part's geometry allows (default {JOINT_SHARE}; assemblies always)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def similar_parts(obj, ratio: float = 2.0) -> bool:
    """Whether ``obj`` has two movable parts whose surface areas are within ``ratio`` of each
    other (so only the image tells which one moved)."""
    areas = sorted(obj.link(n).mesh.area() for n in obj.movable_links())
    return any(b <= ratio * a for a, b in zip(areas, areas[1:], strict=False))


def summary(objects: list) -> str:
    """A table of objects, moving parts and joint types per category, and totals."""
    cats = Counter(o.category for o in objects)
    parts = Counter()
    types = {c: Counter() for c in cats}
    for o in objects:
        parts[o.category] += len(o.movable_links())
        types[o.category].update(j.type for j in o.joints)
    lines = [f"{'category':<18}{'objects':>8}{'parts':>7}{'revolute':>10}{'prismatic':>11}{'continuous':>12}"]
    order = [c for c in CATEGORIES if c in cats] + sorted(c for c in cats if c not in CATEGORIES)
    for c in order:
        t = types[c]
        lines.append(f"{c:<18}{cats[c]:>8}{parts[c]:>7}{t['revolute']:>10}{t['prismatic']:>11}{t['continuous']:>12}")
    total = Counter()
    for t in types.values():
        total.update(t)
    lines.append(f"{'total':<18}{len(objects):>8}{sum(parts.values()):>7}{total['revolute']:>10}"
                 f"{total['prismatic']:>11}{total['continuous']:>12}")
    if objects:
        share = sum(similar_parts(o) for o in objects) / len(objects)
        lines.append(f"objects with two or more similar-sized moving parts: {share:.0%}")
    return "\n".join(lines)


def _progress(iterable, total: int, quiet: bool):
    if quiet:
        return iterable
    try:
        from tqdm import tqdm
    except ImportError:
        return iterable
    return tqdm(iterable, total=total, unit="obj", file=sys.stderr, desc="generate")


def run(args) -> int:
    from ...formats.partnet import write_object

    if args.count < 0 or args.start < 0:
        raise InputError("--count and --start must be >= 0")
    if not 0.0 <= args.joint_share <= 1.0:
        raise InputError(f"--joint-share must be within 0..1, not {args.joint_share}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder; choose another path")
    indices = range(args.start, args.start + args.count)
    names = [object_name(args.seed, i) for i in indices]
    existing = [n for n in names if (out / n).is_dir() and any((out / n).iterdir())]
    if existing and not (args.overwrite or args.skip_existing):
        shown = ", ".join(existing[:3]) + (" ..." if len(existing) > 3 else "")
        raise InputError(f"{len(existing)} object folder(s) already exist in {out} ({shown}); pass "
                         "--skip-existing to keep them and write the rest, or --overwrite to replace them")
    out.mkdir(parents=True, exist_ok=True)
    skip = set(existing) if args.skip_existing else set()
    written = []
    for i, name in _progress(list(zip(indices, names, strict=True)), len(names), args.quiet):
        if name in skip:
            continue
        obj = generate_object(category_of(i), object_rng(args.seed, i), name, args.joint_share)
        write_object(obj, out / name, overwrite=args.overwrite)
        written.append(obj)
    print(f"wrote {len(written)} objects to {out}" + (f" (kept {len(skip)} existing)" if skip else ""))
    print(summary(written))
    return 0
