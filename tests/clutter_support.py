"""Blender's own answer to "which pixels show the object" in a room, for ``test_clutter_render.py``.

    python tests/clutter_support.py OBJECTS_DIR OUT.npz SEED PER_OBJECT

Run in a Python with the ``bpy`` module (its own process: the render scripts' modules go on
``sys.path``). Plans ``PER_OBJECT`` samples of every object with ``--clutter 1``, renders each
as ``ca2t render`` does, then again with flat unlit colours (Workbench ``FLAT`` light, ``OBJECT``
colour): the articulated object's links pure red, the room's pieces pure blue, so a pixel is red
exactly where Blender drew the object in front of everything else. Writes, per sample, that ID
image's object pixels, the label mask and the mask without the room's distractors in the
z-buffer, and the sample's visible share.
"""
import dataclasses
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
for p in (str(ROOT), str(ROOT / "render_scripts")):
    if p not in sys.path:
        sys.path.insert(0, p)

import render_dataset  # noqa: E402
import renderer as renderer_mod  # noqa: E402
import scene as scene_mod  # noqa: E402

from ca2t_core.config import Config  # noqa: E402
from ca2t_core.data import render_plan as rp  # noqa: E402
from ca2t_core.formats.partnet import load_object  # noqa: E402

RESOLUTION = 96


def main(objects, out, seed, per_object) -> None:
    args = render_dataset.build_parser().parse_args(
        ["--objects", objects, "--out", tempfile.mkdtemp(), "--per-object", str(per_object), "--seed", str(seed),
         "--resolution", str(RESOLUTION), "--clutter", "1"])
    config = dataclasses.replace(Config(), resolution=RESOLUTION, clutter_share=1.0)
    r = render_dataset.Renderer(args, tempfile.mkdtemp())
    shading = r.scene.display.shading
    result = {"ids": [], "drawn": [], "mask": [], "mask_alone": [], "visible": [], "occluded": []}
    for name in rp.list_object_folders(objects):
        prepared = rp.PreparedObject.from_object(load_object(os.path.join(objects, name)), name, config.min_part_area)
        objscene = scene_mod.ObjectScene(r.scene, prepared)
        for k in range(per_object):
            plan = rp.plan_sample(prepared, k, seed, config, RESOLUTION)
            r.render(objscene, plan)  # as `ca2t render` renders it: builds the sample's room
            shading.light, shading.color_type = "FLAT", "OBJECT"
            for ob in objscene.objects:
                ob.color = (1.0, 0.0, 0.0, 1.0)
            for ob in r.room.objects:
                ob.color = (0.0, 0.0, 1.0, 1.0)
            rgba = renderer_mod.render_rgba(r.scene, r.tmp_dir)
            shading.light, shading.color_type = "STUDIO", "MATERIAL"
            drawn = (rgba[..., 3] > 127) & (rgba[..., 0] > 200) & (rgba[..., 2] < 60)
            mask = rp.label_mask(prepared, plan)
            result["ids"].append(plan.id)
            result["drawn"].append(drawn)
            result["mask"].append(mask)
            result["mask_alone"].append(rp.label_mask(prepared, dataclasses.replace(plan, clutter=None)))
            result["visible"].append(rp.visible_share(prepared, plan))
            result["occluded"].append(bool(plan.clutter["occluded"]))
        objscene.remove()
    np.savez(out, **{k: np.asarray(v) for k, v in result.items()})


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
