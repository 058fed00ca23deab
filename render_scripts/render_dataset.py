"""Render a CA2T training/evaluation set headlessly.

    blender -b -P render_scripts/render_dataset.py -- --objects DIR --out DIR --per-object K --seed S
        [--resolution PX] [--shard I/N] [--engine workbench|cycles] [--samples N]
        [--magnitude-range LO HI] [--aa OFF|FXAA|5|8|11|16] [--masks] [--photo] [--clutter [P]]

Also runs in a plain Python that has the ``bpy`` module (``python render_dataset.py -- ...``);
``ca2t render`` runs it either way, restarting it every so many objects. Blender 3.4 to 5.x.

Per object the scene is built once; per image only the camera, the moving links' matrix, the
material colours, the lights and the background change; with ``--clutter`` the room of the
image (floor, walls, distractors: ``room.py``) is built before its render and removed after.
What each image shows is decided by ``ca2t_core.data.render_plan`` from ``(seed, object,
index)``; this file only carries it out.

Progress goes to stdout as lines starting with ``@ca2t`` (read by ``ca2t render``):
``@ca2t done <id>``, ``@ca2t existing <count>``, ``@ca2t failed <object>\\t<message>``.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
for p in (ROOT, HERE):  # ca2t_core (numpy-only modules) and the sibling render_scripts modules
    if p not in sys.path:
        sys.path.insert(0, p)

import bpy  # noqa: E402
import look  # noqa: E402
import renderer  # noqa: E402
import room as room_mod  # noqa: E402
import scene as scene_mod  # noqa: E402
import writer  # noqa: E402

from ca2t_core.config import Config  # noqa: E402
from ca2t_core.data import render_plan as rp  # noqa: E402
from ca2t_core.errors import CA2TError  # noqa: E402

PROTOCOL = "@ca2t"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="render_dataset.py", description=__doc__.split("\n\n")[0])
    rp.add_render_arguments(p)
    p.add_argument("--range", default=None, metavar="A:B",
                   help="only objects A..B-1 of this shard's sorted list (used by `ca2t render`)")
    p.add_argument("--no-splits", action="store_true", help="do not write splits.json at the end")
    return p


def script_argv(argv: list) -> list:
    """The arguments after ``--`` (Blender passes its own before it), else all but the program."""
    return argv[argv.index("--") + 1:] if "--" in argv else argv[1:]


def emit(*parts) -> None:
    print(PROTOCOL, *parts, flush=True)


class Renderer:
    """One Blender scene for a whole run: camera, lights and render settings made once."""

    def __init__(self, args, tmp_dir: str):
        scene_mod.reset_blender()
        self.scene = bpy.context.scene
        self.args = args
        self.tmp_dir = tmp_dir
        renderer.configure(self.scene, args.engine, args.resolution, args.samples, args.aa)
        self.camera = scene_mod.Camera(self.scene)
        if args.engine == "workbench":
            self.lights = look.WorkbenchLights(self.scene, tmp_dir)
        else:
            self.lights = look.CyclesLights(self.scene, rp.MAX_LIGHTS)
        self.ground = look.ground_plane(self.scene) if getattr(args, "photo", False) else None
        self.render_info = {"engine": args.engine, "samples": args.samples if args.engine == "cycles" else 0,
                            "aa": args.aa if args.engine == "workbench" else ""}
        if self.ground is not None:
            self.render_info["photo"] = True
        self.room = room_mod.Room(self.scene)

    def render(self, objscene, plan):
        """(H, W, 4) uint8 RGBA of one planned sample, transparent film."""
        self.camera.set_pose(plan.pose)
        objscene.set_motion(set(plan.moving_links), plan.motion_matrix())
        look.apply_materials(objscene, plan.look["materials"])
        if self.args.engine == "workbench":
            self.lights.apply(plan.look["lights"], plan.look["specular"])
        else:
            self.lights.apply(plan.look["lights"], self.camera.rotation())
        if plan.clutter is not None:
            self.room.build(plan.clutter)
        else:
            self.room.remove()
        if self.ground is not None:
            # the object stands on the plane: its lowest articulated point (a door hinged at the
            # bottom may swing below the rest state's floor)
            low = min(objscene.lowest(plan)) - 1e-3
            self.ground.location = (0.0, 0.0, low)
            # a camera below the floor would see the plane's underside hide the object
            self.ground.hide_render = bool(plan.pose.location()[2] < low + 0.05) or plan.clutter is not None
            look.photo_light(self.lights, plan.look["lights"])
            look.bump_materials(objscene)
        return renderer.render_rgba(self.scene, self.tmp_dir)


def finish_sample(samples_dir: str, prepared, plan, rgba, render_info: dict, masks: bool) -> str:
    """Background, blur, noise, PNG encoding and the atomic commit of one rendered sample.

    Runs on a writer thread while Blender renders the next image: numpy and zlib release the GIL.
    """
    rgb = rp.composite(rgba, plan.look, rp.derive_seed(plan.seed, "noise"))
    # photo-like renders hold shadows in the alpha, a room covers it all: the mask is then the
    # rasterized triangles alone
    alpha = None if render_info.get("photo") or plan.clutter is not None else rgba[..., 3]
    mask = rp.label_mask(prepared, plan, alpha) if masks or plan.clutter is not None else None
    extra = {}
    if plan.clutter is not None:
        # where the object is in a busy image (the oracle box of evaluation); the mask of a room
        # is the z-buffer alone, numpy, so the JSON is the same whichever Blender renders it
        extra = {"object_box": rp.object_box(mask), "visible_share": rp.visible_share(prepared, plan)}
    writer.commit_sample(samples_dir, plan.id, rgb, rp.ground_truth_json(plan, render_info, extra),
                         mask if masks else None)
    return plan.id


def render_objects(args) -> list:
    """Render every unfinished sample of this process's objects; returns [(object, message)]
    for the objects that could not be rendered."""
    from ca2t_core.formats.partnet import load_object

    config = dataclasses.replace(Config(), resolution=args.resolution,
                                 magnitude_range=tuple(args.magnitude_range),
                                 joint_swap_share=float(args.joint_swap),
                                 clutter_share=float(args.clutter))
    shard_i, shard_n = rp.parse_shard(args.shard)
    names = rp.shard_objects(rp.list_object_folders(args.objects), shard_i, shard_n)
    if args.range:
        a, b = (int(x) if x else None for x in args.range.split(":"))
        names = names[a:b]
    samples_dir = os.path.join(args.out, "samples")
    os.makedirs(samples_dir, exist_ok=True)
    listing = set(os.listdir(samples_dir))
    failures, renderer_, pending = [], None, None
    tmp_dir = tempfile.mkdtemp(prefix="ca2t_render_")
    pool = ThreadPoolExecutor(max_workers=1)
    try:
        for name in names:
            ids = [rp.sample_id(name, k) for k in range(args.per_object)]
            writer.remove_stale_temporaries(samples_dir, set(ids), listing)
            todo = [k for k, sid in enumerate(ids) if not writer.sample_done(samples_dir, sid, args.masks, listing)]
            if len(todo) < len(ids):
                emit("existing", len(ids) - len(todo))
            if not todo and rp.object_files_done(args.out, name):
                continue
            try:
                obj = load_object(os.path.join(args.objects, name))
                prepared = rp.PreparedObject.from_object(obj, name, config.min_part_area)
                if not rp.object_files_done(args.out, name):
                    rp.write_object_files(args.out, prepared, args.seed)
                if args.all_joints:  # the swap set: one image per (part, allowed joint) pair
                    todo = [k for k in todo if k < len(rp.joint_pairs(prepared, args.seed))]
                plans = [rp.plan_sample(prepared, k, args.seed, config, args.resolution, args.all_joints)
                         for k in todo]
            except (CA2TError, ValueError) as exc:
                failures.append((name, str(exc)))
                emit("failed", f"{name}\t{exc}".replace("\n", " "))
                continue
            if not plans:
                continue
            if renderer_ is None:
                renderer_ = Renderer(args, tmp_dir)
            objscene = scene_mod.ObjectScene(renderer_.scene, prepared, os.path.join(args.objects, name))
            try:
                for plan in plans:
                    rgba = renderer_.render(objscene, plan)
                    if pending is not None:  # at most one sample in flight: bounded memory
                        emit("done", pending.result())
                    pending = pool.submit(finish_sample, samples_dir, prepared, plan, rgba, renderer_.render_info,
                                          args.masks)
            finally:
                objscene.remove()
        if pending is not None:
            emit("done", pending.result())
    finally:
        pool.shutdown(wait=True)
        shutil.rmtree(tmp_dir, ignore_errors=True)
    return failures


def main(argv: list) -> int:
    args = build_parser().parse_args(script_argv(argv))
    if args.per_object < 1:
        print("render_dataset.py: --per-object must be at least 1", file=sys.stderr)
        return 2
    start = time.time()
    try:
        failures = render_objects(args)
        if not args.no_splits:
            rp.write_splits(args.out, args.seed)
    except CA2TError as exc:
        print(f"render_dataset.py: error: {exc}", file=sys.stderr)
        return 1
    for name, message in failures:
        print(f"render_dataset.py: skipped {name}: {message}", file=sys.stderr)
    print(f"render_dataset.py: finished in {time.time() - start:.1f} s, {len(failures)} object(s) skipped",
          flush=True)
    return 0


if __name__ == "__main__":
    code = main(sys.argv)
    sys.stdout.flush()
    if code:
        sys.exit(code)
