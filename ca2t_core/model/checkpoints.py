"""Saving and loading the project's torch files (training checkpoints, shipped weights) safely.

    from ca2t_core.model.checkpoints import load_checkpoint, save_checkpoint
    save_checkpoint({"format": ..., "model": state_dict, ...}, "runs/m.pt")
    ck = load_checkpoint("runs/m.pt", "a CA2T-Net checkpoint", "use a file written by `ca2t train`")

Loading never runs code from a file: ``torch.load(..., weights_only=True)`` only rebuilds
tensors, numbers, strings and the containers of them (what every file of this project holds), so
a pickle that would run a command on load is refused before anything of it runs. Any file that
is not one (random bytes, a pickle of other objects, a truncated download, an empty file) is a
one-line :class:`~ca2t_core.errors.WeightsError` that says what the file is not and what to do;
torch's own many-line message is not shown.

Saving serialises to memory first, then writes the bytes under a hidden temporary name beside
the final one and renames it into place (:func:`ca2t_core.formats.outputs.atomic_write`): a full disk or
a kill leaves the earlier file as it was and no temporary; a write that fails is one
``InputError`` line naming the file and the reason. Used by ``ca2t train``, ``ca2t
train-critic``, the Predictor and the Critic.
"""
from __future__ import annotations

import io
import os
import pickle
import re
import warnings
import zipfile
from pathlib import Path

from ..errors import InputError, WeightsError

__all__ = ["load_checkpoint", "load_state", "remove_if_unused", "run_leaving_nothing", "save_checkpoint",
           "trainer_outputs"]


def save_checkpoint(obj, path) -> int:
    """Write ``obj`` (a dict of tensors, numbers, strings) to ``path`` atomically; returns the
    size in bytes. Raises ``InputError`` (one line) when it cannot be written."""
    import torch

    from ..formats.outputs import atomic_write
    path = Path(path)
    buf = io.BytesIO()
    torch.save(obj, buf)
    data = buf.getvalue()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, data)
    except OSError as exc:
        raise InputError(f"{path}: cannot write the checkpoint ({exc.strerror or exc}; "
                         f"{len(data) / 1e6:.1f} MB); free some space or choose another place") from None
    return len(data)


def _why_not(path: Path, exc: BaseException) -> str:
    """A short reason a file did not load (torch's message is many lines and suggests
    ``weights_only=False``, which is exactly what must not be done with a file of unknown origin)."""
    try:
        size = path.stat().st_size
    except OSError:
        size = -1
    if size == 0:
        return "the file is empty"
    name = re.search(r"GLOBAL (\S+)", str(exc))
    if name:
        return f"it asks to run the Python function {name.group(1)}, and nothing of it was loaded"
    try:
        with open(path, "rb") as f:
            head = f.read(1)
    except OSError:
        head = b""
    if isinstance(exc, pickle.UnpicklingError) and head == b"\x80":
        return "it is a Python pickle of more than tensors and numbers, which may hold code: nothing of it was loaded"
    if zipfile.is_zipfile(path):
        return "it is a zip archive that torch did not write, or one cut short"
    return "it is not a file torch wrote"


def load_checkpoint(path, what: str, fix: str, keys=("model", "config")) -> dict:
    """The dict saved in ``path``, loaded with ``weights_only=True`` onto the CPU.

    ``what``: what the file should be ("a CA2T-Net checkpoint"), ``fix``: what to do instead
    ("use a file written by `ca2t train`"); ``keys``: entries the dict must hold. Raises a one-line
    ``WeightsError`` for a missing file, a file that is not a torch file, one that holds objects
    beyond tensors and numbers, or a dict without ``keys``."""
    import torch
    path = Path(path)
    if not path.is_file():
        where = "is a folder" if path.is_dir() else "does not exist"
        raise WeightsError(f"{path} {where}; {fix}")
    try:
        with warnings.catch_warnings():   # torch warns about the pickle protocol of foreign files
            warnings.simplefilter("ignore")
            ck = torch.load(path, map_location="cpu", weights_only=True)
    except MemoryError:
        raise WeightsError(f"{path}: not {what} (too large to read); {fix}") from None
    except Exception as exc:  # noqa: BLE001 - whatever the bytes are, the file is not one of ours
        raise WeightsError(f"{path}: not {what}, {_why_not(path, exc)}; {fix}") from None
    if not isinstance(ck, dict) or any(k not in ck for k in keys):
        raise WeightsError(f"{path}: not {what} (no {'/'.join(keys)} entries); {fix}")
    return ck


def load_state(module, state, path, what: str, fix: str) -> None:
    """``module.load_state_dict(state)`` (a model or an optimizer); a mismatch is one
    ``WeightsError`` line that counts what differs, not torch's list of every tensor."""
    try:
        module.load_state_dict(state)
        return
    except (RuntimeError, KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if hasattr(module, "named_parameters") and isinstance(state, dict):
        own = module.state_dict()
        missing = [k for k in own if k not in state]
        extra = [k for k in state if k not in own]
        shape = [k for k in own if k in state and getattr(state[k], "shape", None) != own[k].shape]
        parts = [f"{len(v)} {name}" for v, name in ((missing, "missing"), (extra, "unexpected"),
                                                     (shape, "of another shape")) if v]
        example = (missing or extra or shape or [""])[0]
        first = f"{', '.join(parts)} tensors, e.g. {example!r}" if parts else first
    raise WeightsError(f"{path}: {what} does not match this version ({first[:160]}); {fix}")


def remove_if_unused(*paths) -> None:
    """Remove files a run made that hold nothing worth keeping (a log without a checkpoint)."""
    for p in paths:
        try:
            os.unlink(p)
        except OSError:
            pass


def trainer_outputs(datasets: dict, out, export_fp16=None):
    """The ``OutputPlan`` of a trainer (``train-critic``, ``train-mask``): ``datasets`` option ->
    rendered dataset folder (their files are inputs), ``out`` the checkpoint, with its
    ``<stem>.log.jsonl`` and ``<stem>.curve.png`` beside it, and the fp16 export; every place is
    checked before any work."""
    from ..formats.outputs import OutputPlan, dataset_reads
    out = Path(out)
    reads, protected = {}, {}
    for option, root in datasets.items():
        r, p = dataset_reads(option, root)
        reads.update(r)
        protected.update(p)
    plan = OutputPlan(dict(datasets), reads, protected)
    plan.place("--out", out)
    plan.place("--out's log", out.with_name(out.stem + ".log.jsonl"))
    plan.place("--out's curve", out.with_name(out.stem + ".curve.png"))
    if export_fp16:
        plan.place("--export-fp16", export_fp16)
    return plan


def run_leaving_nothing(train, out, resume: bool, plan) -> None:
    """``train(resumed)`` for a trainer whose checkpoint is ``out``: on any failure before the
    first checkpoint of a new run, nothing of it is left (no log, no curve, no folder made)."""
    out = Path(out)
    resumed = bool(resume and out.is_file())
    try:
        train(resumed)
    except BaseException:
        if not resumed and not out.exists():
            remove_if_unused(out.with_name(out.stem + ".log.jsonl"), out.with_name(out.stem + ".curve.png"))
        plan.discard()
        raise
