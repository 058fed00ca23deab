"""``ca2t demo`` (what ``python3 build.py demo`` runs): ``ca2t transfer`` on the bundled example.

Reads ``examples/cabinet.obj`` (a procedural cabinet at rest) and ``examples/photo.png`` (a Cycles
render of it with its door open, made by ``examples/make_example.py``), writes

- ``out/demo.glb``: the cabinet with the door split off, pivoted and animated,
- ``out/demo.json``: the prediction,
- ``out/demo_preview.png``: the input photo, a render of the articulated result from the
  predicted camera and the photo with the masks refinement scored against
  (``ca2t transfer --preview``),

and prints the prediction next to what the example was rendered with (``examples/example.json``).
bpy is imported inside :func:`run` only.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from ca2t_core.errors import InputError

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default=str(ROOT / "out"), help="output folder (default: out/)")
    p.add_argument("--checkpoint", help="CA2T-Net weights (default: the shipped weights)")
    p.add_argument("--examples", default=str(EXAMPLES), help="folder with example.json, the mesh and the photo")
    p.add_argument("--viewport", help="also write a viewport-like overview PNG here (the split part, "
                                      "its rest-state ghost, the axis arrow, the moved state)")


from .bpy_module_exit import finish  # noqa: E402,F401  (the cli calls it last)


def run(args) -> int:
    from .transfer import transfer
    examples = Path(args.examples)
    meta_path = examples / "example.json"
    if not meta_path.is_file():
        raise InputError(f"{meta_path} is missing; make the example with "
                         "`.venv/bin/python examples/make_example.py`")
    meta = json.loads(meta_path.read_text())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = transfer(examples / meta["mesh"], examples / meta["photo"], out / "demo.glb",
                       json_path=out / "demo.json", checkpoint=args.checkpoint, preview=out / "demo_preview.png")
    print(compare(summary["prediction"], meta))
    written = [out / "demo.glb", out / "demo.json", out / "demo_preview.png"]
    if args.viewport:
        import bpy

        from blender_addon import preview as previews
        written.append(previews.render_overview(bpy.context, bpy.data.objects[summary["body"]], args.viewport))
    print("wrote " + ", ".join(str(w) for w in written))
    return 0


def compare(prediction: dict, meta: dict) -> str:
    """Predicted vs rendered: type, axis angle, magnitude, pose angles (text lines)."""
    from ca2t_core.geometry.camera import CameraPose, rotation_error_deg
    from ca2t_core.geometry.motion import MotionParams
    p = MotionParams.from_dict(prediction["motion"]).canonical()
    t = MotionParams.from_dict(meta["motion"]).canonical()
    axis_err = math.degrees(math.acos(float(np.clip(p.axis @ t.axis, -1.0, 1.0))))
    pu, tu = ("rad" if m.type == "revolute" else "units" for m in (p, t))
    pose_err = rotation_error_deg(CameraPose.from_dict(prediction["pose"]), CameraPose.from_dict(meta["pose"]))
    return (f"{'':10}{'predicted':>24}{'rendered':>24}\n"
            f"{'type':10}{p.type:>24}{t.type:>24}\n"
            f"{'magnitude':10}{p.magnitude:>18.3f} {pu:<5}{t.magnitude:>18.3f} {tu:<5}\n"
            f"{'axis':10}{str(np.round(p.axis, 2).tolist()):>24}{str(np.round(t.axis, 2).tolist()):>24}"
            f"   ({axis_err:.1f} deg apart)\n"
            f"camera rotation error {pose_err:.1f} deg")
