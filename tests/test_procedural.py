"""Procedural articulated objects: building blocks, every category's joints and parts, seeds,
the ``ca2t generate`` command and the object folders it writes."""
import argparse
from pathlib import Path

import numpy as np
import pytest

from ca2t_core.config import Config
from ca2t_core.data.procedural import CATEGORIES, command, generate, generate_object, object_rng
from ca2t_core.data.procedural import primitives as P
from ca2t_core.errors import InputError
from ca2t_core.geometry.articulated import Material
from ca2t_core.geometry.motion import apply_motion
from ca2t_core.geometry.pseudo_parts import connected_labels, weld_vertices

MAT = Material("a", (0.5, 0.5, 0.5))
MAT2 = Material("b", (0.2, 0.3, 0.4))

# where an opening part moves: -Y for fronts, +Z for lids (None: no single direction, e.g. a
# spout that swivels either way or a tap handle turning about its own vertical stem)
DOWN_Y, UP_Z = np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])


def expected_direction(label: str, joint):
    horizontal_axis = abs(joint.axis[2]) < 0.5
    if label in ("door", "drawer", "pocket"):
        return DOWN_Y
    if label in ("lid", "seat", "flap"):
        return UP_Z if joint.type == "revolute" else None   # sliding lids move sideways
    if label == "sash":
        return DOWN_Y if joint.type == "revolute" else None
    if label == "handle" and (joint.type == "prismatic" or horizontal_axis):
        return UP_Z
    return None


def closed_and_outward(mesh) -> tuple:
    """(every edge shared by exactly two faces in opposite directions, signed volume)."""
    f = mesh.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    directed = set(map(tuple, e.tolist()))
    manifold = len(directed) == len(e) and all((b, a) in directed for a, b in directed)
    t = mesh.vertices[f]
    vol = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0
    return manifold, vol


def point_triangle_distance(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(P,) distance from points (P, 3) to the nearest of triangles (T, 3, 3), by projecting on
    each triangle's plane and falling back to its three edges when the foot is outside."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    nn = np.linalg.norm(n, axis=1)
    ok = nn > 1e-15
    a, b, c, n = a[ok], b[ok], c[ok], n[ok] / nn[ok, None]
    best = np.full(len(p), np.inf)
    for s in range(0, len(p), 64):
        q = p[s:s + 64, None, :]                               # (Q, 1, 3)
        d_plane = np.einsum("qtk,tk->qt", q - a[None], n)
        foot = q - d_plane[..., None] * n[None]
        inside = np.ones(d_plane.shape, bool)
        for u, v in ((a, b), (b, c), (c, a)):
            inside &= np.einsum("qtk,tk->qt", np.cross(v - u, foot - u[None]), n) >= 0
        d = np.where(inside, np.abs(d_plane), np.inf)
        for u, v in ((a, b), (b, c), (c, a)):
            e = v - u
            t = np.clip(np.einsum("qtk,tk->qt", q - u[None], e) / np.einsum("tk,tk->t", e, e), 0, 1)
            d = np.minimum(d, np.linalg.norm(q - (u[None] + t[..., None] * e[None]), axis=2))
        best[s:s + 64] = d.min(1)
    return best


@pytest.fixture(scope="module")
def samples():
    """Two objects of every category (different seeds)."""
    return {c: [generate_object(c, np.random.default_rng(100 + s), f"t{s}") for s in range(2)] for c in CATEGORIES}


# ---- building blocks -------------------------------------------------------------------------
def test_box_union_is_one_closed_piece_with_the_union_volume():
    # a carcass: five walls of a 1 m cube, 0.1 m thick, open at the front
    walls = [((0, 0, 0), (1, 1, 0.1), MAT), ((0, 0, 0), (0.1, 1, 1), MAT), ((0.9, 0, 0), (1, 1, 1), MAT),
             ((0, 0.9, 0), (1, 1, 1), MAT2), ((0, 0, 0.9), (1, 1, 1), MAT)]
    m = P.box_union(walls)
    manifold, vol = closed_and_outward(m)
    assert manifold
    assert vol == pytest.approx(1 - 0.8 * 0.9 * 0.8)
    w = weld_vertices(m.vertices, 1e-9)
    fw = w[m.faces]
    labels = connected_labels(w.max() + 1, np.r_[fw[:, 0], fw[:, 1]], np.r_[fw[:, 1], fw[:, 2]])
    assert len(np.unique(labels[fw[:, 0]])) == 1
    assert [mat.name for mat in m.materials] == ["a", "b"]
    # the back wall's outside is painted with its own material where no other wall covers it
    c = m.vertices[m.faces].mean(1)
    back = np.isclose(c[:, 1], 1.0) & (c[:, 0] > 0.1) & (c[:, 0] < 0.9) & (c[:, 2] > 0.1) & (c[:, 2] < 0.9)
    assert back.sum() >= 2 and set(m.material_ids[back]) == {1}


@pytest.mark.parametrize("mesh, volume", [
    (P.cylinder((0, 0, 0), 1.0, 2.0, MAT, axis="y", segments=256), 2 * np.pi),
    (P.lathe([(0, 0), (1, 0), (1, 1), (0.9, 1), (0.9, 0.1), (0, 0.1)], MAT, segments=256), np.pi * (1 - 0.81 * 0.9)),
    (P.lathe([(0.5, 0), (1, 0), (1, 0.2), (0.5, 0.2)], MAT, closed=True, segments=256), np.pi * 0.75 * 0.2),
    (P.slab_with_round_hole((0, 0, 0), (1, 1, 1), (0.5, 0.4), 0.3, 0.6, MAT, MAT2, segments=256),
     1 - np.pi * 0.09 * 0.6),
    (P.rounded_box((0, 0, 0), (1, 2, 3), MAT, radius=0.0, bevel=0.0, axis="x"), 6.0),
])
def test_primitives_are_closed_outward_and_have_the_expected_volume(mesh, volume):
    manifold, vol = closed_and_outward(mesh)
    assert manifold
    assert vol == pytest.approx(volume, rel=2e-3)


# ---- categories ------------------------------------------------------------------------------
def test_at_least_fifteen_categories_in_the_spirit_of_partnet_mobility():
    assert len(CATEGORIES) >= 15
    for c in ("StorageFurniture", "Refrigerator", "Microwave", "Oven", "Dishwasher", "WashingMachine",
              "Safe", "Laptop", "Box", "TrashCan", "Toilet", "Door", "Window", "Faucet", "Suitcase", "Table"):
        assert c in CATEGORIES


@pytest.mark.parametrize("category", list(CATEGORIES))
def test_every_category_has_valid_joints_and_a_large_moving_part(category, samples):
    for obj in samples[category]:
        assert obj.category == category
        roots = [link for link in obj.links if link.parent is None]
        assert len(roots) == 1 and roots[0].name == "link_0"
        names = {link.name for link in obj.links}
        assert obj.joints, "every object has a moving part"
        for j in obj.joints:
            assert j.type in ("revolute", "prismatic")
            assert np.linalg.norm(j.axis) == pytest.approx(1.0)
            assert np.all(np.isfinite(j.axis)) and np.all(np.isfinite(j.origin))
            assert np.isfinite(j.lower) and np.isfinite(j.upper) and j.lower < j.upper
            assert j.lower <= 0.0 <= j.upper
            assert j.child in names and obj.link(j.child).parent == j.parent
            if j.type == "revolute":
                assert j.upper <= np.radians(170)
        for link in obj.links:
            m = link.mesh
            assert len(m.faces) and m.faces.max() < len(m.vertices)
            assert m.material_ids.max() < len(m.materials)
            assert link.label
            for mat in m.materials:
                assert all(0.0 <= c <= 1.0 for c in mat.diffuse) and 0.0 <= mat.roughness <= 1.0
        areas = {link.name: link.mesh.area() for link in obj.links}
        total = sum(areas.values())
        assert max(areas[n] for n in obj.movable_links()) >= Config().min_part_area * total
        tris = sum(len(link.mesh.faces) for link in obj.links)
        assert 100 <= tris <= 15000


@pytest.mark.parametrize("category", list(CATEGORIES))
def test_parts_are_separate_pieces_that_do_not_touch_the_body(category, samples):
    obj = samples[category][0]
    m = obj.mesh()
    link_of_face = np.concatenate([np.full(len(link.mesh.faces), k) for k, link in enumerate(obj.links)])
    w = weld_vertices(m.vertices, 1e-7)
    fw = w[m.faces]
    comp = connected_labels(w.max() + 1, np.r_[fw[:, 0], fw[:, 1]], np.r_[fw[:, 1], fw[:, 2]])[fw[:, 0]]
    for c in np.unique(comp):
        assert len(np.unique(link_of_face[comp == c])) == 1, "a connected piece spans two links"
    body = obj.links[0].mesh
    tri = body.vertices[body.faces]
    for name in obj.movable_links():
        d = point_triangle_distance(obj.link(name).mesh.vertices, tri)
        assert d.min() > 5e-4, f"{name} ({obj.link(name).label}) touches the body"


@pytest.mark.parametrize("category", list(CATEGORIES))
def test_opening_moves_parts_out_of_the_body(category, samples):
    for obj in samples[category]:
        for j in obj.joints:
            label = obj.link(j.child).label
            v = obj.link(j.child).mesh.vertices
            moved = apply_motion(v, j.motion(j.upper))
            if j.type == "revolute":
                # points on the hinge axis stay put
                on_axis = j.origin + np.outer([-1.0, 0.5, 2.0], j.axis)
                assert np.allclose(apply_motion(on_axis, j.motion(j.upper)), on_axis)
                rel = v - j.origin
                dist = np.linalg.norm(rel - np.outer(rel @ j.axis, j.axis), axis=1)
                assert np.allclose(np.linalg.norm(moved - j.origin - np.outer((moved - j.origin) @ j.axis, j.axis),
                                                  axis=1), dist)
                far = np.argmax(dist)
            else:
                # every point slides by the same vector along the axis
                assert np.allclose(moved - v, j.upper * j.axis)
                far = 0
            want = expected_direction(label, j)
            if want is None:
                continue
            centroid_shift = (moved.mean(0) - v.mean(0)) @ want
            far_shift = (moved[far] - v[far]) @ want
            assert centroid_shift > 0.01 * np.ptp(v, 0).max(), f"{label} {j.name} centroid does not move out"
            assert far_shift > 0.0, f"{label} {j.name} far edge does not move out"


def test_hinged_fronts_stay_in_front_of_the_body_while_opening(samples):
    """A door or flap swinging on its front edge never enters the carcass's front slab."""
    for category in ("StorageFurniture", "Wardrobe", "Refrigerator", "Microwave", "Oven", "Safe", "Door"):
        for obj in samples[category]:
            body = obj.links[0].mesh.vertices
            y_front = body[:, 1].min()
            for j in obj.joints:
                if j.type != "revolute" or obj.link(j.child).label != "door":
                    continue
                v = obj.link(j.child).mesh.vertices
                for t in (0.25, 0.5, 1.0):
                    moved = apply_motion(v, j.motion(j.upper * t))
                    # whatever was in front of the body's front stays in front (up to the
                    # thickness of the front itself)
                    before = v[:, 1] < y_front
                    assert np.all(moved[before, 1] <= y_front + np.ptp(v[:, 1]) + 1e-9)


# ---- seeds ----------------------------------------------------------------------------------
def _same(a, b) -> bool:
    if a.name != b.name or a.category != b.category or len(a.links) != len(b.links) or len(a.joints) != len(b.joints):
        return False
    for la, lb in zip(a.links, b.links, strict=True):
        if (la.name, la.parent, la.label) != (lb.name, lb.parent, lb.label):
            return False
        if not (np.array_equal(la.mesh.vertices, lb.mesh.vertices) and np.array_equal(la.mesh.faces, lb.mesh.faces)
                and np.array_equal(la.mesh.material_ids,
                                   lb.mesh.material_ids) and la.mesh.materials == lb.mesh.materials):
            return False
    for ja, jb in zip(a.joints, b.joints, strict=True):
        if (ja.type, ja.parent, ja.child, ja.lower, ja.upper) != (jb.type, jb.parent, jb.child, jb.lower, jb.upper):
            return False
        if not (np.array_equal(ja.axis, jb.axis) and np.array_equal(ja.origin, jb.origin)):
            return False
    return True


def test_same_seed_gives_the_same_objects_whatever_the_count():
    first = list(generate(8, seed=5))
    again = list(generate(8, seed=5))
    assert all(_same(a, b) for a, b in zip(first, again, strict=True))
    # object 6 alone, or as part of a longer run, is the same object
    assert _same(next(generate(1, seed=5, start=6)), first[6])
    longer = list(generate(12, seed=5))
    assert all(_same(a, b) for a, b in zip(first, longer[:8], strict=True))
    other = list(generate(8, seed=6))
    assert not any(_same(a, b) for a, b in zip(first, other, strict=True))
    assert [o.name for o in first[:2]] == ["p5_00000", "p5_00001"]


def test_sixty_objects_of_seed_one_cover_every_category_and_both_motion_types():
    objs = list(generate(60, seed=1))
    assert {o.category for o in objs} == set(CATEGORIES) | {"Assembly"}
    types = {j.type for o in objs for j in o.joints}
    assert {"revolute", "prismatic"} <= types
    # most objects have two moving parts of similar size, so only the image tells which moved
    assert np.mean([command.similar_parts(o) for o in objs]) > 0.5


def test_object_rng_depends_on_seed_and_index_only():
    a = object_rng(3, 10).random(4)
    assert np.array_equal(a, object_rng(3, 10).random(4))
    assert not np.array_equal(a, object_rng(3, 11).random(4))
    assert not np.array_equal(a, object_rng(4, 10).random(4))


# ---- the command and the files it writes -------------------------------------------------------
def _args(out, count=3, seed=2, **kw):
    p = argparse.ArgumentParser()
    command.add_arguments(p)
    argv = ["--out", str(out), "--count", str(count), "--seed", str(seed), "--quiet"]
    argv += [f"--{k.replace('_', '-')}" for k, v in kw.items() if v]
    return p.parse_args(argv)


def _tree_bytes(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_generate_writes_folders_that_load_back_and_are_byte_identical(tmp_path, capsys):
    from ca2t_core.formats.partnet import load_object

    assert command.run(_args(tmp_path / "a", count=4)) == 0
    out = capsys.readouterr().out
    assert "wrote 4 objects" in out and "StorageFurniture" in out and "total" in out
    assert command.run(_args(tmp_path / "b", count=4)) == 0
    assert _tree_bytes(tmp_path / "a") == _tree_bytes(tmp_path / "b")
    folders = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert folders == [f"p2_{i:05d}" for i in range(4)]
    for name, obj in zip(folders, generate(4, seed=2), strict=True):
        back = load_object(tmp_path / "a" / name)
        assert back.category == obj.category
        def tree(o):
            return [(link.name, link.parent, link.label) for link in o.links]
        assert tree(back) == tree(obj)
        for lb, lo in zip(back.links, obj.links, strict=True):
            assert len(lb.mesh.faces) == len(lo.mesh.faces)
            assert np.allclose(np.sort(lb.mesh.vertices, axis=0), np.sort(lo.mesh.vertices, axis=0), atol=1e-5)
            assert lb.mesh.area() == pytest.approx(lo.mesh.area(), rel=1e-4)
            mats = {m.name: m for m in lo.mesh.materials}
            assert sorted(mats) == sorted(m.name for m in lb.mesh.materials)
            for mb in lb.mesh.materials:
                assert mb.diffuse == pytest.approx(mats[mb.name].diffuse, abs=1e-3)
                assert mb.roughness == pytest.approx(mats[mb.name].roughness, abs=0.02)
        by_child = [sorted(o.joints, key=lambda j: j.child) for o in (back, obj)]
        for jb, jo in zip(*by_child, strict=True):
            assert (jb.type, jb.parent, jb.child) == (jo.type, jo.parent, jo.child)
            assert np.allclose(jb.axis, jo.axis, atol=1e-6)
            # the origin is any point on the axis for a revolute joint
            d = jb.origin - jo.origin
            assert np.linalg.norm(d - (d @ jo.axis) * jo.axis) < 1e-5 or jo.type == "prismatic"
            assert (jb.lower, jb.upper) == pytest.approx((jo.lower, jo.upper), abs=1e-6)


def test_generate_refuses_existing_folders_unless_told(tmp_path, capsys):
    assert command.run(_args(tmp_path, count=2)) == 0
    before = _tree_bytes(tmp_path)
    with pytest.raises(InputError, match="--skip-existing"):
        command.run(_args(tmp_path, count=3))
    assert _tree_bytes(tmp_path) == before            # nothing written on refusal
    assert command.run(_args(tmp_path, count=3, skip_existing=True)) == 0
    assert "wrote 1 objects" in capsys.readouterr().out
    assert len(list(tmp_path.iterdir())) == 3
    (tmp_path / "p2_00000" / "meta.json").write_text("{}")
    assert command.run(_args(tmp_path, count=1, overwrite=True)) == 0
    assert '"model_cat"' in (tmp_path / "p2_00000" / "meta.json").read_text()
