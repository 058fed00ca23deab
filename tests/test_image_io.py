"""The one image loader (``ca2t_core.formats.image_io``), as the add-on reads a user's photo: EXIF
orientation applied, transparency on grey (not black), 16-bit PNGs as display values, a wide
photo padded around the object (not centre-cropped), tiny images refused with the reason."""
import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from ca2t_core.errors import InputError
from ca2t_core.formats import image_io


def _png16(path, rgb16: np.ndarray) -> None:
    """A 16-bit-per-channel RGB PNG (Pillow cannot write one)."""
    h, w, _ = rgb16.shape
    raw = b"".join(b"\0" + rgb16[y].astype(">u2").tobytes() for y in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    Path = __import__("pathlib").Path
    Path(path).write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0))
                           + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def _blender_loader():
    pytest.importorskip("bpy")
    import addon_support as S
    S.fresh_blender()
    from blender_addon import apply
    return apply.load_image_array


def test_exif_orientation_is_applied(tmp_path):
    a = np.zeros((40, 80, 3), np.uint8)
    a[:, :40] = (255, 0, 0)  # left half red, stored landscape
    im = Image.fromarray(a)
    exif = im.getexif()
    exif[0x0112] = 6  # "rotate 90 CW to view": the viewer sees it portrait, red on top
    im.save(tmp_path / "p.jpg", exif=exif, quality=95)
    rgb = image_io.read_image(tmp_path / "p.jpg")
    assert rgb.shape == (80, 40, 3)
    assert rgb[:30, :, 0].mean() > 200 and rgb[50:, :, 0].mean() < 60


def test_transparent_pixels_become_grey_not_black(tmp_path):
    a = np.zeros((64, 64, 4), np.uint8)
    a[16:48, 16:48] = (200, 30, 30, 255)  # an opaque red square on full transparency
    Image.fromarray(a, "RGBA").save(tmp_path / "cut.png")
    for load in (image_io.read_image, _blender_loader()):
        rgb = load(str(tmp_path / "cut.png"))
        np.testing.assert_array_equal(rgb[0, 0], image_io.BACKGROUND)
        np.testing.assert_array_equal(rgb[32, 32], (200, 30, 30))


def test_16_bit_png_reads_as_its_8_bit_display_values(tmp_path):
    rng = np.random.default_rng(0)
    rgb8 = rng.integers(0, 256, (48, 48, 3)).astype(np.uint8)
    _png16(tmp_path / "deep.png", rgb8.astype(np.uint16) * 257)
    for load in (image_io.read_image, _blender_loader()):
        got = load(str(tmp_path / "deep.png"))
        assert abs(float(got.mean()) - float(rgb8.mean())) < 1.0  # not darkened
        assert np.abs(got.astype(int) - rgb8).max() <= 1
    grey = (rng.integers(0, 256, (48, 48)).astype(np.uint16) * 257)
    Image.fromarray(grey.astype(np.uint16)).save(tmp_path / "grey16.png")
    got = image_io.read_image(tmp_path / "grey16.png")
    assert np.abs(got[..., 0].astype(int) - grey // 257).max() <= 1


def test_wide_photo_is_padded_around_the_object_not_cropped(tmp_path):
    a = np.full((320, 960, 3), 255, np.uint8)
    a[100:220, 20:140] = (0, 0, 255)  # the object, at the far left
    Image.fromarray(a).save(tmp_path / "wide.png")
    for load in (image_io.load_photo, _blender_loader()):
        sq = load(str(tmp_path / "wide.png"))
        assert sq.shape == (960, 960, 3)
        blue = (sq[..., 2] == 255) & (sq[..., 0] == 0)
        assert blue.sum() == 120 * 120  # all of the object is still there
        np.testing.assert_array_equal(sq[0, 0], image_io.BACKGROUND)  # padding, neutral grey
        np.testing.assert_array_equal(sq[320:640], a)  # the photo itself, untouched, centred


def test_tiny_and_broken_images_are_refused_with_the_reason(tmp_path):
    Image.fromarray(np.zeros((20, 200, 3), np.uint8)).save(tmp_path / "tiny.png")
    with pytest.raises(InputError, match="200x20 pixels; the network needs at least 32"):
        image_io.load_photo(tmp_path / "tiny.png")
    (tmp_path / "text.png").write_text("hello")
    with pytest.raises(InputError, match="cannot read the reference image"):
        image_io.load_photo(tmp_path / "text.png")
    with pytest.raises(InputError, match="does not exist"):
        image_io.load_photo(tmp_path / "none.png")


# ---- where the object is: --box and the oracle inputs ------------------------------------------

def test_grey_outside_box_keeps_the_box_and_the_photo_size():
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (60, 100, 3)).astype(np.uint8)
    out = image_io.grey_outside_box(rgb, [20, 10, 60, 40])
    assert out.shape == rgb.shape  # no crop: the camera geometry stays the photo's
    grow = 2  # 5% of the longer side (40 px) = 2 px
    keep = np.zeros((60, 100), bool)
    keep[10 - grow:40 + grow, 20 - grow:60 + grow] = True
    np.testing.assert_array_equal(out[keep], rgb[keep])
    assert (out[~keep] == image_io.BACKGROUND).all()


def test_load_photo_greys_in_photo_pixels_before_the_padding(tmp_path):
    rgb = np.full((40, 80, 3), 250, np.uint8)
    Image.fromarray(rgb).save(tmp_path / "wide.png")
    sq = image_io.load_photo(tmp_path / "wide.png", box=[50, 5, 78, 35])
    assert sq.shape == (80, 80, 3)
    # the photo sits at rows 20..59 of the square; the box (+2 px) at rows 23..56, columns 48..79
    assert (sq[25:55, 52:78] == 250).all()
    assert (sq[25:55, :46] == 128).all() and (sq[:20] == 128).all()


def test_bad_boxes_are_refused_with_the_reason():
    rgb = np.zeros((50, 70, 3), np.uint8)
    for box, message in [([10, 10, 5, 40], "top-left corner first"), ([0, 0, 71, 20], "outside the 70x50"),
                         ([-1, 0, 20, 20], "outside"), ([3, 3, 5, 30], "under 4 pixels"),
                         ([1, 2, 3], "four numbers"), ([0, 0, float("nan"), 9], "finite")]:
        with pytest.raises(InputError, match=message) as err:
            image_io.grey_outside_box(rgb, box)
        assert "\n" not in str(err.value)


def test_grey_outside_mask_keeps_the_object_and_its_edge():
    rgb = np.full((30, 30, 3), 7, np.uint8)
    mask = np.zeros((30, 30), np.uint8)
    mask[10:20, 12:15] = 2
    out = image_io.grey_outside_mask(rgb, mask, margin=1)
    kept = (out == 7).all(2)
    assert kept[9:21, 11:16].all() and kept.sum() == 12 * 5
    assert (out[~kept] == image_io.BACKGROUND).all()
    with pytest.raises(InputError, match="no object pixel"):
        image_io.grey_outside_mask(rgb, np.zeros((30, 30)))
    with pytest.raises(InputError, match="the mask of this image"):
        image_io.grey_outside_mask(rgb, np.ones((20, 30)))


def test_predictor_photo_in_box_reads_files_and_arrays_alike(tmp_path):
    from ca2t_core.model.predictor import photo_in_box
    rng = np.random.default_rng(2)
    rgb = rng.integers(0, 256, (48, 64, 3)).astype(np.uint8)
    Image.fromarray(rgb).save(tmp_path / "p.png")
    box = [8, 4, 40, 30]
    from_file = photo_in_box(tmp_path / "p.png", box)
    np.testing.assert_array_equal(from_file, image_io.load_photo(tmp_path / "p.png", box=box))
    np.testing.assert_array_equal(photo_in_box(rgb, box), from_file)
    rgba = np.concatenate([rgb, np.full((48, 64, 1), 255, np.uint8)], axis=2)
    np.testing.assert_array_equal(photo_in_box(rgba, box), from_file)
    with pytest.raises(InputError, match="outside the 64x48"):
        photo_in_box(rgb, [0, 0, 65, 10])


def _claimed_png(path, width: int, height: int) -> None:
    """A PNG of a few hundred bytes whose header claims ``width`` x ``height`` pixels."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(b"\0" * 1000)) + chunk(b"IEND", b""))


@pytest.mark.parametrize("width, height", [(100_000, 100_000), (9_000, 9_000)])
def test_an_image_claiming_too_many_pixels_is_refused_before_decoding(tmp_path, width, height):
    # 100000 x 100000 trips Pillow's own bomb check; 9000 x 9000 (81 MP) only the project's limit
    from ca2t_core.data.dataset import load_image
    _claimed_png(tmp_path / "bomb.png", width, height)
    for load in (image_io.load_photo, lambda p: load_image(p, 64)):
        with pytest.raises(InputError, match="more than 80 megapixels; scale it down"):
            load(tmp_path / "bomb.png")


def test_a_folder_as_the_photo_is_named_a_folder(tmp_path):
    with pytest.raises(InputError, match="is a folder"):
        image_io.load_photo(tmp_path)


def test_a_thin_photo_is_scaled_before_it_is_padded(tmp_path):
    a = np.full((40, 20_000, 3), 200, np.uint8)
    a[:, :100] = (0, 0, 255)        # the object at the far left
    Image.fromarray(a).save(tmp_path / "thin.png")
    sq = image_io.load_photo(tmp_path / "thin.png")
    assert sq.shape == (image_io.MAX_SQUARE_SIDE,) * 2 + (3,)   # not a 20000 x 20000 (1.2 GB) square
    s = image_io.MAX_SQUARE_SIDE
    rows = sq[s // 2 - 2:s // 2 + 2]    # the photo, 8 pixels high, centred
    assert (rows[:, 30:] == 200).all(axis=-1).mean() > 0.95
    assert (rows[:, :15, 2] > 200).all() and (rows[:, :15, 0] < 60).all()   # the object kept its place
    np.testing.assert_array_equal(sq[0, 0], image_io.BACKGROUND)
