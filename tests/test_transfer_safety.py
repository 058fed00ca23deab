"""``ca2t transfer`` never loses what the user has and reads what it is given correctly or not at
all: outputs that are inputs (or each other) are refused, every output is checked before any
work and written all-or-nothing, OBJ files with NaN vertices or dangling face indices are
refused with the file and line, ``--up`` says which axis of the file is up, and numbers that make
no sense are refused with the reason (here and in ``ca2t render`` / ``ca2t evaluate``)."""
import errno
import os
import subprocess
import sys

import numpy as np
import pytest

from ca2t_core.errors import CA2TError, InputError

import addon_support as S


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    from ca2t_core.formats.objfile import write_obj
    from ca2t_core.geometry.articulated import Mesh
    from ca2t_core.geometry.frame import canonical_to_partnet
    d = tmp_path_factory.mktemp("safety")
    mesh = S.cabinet().mesh()
    write_obj(d / "cabinet.obj", Mesh(canonical_to_partnet(mesh.vertices), mesh.faces, mesh.material_ids,
                                      mesh.materials))
    return {"mesh": mesh, "obj": d / "cabinet.obj", "photo": S.write_photo(d / "photo.png", seed=3),
            "checkpoint": S.tiny_checkpoint(d / "tiny.pt", seed=1), "dir": d}


def _transfer(*args, **kw):
    from ca2t_headless.transfer import transfer
    return transfer(*args, **kw)


def _listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_outputs_that_are_inputs_or_each_other_are_refused(inputs, tmp_path):
    import trimesh
    glb = tmp_path / "cabinet.glb"
    m = inputs["mesh"]
    trimesh.Trimesh(m.vertices, m.faces, process=False).export(glb)
    photo = tmp_path / "photo.png"
    photo.write_bytes(inputs["photo"].read_bytes())
    before = {p: p.read_bytes() for p in (glb, photo)}
    ck = inputs["checkpoint"]
    cases = [
        ((glb, photo, glb), {}, "--out .* is the --mesh input"),
        ((glb, photo, tmp_path / "o.glb"), {"json_path": glb}, "--json .* is the --mesh input"),
        ((glb, photo, tmp_path / "o.glb"), {"json_path": photo}, "--json .* is the --image( 1)? input"),
        ((glb, photo, tmp_path / "o.glb"), {"json_path": tmp_path / "o.glb"}, "overwrite each other"),
        ((glb, photo, tmp_path / "u" / "o.glb"), {"urdf": tmp_path / "u"}, "overwrite each other"),
        ((glb, photo, tmp_path / "o.glb"), {"urdf": tmp_path}, "overwrite each other"),
        ((glb, photo, tmp_path.parent / f"{tmp_path.name}_o.glb"), {"urdf": tmp_path}, "holds the --mesh input"),
        # the same file under another name is still the same file
        ((glb, photo, tmp_path / "." / "cabinet.glb"), {}, "is the --mesh input"),
    ]
    for args, kw, message in cases:
        with pytest.raises(InputError, match=message):
            _transfer(*args, checkpoint=ck, **kw)
    assert {p: p.read_bytes() for p in before} == before
    assert _listing(tmp_path) == ["cabinet.glb", "photo.png"]  # no temporary left behind


def test_every_output_place_is_checked_before_any_work(inputs, tmp_path):
    obj, photo, ck = inputs["obj"], inputs["photo"], inputs["checkpoint"]
    (tmp_path / "x.glb").mkdir()
    (tmp_path / "afile").write_text("user file")
    cases = [
        ((obj, photo, tmp_path / "x.glb"), {}, "is a folder"),
        ((obj, photo, tmp_path / "o.glb"), {"json_path": tmp_path / "afile" / "p.json"}, "is a file, not a folder"),
        ((obj, photo, tmp_path / "o.glb"), {"urdf": tmp_path / "afile"}, "is a file"),
        ((obj, photo, tmp_path / "new" / "deeper" / "o.glb"), {"urdf": tmp_path / "afile"}, "is a file"),
    ]
    for args, kw, message in cases:
        with pytest.raises(InputError, match=message):
            _transfer(*args, checkpoint=ck, **kw)
        # Nothing written, no folder made, no temporary left.
        assert _listing(tmp_path) == ["afile", "x.glb"], args
    assert (tmp_path / "afile").read_text() == "user file"


def test_a_failure_while_writing_leaves_no_output(inputs, tmp_path, monkeypatch):
    pytest.importorskip("bpy")
    import blender_addon.export

    def full_disk(*args, **kw):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(blender_addon.export, "export_urdf", full_disk)
    out = tmp_path / "out"
    with pytest.raises(InputError, match="No space left on device.*nothing was written"):
        _transfer(inputs["obj"], inputs["photo"], out / "o.glb", json_path=out / "p.json",
                  urdf=out / "urdf", checkpoint=inputs["checkpoint"])
    assert not out.exists()  # not the glb, not the JSON, not the folder made for them


def test_cli_refuses_a_folder_as_out_in_one_line(inputs, tmp_path):
    (tmp_path / "x.glb").mkdir()
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", "transfer", "--mesh", str(inputs["obj"]),
                           "--image", str(inputs["photo"]), "--out", str(tmp_path / "x.glb")],
                          cwd=S.ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stderr.strip().count("\n") == 0 and "is a folder" in proc.stderr, proc.stderr


@pytest.mark.parametrize("lines, message", [
    (["v 0 0 0", "v 1 0 0", "v nan 1 0", "f 1 2 3"], "line 3: vertex 3"),
    (["v 0 0 0", "v 1 0 0", "v 0 inf 0", "f 1 2 3"], "line 3: vertex 3"),
    (["v 0 0 0", "v 1 0 0", "v 0 1 0", "f 0 1 2"], "line 4: face corner '0' names no vertex"),
    (["v 0 0 0", "v 1 0 0", "v 0 1 0", "f 1 2 3", "f 1/1 2/2 9/9"], "line 5: a face names vertex 9"),
    (["v 0 0 0", "v 1 0 0", "v 0 1 0", "f -1 -2 -4"], "line 4: face corner '-4'"),
])
def test_broken_obj_files_are_refused_with_the_line(inputs, tmp_path, lines, message):
    path = tmp_path / "broken.obj"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(CA2TError, match=f"broken.obj: {message}"):
        _transfer(path, inputs["photo"], tmp_path / "o.glb", checkpoint=inputs["checkpoint"])
    assert not (tmp_path / "o.glb").exists()


def test_valid_obj_passes_the_check(inputs):
    from ca2t_core.formats.objfile import check_obj_numbers
    check_obj_numbers(inputs["obj"])  # no error on a well-formed file


@pytest.mark.parametrize("suffix", [".ply", ".stl", ".obj"])
def test_up_option_reads_y_up_and_z_up_files_alike(inputs, tmp_path, suffix):
    pytest.importorskip("bpy")
    import bpy
    import trimesh

    from ca2t_core.geometry.frame import canonical_to_partnet
    mesh = inputs["mesh"]
    path = tmp_path / f"y_up{suffix}"
    trimesh.Trimesh(canonical_to_partnet(mesh.vertices), mesh.faces, process=False).export(path)
    summary = _transfer(path, inputs["photo"], tmp_path / "out.glb", checkpoint=inputs["checkpoint"], up="y")
    body = bpy.data.objects[summary["body"]]
    world = np.array([body.matrix_world @ v.co for v in body.ca2t.original_mesh.vertices])
    assert S.same_point_sets(world, mesh.vertices, atol=1e-5)  # +Y up in the file: +Z up here


def test_glb_with_up_z_is_refused(inputs, tmp_path):
    path = tmp_path / "m.glb"
    path.write_bytes(b"glTF")
    with pytest.raises(InputError, match="glTF files are \\+Y up"):
        _transfer(path, inputs["photo"], tmp_path / "o.glb", up="z")


@pytest.mark.parametrize("argv, message", [
    (["--frames", "48", "1"], "--frames 48 1: the moved frame must come after"),
    (["--frames", "5", "5"], "--frames 5 5"),
    (["--amount", "1e30"], "--amount 1e\\+30"),
    (["--amount", "nan"], "--amount nan"),
    (["--threshold", "2"], "--threshold 2.0"),
    (["--threshold", "-0.1"], "--threshold -0.1"),
    (["--points-per-part", "-5"], "--points-per-part -5"),
    (["--points-per-part", "100001"], "--points-per-part 100001"),
])
def test_transfer_refuses_numbers_that_make_no_sense(inputs, tmp_path, argv, message):
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", "transfer", "--mesh", str(inputs["obj"]),
                           "--image", str(inputs["photo"]), "--out", str(tmp_path / "o.glb"), *argv],
                          cwd=S.ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert message.replace("\\", "") in proc.stderr or __import__("re").search(message, proc.stderr), proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "o.glb").exists()


@pytest.mark.parametrize("argv, message", [
    (["render", "--objects", "OBJ", "--out", "OUT", "--per-object", "2", "--seed", "0",
      "--magnitude-range", "2", "-1"], "--magnitude-range 2.0 -1.0: must be"),
    (["render", "--objects", "OBJ", "--out", "OUT", "--per-object", "2", "--seed", "0",
      "--resolution", "0"], "--resolution 0: must be"),
    (["render", "--objects", "OBJ", "--out", "OUT", "--per-object", "0", "--seed", "0"], "--per-object 0"),
    (["evaluate", "--data", "OBJ", "--json", "OUT/x.json", "--max-samples", "0"], "--max-samples 0: must be"),
    (["generate", "--out", "OUT", "--count", "-1", "--seed", "0"], "--count -1: must be"),
    (["render", "--objects", "OBJ", "--out", "OUT", "--per-object", "2", "--seed", "0",
      "--resolution", "5000"], "--resolution 5000: must be"),
    (["render", "--objects", "OBJ", "--out", "OUT", "--per-object", "2", "--seed", "0", "--jobs", "0"],
     "--jobs 0: must be"),
    (["render", "--objects", "OBJ", "--out", "OUT", "--per-object", "2", "--seed", "0", "--samples", "0"],
     "--samples 0: must be"),
    (["render", "--objects", "OBJ", "--out", "OUT", "--per-object", "2", "--seed", "0", "--joint-swap", "nan"],
     "--joint-swap nan: must be"),
    (["render", "--objects", "OBJ", "--out", "OUT", "--per-object", "2", "--seed", "0",
      "--magnitude-range", "nan", "1"], "--magnitude-range nan 1.0: must be"),
    (["train", "--data", "OBJ", "--out", "OUT/m.pt", "--epochs", "0"], "--epochs 0: must be"),
    (["train", "--data", "OBJ", "--out", "OUT/m.pt", "--max-steps", "0"], "--max-steps 0: must be"),
    (["train", "--data", "OBJ", "--out", "OUT/m.pt", "--time-budget", "0"], "--time-budget 0.0: must be"),
    (["train", "--data", "OBJ", "--out", "OUT/m.pt", "--time-budget", "nan"], "--time-budget nan: must be"),
    (["train-critic", "--data", "OBJ", "--out", "OUT/c.pt", "--max-steps", "0"], "--max-steps 0: must be"),
    (["train-critic", "--data", "OBJ", "--out", "OUT/c.pt", "--time-budget", "-1"], "--time-budget -1.0: must be"),
    (["train-critic", "--data", "OBJ", "--out", "OUT/c.pt", "--threads", "0"], "--threads 0: must be"),
])
def test_render_evaluate_generate_refuse_numbers_that_make_no_sense(tmp_path, argv, message):
    (tmp_path / "objs").mkdir()
    argv = [a.replace("OBJ", str(tmp_path / "objs")).replace("OUT", str(tmp_path / "out")) for a in argv]
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", *argv], cwd=S.ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 1 and message in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()
