"""Joint randomization (``ca2t_core.data.joint_options``) and the category-free assemblies: every
joint a part's geometry allows opens the part out of the body, hinges sit on the edges of the
part's outer face, and the same mesh gets different joints."""
import numpy as np
import pytest

from ca2t_core.data.joint_options import allowed_joints, outward_direction, randomize_joints
from ca2t_core.data.procedural.generator import ASSEMBLY, generate, generate_object
from ca2t_core.geometry.motion import apply_motion


def _parts(category, seeds=range(4)):
    for s in seeds:
        obj = generate_object(category, np.random.default_rng(500 + s), f"j{s}")
        for j in obj.joints:
            if j.parent == obj.links[0].name:
                yield obj, j


def _box(obj, link):
    v = np.concatenate([obj.link(n).mesh.vertices for n in obj.subtree(link)])
    return v.min(0), v.max(0), v


def test_a_cabinet_door_may_hinge_on_any_edge_or_slide_out():
    for obj, j in _parts("StorageFurniture"):
        if obj.link(j.child).label != "door":
            continue
        options = allowed_joints(obj, j)
        assert options[0] is j
        k, s = outward_direction(obj, j)
        assert (k, s) == (1, -1.0), "a cabinet front faces -Y"
        hinges = [o for o in options[1:] if o.type == "revolute"]
        slides = [o for o in options[1:] if o.type == "prismatic"]
        assert len(hinges) == 4 and len(slides) >= 1
        lo, hi, v = _box(obj, j.child)
        axes = {tuple(np.round(np.abs(h.axis)).astype(int)) for h in hinges}
        assert axes == {(1, 0, 0), (0, 0, 1)}, "two vertical and two horizontal edges"
        for h in hinges:
            # the hinge line lies on the door's front face (where the cabinet's own hinge is, not
            # on the handle's tip), on one of its edges
            assert h.origin[1] == pytest.approx(j.origin[1], abs=1e-3)
            other = 0 if abs(h.axis[2]) > 0.5 else 2
            assert min(abs(h.origin[other] - lo[other]), abs(h.origin[other] - hi[other])) < 1e-9
            moved = apply_motion(v, h.motion(h.upper))
            assert (moved.mean(0) - v.mean(0))[1] < -0.01, "the door swings out to the front"
            assert moved[:, 1].max() <= hi[1] + 1e-6, "nothing swings back into the body"
        for sl in slides:
            assert np.allclose(sl.axis, [0, -1, 0]) and sl.upper > 0
        return
    pytest.fail("no cabinet door drawn")


def test_a_drawer_only_slides_and_a_lid_may_also_slide_off():
    for obj, j in _parts("DrawerChest"):
        if obj.link(j.child).label == "drawer":
            assert all(o.type == "prismatic" for o in allowed_joints(obj, j)), "a deep box never hinges"
            break
    for obj, j in _parts("Box", range(8)):
        k_s = outward_direction(obj, j)
        if k_s == (2, 1.0):
            options = allowed_joints(obj, j)
            sideways = [o for o in options if o.type == "prismatic" and abs(o.axis[2]) < 0.5]
            hinges = [o for o in options if o.type == "revolute"]
            assert len(sideways) == 4 and len(hinges) >= 4
            return
    pytest.fail("no lid facing up drawn")


def test_the_same_mesh_gets_different_joints():
    obj = generate_object("StorageFurniture", np.random.default_rng(3), "same")
    drawn = set()
    for seed in range(40):
        copy = generate_object("StorageFurniture", np.random.default_rng(3), "same")
        randomize_joints(copy, np.random.default_rng(seed))
        assert all(np.array_equal(a.mesh.vertices, b.mesh.vertices) for a, b in zip(obj.links, copy.links, strict=True))
        drawn.add(tuple((j.type, *np.round(j.axis, 3), *np.round(j.origin, 3)) for j in copy.joints))
    assert len(drawn) >= 5  # the original, two slides... four hinges: at least five seen


def test_assemblies_are_valid_objects_and_a_third_of_a_stream():
    objs = list(generate(30, seed=9))
    assemblies = [o for o in objs if o.category == ASSEMBLY]
    assert len(assemblies) == 10
    types = set()
    for obj in assemblies:
        assert obj.joints
        names = {link.name for link in obj.links}
        for j in obj.joints:
            assert j.type in ("revolute", "prismatic") and j.lower <= 0.0 <= j.upper and j.lower < j.upper
            assert np.linalg.norm(j.axis) == pytest.approx(1.0) and j.child in names
            types.add(j.type)
            v = obj.link(j.child).mesh.vertices
            body = obj.links[0].mesh.vertices
            moved = apply_motion(v, j.motion(j.upper))
            assert np.abs(moved - v).max() > 1e-3, "every joint moves its part"
            assert len(body) and len(v)
    assert types == {"revolute", "prismatic"}
    labels = {obj.link(j.child).label for obj in assemblies for j in obj.joints}
    assert len(labels) >= 3, labels
