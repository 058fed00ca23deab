"""The photo settings' Object Box: with Use Object Box on, the photo that Transfer and Add Joint
from Photo hand the predictor is grey outside the box (and its small margin), in the photo's own
pixels, as ``ca2t transfer --box`` does; a box outside the photo or with no area is refused with
a message before anything in the scene changes, and the predictor is never called."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402

BOX = (30, 8, 70, 56)  # X0 Y0 X1 Y1 in the 96 x 64 photo: the middle, away from every edge


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from PIL import Image
    d = tmp_path_factory.mktemp("object_box")
    rng = np.random.default_rng(0)
    # A wide photo (padded to a square for the network) with no grey pixel anywhere.
    photo = rng.integers(140, 255, size=(64, 96, 3), dtype=np.uint8)
    Image.fromarray(photo).save(d / "wide.png")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": d / "wide.png",
            "second": S.write_photo(d / "second.png", seed=3)}


class Recording:
    """The real predictor, keeping a copy of every image it is handed."""

    def __init__(self, real):
        self.real, self.images = real, []

    def predict(self, image, *args, **kw):
        self.images.append(np.array(image, copy=True))
        return self.real.predict(image, *args, **kw)


@pytest.fixture
def recording(files):
    from blender_addon import background
    S.fresh_blender(files["checkpoint"])
    predictor = Recording(background.get_predictor(bpy.context))
    background.set_predictor(bpy.context, predictor)
    yield predictor
    background._PREDICTORS.clear()


def _cabinet():
    return S.active_cabinet()


def _use_box(photo, box):
    s = bpy.context.scene.ca2t
    s.image_path = str(photo)
    s.use_object_box = True
    s.object_box = box


def _assert_grey_outside(received, photo, box):
    """``received`` is the photo padded to a square, grey outside ``box`` widened by its margin,
    the photo's own pixels inside."""
    from ca2t_core.formats import image_io
    rgb = image_io.read_image(photo)
    h, w = rgb.shape[:2]
    top = (w - h) // 2  # the wide photo sits in the middle rows of the square
    assert received.shape == (w, w, 3)
    x0, y0, x1, y1 = box
    grow = max(2, round(image_io.BOX_MARGIN * max(x1 - x0, y1 - y0)))
    inside = np.zeros((w, w), bool)
    inside[top + y0 - grow:top + y1 + grow, x0 - grow:x1 + grow] = True
    assert (received[~inside] == image_io.BACKGROUND).all(), "a pixel outside the box is not grey"
    np.testing.assert_array_equal(received[top + y0 - grow:top + y1 + grow, x0 - grow:x1 + grow],
                                  rgb[y0 - grow:y1 + grow, x0 - grow:x1 + grow])
    assert (rgb != image_io.BACKGROUND).any(axis=2).all(), "the photo itself has no grey pixel"


def test_transfer_hands_the_predictor_the_photo_grey_outside_the_box(recording, files):
    from ca2t_core.formats import image_io
    body = _cabinet()
    bpy.context.scene.ca2t.image_path = str(files["photo"])
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}   # the box is off: the whole photo
    np.testing.assert_array_equal(recording.images[-1], image_io.load_photo(files["photo"]))
    _use_box(files["photo"], BOX)
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}   # Transfer Again, with the box
    assert len(recording.images) == 2 and body.ca2t.role == "BODY"
    _assert_grey_outside(recording.images[-1], files["photo"], BOX)


def test_add_joint_hands_the_predictor_its_photo_grey_outside_the_box(recording, files):
    body = _cabinet()
    bpy.context.scene.ca2t.image_path = str(files["second"])
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    _use_box(files["photo"], BOX)
    assert bpy.ops.object.ca2t_add_joint() == {"FINISHED"}
    assert len(body.ca2t.joints) == 2
    _assert_grey_outside(recording.images[-1], files["photo"], BOX)


def _scene_state():
    return (sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes),
            sorted(o.ca2t.role for o in bpy.data.objects))


@pytest.mark.parametrize("box, words", [
    ((30, 8, 97, 56), "reaches outside the 96x64 photo"),
    ((0, 0, 40, 65), "reaches outside the 96x64 photo"),
    ((0, 0, 0, 0), "give the top-left corner first"),
    ((50, 10, 20, 40), "give the top-left corner first"),
    ((10, 10, 12, 40), "is under 4 pixels a side"),
], ids=["past the right edge", "past the bottom", "empty", "corners swapped", "too thin"])
def test_a_bad_box_is_refused_and_nothing_changes(recording, files, box, words):
    _cabinet()
    _use_box(files["photo"], box)
    before = _scene_state()
    with pytest.raises(RuntimeError, match=f"Object Box .*{words}"):
        bpy.ops.object.ca2t_transfer()
    assert _scene_state() == before and recording.images == []


def test_a_bad_box_refuses_add_joint_and_the_result_stays(recording, files):
    body = _cabinet()
    bpy.context.scene.ca2t.image_path = str(files["second"])
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    before, calls = _scene_state(), len(recording.images)
    _use_box(files["photo"], (0, 0, 200, 40))
    with pytest.raises(RuntimeError, match="Object Box .*reaches outside the 96x64 photo"):
        bpy.ops.object.ca2t_add_joint()
    assert _scene_state() == before and len(recording.images) == calls and len(body.ca2t.joints) == 1


def test_the_box_is_drawn_with_the_photo_settings(recording):
    from types import SimpleNamespace

    from blender_addon import panels

    class Layout:
        def __init__(self, rows):
            self.rows = rows

        def __getattr__(self, name):
            if name in ("column", "row", "box", "split"):
                return lambda *a, **kw: self
            if name == "prop":
                return lambda data, prop, **kw: self.rows.append(prop)
            return lambda *a, **kw: SimpleNamespace()

    rows = []
    panels.VIEW3D_PT_ca2t_transfer.draw(SimpleNamespace(layout=Layout(rows)), bpy.context)
    assert rows.index("image_path") < rows.index("use_object_box") < rows.index("object_box") < rows.index("refine")
