"""``ca2t transfer``: the add-on's whole path headlessly, in Blender's ``bpy`` module.

    ca2t transfer --mesh MESH --image IMAGE [--image IMAGE ...] --out OUT.glb [--json PRED.json]
                  [--preview PREVIEW.png] [--urdf DIR [--urdf-frame blender|partnet]] [--mjcf DIR]
                  [--box X0 Y0 X1 Y1 ...]
    ca2t transfer --batch LIST.csv --out DIR [--shard I/N]      (``batch.py``)

Imports the rest-state mesh (OBJ, glTF/GLB, PLY, STL; ``--up`` says which axis of the file is up,
by default +Y for OBJ and glTF, which come in +Z up, and +Z for PLY and STL), joins what the file holds into one object,
enables the add-on from this checkout (``blender_addon/``) and runs the same operators as the
panel: Transfer Articulation, then Export glTF (and URDF). The JSON is the prediction in Blender
world coordinates of the imported mesh (``motion``), in the normalized frame
(``motion_normalized``), the camera ``pose`` and the candidate ``parts`` (``faces`` are polygon
indices of the imported mesh, in file order for OBJ/PLY/STL). ``--preview`` writes what the
demo shows: the (first) photo, the result drawn from the predicted camera at the moved frame, and
the photo with the masks refinement scored the hypotheses against (the moving part tinted, the
object outlined).

``--box X0 Y0 X1 Y1`` (once per ``--image``, in order): where the object is in a busy photo, in
its pixels (upright, X1 / Y1 one past the last column / row). Outside it (and a small margin) the
photo turns flat grey before the network reads it (``image_io.grey_outside_box``): the photo the
add-on is given is that greyed copy, written losslessly to a temporary folder, so the add-on's
path is unchanged and the camera geometry stays the photo's. The JSON keeps the photo's own path
and says the ``box``.

bpy is imported inside :func:`run` / :func:`transfer` only (``ca2t --help`` stays fast).
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import sys
import tempfile
import time
from contextlib import nullcontext
from pathlib import Path

from ca2t_core.editing.articulation_plan import MOVABLE_THRESHOLD, MOVED_FRAME, REST_FRAME
from ca2t_core.errors import InputError

ADDON = "blender_addon"
MESH_SUFFIXES = (".obj", ".glb", ".gltf", ".ply", ".stl")
UP_CHOICES = ("auto", "y", "z")
MAX_AMOUNT = 10.0          # --amount: at most ten times the predicted motion
MAX_POINTS_PER_PART = 100_000


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mesh", help="rest-state mesh: .obj, .glb/.gltf, .ply or .stl")
    p.add_argument("--image", action="append",
                   help="photo of the object with a part moved (PNG/JPEG); several --image: one "
                        "joint per photo, each showing another part moved")
    p.add_argument("--out", required=True,
                   help="animated glTF binary to write (.glb); with --batch, the results folder")
    p.add_argument("--json", help="write the prediction here (JSON)")
    p.add_argument("--box", type=float, nargs=4, action="append", metavar=("X0", "Y0", "X1", "Y1"),
                   help="where the object is in a busy photo, in its pixels (top-left X0 Y0, bottom-right "
                        "X1 Y1): the rest of the photo turns grey before the network reads it; once per "
                        "--image, in the same order")
    p.add_argument("--preview", help="write the photo, the result drawn from the predicted camera and the "
                                     "masks refinement scored against side by side here (PNG), as the demo does")
    p.add_argument("--urdf", help="also write a URDF folder here")
    p.add_argument("--urdf-frame", choices=("blender", "partnet"), default="blender",
                   help="URDF frame: blender (model.urdf, +Z up, front -Y, the default) or partnet "
                        "(mobility.urdf in the PartNet-Mobility layout)")
    p.add_argument("--mjcf", help="also write an MJCF (MuJoCo) folder here")
    p.add_argument("--batch", help="CSV list (header, then mesh,image[,image...] rows): transfer "
                                   "every row in this process into the --out folder")
    p.add_argument("--shard", help="with --batch: do rows I, I+N, ... of the list (I/N, from 0)")
    p.add_argument("--checkpoint", help="CA2T-Net weights (default: the shipped weights)")
    p.add_argument("--device", default="cpu", help="torch device (cpu, cuda)")
    p.add_argument("--points-per-part", type=int, default=0,
                   help="points sampled per candidate part (0: the checkpoint's value)")
    p.add_argument("--threshold", type=float, default=MOVABLE_THRESHOLD,
                   help=f"a part moves when more than this share of its points is movable (default "
                        f"{MOVABLE_THRESHOLD:g})")
    p.add_argument("--frames", type=int, nargs=2, default=(REST_FRAME, MOVED_FRAME), metavar=("REST", "MOVED"),
                   help=f"rest frame and moved frame of the animation (default {REST_FRAME} {MOVED_FRAME})")
    p.add_argument("--loop", action="store_true", help="go back to rest after the moved frame")
    p.add_argument("--amount", type=float, default=1.0,
                   help="share of the predicted magnitude at the moved frame (<1 interpolates, >1 extrapolates)")
    p.add_argument("--seed", type=int, default=0, help="seed of the point sampling")
    p.add_argument("--no-refine", action="store_true",
                   help="the network's answer as it is: no snapping to the part's geometry, no "
                        "render-and-compare against the photo")
    p.add_argument("--up", choices=UP_CHOICES, default="auto",
                   help="which axis of the mesh file is up (auto: +Y for OBJ and glTF, as those "
                        "formats define, +Z for PLY and STL, as Blender reads them)")


def load_predictor(args):
    """The Predictor the add-on would load for these options (once, for a batch)."""
    from ca2t_core.model.predictor import Predictor
    if args.checkpoint and not os.path.isfile(str(args.checkpoint)):
        where = "is a folder" if os.path.isdir(str(args.checkpoint)) else "does not exist"
        raise InputError(f"checkpoint {args.checkpoint} {where}; pass a file written by `ca2t train`")
    return Predictor(checkpoint=args.checkpoint or None, device=args.device,
                     points_per_part=args.points_per_part or None, threshold=args.threshold)


from .bpy_module_exit import finish  # noqa: E402,F401  (the cli calls it last)


def run(args) -> int:
    t0 = time.perf_counter()
    if args.batch:
        if args.mesh or args.image or args.json or args.urdf or args.mjcf or args.preview or args.box:
            raise InputError("--batch takes the meshes and images from the list and writes every "
                             "result under --out; leave out --mesh, --image, --json, --preview, --urdf, "
                             "--mjcf, --box")
        from .batch import run_batch
        return run_batch(args, transfer, lambda: load_predictor(args))
    if args.shard:
        raise InputError("--shard splits a --batch list; give --batch LIST.csv too")
    if not args.mesh or not args.image:
        raise InputError("give --mesh MESH and --image IMAGE (or --batch LIST.csv)")
    summary = transfer(args.mesh, args.image, args.out, json_path=args.json, urdf=args.urdf,
                       mjcf=args.mjcf, urdf_frame=args.urdf_frame,
                       checkpoint=args.checkpoint, device=args.device,
                       points_per_part=args.points_per_part, threshold=args.threshold,
                       frames=tuple(args.frames), loop=args.loop, amount=args.amount, seed=args.seed,
                       up=args.up, refine=not args.no_refine, boxes=args.box, preview=args.preview)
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


_OS_ERROR = re.compile(r"(?:OSError|PermissionError|FileNotFoundError): \[Errno (\d+)\] ([^\n]*)")


def _call(op, **kw):
    """Run an operator; its error report becomes an InputError with the same message.

    An exporter that fails to write (a full disk) raises inside Blender, which prints the
    traceback and hands it back as the message: that becomes one line naming the system's
    reason, and the traceback Blender printed meanwhile is dropped. Any other failure's console
    output is kept (a bug needs its traceback)."""
    with _stderr_captured() as captured:
        try:
            result = op(**kw)
        except RuntimeError as exc:
            message = str(exc).strip()
            written = _OS_ERROR.search(message)
            if written:
                captured["drop"] = True
                raise InputError(f"cannot write the results ({written.group(2).strip()}); nothing was "
                                 "written") from None
            for prefix in ("Error: ", "Operator "):
                if message.startswith(prefix):
                    message = message[len(prefix):]
            raise InputError(message.strip()) from None
    if "FINISHED" not in result:
        raise InputError(f"{op.idname_py()} did not finish ({sorted(result)})")


@contextlib.contextmanager
def _stderr_captured():
    """Collect what is written to file descriptor 2 (Blender's C code writes there too); give it
    back afterwards unless ``captured["drop"]`` was set."""
    import tempfile
    captured = {"drop": False}
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):   # no real stderr (an embedding host): nothing to collect
        yield captured
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield captured
        finally:
            try:
                sys.stderr.flush()
            except ValueError:
                pass
            os.dup2(saved, 2)
            os.close(saved)
            if not captured["drop"]:
                tmp.seek(0)
                text = tmp.read()
                if text:
                    os.write(2, text)


def _earlier_urdf(folder: Path) -> bool:
    """A folder an earlier URDF export wrote (replaced by a new one, never a folder of other files)."""
    return any((folder / name).is_file() for name in ("model.urdf", "mobility.urdf"))


def check_settings(points_per_part=0, threshold=MOVABLE_THRESHOLD, frames=(REST_FRAME, MOVED_FRAME), amount=1.0,
                   up="auto") -> None:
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


def check_boxes(images, boxes) -> list:
    """One checked box (``(x0, y0, x1, y1)`` ints) or None per image; ``boxes`` None, or one per
    image. Reads each boxed photo's size, so a box outside it is refused before any work."""
    if not boxes:
        return [None] * len(images)
    boxes = list(boxes)
    if len(boxes) != len(images):
        raise InputError(f"{len(boxes)} --box for {len(images)} --image: give one --box per --image, "
                         "in the same order")
    from ca2t_core.formats.image_io import check_box, read_image
    out = []
    for k, (image, box) in enumerate(zip(images, boxes, strict=True)):
        if box is None:
            out.append(None)
            continue
        h, w = read_image(image).shape[:2]
        out.append(check_box(box, w, h, "--box" if len(images) == 1 else f"--box {k + 1}"))
    return out


def boxed_photos(images, boxes, folder) -> list:
    """The absolute paths of the photos the add-on reads: each image itself, or for a boxed one a
    lossless PNG of it grey outside its box, in the temporary ``folder``."""
    seen = []
    for k, (image, box) in enumerate(zip(images, boxes, strict=True)):
        if box is None:
            seen.append(str(Path(image).resolve()))
            continue
        from PIL import Image

        from ca2t_core.formats.image_io import grey_outside_box, read_image
        path = Path(folder) / f"photo{k + 1}_in_box.png"
        Image.fromarray(grey_outside_box(read_image(image), box)).save(path)
        seen.append(str(path))
    return seen


def check_mesh(mesh, up="auto") -> None:
    """The mesh file exists, has a format Blender imports here, holds no NaN or infinite vertex
    (every format: ``formats.mesh_files``) and (OBJ) no dangling face index."""
    path = str(mesh)
    suffix = Path(path).suffix.lower()
    if os.path.isdir(path):
        raise InputError(f"mesh file {path} is a folder; pass the object's rest-state mesh file "
                         f"({', '.join(MESH_SUFFIXES)})")
    if not os.path.isfile(path):
        raise InputError(f"mesh file {path} does not exist; pass the object's rest-state mesh "
                         f"({', '.join(MESH_SUFFIXES)})")
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"{path}: unsupported mesh format {suffix!r}; use one of {', '.join(MESH_SUFFIXES)}")
    if suffix in (".glb", ".gltf") and up == "z":
        raise InputError("--up z: glTF files are +Y up by the format's definition; leave --up out")
    from ca2t_core.formats.mesh_files import check_mesh_numbers
    check_mesh_numbers(path)


def transfer(mesh, image, out, json_path=None, urdf=None, checkpoint=None, device="cpu",
             points_per_part=0, threshold=MOVABLE_THRESHOLD, frames=(REST_FRAME, MOVED_FRAME), loop=False,
             amount=1.0, seed=0, predictor=None, up="auto", mjcf=None, urdf_frame="blender", refine=True,
             boxes=None, preview=None) -> dict:
    """The headless add-on path in the current ``bpy`` session (reset to an empty scene first).

    Every input and output is checked before any work (see ``ca2t_core.formats.outputs.OutputPlan``); the files are
    written under temporary names and renamed into place at the end, so a failure leaves none
    of them. Returns a summary: ``body`` / ``part`` object names, ``part_faces``, ``motion``
    (world, as in the JSON), ``prediction`` (the JSON dict) and ``written`` (paths). The scene
    stays as the add-on left it (the demo renders it). ``predictor``: an already loaded
    ``Predictor`` to use instead of loading the preferences' one (benchmarks, tests). ``up``:
    which file axis is up (``auto``: +Y for OBJ and glTF, +Z for PLY and STL).

    ``image``: one photo, or a list: the first runs Transfer Articulation, each further one Add
    Joint from Photo, so the object gets one joint per photo. The JSON is then the first joint's
    prediction with ``joints``: every joint's (``name``, ``part``, ``image``, ``motion`` and the
    rest of its prediction; a later joint's ``faces`` index the body's faces left after the
    earlier parts were split off). ``mjcf``: an MJCF folder; ``urdf_frame``: ``blender`` or
    ``partnet``. ``boxes``: None, or one object box ``[x0, y0, x1, y1]`` (photo pixels) or None
    per image: the photo is grey outside it (``--box``). ``preview``: a PNG of the first photo beside
    the result drawn from its predicted camera and the masks refinement scored against
    (:func:`write_preview`).
    """
    images = [image] if isinstance(image, (str, os.PathLike)) else list(image)
    if not images:
        raise InputError("give at least one --image")
    check_settings(points_per_part, threshold, frames, amount, up)
    check_mesh(mesh, up)
    for image in images:
        if os.path.isdir(str(image)):
            raise InputError(f"image {image} is a folder; pass the photo file of the object with its part moved")
        if not os.path.isfile(str(image)):
            raise InputError(f"image {image} does not exist; pass the photo of the object with its part moved")
    if checkpoint and not os.path.isfile(str(checkpoint)):
        where = "is a folder" if os.path.isdir(str(checkpoint)) else "does not exist"
        raise InputError(f"checkpoint {checkpoint} {where}; pass a file written by `ca2t train`")
    boxes = check_boxes(images, boxes)
    if not str(out).lower().endswith(".glb"):
        raise InputError(f"--out {out}: the animated result is written as glTF binary; name it *.glb")
    if preview and not str(preview).lower().endswith(".png"):
        raise InputError(f"--preview {preview}: the preview is written as PNG; name it *.png")
    from ca2t_core.formats.outputs import OutputPlan, side_inputs
    plan = OutputPlan({"--mesh": mesh, "--checkpoint": checkpoint,
                       **{"--image" + (f" {k + 1}" if k else ""): im for k, im in enumerate(images)}},
                      reads=side_inputs("--mesh", mesh))
    scratch = tempfile.TemporaryDirectory(prefix="ca2t_box_") if any(b is not None for b in boxes) else nullcontext()
    with plan, scratch as scratch_dir:  # any error from here on removes every temporary and folder made
        out_tmp = plan.file("--out", out)
        json_tmp = plan.file("--json", json_path) if json_path else None
        preview_tmp = plan.file("--preview", preview) if preview else None
        urdf_tmp = plan.folder("--urdf", urdf, earlier=_earlier_urdf) if urdf else None
        mjcf_tmp = plan.folder("--mjcf", mjcf, earlier=lambda f: (f / "model.xml").is_file()) if mjcf else None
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
        s.refine = bool(refine)
        seen = boxed_photos(images, boxes, scratch_dir)  # what the network reads: grey outside a --box
        s.image_path = seen[0]
        from blender_addon import background  # importable once the add-on is enabled
        if predictor is not None:
            background.set_predictor(bpy.context, predictor)
        body = import_mesh(bpy, mesh, up)
        _call(bpy.ops.object.ca2t_transfer)
        for extra in seen[1:]:
            _call(bpy.ops.object.ca2t_add_joint, image=extra)
        from blender_addon import joints
        records = joints.joint_records(body)
        _call(bpy.ops.export_scene.ca2t_gltf, filepath=str(out_tmp))
        from ca2t_core.formats import prediction_json
        prediction = prediction_json.unpack(records[0].prediction_json)
        if boxes[0] is not None:
            prediction["box"] = list(boxes[0])
        if len(records) > 1:
            given = dict(zip(seen, (str(Path(im).resolve()) for im in images), strict=True))
            prediction["joints"] = [{"name": j.name, "part": j.part.name,
                                     "image": given.get(j.image_path, j.image_path),
                                     **({"box": list(b)} if b is not None else {}),
                                     **prediction_json.unpack(j.prediction_json)}
                                    for j, b in zip(records, boxes, strict=True)]
        if json_tmp:
            json_tmp.write_text(prediction_json.dumps(prediction))
        if urdf_tmp:
            from blender_addon import export
            export.export_urdf(bpy.context, body, str(urdf_tmp), overwrite=True, frame=urdf_frame)
        if mjcf_tmp:
            from blender_addon import export
            export.export_mjcf(bpy.context, body, str(mjcf_tmp), overwrite=True)
        if preview_tmp:  # last: it adds the predicted camera to the scene and goes to the moved frame
            write_preview(body, images[0], preview_tmp)
        written = plan.commit()
    first = records[0].part
    return {"body": body.name, "part": first.name, "part_faces": len(first.data.polygons),
            "motion": prediction["motion"], "prediction": prediction, "written": written}


def write_preview(body, photo, path) -> Path:
    """Three views side by side, written to ``path`` as PNG: the input ``photo`` (upright, as the
    network read it), the result on ``body`` rendered from its predicted camera (the scene
    ``transfer`` left in the current bpy session), and the photo with the masks refinement scored
    the hypotheses against (the moving part tinted, the object outlined; the first joint's
    overlay the add-on stored, ``blender_addon.mask_overlay``; the photo as it is,
    captioned so, where there are none: refinement off). (H + 38, 3 W + 32) for an (H, W) photo."""
    import bpy
    import numpy as np
    from PIL import Image

    from blender_addon import joints, mask_overlay, preview
    from ca2t_core.formats.image_io import read_image
    from ca2t_core.formats.photo_masks import caption
    rgb = read_image(photo)
    render = preview.render_predicted_view(bpy.context, body, size=(rgb.shape[1], rgb.shape[0]))
    records = joints.joint_records(body)
    stored = records[0].mask_preview if records else body.ca2t.mask_preview
    if stored is not None:
        overlay, words = mask_overlay.pixels(stored), stored.get(mask_overlay.CAPTION, "")
        if overlay.shape[:2] != rgb.shape[:2]:  # stored at most OVERLAY_SIDE a side
            overlay = np.asarray(Image.fromarray(overlay).resize((rgb.shape[1], rgb.shape[0]), Image.BILINEAR))
    else:
        overlay, words = rgb, caption(None)
    panels = preview.side_by_side([rgb, render, overlay], ("input photo", "transferred, predicted camera", words))
    Image.fromarray(panels).save(path, format="PNG")
    return Path(path)
