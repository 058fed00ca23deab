"""``ca2t render``: renders a training/evaluation set with Blender, headlessly.

Runs ``render_scripts/render_dataset.py`` in Blender, found in this order: ``--blender PATH``,
a ``blender`` on PATH, else the ``bpy`` module of this Python (``--use-bpy-module`` forces it).
The objects of this shard (``--shard I/N``) are cut into chunks of ``--objects-per-process``; each
chunk runs in a fresh Blender process (Blender's memory grows over a long run), up to ``--jobs``
at once. Progress comes back as ``@ca2t`` lines on the processes' stdout and drives a progress
bar with images per second. Finished samples are skipped (resume), objects that fail to load are
reported at the end, and ``splits.json`` is written from all finished samples once every chunk is
done (``--splits-only`` rewrites it, e.g. after the last shard of an array job).
"""
from __future__ import annotations

import argparse
import collections
import importlib.util
import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

from ..errors import CA2TError, InputError
from . import render_plan as rp

__all__ = ["PROTOCOL", "ROOT", "SCRIPT", "add_arguments", "blender_command", "blender_environment",
           "check_dataset", "render", "resolve_paths", "run", "script_arguments"]

ROOT = Path(__file__).resolve().parents[2]  # the checkout: ca2t_core/data/ -> root
SCRIPT = ROOT / "render_scripts" / "render_dataset.py"
PROTOCOL = "@ca2t"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    rp.add_render_arguments(parser, required=False)
    g = parser.add_argument_group("Blender and processes")
    g.add_argument("--blender", metavar="PATH", help="Blender executable (default: `blender` on PATH, "
                   "else the bpy module)")
    g.add_argument("--use-bpy-module", action="store_true", help="run in this Python's bpy module "
                   "even when a blender binary is on PATH")
    g.add_argument("--objects-per-process", type=int, default=50, metavar="M",
                   help="start a fresh Blender process every M objects (bounded memory)")
    g.add_argument("--jobs", type=int, default=1, help="Blender processes at once")
    g.add_argument("--splits-only", action="store_true", help="only (re)write splits.json from the "
                   "finished samples in --out")
    g.add_argument("--no-splits", action="store_true", help="do not write splits.json")
    g.add_argument("--quiet", action="store_true", help="no progress bar")


def blender_environment(executable: str) -> dict:
    """The environment for a Blender process: its own folder first on PATH.

    A Blender built against the system Python (Debian's) lets that Python find its home from the
    first ``python3`` on PATH; under pyenv or a virtual environment that is another Python whose
    standard library and site-packages (no numpy) do not belong to Blender's.
    """
    env = dict(os.environ)
    here = os.path.dirname(os.path.abspath(executable))
    env["PATH"] = here + os.pathsep + env.get("PATH", "")
    env.pop("PYTHONHOME", None)
    return env


def blender_command(blender: str | None = None, use_bpy_module: bool = False) -> list:
    """The command prefix that runs the render script; arguments for it follow."""
    if not use_bpy_module:
        exe = blender or shutil.which("blender")
        if blender and not (os.path.isfile(blender) and os.access(blender, os.X_OK)) and not shutil.which(blender):
            raise InputError(f"--blender {blender}: not an executable; give the path of a Blender binary")
        if exe:
            return [exe, "-b", "--factory-startup", "-noaudio", "--python-exit-code", "1",
                    "-P", str(SCRIPT), "--"]
    if importlib.util.find_spec("bpy") is None:
        raise InputError("no Blender found: install Blender (e.g. `apt-get install blender`), pass "
                         "--blender PATH, or install the bpy module (`pip install bpy==5.0.1`)")
    return [sys.executable, str(SCRIPT), "--"]


def script_arguments(args, extra=()) -> list:
    """The render script's options from ``ca2t render``'s parsed ``args``."""
    out = ["--objects", str(args.objects), "--out", str(args.out), "--per-object", str(args.per_object),
           "--seed", str(args.seed), "--resolution", str(args.resolution), "--shard", str(args.shard),
           "--engine", args.engine, "--samples", str(args.samples), "--aa", args.aa,
           "--magnitude-range", repr(float(args.magnitude_range[0])), repr(float(args.magnitude_range[1]))]
    out.append("--masks" if args.masks else "--no-masks")
    out += ["--joint-swap", repr(float(args.joint_swap))]
    if args.all_joints:
        out.append("--all-joints")
    if args.photo:
        out.append("--photo")
    if args.clutter:
        out += ["--clutter", repr(float(args.clutter))]
    return out + list(extra)


def _pending_chunks(args, names: list) -> tuple:
    """``([(a, b) object ranges with work left], finished sample count)`` over this shard's ``names``."""
    samples = Path(args.out) / "samples"
    listing = set(os.listdir(samples)) if samples.is_dir() else set()
    m = max(1, int(args.objects_per_process))
    chunks, finished = [], 0
    for a in range(0, len(names), m):
        work = False
        for name in names[a:a + m]:
            wanted = [rp.sample_id(name, k) for k in range(args.per_object)]
            done = sum(1 for sid in wanted if f"{sid}.json" in listing and f"{sid}.png" in listing
                       and (not args.masks or f"{sid}_mask.png" in listing))
            finished += done
            work = work or done < len(wanted) or not rp.object_files_done(args.out, name)
        if work:
            chunks.append((a, min(a + m, len(names))))
    return chunks, finished


class _Chunk:
    """One Blender process over objects ``a..b-1`` of the shard; its output is read by a thread."""

    def __init__(self, command: list, a: int, b: int, events: queue.Queue, attempt: int = 1):
        self.a, self.b, self.attempt = a, b, attempt
        self.tail = collections.deque(maxlen=40)
        self.proc = subprocess.Popen(command + ["--range", f"{a}:{b}"], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1, cwd=str(ROOT),
                                     errors="replace", env=blender_environment(command[0]))
        self.thread = threading.Thread(target=self._read, args=(events,), daemon=True)
        self.thread.start()

    def _read(self, events: queue.Queue) -> None:
        for line in self.proc.stdout:
            line = line.rstrip("\n")
            if line.startswith(PROTOCOL + " "):
                kind, _, rest = line[len(PROTOCOL) + 1:].partition(" ")
                events.put((self, kind, rest))
            elif line.strip():
                self.tail.append(line)
        self.proc.wait()
        events.put((self, "exit", self.proc.returncode))


def resolve_paths(args) -> None:
    """Make ``--objects`` and ``--out`` absolute against the caller's folder: Blender runs in the
    checkout, where a relative path would name another place."""
    for name in ("objects", "out"):
        if getattr(args, name, None):
            setattr(args, name, os.path.abspath(os.path.expanduser(getattr(args, name))))


def check_dataset(args, names: list) -> None:
    """Refuse an ``--out`` that is the objects folder (or in it) or a file, an objects folder with
    no object in it, and adding to a dataset rendered with another seed or resolution (the
    samples would silently mix)."""
    objects, out = Path(args.objects), Path(args.out)
    if out == objects or objects in out.parents:
        raise InputError(f"--out {out} is inside --objects {objects}; write the dataset to its own folder")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is a file; give a folder for the dataset")
    for part in ("samples", "objects", "cache"):
        if objects == out / part or (out / part) in objects.parents:
            raise InputError(f"--objects {objects} is inside the {part}/ folder of --out {out}, which "
                             "the render writes; keep the objects in their own folder")
    if not names:
        raise InputError(f"--objects {objects} holds no object folders; give the folder that "
                         "`ca2t generate --out` wrote")
    samples = out / "samples"
    done = sorted(samples.glob("*.json")) if samples.is_dir() else []
    for path in done[:1]:
        import json
        try:
            d = json.loads(path.read_text())
            sid = path.stem
            expected = rp.sample_seed(args.seed, d["object"], int(sid.rsplit("_", 1)[1]))
        except (ValueError, KeyError, IndexError, OSError):
            continue  # an unreadable sample is the renderer's to redo
        if int(d.get("seed", expected)) != expected:
            raise InputError(f"--out {out} was rendered with another --seed; use that seed to "
                             "resume it, or write to a new folder")
        if "resolution" in d and int(d["resolution"]) != int(args.resolution):
            raise InputError(f"--out {out} was rendered at {d['resolution']} px, not --resolution "
                             f"{args.resolution}; use the same resolution to resume it, or a new folder")


def render(args) -> dict:
    """Run the whole render of this shard; returns a summary dict (rendered, failed, seconds)."""
    if args.per_object is None or args.objects is None:
        raise InputError("ca2t render needs --objects DIR and --per-object K (or --splits-only)")
    if args.per_object < 1:
        raise InputError("--per-object must be at least 1")
    resolve_paths(args)
    shard_i, shard_n = rp.parse_shard(args.shard)
    every = rp.list_object_folders(args.objects)
    check_dataset(args, every)
    names = rp.shard_objects(every, shard_i, shard_n)
    base = blender_command(args.blender, args.use_bpy_module) + script_arguments(args, ["--no-splits"])
    made = [p for p in (Path(args.out), Path(args.out, "samples")) if not p.exists()]
    Path(args.out, "samples").mkdir(parents=True, exist_ok=True)
    pending, finished = _pending_chunks(args, names)
    total = len(names) * args.per_object

    bar = None
    if not args.quiet:
        from tqdm import tqdm
        bar = tqdm(total=total, initial=finished, unit="img", desc="render", dynamic_ncols=True)
    events: queue.Queue = queue.Queue()
    running, failed_objects, failed_chunks = [], {}, []
    rendered, start = 0, time.time()
    todo = list(pending)
    try:
        while todo or running:
            while todo and len(running) < max(1, args.jobs):
                a, b = todo.pop(0)
                running.append(_Chunk(base, a, b, events))
            chunk, kind, rest = events.get()
            if kind == "done":
                rendered += 1
                if bar is not None:
                    bar.update(1)
            elif kind == "failed":
                name, _, message = rest.partition("\t")
                failed_objects[name] = message
                if bar is not None:
                    bar.total -= args.per_object  # that object's images will never come
                    bar.write(f"skipped {name}: {message}")
            elif kind == "exit":
                chunk.thread.join()
                running.remove(chunk)
                if rest != 0:
                    if chunk.attempt < 2:  # resumable: a retry redoes only what is missing
                        running.append(_Chunk(base, chunk.a, chunk.b, events, chunk.attempt + 1))
                    else:
                        failed_chunks.append((chunk.a, chunk.b, rest, "\n".join(chunk.tail)))
    except BaseException:
        for c in running:
            c.proc.terminate()
        raise
    finally:
        if bar is not None:
            bar.close()
    seconds = time.time() - start
    if names and len(failed_objects) == len(names) and not rp.finished_samples(args.out):
        # every object folder is broken: no dataset, and nothing made for it left behind
        for folder in [Path(args.out, "objects")] + made[::-1]:
            try:
                folder.rmdir()
            except OSError:
                pass
        name, message = sorted(failed_objects.items())[0]
        raise InputError(f"--objects {args.objects}: none of its {len(names)} object folder(s) could be "
                         f"read ({name}: {message}); fix them or give the folder `ca2t generate` wrote")
    if not args.no_splits:
        rp.write_splits(args.out, args.seed)
    return {"rendered": rendered, "seconds": seconds, "failed_objects": failed_objects,
            "failed_chunks": failed_chunks, "objects": len(names), "already_done": finished}


def run(args) -> int:
    resolve_paths(args)
    if args.splits_only:
        splits = rp.write_splits(args.out, args.seed)
        n = len(splits["i_split"]["train"]) + len(splits["i_split"]["val"])
        print(f"wrote {Path(args.out) / 'splits.json'} over {n} samples")
        return 0
    s = render(args)
    rate = s["rendered"] / s["seconds"] if s["seconds"] > 0 else 0.0
    print(f"rendered {s['rendered']} images in {s['seconds']:.1f} s ({rate:.1f} images/s); "
          f"{s['already_done']} were already done; {s['objects']} objects in this shard")
    for name, message in sorted(s["failed_objects"].items()):
        print(f"skipped object {name}: {message}", file=sys.stderr)
    for a, b, rc, tail in s["failed_chunks"]:
        print(f"Blender failed twice (exit {rc}) on objects {a}..{b - 1} of this shard; last output:\n{tail}",
              file=sys.stderr)
    if s["failed_chunks"]:
        raise CA2TError(f"{len(s['failed_chunks'])} Blender process(es) failed; rerun the same command "
                        "to resume, the output above says why")
    return 0
