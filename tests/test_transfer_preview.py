"""``ca2t transfer --preview PNG`` writes what the demo shows: the photo, the result drawn from
the predicted camera and the photo with the masks refinement scored against (the moving part
tinted where its mask is), so a command-line user sees the answer and why it won; it never
overwrites an input and is refused up front when it cannot be a PNG."""
import subprocess
import sys

import numpy as np
import pytest

from ca2t_core.errors import InputError

import addon_support as S

pytestmark = pytest.mark.slow  # renders in Blender


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    from ca2t_core.formats.objfile import write_obj
    from ca2t_core.geometry.articulated import Mesh
    from ca2t_core.geometry.frame import canonical_to_partnet
    d = tmp_path_factory.mktemp("preview")
    mesh = S.cabinet().mesh()
    write_obj(d / "cabinet.obj", Mesh(canonical_to_partnet(mesh.vertices), mesh.faces, mesh.material_ids,
                                      mesh.materials))
    return {"obj": d / "cabinet.obj", "photo": S.write_photo(d / "photo.png", size=64, seed=3),
            "checkpoint": S.tiny_checkpoint(d / "tiny.pt", seed=1)}


def test_the_preview_is_the_photo_the_result_and_the_masks_side_by_side(inputs, tmp_path):
    pytest.importorskip("bpy")
    from PIL import Image

    from ca2t_core.formats.photo_masks import OUTLINE
    preview = tmp_path / "shown" / "preview.png"
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", "transfer", "--mesh", str(inputs["obj"]),
                           "--image", str(inputs["photo"]), "--out", str(tmp_path / "out.glb"),
                           "--preview", str(preview), "--checkpoint", str(inputs["checkpoint"])],
                          cwd=S.ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert str(preview) in proc.stdout                      # named among what was written
    with Image.open(preview) as im:
        assert im.format == "PNG"
        assert im.size == (3 * 64 + 32, 64 + 38)            # three 64 px views, margins and captions
        shown = np.asarray(im.convert("RGB"))
    photo = np.asarray(Image.open(inputs["photo"]).convert("RGB"))
    np.testing.assert_array_equal(shown[8:8 + 64, 8:8 + 64], photo)   # the photo on the left, as it is
    middle = shown[8:8 + 64, 64 + 16:2 * 64 + 16].astype(int)
    assert middle.std() > 5                                  # the render in the middle is not blank
    # The untrained network has no mask heads: the object is the photo's foreground estimate,
    # outlined; no part mask, so nothing tinted.
    right = shown[8:8 + 64, 2 * 64 + 24:3 * 64 + 24]
    assert ((right == photo).all(2) | (right == OUTLINE).all(2)).all()


def test_the_masks_panel_tints_the_photo_where_the_part_mask_is(tmp_path):
    """A wide photo (the network reads it padded to a square) and 2D heads that put the moving
    part at a known block of the square: the third view tints those photo pixels."""
    pytest.importorskip("bpy")
    from PIL import Image

    from ca2t_core.formats.objfile import write_obj
    from ca2t_core.geometry.articulated import Mesh
    from ca2t_core.geometry.frame import canonical_to_partnet
    from ca2t_headless.transfer import transfer
    mesh = S.cabinet().mesh()
    write_obj(tmp_path / "cabinet.obj", Mesh(canonical_to_partnet(mesh.vertices), mesh.faces, mesh.material_ids,
                                             mesh.materials))
    h, w = 64, 96
    photo = np.random.default_rng(4).integers(0, 256, (h, w, 3), dtype=np.uint8)
    Image.fromarray(photo).save(tmp_path / "wide.png")
    checkpoint = S.tiny_checkpoint(tmp_path / "tiny.pt", seed=1)
    part_block = (12, 18, 18, 28)
    transfer(tmp_path / "cabinet.obj", tmp_path / "wide.png", tmp_path / "o.glb", preview=tmp_path / "p.png",
             predictor=S.heads_predictor(checkpoint, (8, 24, 2, 30), part_block), checkpoint=checkpoint)
    shown = np.asarray(Image.open(tmp_path / "p.png").convert("RGB"))
    assert shown.shape == (h + 38, 3 * w + 32, 3)
    right = shown[8:8 + h, 2 * w + 24:3 * w + 24]
    tinted, part = S.tinted(right, photo), S.block_in_photo(part_block, (h, w))
    assert not (tinted & ~part).any() and tinted.sum() >= part.sum() - 4
    box = [(int(a.min()), int(a.max())) for a in np.nonzero(tinted)]
    assert box == [(int(a.min()), int(a.max())) for a in np.nonzero(part)]


def test_a_preview_on_the_photo_is_refused_and_the_photo_kept(inputs):
    from ca2t_headless.transfer import transfer
    target = inputs["photo"]
    before = target.read_bytes()
    with pytest.raises(InputError, match="--preview .* is the --image input"):
        transfer(inputs["obj"], inputs["photo"], target.with_name("never.glb"), preview=target,
                 checkpoint=inputs["checkpoint"])
    assert target.read_bytes() == before
    assert not target.with_name("never.glb").exists()


def test_a_preview_that_is_not_a_png_is_refused_before_any_work(inputs, tmp_path):
    from ca2t_headless.transfer import transfer
    with pytest.raises(InputError, match=r"--preview .*\.jpg: the preview is written as PNG"):
        transfer(inputs["obj"], inputs["photo"], tmp_path / "o.glb", preview=tmp_path / "p.jpg",
                 checkpoint=inputs["checkpoint"])
    assert list(tmp_path.iterdir()) == []
