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

from .errors import CA2TError

COMMANDS = {
    "generate": ("ca2t_core.procedural.command", "write procedural articulated objects"),
    "render": ("ca2t_core.render_driver", "render a training/evaluation set with Blender"),
    "train": ("ca2t_core.model.train", "train CA2T-Net"),
    "evaluate": ("ca2t_core.model.evaluate", "evaluate CA2T-Net, RandMot and FreqMot (Table 2)"),
    "transfer": ("ca2t_headless.transfer", "mesh + photo in, animated glTF out (headless add-on path)"),
    "demo": ("ca2t_headless.demo", "run the main job on the bundled example"),
}
# The checkout that holds ca2t_core, ca2t_headless and blender_addon side by side.
CHECKOUT = Path(__file__).resolve().parent.parent


def _import_command(module: str):
    if not module.startswith("ca2t_core.") and (CHECKOUT / module.split(".")[0]).is_dir() \
            and str(CHECKOUT) not in sys.path:
        # An installed ``ca2t`` maps only ca2t_core; the Blender side is found in the checkout.
        sys.path.append(str(CHECKOUT))
    return importlib.import_module(module)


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
        p.set_defaults(_run=mod.run)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "_missing", None):
        print(f"ca2t {args.command}: not available in this build ({args._missing} missing)", file=sys.stderr)
        return 2
    try:
        return int(args._run(args) or 0)
    except CA2TError as exc:
        print(f"ca2t {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"ca2t {args.command}: interrupted", file=sys.stderr)
        return 130
