"""``ca2t transfer``: mesh file + photo in, animated glTF + prediction JSON + URDF out.

The network is a real, untrained CA2T-Net; the checks are that the files agree with each other
and with the input mesh, whatever it predicted.
"""
import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("bpy")

from ca2t_core.geometry.frame import Normalization, canonical_to_partnet  # noqa: E402
from ca2t_core.geometry.motion import MotionParams, apply_motion  # noqa: E402

import addon_support as S  # noqa: E402


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    from ca2t_core.formats.objfile import write_mtl, write_obj
    from ca2t_core.geometry.articulated import Mesh
    d = tmp_path_factory.mktemp("transfer")
    mesh = S.cabinet().mesh()
    # OBJ files are Y-up (PartNet-Mobility, Blender's OBJ exporter); the importer turns them +Z up.
    y_up = Mesh(canonical_to_partnet(mesh.vertices), mesh.faces, mesh.material_ids, mesh.materials)
    write_obj(d / "cabinet.obj", y_up, "cabinet.mtl")
    write_mtl(d / "cabinet.mtl", mesh.materials)
    return {"mesh": mesh, "obj": d / "cabinet.obj", "photo": S.write_photo(d / "photo.png", seed=3),
            "checkpoint": S.tiny_checkpoint(d / "tiny.pt", seed=1), "dir": d}


def test_cli_writes_consistent_glb_json_and_urdf(inputs, tmp_path):
    from ca2t_core.formats.partnet import load_object
    out, pred_json, urdf = tmp_path / "out.glb", tmp_path / "pred.json", tmp_path / "urdf"
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", "transfer", "--mesh", str(inputs["obj"]),
                           "--image", str(inputs["photo"]), "--out", str(out), "--json", str(pred_json),
                           "--urdf", str(urdf), "--urdf-frame", "partnet",
                           "--checkpoint", str(inputs["checkpoint"])],
                          cwd=S.ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "wrote" in proc.stdout
    d = json.loads(pred_json.read_text())
    assert {"motion", "motion_normalized", "pose", "parts"} <= set(d)
    assert {"azimuth", "elevation", "inplane", "fov", "distance"} <= set(d["pose"])
    mesh = inputs["mesh"]
    # Every face of the file is in exactly one candidate part.
    faces = sorted(f for p in d["parts"] for f in p["faces"])
    assert faces == list(range(len(mesh.faces)))
    motion = MotionParams.from_dict(d["motion"])
    assert motion.magnitude >= 0
    # motion (world) and motion_normalized are the same motion under the normalization.
    norm = Normalization.from_points(mesh.vertices)
    back = norm.motion_from_normalized(MotionParams.from_dict(d["motion_normalized"]))
    np.testing.assert_allclose(back.axis, motion.axis, atol=1e-5)
    np.testing.assert_allclose(back.magnitude, motion.magnitude, rtol=1e-5)
    # The glb's part, at the end of its animation, is the moving faces moved by the JSON motion.
    # (The add-on splits off the parts marked moving, repaired so a body remains.)
    from ca2t_core.editing.articulation_plan import select_moving_parts
    split = select_moving_parts([p["moving"] for p in d["parts"]], [p["probability"] for p in d["parts"]])
    assert [p["split"] for p in d["parts"]] == split.tolist()
    moving_faces = sorted(f for p in d["parts"] if p["split"] for f in p["faces"])
    gltf, _ = S.read_glb(out)
    assert gltf["animations"][0]["channels"]
    part_name = next(n["name"] for n in gltf["nodes"] if n["name"].endswith("_part"))
    end = S.glb_node_vertices_at_end(out, part_name)
    rest = mesh.vertices[np.unique(mesh.faces[moving_faces])]
    assert S.same_point_sets(end, apply_motion(rest, motion), atol=1e-4)
    # The URDF reads back with the predicted joint, limits 0..magnitude.
    obj = load_object(urdf)
    (joint,) = obj.joints
    assert joint.type == motion.type
    np.testing.assert_allclose(joint.axis, motion.axis, atol=1e-5)
    assert (joint.lower, joint.upper) == (pytest.approx(0.0), pytest.approx(motion.magnitude, rel=1e-5))
    moved = apply_motion(obj.link(joint.child).mesh.vertices, joint.motion(joint.upper))
    assert S.same_point_sets(moved, end, atol=1e-4)


@pytest.mark.parametrize("suffix", [".glb", ".ply", ".stl"])
def test_other_mesh_formats_import_in_the_canonical_frame(inputs, tmp_path, suffix):
    import trimesh

    from ca2t_headless.transfer import transfer
    mesh = inputs["mesh"]
    # glTF is Y-up like OBJ; PLY and STL are read as they are (+Z up).
    verts = canonical_to_partnet(mesh.vertices) if suffix == ".glb" else mesh.vertices
    path = tmp_path / f"cabinet{suffix}"
    trimesh.Trimesh(verts, mesh.faces, process=False).export(path)
    summary = transfer(path, inputs["photo"], tmp_path / "out.glb", checkpoint=inputs["checkpoint"])
    import bpy
    body = bpy.data.objects[summary["body"]]
    world = np.array([body.matrix_world @ v.co for v in body.ca2t.original_mesh.vertices])
    # Same shape, same place as the canonical mesh (welded or not, depending on the importer).
    assert S.same_point_sets(world, mesh.vertices, atol=1e-5)
    assert summary["part_faces"] > 0 and (tmp_path / "out.glb").stat().st_size > 0


def test_bad_inputs_have_messages(inputs, tmp_path):
    from ca2t_core.errors import InputError
    from ca2t_headless.transfer import transfer
    photo, obj, ck = inputs["photo"], inputs["obj"], inputs["checkpoint"]
    cases = [
        ((tmp_path / "none.obj", photo, tmp_path / "o.glb"), {}, "does not exist"),
        ((photo, photo, tmp_path / "o.glb"), {}, "unsupported mesh format"),
        ((obj, tmp_path / "none.png", tmp_path / "o.glb"), {}, "image .* does not exist"),
        ((obj, photo, tmp_path / "o.gltf"), {}, "name it \\*.glb"),
        ((obj, photo, tmp_path / "o.glb"), {"checkpoint": tmp_path / "none.pt"}, "checkpoint .* does not exist"),
    ]
    for args, kw, message in cases:
        kw.setdefault("checkpoint", ck)
        with pytest.raises(InputError, match=message):
            transfer(*args, **kw)
    not_image = tmp_path / "text.png"
    not_image.write_text("hello")
    with pytest.raises(InputError, match="cannot read the reference image"):
        transfer(obj, not_image, tmp_path / "o.glb", checkpoint=ck)
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("user file")
    with pytest.raises(InputError, match="not empty"):
        transfer(obj, photo, tmp_path / "o.glb", urdf=full, checkpoint=ck)
    assert (full / "keep.txt").read_text() == "user file"


def test_cli_reports_errors_without_a_traceback(inputs, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", "transfer", "--mesh", str(tmp_path / "x.obj"),
                           "--image", str(inputs["photo"]), "--out", str(tmp_path / "o.glb")],
                          cwd=S.ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert "ca2t transfer: error:" in proc.stderr and "Traceback" not in proc.stderr


def test_demo_writes_the_glb_and_the_preview(inputs, tmp_path):
    from PIL import Image
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", "demo", "--out", str(out),
                           "--checkpoint", str(inputs["checkpoint"])],
                          cwd=S.ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    gltf, _ = S.read_glb(out / "demo.glb")
    assert gltf["animations"][0]["channels"]
    photo = Image.open(S.ROOT / "examples" / "photo.png")
    preview = Image.open(out / "demo_preview.png")
    assert preview.width > 2 * photo.width and preview.height >= photo.height
    left = np.asarray(preview.convert("RGB"))[8:8 + photo.height, 8:8 + photo.width]
    np.testing.assert_array_equal(left, np.asarray(photo.convert("RGB")))  # the photo, as it is
    right = np.asarray(preview.convert("RGB"))[8:8 + photo.height, 16 + photo.width:16 + 2 * photo.width]
    assert right.std() > 5  # the object is in the predicted view (the distance frames it)
    assert "camera rotation error" in proc.stdout


def test_box_greys_the_photo_outside_the_object(inputs, tmp_path):
    from ca2t_core.formats import image_io
    from ca2t_core.model.predictor import Predictor
    from ca2t_headless.transfer import transfer
    real = Predictor(checkpoint=inputs["checkpoint"])
    seen = []

    class Spy:  # the real predictor, remembering the image the add-on hands it
        def __getattr__(self, name):
            return getattr(real, name)

        def predict(self, image, *args, **kw):
            seen.append(np.array(image))
            return real.predict(image, *args, **kw)

    photo = inputs["photo"]
    h, w = image_io.read_image(photo).shape[:2]
    box = [w // 4, h // 5, w // 2, (3 * h) // 4]
    transfer(inputs["obj"], photo, tmp_path / "o.glb", json_path=tmp_path / "p.json", predictor=Spy(),
             checkpoint=inputs["checkpoint"], boxes=[box])
    expected = image_io.load_photo(photo, box=box)
    assert (expected != image_io.load_photo(photo)).any()
    np.testing.assert_array_equal(seen[0], expected)
    assert json.loads((tmp_path / "p.json").read_text())["box"] == box


def test_bad_box_is_refused_before_any_work(inputs, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", "transfer", "--mesh", str(inputs["obj"]),
                           "--image", str(inputs["photo"]), "--out", str(tmp_path / "o.glb"),
                           "--box", "10", "10", "100000", "40"],
                          cwd=S.ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "--box 10 10 100000 40 reaches outside the" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())
    from ca2t_core.errors import InputError
    from ca2t_headless.transfer import transfer
    with pytest.raises(InputError, match="one --box per --image"):
        transfer(inputs["obj"], [inputs["photo"], inputs["photo"]], tmp_path / "o.glb", boxes=[[0, 0, 9, 9]],
                 checkpoint=inputs["checkpoint"])
