"""The ``ca2t`` command line (also ``python -m ca2t_core``).

Each command lives in the module that owns its concept; that module provides
``add_arguments(parser)`` and ``run(args) -> int``. Heavy imports (torch, bpy) happen inside
``run`` so that ``ca2t --help`` and ``ca2t generate`` stay fast.

The commands that drive the add-on (``transfer``, ``demo``) live above the library, in
``ca2t_headless/`` next to ``blender_addon/``: this table names them, and nothing in ``ca2t_core``
imports them. They are there in a checkout of the project; elsewhere they say they are missing.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from .errors import CA2TError, InputError

__all__ = ["CHECKOUT", "COMMANDS", "EXTRAS", "NUMBER_RULES", "build_parser", "check_numbers", "main"]

COMMANDS = {
    "generate": ("ca2t_core.data.procedural.command", "write procedural articulated objects"),
    "render": ("ca2t_core.data.render_driver", "render a training/evaluation set with Blender"),
    "train": ("ca2t_core.model.train", "train CA2T-Net"),
    "train-critic": ("ca2t_core.model.critic_train", "train the joint critic that checks hypotheses against the photo"),
    "train-mask": ("ca2t_core.model.part_mask_train", "train the moving-part mask estimator that reads the photo"),
    "evaluate": ("ca2t_core.model.evaluate", "evaluate CA2T-Net, RandMot and FreqMot (Table 2)"),
    "calibrate": ("ca2t_core.model.calibrate", "fit the answers' confidence on `ca2t evaluate --per-sample` lines"),
    "transfer": ("ca2t_headless.transfer", "mesh + photo in, animated glTF out (headless add-on path)"),
    "demo": ("ca2t_headless.demo", "run the main job on the bundled example"),
}
# Packages of pyproject.toml's extras: a command that needs one missing says which extra brings it.
EXTRAS = {"torch": "model", "bpy": "blender"}
# The checkout that holds ca2t_core, ca2t_headless and blender_addon side by side.
CHECKOUT = Path(__file__).resolve().parent.parent


def _import_command(module: str):
    if not module.startswith("ca2t_core.") and (CHECKOUT / module.split(".")[0]).is_dir() \
            and str(CHECKOUT) not in sys.path:
        # An installed ``ca2t`` maps only ca2t_core; the Blender side is found in the checkout.
        sys.path.append(str(CHECKOUT))
    return importlib.import_module(module)


# Numbers that make no sense are refused with the reason before any work, never clamped:
# option dest -> (accepts the parsed value, what it must be). Every command with the option.
def _finite(v) -> bool:
    return v == v and v not in (float("inf"), float("-inf"))


NUMBER_RULES = {
    "count": (lambda v: v >= 1, "at least 1"),
    "per_object": (lambda v: v is None or v >= 1, "at least 1"),
    "resolution": (lambda v: 16 <= v <= 4096, "an image side from 16 to 4096 pixels"),
    "samples": (lambda v: v >= 1, "at least 1 sample per pixel"),
    "magnitude_range": (lambda v: all(map(_finite, v)) and 0.0 <= v[0] <= v[1] <= 1.0,
                        "two shares of the joint range, 0 <= LOW <= HIGH <= 1"),
    "joint_swap": (lambda v: _finite(v) and 0.0 <= v <= 1.0, "a share from 0 to 1"),
    "clutter": (lambda v: _finite(v) and 0.0 <= v <= 1.0, "a share of the images from 0 to 1"),
    "joint_share": (lambda v: _finite(v) and 0.0 <= v <= 1.0, "a share from 0 to 1"),
    "jobs": (lambda v: v >= 1, "at least 1"),
    "objects_per_process": (lambda v: v >= 1, "at least 1"),
    "max_samples": (lambda v: v is None or v >= 1, "at least 1 (leave it out for every sample)"),
    "max_steps": (lambda v: v is None or v >= 1, "at least 1"),
    "epochs": (lambda v: v is None or v >= 1, "at least 1"),
    "time_budget": (lambda v: v is None or (_finite(v) and v > 0), "a positive number of minutes"),
    "workers": (lambda v: v >= 0, "0 or more"),
    "threads": (lambda v: v is None or v >= 1, "at least 1"),
    "start": (lambda v: v >= 0, "0 or more"),
}


def check_numbers(args) -> None:
    """Raise ``InputError`` naming the first option whose value breaks its rule."""
    for dest, (ok, what) in NUMBER_RULES.items():
        if dest in vars(args) and not ok(getattr(args, dest)):
            value = getattr(args, dest)
            shown = " ".join(map(str, value)) if isinstance(value, (list, tuple)) else value
            raise InputError(f"--{dest.replace('_', '-')} {shown}: must be {what}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ca2t", description="CA2T: articulation transfer from one image")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        try:
            mod = _import_command(module)
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.split(".")[0] in ("ca2t_core", "ca2t_headless"):
                p.set_defaults(_missing=module)
                continue
            raise
        mod.add_arguments(p)
        # ``finish(status)``, when a command module has one, runs last (the Blender-side
        # commands leave there before bpy 4.2's crashing teardown can lose the status).
        p.set_defaults(_run=mod.run, _finish=getattr(mod, "finish", None))
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    status = _main(args)
    if getattr(args, "_finish", None):
        args._finish(status)
    return status


def _main(args) -> int:
    if getattr(args, "_missing", None):
        print(f"ca2t {args.command}: not available in this build ({args._missing} missing)", file=sys.stderr)
        return 2
    try:
        check_numbers(args)
        return int(args._run(args) or 0)
    except CA2TError as exc:
        print(f"ca2t {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # a full disk, a read-only folder: one line, not a traceback
        print(f"ca2t {args.command}: error: {exc.strerror or exc}"
              + (f": {exc.filename}" if exc.filename else ""), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"ca2t {args.command}: interrupted", file=sys.stderr)
        return 130
    except ModuleNotFoundError as exc:
        top = (exc.name or "").split(".")[0]
        if top not in EXTRAS:
            raise
        print(f"ca2t {args.command}: error: needs {top}, which this Python lacks: install the "
              f"{EXTRAS[top]!r} extra (`pip install 'ca2t[{EXTRAS[top]}]'`; `python3 build.py setup` in "
              "a checkout installs every extra)", file=sys.stderr)
        return 1
