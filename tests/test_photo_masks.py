"""The masks refinement scored against come back with the prediction, on the photo's own pixels
(the network's square input padded and resized the photo; the masks undo both), with where they
came from; the overlay tints exactly the moving-part mask's pixels and outlines the object mask."""
import json

import numpy as np
import pytest

from ca2t_core.formats import image_io
from ca2t_core.formats.photo_masks import OUTLINE, PART_TINT, TINT_ALPHA, PhotoMasks, caption, draw_overlay

import addon_support as S

# ---- the overlay -------------------------------------------------------------------------------

def test_the_overlay_tints_exactly_the_moving_part_pixels():
    rng = np.random.default_rng(0)
    photo = rng.integers(0, 256, (40, 70, 3), dtype=np.uint8)
    part = np.zeros((40, 70), np.float32)
    part[5:12, 30:52] = 0.9
    part[20, 3] = 0.5          # the threshold itself is on
    part[21, 3] = 0.49         # under it is off
    out = draw_overlay(photo, part)
    on = part >= 0.5
    np.testing.assert_array_equal(out[~on], photo[~on])               # nothing else changes
    expected = np.round((1 - TINT_ALPHA) * photo[on].astype(float) + TINT_ALPHA * np.array(PART_TINT))
    np.testing.assert_array_equal(out[on], expected.astype(np.uint8))
    assert out.dtype == np.uint8 and out.shape == photo.shape


def test_the_object_mask_is_outlined_along_its_edge_inside_it():
    photo = np.full((30, 40, 3), 100, np.uint8)
    obj = np.zeros((30, 40))
    obj[5:25, 10:30] = 1.0
    out = draw_overlay(photo, None, obj, outline_width=1)
    drawn = (out != photo).any(2)
    edge = np.zeros((30, 40), bool)
    edge[5:25, 10:30] = True
    edge[6:24, 11:29] = False
    np.testing.assert_array_equal(drawn, edge)
    assert (out[edge] == OUTLINE).all()
    with pytest.raises(ValueError, match="the part mask is"):
        draw_overlay(photo, np.zeros((10, 10)))


def test_the_caption_names_the_sources():
    assert caption({"object": "model", "part": "estimator"}) == "moving part: estimator, outline: model"
    assert caption({"object": "photo", "part": None}) == "no part mask sure enough, outline: photo estimate"
    assert caption(None) == "no masks (refinement off)"


# ---- the network's square back onto the photo ---------------------------------------------------

@pytest.mark.parametrize("height, width", [(48, 96), (96, 48), (47, 101), (50, 50), (30, 200)])
def test_from_square_undoes_to_square_pixel_for_pixel(height, width, monkeypatch):
    monkeypatch.setattr(image_io, "MAX_SQUARE_SIDE", 128)  # (30, 200) is scaled before padding
    marker = np.zeros((height, width, 3), np.uint8)
    marker[height // 4:height // 2, width // 3:width // 2 + 3] = 255
    square = image_io.to_square(marker)
    back = image_io.from_square(square[..., 0] / 255.0, (height, width), size=square.shape[:2]
                                if height == width else None)
    assert back.shape == (height, width)
    if max(height, width) <= 128:   # no scaling: the crop of the padding, exactly
        np.testing.assert_array_equal(back > 0.5, marker[..., 0] > 0)
    else:                           # scaled: the marker's edges within a pixel
        assert np.abs((back > 0.5).astype(int) - (marker[..., 0] > 0)).sum() <= 2 * (height + width) // 3
        rows, cols = np.nonzero(back > 0.5)
        assert abs(rows.mean() - np.mean(range(height // 4, height // 2))) < 1.0
        assert abs(cols.mean() - np.mean(range(width // 3, width // 2 + 3))) < 1.0


def test_square_window_is_where_to_square_puts_the_photo():
    assert image_io.square_window(50, 100) == (0.0, 0.25, 1.0, 0.75)
    assert image_io.square_window(100, 50) == (0.25, 0.0, 0.75, 1.0)
    assert image_io.square_window(64, 64) == (0.0, 0.0, 1.0, 1.0)


# ---- the Predictor (the network and refinement run: slow) --------------------------------------

R = 32                       # the tiny preset's input resolution
PHOTO = (64, 128)            # (H, W): padded to 128 x 128, the photo in rows 32..95 of the square
PART_BLOCK = (12, 16, 4, 12)   # rows, columns of the map at R where the moving part is
OBJECT_BLOCK = (9, 20, 2, 22)


def block(rows_cols, value=1.0):
    m = np.zeros((R, R), np.float32)
    r0, r1, c0, c1 = rows_cols
    m[r0:r1, c0:c1] = value
    return m


def expected_photo_pixels(rows_cols, photo=PHOTO, size=None):
    """(h, w) bool: the pixels of the photo (or of its copy scaled to ``size``) whose centre,
    placed in the padded square and scaled to R, falls inside the block (worked out without the
    library's mapping)."""
    h, w = photo
    oh, ow = size or photo
    s = max(h, w)
    ys = ((np.arange(oh) + 0.5) * h / oh + (s - h) // 2) * R / s
    xs = ((np.arange(ow) + 0.5) * w / ow + (s - w) // 2) * R / s
    r0, r1, c0, c1 = rows_cols
    return ((ys >= r0) & (ys < r1))[:, None] & ((xs >= c0) & (xs < c1))[None, :]


def assert_on(mask, expected):
    """``mask`` > 0.5 is the ``expected`` region: nothing outside it, the same bounding box (a
    shift or flip by one pixel fails), all of it but the corners bilinear resampling rounds off."""
    on = mask > 0.5
    assert not (on & ~expected).any(), "mask pixels outside the region"
    box = [(int(a.min()), int(a.max())) for a in np.nonzero(on)]
    assert box == [(int(a.min()), int(a.max())) for a in np.nonzero(expected)]
    assert (on & expected).sum() >= expected.sum() - 4


@pytest.fixture(scope="module")
def predictor(tmp_path_factory):
    import torch

    from ca2t_core.model.predictor import Predictor
    torch.set_num_threads(1)
    return Predictor(S.tiny_checkpoint(tmp_path_factory.mktemp("masks") / "tiny.pt"), critic=False,
                     mask_estimator=False)


def _mesh():
    mesh = S.cabinet().mesh()
    return mesh.vertices, mesh.faces


def _photo():
    return np.random.default_rng(1).integers(0, 256, PHOTO + (3,), dtype=np.uint8)


@pytest.mark.slow
@pytest.mark.parametrize("as_file", [False, True])
def test_given_masks_come_back_on_the_photo_pixels_they_cover(predictor, as_file, tmp_path):
    from PIL import Image
    v, f = _mesh()
    photo = _photo()
    image = photo
    if as_file:
        image = tmp_path / "photo.png"
        Image.fromarray(photo).save(image)
    p = predictor.predict(image, v, f, object_mask=block(OBJECT_BLOCK), part_mask=block(PART_BLOCK))
    m = p.masks
    assert (m.object_source, m.part_source) == ("given", "given")
    assert m.photo_size == PHOTO and m.part.shape == PHOTO and m.object.shape == PHOTO
    assert_on(m.part, expected_photo_pixels(PART_BLOCK))
    assert_on(m.object, expected_photo_pixels(OBJECT_BLOCK))
    d = json.loads(json.dumps(p.to_dict()))
    assert d["masks"] == {"object": "given", "part": "given"}   # where from, not the masks


@pytest.mark.slow
def test_with_a_box_the_masks_stay_in_the_photos_frame(predictor):
    v, f = _mesh()
    p = predictor.predict(_photo(), v, f, object_mask=block(OBJECT_BLOCK), part_mask=block(PART_BLOCK),
                          box=[10, 5, 100, 60])
    assert p.masks.photo_size == PHOTO
    assert_on(p.masks.part, expected_photo_pixels(PART_BLOCK))


@pytest.mark.slow
def test_the_network_heads_masks_and_the_estimators_are_named_so(predictor, monkeypatch):
    v, f = _mesh()
    real = predictor.predict_points

    def with_heads(*args):
        pp = real(*args)
        pp.object_mask, pp.part_mask = block(OBJECT_BLOCK, 0.95), block(PART_BLOCK)
        return pp

    monkeypatch.setattr(predictor, "predict_points", with_heads)
    p = predictor.predict(_photo(), v, f)
    assert (p.masks.object_source, p.masks.part_source) == ("model", "model")
    assert_on(p.masks.part, expected_photo_pixels(PART_BLOCK))

    class Estimator:  # the moving-part estimator's answer on the whole square input
        def estimate(self, image, points, labels, pose):
            assert image.shape == (R, R, 3)
            return type("Maps", (), {"channel": lambda self, name: block((8, 12, 0, 4))})()

    monkeypatch.setattr(predictor, "_mask_estimator", Estimator())
    p = predictor.predict(_photo(), v, f)
    assert (p.masks.object_source, p.masks.part_source) == ("model", "estimator")
    assert_on(p.masks.part, expected_photo_pixels((8, 12, 0, 4)))


@pytest.mark.slow
def test_unsure_masks_are_the_ones_refinement_dropped(predictor):
    v, f = _mesh()
    p = predictor.predict(_photo(), v, f, object_mask=block(OBJECT_BLOCK, 0.3), part_mask=block(PART_BLOCK, 0.3))
    assert p.masks.part is None and p.masks.part_source is None       # not scored: not shown
    assert p.masks.object_source == "photo"                           # the foreground estimate instead
    assert p.to_dict()["masks"] == {"object": "photo", "part": None}


@pytest.mark.slow
def test_without_a_render_there_are_no_masks(predictor):
    v, f = _mesh()
    for mode in ("snap", "raw"):
        p = predictor.predict(_photo(), v, f, refine=mode, part_mask=block(PART_BLOCK))
        assert p.masks is None and "masks" not in p.to_dict()


def test_in_photo_maps_onto_the_photo_whose_square_the_predictor_was_given():
    """The add-on hands the predictor the padded square: the photo's size maps the masks back."""
    m = PhotoMasks(block(OBJECT_BLOCK), block(PART_BLOCK), "model", "model", (128, 128))
    obj, part = m.in_photo(photo_size=PHOTO)
    assert_on(part, expected_photo_pixels(PART_BLOCK))
    small_obj, small_part = m.in_photo(photo_size=PHOTO, size=(32, 64))
    assert small_part.shape == (32, 64)
    assert_on(small_part, expected_photo_pixels(PART_BLOCK, size=(32, 64)))
    with pytest.raises(ValueError, match="source is one of"):
        PhotoMasks(block(OBJECT_BLOCK), None, "network", None, (32, 32))
