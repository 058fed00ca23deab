"""The ``ca2t`` command line (also ``python -m ca2t_core``).

Each command lives in the module that owns its concept; that module provides
``add_arguments(parser)`` and ``run(args) -> int``. Heavy imports (torch, bpy) happen inside
``run`` so that ``ca2t --help`` and ``ca2t generate`` stay fast.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from .errors import CA2TError

COMMANDS = {
    "generate": ("ca2t_core.procedural.command", "write procedural articulated objects"),
    "render": ("ca2t_core.render_driver", "render a training/evaluation set with Blender"),
    "train": ("ca2t_core.model.train", "train CA2T-Net"),
    "evaluate": ("ca2t_core.model.evaluate", "evaluate CA2T-Net, RandMot and FreqMot (Table 2)"),
    "transfer": ("ca2t_core.transfer", "mesh + photo in, animated glTF out (headless add-on path)"),
    "demo": ("ca2t_core.demo", "run the main job on the bundled example"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ca2t", description="CA2T: articulation transfer from one image")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.startswith("ca2t_core"):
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
