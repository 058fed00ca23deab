"""OBJ / MTL reading and writing: polygons, index forms, materials, paths, determinism."""
from pathlib import Path

import numpy as np
import pytest

from ca2t_core.errors import ObjectFolderError
from ca2t_core.formats.objfile import ns_to_roughness, read_mtl, read_obj, roughness_to_ns, write_mtl, write_obj
from ca2t_core.geometry.articulated import Material, Mesh

from shared_fixture import FIXTURE  # noqa: E402

# A quad with v/vt/vn corners, a pentagon with negative (relative) v//vn corners, a plain
# triangle before any usemtl, two materials.
OBJ_TEXT = """\
# test object
mtllib parts.mtl
f 1 2 3
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
usemtl wood
f 1/1/1 2/2/1 3/3/1 4/4/1
v 0 0 1
v 1 0 1
v 1.5 0.5 1
v 1 1 1
v 0 1 1
usemtl metal
f -5//1 -4//1 -3//1 -2//1 -1//1
"""
MTL_TEXT = """\
newmtl wood
Kd 0.5 0.25 0.125
Ns 30
d 0.8
map_Kd -s 1 1 1 images/wood.png
newmtl metal
Kd 0.9 0.9 0.9
Ns 1000
Tr 0.25
"""


def _object_folder(tmp_path, obj_text=OBJ_TEXT, mtl_text=MTL_TEXT) -> Path:
    mesh_dir = tmp_path / "obj" / "textured_objs"
    (mesh_dir / "images").mkdir(parents=True)
    (mesh_dir / "images" / "wood.png").write_bytes(b"not really a png")
    (mesh_dir / "part.obj").write_text(obj_text)
    (mesh_dir / "parts.mtl").write_text(mtl_text)
    return mesh_dir / "part.obj"


def test_polygons_are_fan_triangulated_and_relative_indices_resolved(tmp_path):
    # the first face uses vertices that come later in the file: written before any vertex,
    # "f 1 2 3" still means the first three vertices of the file
    obj = _object_folder(tmp_path)
    mesh = read_obj(obj, tmp_path / "obj")
    assert mesh.vertices.shape == (9, 3)
    # 1 triangle + quad (2) + pentagon (3)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 1, 2], [0, 2, 3],
                                               [4, 5, 6], [4, 6, 7], [4, 7, 8]])
    names = [m.name for m in mesh.materials]
    assert [names[i] for i in mesh.material_ids] == ["default", "wood", "wood",
                                                     "metal", "metal", "metal"]
    # every triangle of a flat polygon lies in its plane, and areas add up to the polygon's
    t = mesh.vertices[mesh.faces]
    assert np.allclose(t[3:, :, 2], 1.0)
    sub = Mesh(mesh.vertices, mesh.faces[3:], mesh.material_ids[3:], mesh.materials)
    assert sub.area() == pytest.approx(1.0 + 0.25)        # unit square + triangle (1,0)(1.5,.5)(1,1)


def test_uvs_follow_face_corners(tmp_path):
    mesh = read_obj(_object_folder(tmp_path), tmp_path / "obj")
    assert mesh.uvs.shape == (6, 3, 2)
    np.testing.assert_allclose(mesh.uvs[1], [[0, 0], [1, 0], [1, 1]])   # quad's first triangle
    np.testing.assert_allclose(mesh.uvs[2], [[0, 0], [1, 1], [0, 1]])
    np.testing.assert_allclose(mesh.uvs[3:], 0.0)                        # corners without vt


def test_mtl_properties_and_texture_relative_to_object_folder(tmp_path):
    mesh = read_obj(_object_folder(tmp_path), tmp_path / "obj")
    wood = next(m for m in mesh.materials if m.name == "wood")
    metal = next(m for m in mesh.materials if m.name == "metal")
    assert wood.diffuse == pytest.approx((0.5, 0.25, 0.125))
    assert wood.opacity == pytest.approx(0.8)
    assert wood.roughness == pytest.approx(1 - np.sqrt(30 / 1000))
    assert wood.texture == "textured_objs/images/wood.png"
    assert metal.roughness == pytest.approx(0.0)          # Ns 1000 = mirror-like
    assert metal.opacity == pytest.approx(0.75)           # Tr = 1 - d
    assert metal.texture is None


def test_roughness_mapping_round_trips():
    for r in (0.0, 0.2, 0.5, 0.83, 1.0):
        assert ns_to_roughness(roughness_to_ns(r)) == pytest.approx(r)
    assert ns_to_roughness(5000) == 0.0 and ns_to_roughness(-3) == 1.0


@pytest.mark.parametrize("line, where", [
    ("mtllib ../../outside.mtl", "part.obj"),
    ("mtllib /etc/outside.mtl", "part.obj"),
])
def test_mtllib_leaving_the_folder_is_refused(tmp_path, line, where):
    obj = _object_folder(tmp_path, OBJ_TEXT.replace("mtllib parts.mtl", line))
    with pytest.raises(ObjectFolderError, match="leaves the object folder") as e:
        read_obj(obj, tmp_path / "obj")
    assert e.value.path.endswith(where)


def test_texture_leaving_the_folder_is_refused(tmp_path):
    (tmp_path / "secret.png").write_bytes(b"x")
    obj = _object_folder(tmp_path, mtl_text=MTL_TEXT.replace("images/wood.png", "../../../secret.png"))
    with pytest.raises(ObjectFolderError, match="leaves the object folder") as e:
        read_obj(obj, tmp_path / "obj")
    assert e.value.path.endswith("parts.mtl")


@pytest.mark.parametrize("bad, problem", [
    ("f 1 2 30\n", "vertex that does not exist"),
    ("f 1 2\n", "fewer than 3 corners"),
    ("v 1 2\n", "'v'"),
    ("f 1 x 3\n", "'f'"),
])
def test_broken_obj_names_the_file(tmp_path, bad, problem):
    obj = _object_folder(tmp_path, OBJ_TEXT + bad)
    with pytest.raises(ObjectFolderError, match=problem) as e:
        read_obj(obj, tmp_path / "obj")
    assert e.value.path.endswith("part.obj")


def test_write_read_round_trip_and_identical_bytes(tmp_path):
    src = read_obj(_object_folder(tmp_path), tmp_path / "obj")
    src.materials[0].texture = None
    out = tmp_path / "out"
    out.mkdir()
    for k in (1, 2):
        write_obj(out / f"m{k}.obj", src, f"m{k}.mtl")
        write_mtl(out / f"m{k}.mtl", src.materials, ["images/wood.png", None, None])
    assert (out / "m1.mtl").read_bytes() == (out / "m2.mtl").read_bytes()
    assert ((out / "m1.obj").read_text().replace("m1.mtl", "m2.mtl")
            == (out / "m2.obj").read_text())
    (out / "images").mkdir()
    (out / "images" / "wood.png").write_bytes(b"x")
    back = read_obj(out / "m1.obj", out)
    np.testing.assert_allclose(back.vertices, src.vertices, atol=1e-6)
    np.testing.assert_array_equal(back.faces, src.faces)
    np.testing.assert_allclose(back.uvs, src.uvs, atol=1e-6)
    for a, b in zip(back.material_ids, src.material_ids, strict=True):
        ma, mb = back.materials[a], src.materials[b]
        assert ma.name == mb.name
        assert ma.diffuse == pytest.approx(mb.diffuse, abs=1e-6)
        assert ma.roughness == pytest.approx(mb.roughness, abs=1e-6)
        assert ma.opacity == pytest.approx(mb.opacity, abs=1e-6)
    assert back.materials[list(back.material_ids).index(1)].texture == "images/wood.png"


def test_duplicate_material_names_stay_distinct(tmp_path):
    mesh = Mesh(np.eye(3), np.array([[0, 1, 2], [0, 2, 1]]), np.array([0, 1], np.int32),
                [Material("paint", (1, 0, 0)), Material("paint", (0, 0, 1))])
    write_obj(tmp_path / "m.obj", mesh, "m.mtl")
    write_mtl(tmp_path / "m.mtl", mesh.materials)
    back = read_obj(tmp_path / "m.obj")
    colours = [back.materials[i].diffuse for i in back.material_ids]
    assert colours == [pytest.approx((1, 0, 0)), pytest.approx((0, 0, 1))]
    assert read_mtl(tmp_path / "m.mtl").keys() == {"paint", "paint_1"}


@pytest.mark.skipif(not FIXTURE.is_dir(), reason="PartNet-Mobility fixture not available")
@pytest.mark.parametrize("name", ["original-1", "original-2", "original-3"])
def test_fixture_meshes_match_an_independent_reader(name):
    trimesh = pytest.importorskip("trimesh")
    path = FIXTURE / "textured_objs" / f"{name}.obj"
    ours = read_obj(path, FIXTURE)
    ref = trimesh.load(path, process=False, force="mesh")
    np.testing.assert_allclose(ours.vertices[ours.faces], ref.vertices[ref.faces], atol=1e-9)
    assert ours.materials[0].name == "material_0_0"
