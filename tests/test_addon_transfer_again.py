"""Transfer Again is all or nothing to its last step: when applying the new result fails, the
earlier result is back as it was (part, axis arrow, action, body mesh, fields), and when it
succeeds nothing of the earlier one is left over."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("transfer_again")
    return {"checkpoint": S.tiny_checkpoint(d / "tiny.pt"), "photo": S.write_photo(d / "photo.png")}


def _scene_state(body):
    r = body.ca2t
    part, arrow = r.part, r.arrow
    return {"objects": sorted(o.name for o in bpy.context.scene.objects),
            "meshes": sorted(m.name for m in bpy.data.meshes),
            "actions": sorted(a.name for a in bpy.data.actions),
            "role": r.role, "part": part.name, "arrow": arrow.name,
            "action": part.animation_data.action.name, "body faces": len(body.data.polygons),
            "part faces": len(part.data.polygons), "joints": [j.part.name for j in r.joints],
            "parts": [(p.index, p.moving, p.faces) for p in r.parts], "axis": tuple(r.axis),
            "hidden": r.hidden_modifiers, "prediction": r.prediction_json,
            "original": r.original_mesh.name, "moved": S.part_world_vertices(part, 48).round(6).tolist()}


@pytest.mark.parametrize("step", ["rekey", "add_record", "make_part_objects"])
def test_a_failure_while_applying_the_new_result_puts_the_earlier_one_back(files, monkeypatch, step):
    from blender_addon import apply
    body = S.transferred_cabinet(files["checkpoint"], files["photo"])
    body.modifiers.new("weld", "WELD")  # a modifier the result hides: shown again only on Revert
    before = _scene_state(body)

    def broken(*args, **kwargs):
        raise RuntimeError("broken on purpose")

    target = apply.records if step == "add_record" else apply
    monkeypatch.setattr(target, step, broken)
    with pytest.raises(RuntimeError, match="broken on purpose"):  # reported as an error
        bpy.ops.object.ca2t_transfer()
    monkeypatch.undo()
    assert _scene_state(body) == before
    assert body.ca2t.part.name in bpy.context.scene.objects
    # The earlier result still works: Revert rejoins the whole cabinet.
    assert bpy.ops.object.ca2t_revert() == {"FINISHED"}
    assert len(body.data.polygons) == len(S.cabinet().mesh().faces)
    assert sorted(o.name for o in bpy.data.objects) == [body.name]


def test_transfer_again_replaces_the_earlier_result_and_keeps_its_names(files):
    body = S.transferred_cabinet(files["checkpoint"], files["photo"])
    before = _scene_state(body)
    bpy.context.scene.ca2t.seed = 3
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    after = _scene_state(body)
    for key in ("objects", "meshes", "actions", "part", "arrow", "action"):
        assert after[key] == before[key], key
    assert not [b.name for c in (bpy.data.objects, bpy.data.meshes, bpy.data.actions) for b in c
                if "aside" in b.name]
    assert np.isfinite(np.array(after["moved"])).all()
