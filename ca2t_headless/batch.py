"""``ca2t transfer --batch LIST.csv --out DIR``: many transfers in one process, the model loaded once.

    ca2t transfer --batch LIST.csv --out DIR [--shard I/N] [--checkpoint CKPT] [...]

``LIST.csv``: a header row, then one row per object: ``mesh,image[,image...]`` (one joint per
image, as ``--image`` given several times); relative paths are read from the CSV's folder, blank
lines and blank trailing cells are ignored. Row ``k`` (counted from 1 after the header) writes
``DIR/<k:05d>_<mesh name>/`` holding ``result.glb``, ``prediction.json``, ``urdf/`` and ``mjcf/``.

The report: one JSON line per row, printed and appended to ``DIR/report.jsonl``
(``report-<I>of<N>.jsonl`` for a shard): ``row``, ``mesh``, ``images``, ``status`` (``ok`` or
``error``), ``error`` (the message, which says what to fix), ``folder``, ``joints``, ``seconds``.
A bad row is reported and the batch goes on; a row is appended only once its files are in place,
so running the same command again (after a crash, a kill or a fix) skips every row already
reported ``ok`` for the same inputs and retries the others. ``--shard I/N`` takes rows
``I, I+N, ...`` (numbered from 0, as ``ca2t render``), so N machines share a list.

Runs that share a folder (two commands started on the same list, or shards over one folder)
each claim a row before working it: a lock on ``DIR/.claims/<row>.lock`` (``fcntl.flock``, which
the system releases when a process ends, so a killed run leaves no stale claim), and the report
is read again once the claim is held. A row another run is working is left to it; every row is
done once and has one report line. The summary counts those rows as "taken by another run".
"""
from __future__ import annotations

import csv
import json
import re
import sys
import time
from collections import Counter
from pathlib import Path

from ca2t_core.errors import CA2TError, InputError

REPORT = "report.jsonl"


def read_rows(path) -> list:
    """``[(row number, mesh, [images])]`` of a batch list (paths resolved against its folder).

    A row without a mesh and an image stays in the list with ``mesh`` None: it becomes an error
    line in the report, not a stop."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--batch {path}: no such file; give a CSV with a header row, then "
                         "mesh,image[,image...] rows")
    base = path.resolve().parent
    with open(path, newline="", encoding="utf-8-sig") as f:
        table = list(csv.reader(f))
    if not table:
        raise InputError(f"--batch {path}: the file is empty; it needs a header row, then "
                         "mesh,image[,image...] rows")
    rows = []
    for k, cells in enumerate(table[1:], start=1):
        cells = [c.strip() for c in cells]
        while cells and not cells[-1]:
            cells.pop()
        if not cells:
            continue
        resolved = [str((base / c).resolve()) if c else "" for c in cells]
        if len(resolved) < 2 or not all(resolved):
            rows.append((k, None, resolved))
        else:
            rows.append((k, resolved[0], resolved[1:]))
    return rows


def report_path(out: Path, shard) -> Path:
    return out / (REPORT if shard == (0, 1) else f"report-{shard[0]}of{shard[1]}.jsonl")


def report_lines(out: Path) -> list:
    """``[((row, mesh, images), status)]`` of every line of every report of ``out`` (every shard's)."""
    lines = []
    for path in sorted(out.glob("report*.jsonl")):
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                entry = json.loads(line)
                lines.append(((entry["row"], entry["mesh"], tuple(entry["images"])), entry.get("status")))
            except (ValueError, KeyError, TypeError):
                continue  # a line cut short by a kill
    return lines


def finished_rows(out: Path) -> set:
    """``{(row, mesh, images)}`` reported ``ok`` in any report of ``out`` (every shard's)."""
    return {key for key, status in report_lines(out) if status == "ok"}


def row_folder(out: Path, row: int, mesh) -> Path:
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(mesh).stem if mesh else "row")[:60]
    return out / f"{row:05d}_{stem}"


class RowClaim:
    """An exclusive claim on one row of a batch folder (``with RowClaim(out, row) as mine``):
    ``mine`` is False while another process (or another open of the same file) holds it."""

    def __init__(self, out: Path, row: int):
        self.path = out / ".claims" / f"{row:05d}.lock"
        self.file = None

    def __enter__(self) -> bool:
        try:
            import fcntl
        except ImportError:      # no flock (Windows): runs must not share a folder there
            return True
        self.path.parent.mkdir(exist_ok=True)
        self.file = open(self.path, "a+b")
        try:
            fcntl.flock(self.file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.file.close()
            self.file = None
            return False
        return True

    def __exit__(self, *exc) -> None:
        if self.file is not None:
            self.file.close()    # closing releases the lock
            self.file = None


def run_batch(args, transfer, load_predictor) -> int:
    """The batch of ``args`` (the ``ca2t transfer`` options); ``transfer`` is the one-object path
    (``ca2t_headless.transfer.transfer``), ``load_predictor()`` loads the model once."""
    from tqdm import tqdm

    from ca2t_core.data.render_plan import parse_shard
    shard = parse_shard(args.shard) if args.shard else (0, 1)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: with --batch this is the folder the results go to, and it "
                         "is a file; give a folder")
    written = out.resolve() / ".claims"
    listed = Path(args.batch).resolve()
    if listed.parent == out.resolve() and listed.name.startswith("report") and listed.suffix == ".jsonl" \
            or written in listed.parents:
        raise InputError(f"--batch {args.batch} is a file the batch writes in --out {out}; keep the "
                         "list elsewhere")
    rows = read_rows(args.batch)[shard[0]::shard[1]]
    out.mkdir(parents=True, exist_ok=True)
    seen = Counter(key for key, _ in report_lines(out))   # lines there before this run
    cache = {"size": None, "counts": seen}

    def lines_now() -> Counter:
        """The report lines per row now (read again only when a report grew)."""
        size = sum(p.stat().st_size for p in out.glob("report*.jsonl"))
        if size != cache["size"]:
            cache.update(size=size, counts=Counter(key for key, _ in report_lines(out)))
        return cache["counts"]
    done = finished_rows(out)
    todo = [r for r in rows if (r[0], r[1], tuple(r[2])) not in done]
    predictor = load_predictor() if any(mesh for _, mesh, _ in todo) else None
    counts = {"ok": 0, "error": 0, "done meanwhile": 0, "taken": 0}
    with open(report_path(out, shard), "a", encoding="utf-8") as report:
        bar = tqdm(todo, desc="transfer", unit="row", file=sys.stderr, dynamic_ncols=True,
                   disable=None)
        for row, mesh, images in bar:
            with RowClaim(out, row) as mine:
                if not mine:
                    counts["taken"] += 1       # another run is working it: its line, not ours
                    continue
                key = (row, mesh, tuple(images))
                if lines_now()[key] > seen[key]:   # another run did it while this one started

                    counts["done meanwhile"] += 1
                    continue
                _do_row(args, transfer, predictor, out, row, mesh, images, counts, report, bar)
    skipped = len(rows) - len(todo) + counts["done meanwhile"]
    print(f"batch: {counts['ok']} ok, {counts['error']} failed, {skipped} already done"
          + (f", {counts['taken']} taken by another run" if counts["taken"] else "")
          + f" ({len(rows)} rows in this shard); report in {report_path(out, shard)}", file=sys.stderr)
    return 1 if counts["error"] else 0


def _do_row(args, transfer, predictor, out, row, mesh, images, counts, report, bar) -> None:
    """Transfer one claimed row and append its report line."""
    t0 = time.perf_counter()
    folder = row_folder(out, row, mesh)
    entry = {"row": row, "mesh": mesh, "images": images, "folder": str(folder)}
    try:
        if mesh is None:
            raise InputError(f"row {row} of {args.batch}: needs a mesh and at least one "
                             f"image (mesh,image[,image...]), got {len(images)} cell(s)")
        summary = transfer(mesh, images, folder / "result.glb",
                           json_path=folder / "prediction.json", urdf=folder / "urdf",
                           mjcf=folder / "mjcf", urdf_frame=args.urdf_frame,
                           predictor=predictor, **_settings(args))
        entry.update(status="ok", joints=len(summary["prediction"].get("joints", [1])))
    except CA2TError as exc:
        entry.update(status="error", error=str(exc))
    except Exception as exc:  # noqa: BLE001 - a bug on one row must not stop the rest
        entry.update(status="error", error=f"{type(exc).__name__}: {exc}")
    entry["seconds"] = round(time.perf_counter() - t0, 3)
    counts[entry["status"]] += 1
    line = json.dumps(entry)
    report.write(line + "\n")
    report.flush()
    bar.write(line, file=sys.stdout)
    bar.set_postfix(ok=counts["ok"], errors=counts["error"])


def _settings(args) -> dict:
    return {"checkpoint": args.checkpoint, "device": args.device,
            "points_per_part": args.points_per_part, "threshold": args.threshold,
            "frames": tuple(args.frames), "loop": args.loop, "amount": args.amount,
            "seed": args.seed, "up": getattr(args, "up", "auto"),
            "refine": not getattr(args, "no_refine", False)}
