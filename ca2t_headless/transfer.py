"""``ca2t transfer``: the add-on's whole path headlessly, in Blender's ``bpy`` module.

    ca2t transfer --mesh MESH --image IMAGE --out OUT.glb [--json PRED.json] [--urdf DIR]

Imports the rest-state mesh (OBJ, glTF/GLB, PLY, STL; ``--up`` says which axis of the file is up,
by default +Y for OBJ and glTF, which come in +Z up, and +Z for PLY and STL), joins what the file holds into one object,
enables the add-on from this checkout (``blender_addon/``) and runs the same operators as the
panel: Transfer Articulation, then Export glTF (and URDF). The JSON is the prediction in Blender
world coordinates of the imported mesh (``motion``), in the normalized frame
(``motion_normalized``), the camera ``pose`` and the candidate ``parts`` (``faces`` are polygon
indices of the imported mesh, in file order for OBJ/PLY/STL).

bpy is imported inside :func:`run` / :func:`transfer` only (``ca2t --help`` stays fast).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from ca2t_core.errors import InputError

ADDON = "blender_addon"
MESH_SUFFIXES = (".obj", ".glb", ".gltf", ".ply", ".stl")
UP_CHOICES = ("auto", "y", "z")
MAX_AMOUNT = 10.0          # --amount: at most ten times the predicted motion
MAX_POINTS_PER_PART = 100_000


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mesh", required=True, help="rest-state mesh: .obj, .glb/.gltf, .ply or .stl")
    p.add_argument("--image", required=True, help="photo of the object with a part moved (PNG/JPEG)")
    p.add_argument("--out", required=True, help="animated glTF binary to write (.glb)")
    p.add_argument("--json", help="write the prediction here (JSON)")
    p.add_argument("--urdf", help="also write a URDF folder (PartNet-Mobility layout) here")
    p.add_argument("--checkpoint", help="CA2T-Net weights (default: the shipped weights)")
    p.add_argument("--device", default="cpu", help="torch device (cpu, cuda)")
    p.add_argument("--points-per-part", type=int, default=0,
                   help="points sampled per candidate part (0: the checkpoint's value)")
    p.add_argument("--threshold", type=float, default=0.5,
                   help="a part moves when more than this share of its points is movable")
    p.add_argument("--frames", type=int, nargs=2, default=(1, 48), metavar=("REST", "MOVED"),
                   help="rest frame and moved frame of the animation (default 1 48)")
    p.add_argument("--loop", action="store_true", help="go back to rest after the moved frame")
    p.add_argument("--amount", type=float, default=1.0,
                   help="share of the predicted magnitude at the moved frame (<1 interpolates, >1 extrapolates)")
    p.add_argument("--seed", type=int, default=0, help="seed of the point sampling")
    p.add_argument("--up", choices=UP_CHOICES, default="auto",
                   help="which axis of the mesh file is up (auto: +Y for OBJ and glTF, as those "
                        "formats define, +Z for PLY and STL, as Blender reads them)")


def run(args) -> int:
    t0 = time.perf_counter()
    summary = transfer(args.mesh, args.image, args.out, json_path=args.json, urdf=args.urdf,
                       checkpoint=args.checkpoint, device=args.device,
                       points_per_part=args.points_per_part, threshold=args.threshold,
                       frames=tuple(args.frames), loop=args.loop, amount=args.amount, seed=args.seed,
                       up=args.up)
    m = summary["motion"]
    unit = "rad" if m["type"] == "revolute" else "units"
    print(f"{summary['part']}: {m['type']} part of {summary['part_faces']} faces, magnitude "
          f"{m['magnitude']:.3f} {unit}, axis {[round(a, 3) for a in m['axis']]}; wrote "
          + ", ".join(summary["written"]) + f" in {time.perf_counter() - t0:.1f} s")
    return 0


def _import_bpy():
    try:
        import bpy
    except ImportError:
        raise InputError("ca2t transfer needs Blender's Python module: `pip install bpy==5.0.1` "
                         "(Python 3.11), or run `python3 build.py setup`") from None
    return bpy


def enable_addon(bpy):
    """Enable the add-on from this checkout (``blender_addon`` next to this package)."""
    import addon_utils
    root = str(Path(__file__).resolve().parent.parent)
    if not (Path(root) / ADDON / "__init__.py").is_file():
        raise InputError(f"the add-on sources ({ADDON}/) are not next to ca2t_headless in {root}; run "
                         "ca2t transfer from a checkout of the project")
    if root not in sys.path:
        sys.path.insert(0, root)
    addon_utils.enable(ADDON, default_set=True, handle_error=None)
    if ADDON not in bpy.context.preferences.addons:
        raise InputError(f"the add-on in {root}/{ADDON} could not be enabled")
    return bpy.context.preferences.addons[ADDON].preferences


def import_mesh(bpy, path: str, up: str = "auto"):
    """Import ``path`` into the current scene; returns the one mesh object it becomes.

    ``up``: the file's up axis, ``y`` (turned to +Z, front -Y: Blender's OBJ/glTF convention) or
    ``z`` (read as it is); ``auto`` is ``y`` for OBJ and glTF, ``z`` for PLY and STL."""
    path = str(path)
    suffix = Path(path).suffix.lower()
    check_mesh(path, up)
    if up == "auto":
        up = "y" if suffix in (".obj", ".glb", ".gltf") else "z"
    axes = {"forward_axis": "NEGATIVE_Z", "up_axis": "Y"} if up == "y" else {"forward_axis": "Y", "up_axis": "Z"}
    before = set(bpy.data.objects)
    try:
        if suffix == ".obj":
            # One object in file face order: loose parts (not OBJ groups) are the candidates.
            bpy.ops.wm.obj_import(filepath=path, use_split_objects=False, use_split_groups=False, **axes)
        elif suffix in (".glb", ".gltf"):
            bpy.ops.import_scene.gltf(filepath=path)
        elif suffix == ".ply":
            bpy.ops.wm.ply_import(filepath=path, **axes)
        else:
            bpy.ops.wm.stl_import(filepath=path, **axes)
    except RuntimeError as exc:
        raise InputError(f"{path}: Blender could not import it ({str(exc).strip()}); check the file") from None
    meshes = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
    meshes = [o for o in meshes if len(o.data.polygons)]
    if not meshes:
        raise InputError(f"{path}: the file holds no mesh with faces")
    bpy.context.view_layer.update()
    active = max(meshes, key=lambda o: len(o.data.polygons))
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    for o in meshes:
        o.select_set(True)
    bpy.context.view_layer.objects.active = active
    if len(meshes) > 1:
        with bpy.context.temp_override(active_object=active, selected_editable_objects=meshes,
                                       selected_objects=meshes):
            bpy.ops.object.join()
    return active


def _call(op, **kw):
    """Run an operator; its error report becomes an InputError with the same message."""
    try:
        result = op(**kw)
    except RuntimeError as exc:
        message = str(exc).strip()
        for prefix in ("Error: ", "Operator "):
            if message.startswith(prefix):
                message = message[len(prefix):]
        raise InputError(message.strip()) from None
    if "FINISHED" not in result:
        raise InputError(f"{op.idname_py()} did not finish ({sorted(result)})")


def _earlier_urdf(folder: Path) -> bool:
    """A folder an earlier URDF export wrote (replaced by a new one, never a folder of other files)."""
    return any((folder / name).is_file() for name in ("model.urdf", "mobility.urdf"))


def check_settings(points_per_part=0, threshold=0.5, frames=(1, 48), amount=1.0, up="auto") -> None:
    """Refuse numbers that make no sense, with the reason (nothing is clamped)."""
    rest, moved = (int(f) for f in frames)
    if moved <= rest:
        raise InputError(f"--frames {rest} {moved}: the moved frame must come after the rest frame")
    if not (math.isfinite(amount) and 0.0 < amount <= MAX_AMOUNT):
        raise InputError(f"--amount {amount}: a share of the predicted magnitude, above 0 and at most "
                         f"{MAX_AMOUNT:g} (1 is the predicted motion)")
    if not (math.isfinite(threshold) and 0.0 <= threshold < 1.0):
        raise InputError(f"--threshold {threshold}: a share of a part's points, from 0 up to (not "
                         "including) 1")
    if not 0 <= int(points_per_part) <= MAX_POINTS_PER_PART:
        raise InputError(f"--points-per-part {points_per_part}: 0 (the checkpoint's value) or a "
                         f"count up to {MAX_POINTS_PER_PART}")
    if up not in UP_CHOICES:
        raise InputError(f"--up {up}: one of {', '.join(UP_CHOICES)}")


def check_mesh(mesh, up="auto") -> None:
    """The mesh file exists, has a format Blender imports here, and (OBJ) holds no NaN vertex or
    dangling face index."""
    path = str(mesh)
    suffix = Path(path).suffix.lower()
    if not os.path.isfile(path):
        raise InputError(f"mesh file {path} does not exist; pass the object's rest-state mesh "
                         f"({', '.join(MESH_SUFFIXES)})")
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"{path}: unsupported mesh format {suffix!r}; use one of {', '.join(MESH_SUFFIXES)}")
    if suffix in (".glb", ".gltf") and up == "z":
        raise InputError(f"--up z: glTF files are +Y up by the format's definition; leave --up out")
    if suffix == ".obj":
        from ca2t_core.objfile import check_obj_numbers
        check_obj_numbers(path)


def transfer(mesh, image, out, json_path=None, urdf=None, checkpoint=None, device="cpu",
             points_per_part=0, threshold=0.5, frames=(1, 48), loop=False, amount=1.0, seed=0,
             predictor=None, up="auto") -> dict:
    """The headless add-on path in the current ``bpy`` session (reset to an empty scene first).

    Every input and output is checked before any work (see ``outputs.OutputPlan``); the files are
    written under temporary names and renamed into place at the end, so a failure leaves none
    of them. Returns a summary: ``body`` / ``part`` object names, ``part_faces``, ``motion``
    (world, as in the JSON), ``prediction`` (the JSON dict) and ``written`` (paths). The scene
    stays as the add-on left it (the demo renders it). ``predictor``: an already loaded
    ``Predictor`` to use instead of loading the preferences' one (benchmarks, tests). ``up``:
    which file axis is up (``auto``: +Y for OBJ and glTF, +Z for PLY and STL).
    """
    check_settings(points_per_part, threshold, frames, amount, up)
    check_mesh(mesh, up)
    if not os.path.isfile(str(image)):
        raise InputError(f"image {image} does not exist; pass the photo of the object with its part moved")
    if checkpoint and not os.path.isfile(str(checkpoint)):
        raise InputError(f"checkpoint {checkpoint} does not exist; pass a file written by `ca2t train`")
    if not str(out).lower().endswith(".glb"):
        raise InputError(f"--out {out}: the animated result is written as glTF binary; name it *.glb")
    from .outputs import OutputPlan
    plan = OutputPlan({"--mesh": mesh, "--image": image, "--checkpoint": checkpoint})
    with plan:  # any error from here on removes every temporary and folder made
        out_tmp = plan.file("--out", out)
        json_tmp = plan.file("--json", json_path) if json_path else None
        urdf_tmp = plan.folder("--urdf", urdf, earlier=_earlier_urdf) if urdf else None
        bpy = _import_bpy()
        bpy.ops.wm.read_factory_settings(use_empty=True)
        prefs = enable_addon(bpy)
        prefs.checkpoint = str(Path(checkpoint).resolve()) if checkpoint else ""
        if device != "cpu":
            import torch  # the preferences list CUDA only once torch is loaded and sees a GPU
            if device != "cuda" or not torch.cuda.is_available():
                raise InputError(f"--device {device}: only cpu, or cuda with a CUDA build of torch and a GPU")
        prefs.device = device
        prefs.points_per_part, prefs.threshold = int(points_per_part), float(threshold)
        scene = bpy.context.scene
        s = scene.ca2t
        s.frame_start, s.frame_end = int(frames[0]), int(frames[1])
        s.loop, s.extrapolate, s.seed = bool(loop), float(amount), int(seed)
        s.image_path = str(Path(image).resolve())
        from blender_addon import operators  # importable once the add-on is enabled
        if predictor is not None:
            operators.set_predictor(bpy.context, predictor)
        body = import_mesh(bpy, mesh, up)
        _call(bpy.ops.object.ca2t_transfer)
        r = body.ca2t
        _call(bpy.ops.export_scene.ca2t_gltf, filepath=str(out_tmp))
        prediction = json.loads(r.prediction_json)
        if json_tmp:
            json_tmp.write_text(json.dumps(prediction, indent=1))
        if urdf_tmp:
            from blender_addon import export
            export.export_urdf(bpy.context, body, str(urdf_tmp), overwrite=True)
        written = plan.commit()
    return {"body": body.name, "part": r.part.name, "part_faces": len(r.part.data.polygons),
            "motion": prediction["motion"], "prediction": prediction, "written": written}
