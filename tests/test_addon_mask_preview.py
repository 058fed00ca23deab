"""The Photo Masks panel shows the photo with the masks refinement scored against, so the user
sees why the answer won: after a transfer the result holds that overlay as an image packed into
the .blend (nothing written beside the user's files), each joint its own; it is there after the
file is reopened, goes with Refine off, and the moving part's tint sits on the photo pixels the
mask covers (the network read a padded square of the wide photo; the overlay undoes that)."""
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402

PHOTO = (64, 96)                         # (H, W): wide, padded to 96 x 96 for the network
PART_BLOCK, OBJECT_BLOCK = (14, 20, 6, 14), (10, 24, 4, 28)   # rows, columns of the 32 px input


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from PIL import Image
    d = tmp_path_factory.mktemp("maskview")
    photo_dir = d / "photos"
    photo_dir.mkdir()
    rgb = np.random.default_rng(2).integers(0, 256, PHOTO + (3,), dtype=np.uint8)
    Image.fromarray(rgb).save(photo_dir / "wide.png")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": photo_dir / "wide.png", "rgb": rgb}


@pytest.fixture(scope="module")
def predictor(files):
    return S.heads_predictor(files["checkpoint"], OBJECT_BLOCK, PART_BLOCK)


def _transfer(files, predictor, refine=True):
    return S.transferred_cabinet(files["checkpoint"], files["photo"], predictor=predictor, refine=refine)


class _Layout:
    """Records a panel's template_icon and label calls."""

    def __init__(self, rows):
        self.rows = rows

    def column(self, **_):
        return self

    row = column

    def template_icon(self, icon_value=0, **_):
        self.rows.append(("icon", icon_value))

    def label(self, text="", **_):
        self.rows.append(("label", text))

    def __getattr__(self, name):
        return lambda *a, **k: SimpleNamespace()


def _panel_rows():
    from blender_addon import panels
    rows = []
    panels.VIEW3D_PT_ca2t_masks.draw(SimpleNamespace(layout=_Layout(rows)), bpy.context)
    return rows


def test_the_panel_shows_the_overlay_packed_into_the_blend_with_the_part_where_the_mask_is(files, predictor, tmp_path):
    from blender_addon import mask_overlay
    from ca2t_core.formats.photo_masks import OUTLINE
    before = sorted(p.name for p in files["photo"].parent.iterdir())
    body = _transfer(files, predictor)
    r = body.ca2t
    image = r.mask_preview
    assert image is not None and r.joints[0].mask_preview == image         # the joint's record holds it
    assert image.packed_file is not None and image.filepath == ""         # in the .blend, on no disk
    assert tuple(image.size) == (PHOTO[1], PHOTO[0])                       # the photo's frame, not the square
    shown = mask_overlay.pixels(image)
    part = S.block_in_photo(PART_BLOCK, PHOTO)
    tinted = S.tinted(shown, files["rgb"])
    assert not (tinted & ~part).any()                                      # no tint off the mask
    assert tinted.sum() >= part.sum() - 4                                  # all of it but its corners
    box = [(int(a.min()), int(a.max())) for a in np.nonzero(tinted)]
    assert box == [(int(a.min()), int(a.max())) for a in np.nonzero(part)]   # not shifted, not flipped
    assert (shown == OUTLINE).all(2).any()                                 # the object outlined
    rows = _panel_rows()
    assert ("icon", image.preview.icon_id) in rows
    assert ("label", "moving part: model, outline: model") in rows
    assert sorted(p.name for p in files["photo"].parent.iterdir()) == before  # nothing beside the photo

    blend, name = tmp_path / "scene.blend", body.name
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    body = bpy.data.objects[name]
    image = body.ca2t.mask_preview
    assert image is not None and image.packed_file is not None
    np.testing.assert_array_equal(mask_overlay.pixels(image), shown)    # reopened, the same picture
    bpy.context.view_layer.objects.active = body
    assert ("icon", image.preview.icon_id) in _panel_rows()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.blend"]  # no image file next to it


def test_refine_off_shows_none_transfer_again_drops_the_old_one_toggling_a_part_keeps_it(files, predictor):
    body = _transfer(files, predictor)
    old = body.ca2t.mask_preview.name
    bpy.context.scene.ca2t.refine = False
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    assert body.ca2t.mask_preview is None
    assert old not in bpy.data.images                                     # the earlier result's went with it
    assert _panel_rows() == [("label", "None (Refine was off)")]
    bpy.context.scene.ca2t.refine = True
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    overlay = body.ca2t.mask_preview
    assert overlay is not None
    still = next(item.index for item in body.ca2t.parts if not item.moving)
    assert bpy.ops.object.ca2t_toggle_part(index=still) == {"FINISHED"}   # split again, no network run
    assert body.ca2t.mask_preview == overlay and body.ca2t.joints[0].mask_preview == overlay
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    assert body.ca2t.mask_preview is None


def test_each_joint_keeps_the_overlay_of_its_own_photo(files, predictor, tmp_path):
    from PIL import Image

    from blender_addon import mask_overlay
    body = _transfer(files, predictor)
    second = np.random.default_rng(5).integers(0, 256, (48, 80, 3), dtype=np.uint8)
    Image.fromarray(second).save(tmp_path / "second.png")
    assert bpy.ops.object.ca2t_add_joint("EXEC_DEFAULT", True, image=str(tmp_path / "second.png")) == {"FINISHED"}
    r = body.ca2t
    first, other = (j.mask_preview for j in r.joints)
    assert first is not None and other is not None and first != other
    assert tuple(other.size) == (80, 48)                                   # the second photo's frame
    tinted = S.tinted(mask_overlay.pixels(other), second)                # drawn over the second photo
    assert tinted.any() and not (tinted & ~S.block_in_photo(PART_BLOCK, (48, 80))).any()
    assert bpy.ops.object.ca2t_select_joint(index=0) == {"FINISHED"}
    assert r.mask_preview == first                                         # the panel shows the edited joint's
    assert bpy.ops.object.ca2t_select_joint(index=1) == {"FINISHED"}
    assert r.mask_preview == other
