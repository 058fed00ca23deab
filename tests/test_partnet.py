"""PartNet-Mobility folders: loading a genuine object, writing and reading back, malformed folders."""
import math
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from ca2t_core.errors import ObjectFolderError
from ca2t_core.formats.objfile import read_obj
from ca2t_core.formats.partnet import load_object, write_object
from ca2t_core.geometry.articulated import ArticulatedObject, Joint, Link, Material, Mesh
from ca2t_core.geometry.frame import partnet_to_canonical

from shared_fixture import FIXTURE  # noqa: E402

needs_fixture = pytest.mark.skipif(not FIXTURE.is_dir(),
                                   reason="PartNet-Mobility fixture not available")


@pytest.fixture(scope="module")
def bottle():
    return load_object(FIXTURE)


def _box(lo, hi) -> Mesh:
    """Axis-aligned box (8 vertices, 12 triangles) from corner ``lo`` to ``hi``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]]
                  for i in range(8)])
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    return Mesh(v, f, np.zeros(12, np.int32), [Material("paint", (0.6, 0.3, 0.1), 0.4)])


def _cabinet() -> ArticulatedObject:
    """A cabinet frame with a door hinged on its left edge (canonical frame: front faces -Y)."""
    body = Link("frame", _box((-0.5, -0.2, 0.0), (0.5, 0.2, 1.2)), None, "cabinet_frame")
    door = Link("door", _box((-0.5, -0.25, 0.05), (0.5, -0.2, 1.15)), "frame", "door")
    hinge = Joint("hinge", "revolute", "frame", "door", np.array([0.0, 0.0, 1.0]),
                  np.array([-0.5, -0.2, 0.0]), 0.0, math.pi / 2)
    return ArticulatedObject("cabinet", "StorageFurniture", [body, door], [hinge], {"source": "test"})


def _folder_bytes(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _assert_same_object(a: ArticulatedObject, b: ArticulatedObject, names=None):
    names = names or {link.name: link.name for link in a.links}
    assert b.category == a.category
    assert sorted(link.name for link in b.links) == sorted(names.values())
    for la in a.links:
        lb = b.link(names[la.name])
        assert lb.parent == (names[la.parent] if la.parent else None)
        assert lb.label == la.label
        np.testing.assert_allclose(lb.mesh.vertices[lb.mesh.faces],
                                   la.mesh.vertices[la.mesh.faces], atol=2e-6)
        ka = [(m.diffuse, m.roughness, m.opacity) for m in (la.mesh.materials[i] for i in la.mesh.material_ids)]
        kb = [(m.diffuse, m.roughness, m.opacity) for m in (lb.mesh.materials[i] for i in lb.mesh.material_ids)]
        np.testing.assert_allclose(np.array([[*d, r, o] for d, r, o in kb]),
                                   np.array([[*d, r, o] for d, r, o in ka]), atol=1e-5)
    assert len(b.joints) == len(a.joints)
    for ja in a.joints:
        jb = b.joints_of(names[ja.child])[a.joints_of(ja.child).index(ja)]
        assert (jb.type, jb.parent) == (ja.type, names[ja.parent])
        np.testing.assert_allclose(jb.axis, ja.axis, atol=1e-9)
        np.testing.assert_allclose(jb.origin, ja.origin, atol=1e-9)
        assert (jb.lower, jb.upper) == pytest.approx((ja.lower, ja.upper), abs=1e-9)


# ---- the genuine PartNet-Mobility bottle --------------------------------------------------------

@needs_fixture
def test_bottle_links_labels_and_category(bottle):
    assert bottle.category == "Bottle"
    assert bottle.meta["model_id"] == "6b8b2cb01c376064c8724d5673a063a6"
    assert [link.name for link in bottle.links] == ["link_0", "link_1"]
    body, lid = bottle.link("link_1"), bottle.link("link_0")
    assert (body.parent, lid.parent) == (None, "link_1")
    assert (body.label, lid.label) == ("bottle_body", "rotation_lid")
    # both body visuals merged into the body's mesh, their names kept
    assert [v for v, _ in body.visuals] == ["body-5", "neck-6"]
    n_body = sum(len(read_obj(FIXTURE / "textured_objs" / f, FIXTURE).faces)
                 for f in ("original-3.obj", "original-1.obj"))
    assert len(body.mesh.faces) == n_body
    assert [v for v, _ in lid.visuals] == ["lid-7"]


@needs_fixture
def test_forward_kinematics_reproduces_partnet_to_canonical(bottle):
    # The root rpy + visual and joint offsets + Rz(90) must equal (x, y, z) -> (x, -z, y) of the
    # raw mesh files: the lid's joint origin and its visual offset cancel.
    for link, files in (("link_1", ["original-3.obj", "original-1.obj"]),
                        ("link_0", ["original-2.obj"])):
        raw = [read_obj(FIXTURE / "textured_objs" / f, FIXTURE) for f in files]
        expect = np.concatenate([partnet_to_canonical(m.vertices)[m.faces] for m in raw])
        mesh = bottle.link(link).mesh
        np.testing.assert_allclose(mesh.vertices[mesh.faces], expect, atol=1e-12)


@needs_fixture
def test_bottle_is_upright_in_the_canonical_frame(bottle):
    lo, hi = bottle.bounds()
    size = hi - lo
    assert size[2] > 1.5 * max(size[0], size[1])
    # the lid sits on top of the body
    assert bottle.link("link_0").mesh.vertices[:, 2].min() > bottle.link("link_1").mesh.vertices[:, 2].mean()


@needs_fixture
def test_lid_screw_joint_from_helper_link(bottle):
    slide, turn = bottle.joints_of("link_0")
    assert (slide.name, slide.type, slide.parent) == ("joint_2", "prismatic", "link_1")
    assert (turn.name, turn.type, turn.parent) == ("joint_0", "continuous", "link_1")
    assert len(bottle.joints) == 2
    for j in (slide, turn):
        assert abs(j.axis[2]) == pytest.approx(1.0)
    # one vertical line: same direction, origin difference along it
    assert abs(np.dot(slide.axis, turn.axis)) == pytest.approx(1.0)
    assert np.linalg.norm(np.cross(turn.origin - slide.origin, turn.axis)) < 1e-9
    # the axis passes through the lid's rotation centre (PartNet origin (x, z) = (-0.00547, -0.00106))
    np.testing.assert_allclose(turn.origin[:2], [-0.005474442099535147, 0.001057485751011103])
    # raw limits: prismatic range not containing the rest pose; continuous is a full turn
    assert (slide.lower, slide.upper) == pytest.approx((-0.108, -0.008))
    assert (turn.lower, turn.upper) == pytest.approx((-math.pi, math.pi))


@needs_fixture
def test_lid_motion_lifts_it_straight_along_the_axis(bottle):
    slide, turn = bottle.joints_of("link_0")
    lid = bottle.link("link_0").mesh
    moved = bottle.mesh({"link_0": slide.motion(slide.lower)})     # links in order: lid first
    shift = moved.vertices[:len(lid.vertices)] - lid.vertices
    np.testing.assert_array_equal(moved.vertices[len(lid.vertices):],
                                  bottle.link("link_1").mesh.vertices)
    np.testing.assert_allclose(shift, np.tile(slide.lower * slide.axis, (len(shift), 1)), atol=1e-12)
    # turning keeps every lid point at its distance from the vertical axis
    turned = turn.motion(1.0).matrix()
    p = lid.vertices @ turned[:3, :3].T + turned[:3, 3]
    r0 = np.linalg.norm(np.cross(lid.vertices - turn.origin, turn.axis), axis=1)
    r1 = np.linalg.norm(np.cross(p - turn.origin, turn.axis), axis=1)
    np.testing.assert_allclose(r1, r0, atol=1e-12)
    assert np.abs(p - lid.vertices).max() > 0.01


@needs_fixture
def test_bottle_write_read_round_trip(bottle, tmp_path):
    mapping = write_object(bottle, tmp_path / "b")
    assert mapping == {"link_0": "link_0", "link_1": "link_1"}
    back = load_object(tmp_path / "b")
    _assert_same_object(bottle, back)
    assert [j.name for j in back.joints] == ["joint_2", "joint_0"]
    assert back.link("link_1").visuals == bottle.link("link_1").visuals
    assert back.meta == bottle.meta
    urdf = (tmp_path / "b" / "mobility.urdf").read_text()
    assert 'rpy="1.570796326794897 0 -1.570796326794897"' in urdf
    assert '<link name="base"/>' in urdf and '<link name="link_0_helper"/>' in urdf
    sem = (tmp_path / "b" / "semantics.txt").read_text().splitlines()
    assert sem == ["link_0 slider+ rotation_lid", "link_1 free bottle_body"]


@needs_fixture
def test_writing_twice_gives_identical_bytes(bottle, tmp_path):
    # the folder name is the object's name (the URDF robot name), so keep it
    out = [tmp_path / k / bottle.name for k in ("one", "two", "three")]
    write_object(bottle, out[0])
    write_object(bottle, out[1])
    write_object(load_object(out[0]), out[2])
    one = _folder_bytes(out[0])
    assert one == _folder_bytes(out[1])
    assert one == _folder_bytes(out[2])                     # a written object is a fixed point
    assert not list(tmp_path.glob("*/.*"))                  # no temporary folders left behind


@needs_fixture
def test_cross_check_disagreement_warns_and_urdf_wins(tmp_path):
    shutil.copytree(FIXTURE, tmp_path / "o")
    j = tmp_path / "o" / "mobility_v2.json"
    # the json makes the static body a slider: the URDF's fixed body wins
    j.write_text(j.read_text().replace('"joint":"free"', '"joint":"slider"'))
    with pytest.warns(UserWarning, match="link_1 is a 'slider' here"):
        obj = load_object(tmp_path / "o")
    assert obj.joints_of("link_1") == [] and obj.link("link_1").parent is None
    assert [j.type for j in obj.joints_of("link_0")] == ["prismatic", "continuous"]


# ---- a hand-built door: names mapped, hinge kept ------------------------------------------------

def test_door_hinge_survives_write_and_reload(tmp_path):
    cab = _cabinet()
    names = write_object(cab, tmp_path / "cab")
    assert names == {"frame": "link_0", "door": "link_1"}
    back = load_object(tmp_path / "cab")
    _assert_same_object(cab, back, names)
    assert back.meta == {"source": "test"} and back.category == "StorageFurniture"
    (hinge,) = back.joints
    door = back.link("link_1").mesh.vertices
    m = hinge.motion(1.2).matrix()
    moved = door @ m[:3, :3].T + m[:3, 3]
    # the door's vertices on the hinge line stay where they are, the far edge swings out
    on_axis = np.linalg.norm(np.cross(door - hinge.origin, hinge.axis), axis=1) < 1e-9
    assert on_axis.sum() == 2
    np.testing.assert_allclose(moved[on_axis], door[on_axis], atol=1e-9)
    assert np.linalg.norm(moved - door, axis=1).max() > 1.0
    # and it moves exactly as the original joint moves the original door
    orig = cab.mesh({"door": cab.joints[0].motion(1.2)}).vertices[8:]
    np.testing.assert_allclose(moved, orig, atol=2e-6)
    sem = (tmp_path / "cab" / "semantics.txt").read_text()
    assert sem == "link_0 free cabinet_frame\nlink_1 hinge door\n"


def test_nested_and_multi_joint_links_round_trip(tmp_path):
    # a drawer sliding out of the cabinet, a knob turning on the drawer (its joint frame hangs
    # from a moving link) and a lid with three joints in one chain (two helper links)
    cab = _cabinet()
    cab.links += [Link("drawer", _box((-0.4, -0.3, 0.2), (0.4, 0.1, 0.5)), "frame", "drawer"),
                  Link("knob", _box((-0.05, -0.4, 0.3), (0.05, -0.3, 0.4)), "drawer", "knob"),
                  Link("lid", _box((-0.5, -0.2, 1.2), (0.5, 0.2, 1.3)), "frame", "lid")]
    z, y = np.array([0.0, 0, 1]), np.array([0.0, -1, 0])
    cab.joints += [Joint("slide", "prismatic", "frame", "drawer", y, np.array([0, -0.3, 0.35]), 0, 0.3),
                   Joint("turn", "revolute", "drawer", "knob", y, np.array([0, -0.35, 0.35]), -1, 1),
                   Joint("lift", "prismatic", "frame", "lid", z, np.array([0.1, 0, 1.2]), 0, 0.1),
                   Joint("tilt", "revolute", "frame", "lid", np.array([1.0, 0, 0]),
                         np.array([0, 0.2, 1.2]), 0, 1.0),
                   Joint("spin", "continuous", "frame", "lid", z, np.array([0, 0, 1.25]),
                         -math.pi, math.pi)]
    names = write_object(cab, tmp_path / "cabinet")
    back = load_object(tmp_path / "cabinet")
    _assert_same_object(cab, back, names)
    lid = names["lid"]
    assert [j.type for j in back.joints_of(lid)] == ["prismatic", "revolute", "continuous"]
    urdf = (tmp_path / "cabinet" / "mobility.urdf").read_text()
    assert f'<link name="{lid}_helper"/>' in urdf and f'<link name="{lid}_helper_2"/>' in urdf
    # the knob's axis rides on the drawer: moving both keeps the knob centred on its axis
    knob = back.link(names["knob"]).mesh.vertices
    slide, turn = back.joints_of(names["drawer"])[0], back.joints_of(names["knob"])[0]
    moved = back.mesh({names["drawer"]: slide.motion(0.2), names["knob"]: turn.motion(0.5)})
    start = sum(len(link.mesh.vertices) for link in back.links[:back.links.index(back.link(names["knob"]))])
    centre = moved.vertices[start:start + len(knob)].mean(0)
    np.testing.assert_allclose(centre, knob.mean(0) + 0.2 * slide.axis, atol=1e-9)


def test_rigidly_attached_link_is_merged_into_its_parent(tmp_path):
    cab = _cabinet()
    cab.links.append(Link("handle", _box((0.3, -0.3, 0.5), (0.4, -0.25, 0.7)), "door", "handle"))
    write_object(cab, tmp_path / "cabinet")
    back = load_object(tmp_path / "cabinet")
    assert [link.name for link in back.links] == ["link_0", "link_1"]
    door = back.link("link_1")
    assert [v for v, _ in door.visuals] == ["door", "handle"]
    assert len(door.mesh.faces) == 24
    assert back.joints[0].child == "link_1"


def test_texture_and_uvs_are_written_with_the_object(tmp_path):
    cab = _cabinet()
    img = tmp_path / "wood.png"
    img.write_bytes(b"\x89PNG fake")
    door = cab.link("door").mesh
    door.materials = [Material("wood", (1, 1, 1), 0.7, 1.0, str(img))]
    door.uvs = np.random.default_rng(0).random((len(door.faces), 3, 2)).astype(np.float32)
    out = tmp_path / "cabinet"                              # folder name = object name
    write_object(cab, out)
    back = load_object(out).link("link_1").mesh
    assert back.materials[0].texture == "textured_objs/images/wood.png"
    assert (out / "textured_objs" / "images" / "wood.png").read_bytes() == img.read_bytes()
    np.testing.assert_allclose(back.uvs, door.uvs, atol=1e-6)
    # rewriting the loaded object finds the texture through `source`
    again = tmp_path / "again" / "cabinet"
    write_object(load_object(out), again, source=out)
    assert _folder_bytes(again) == _folder_bytes(out)


def test_existing_folder_is_not_replaced_without_overwrite(tmp_path):
    out = tmp_path / "cab"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ObjectFolderError, match="not empty"):
        write_object(_cabinet(), out)
    assert (out / "notes.txt").read_text() == "mine"
    write_object(_cabinet(), out, overwrite=True)
    assert not (out / "notes.txt").exists() and (out / "mobility.urdf").is_file()
    (tmp_path / "empty").mkdir()
    write_object(_cabinet(), tmp_path / "empty")            # an empty folder is fine
    assert (tmp_path / "empty" / "mobility.urdf").is_file()


def test_missing_meta_gives_unknown_category_with_a_warning(tmp_path):
    write_object(_cabinet(), tmp_path / "cab")
    (tmp_path / "cab" / "meta.json").unlink()
    (tmp_path / "cab" / "semantics.txt").unlink()
    with pytest.warns(UserWarning, match="meta.json"):
        obj = load_object(tmp_path / "cab")
    assert obj.category == "unknown"
    # labels fall back to mobility_v2.json's names
    assert [link.label for link in obj.links] == ["cabinet_frame", "door"]


# ---- malformed folders --------------------------------------------------------------------------

def _edit_urdf(pattern, repl, count=1):
    def edit(folder: Path):
        p = folder / "mobility.urdf"
        text, n = re.subn(pattern, repl, p.read_text(), count=count)
        assert n, pattern
        p.write_text(text)
    return edit


CORRUPTIONS = {
    "no urdf": (lambda f: (f / "mobility.urdf").unlink(), "mobility.urdf", "missing"),
    "no mesh": (lambda f: (f / "textured_objs" / "link_1.obj").unlink(), "link_1.obj",
                "does not exist"),
    "bad xml": (lambda f: (f / "mobility.urdf").write_text(
        (f / "mobility.urdf").read_text()[:-40]), "mobility.urdf", "not valid XML"),
    "broken mesh": (lambda f: (f / "textured_objs" / "link_1.obj").write_text("v 0 0 0\nf 1 2 3\n"),
                    "link_1.obj", "vertex that does not exist"),
    "relative escape": (_edit_urdf(r'filename="textured_objs/link_1.obj"',
                                   'filename="../../cab/textured_objs/link_1.obj"'),
                        "mobility.urdf", "leaves the object folder"),
    "absolute path": (_edit_urdf(r'filename="textured_objs/', 'filename="/tmp/textured_objs/'),
                      "mobility.urdf", "absolute"),
    "nan axis": (_edit_urdf(r'<axis xyz="[^"]*"', '<axis xyz="nan 0 1"'), "mobility.urdf",
                 "joint 'joint_1' <axis>: xyz='nan 0 1' has a NaN"),
    "zero axis": (_edit_urdf(r'<axis xyz="[^"]*"', '<axis xyz="0 0 0"'), "mobility.urdf",
                  "joint 'joint_1' has a zero-length <axis>"),
    "nan origin": (_edit_urdf(r'(type="revolute">\s*<origin )xyz="[^"]*"', r'\1xyz="0 nan 0"'),
                   "mobility.urdf", "joint 'joint_1' <origin>: xyz='0 nan 0' has a NaN"),
    "lower > upper": (_edit_urdf(r'lower="0" upper="[^"]*"', 'lower="1" upper="0.5"'),
                      "mobility.urdf", "lower=1.0 > upper=0.5"),
    "unknown link": (_edit_urdf(r'<parent link="link_0"/>', '<parent link="link_7"/>'),
                     "mobility.urdf", "unknown parent link 'link_7'"),
    "cycle": (_edit_urdf(r'<child link="link_0"/>\s*<parent link="base"/>',
                         '<child link="link_0"/><parent link="link_1"/>'),
              "mobility.urdf", "cycle"),
}


@pytest.mark.parametrize("case", sorted(CORRUPTIONS))
def test_malformed_folder_names_file_and_problem(tmp_path, case):
    corrupt, file, problem = CORRUPTIONS[case]
    folder = tmp_path / "cab"
    write_object(_cabinet(), folder)
    load_object(folder)                                     # sound before the corruption
    corrupt(folder)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ObjectFolderError) as e:
            load_object(folder)
    assert Path(e.value.path).name == file
    assert problem in e.value.problem
