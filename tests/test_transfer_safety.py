"""``ca2t transfer`` never loses what the user has and reads what it is given correctly or not at
all: outputs that are inputs (or each other) are refused, every output is checked before any
work and written all-or-nothing, OBJ files with NaN vertices or dangling face indices are
refused with the file and line, ``--up`` says which axis of the file is up, and numbers that make
no sense are refused with the reason (here and in ``ca2t render`` / ``ca2t evaluate``)."""
import errno
import os
import subprocess
import sys
from pathlib import Path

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

    seen = {}

    def full_disk(context, body, folder, **kw):
        # the glb and the JSON are written by now: under temporary names next to their places
        seen["listing"] = _listing(out)
        seen["folder"] = folder
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(blender_addon.export, "export_urdf", full_disk)
    out = tmp_path / "out"
    with pytest.raises(InputError, match="No space left on device.*nothing was written"):
        _transfer(inputs["obj"], inputs["photo"], out / "o.glb", json_path=out / "p.json",
                  urdf=out / "urdf", checkpoint=inputs["checkpoint"])
    assert not out.exists()  # not the glb, not the JSON, not the folder made for them
    names = seen["listing"]
    assert "o.glb" not in names and "p.json" not in names and "urdf" not in names  # none final yet
    assert len(names) == 3 and all(n.startswith(".") and ".ca2t-" in n for n in names), names
    assert {n.rsplit(".", 1)[-1] for n in names} >= {"glb", "json"}   # the exporters' suffixes kept
    assert Path(seen["folder"]).parent == out and Path(seen["folder"]).name in names


def test_urdf_and_mjcf_folders_must_be_new_empty_or_an_earlier_export_of_their_kind(inputs, tmp_path):
    """A folder that holds other files, or an export of the other kind, is refused (nothing
    touched); an empty folder is filled, an earlier export of the same kind is replaced whole."""
    obj, photo, ck = inputs["obj"], inputs["photo"], inputs["checkpoint"]
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "todo.txt").write_text("mine")
    an_mjcf = tmp_path / "an_mjcf"
    an_mjcf.mkdir()
    (an_mjcf / "model.xml").write_text("<mujoco/>")
    a_urdf = tmp_path / "a_urdf"
    a_urdf.mkdir()
    (a_urdf / "model.urdf").write_text("<robot name='old'/>")
    (a_urdf / "stale.txt").write_text("from the earlier export")
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    for kw, message in [({"urdf": notes}, "--urdf .*notes: the folder is not empty and holds no earlier export"),
                        ({"mjcf": notes}, "--mjcf .*notes: the folder is not empty"),
                        ({"urdf": an_mjcf}, "--urdf .*an_mjcf: the folder is not empty"),
                        ({"mjcf": a_urdf}, "--mjcf .*a_urdf: the folder is not empty")]:
        with pytest.raises(InputError, match=message):
            _transfer(obj, photo, tmp_path / "o.glb", checkpoint=ck, **kw)
        assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before, kw
    empty = tmp_path / "empty"
    empty.mkdir()
    _transfer(obj, photo, tmp_path / "o.glb", checkpoint=ck, urdf=a_urdf, mjcf=empty, refine=False)
    assert not (a_urdf / "stale.txt").exists(), "the earlier export is replaced, not added to"
    assert "<robot name='old'/>" not in (a_urdf / "model.urdf").read_text()
    assert (empty / "model.xml").is_file() and "<mujoco" in (empty / "model.xml").read_text()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no temporary left


def test_cli_refuses_a_folder_as_out_in_one_line(inputs, tmp_path):
    (tmp_path / "x.glb").mkdir()
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", "transfer", "--mesh", str(inputs["obj"]),
                           "--image", str(inputs["photo"]), "--out", str(tmp_path / "x.glb")],
                          cwd=S.ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stderr.strip().count("\n") == 0 and "is a folder" in proc.stderr, proc.stderr
    assert proc.stderr.startswith(f"ca2t transfer: error: --out {tmp_path / 'x.glb'} is a folder; give a file name")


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


@pytest.mark.parametrize("lines, twin", [
    # each valid form passes; its twin, one number changed, is refused (so a check that lets
    # everything through fails here)
    (["v 0 0 0", "v 1 0 0", "v 0 1 0", "f 1 2 3"], (2, "v 0 nan 0")),
    (["v 0 0 0 1 0 0", "v 1 0 0 0 1 0", "v 0 1 0 0 0 1", "f 1 2 3"], (1, "v 1 0 inf 0 1 0")),   # vertex colours
    (["v 0 0 0", "v 1 0 0", "v 0 1 0", "vt 0 0", "vn 0 0 1", "f 1/1/1 2/1/1 3//1"], (5, "f 1/1/1 2/1/1 4//1")),
    (["v 0 0 0", "v 1 0 0", "v 0 1 0", "f -3 -2 -1"], (3, "f -4 -2 -1")),             # relative indices
    (["f 1 2 3", "v 0 0 0", "v 1 0 0", "v 0 1 0"], (0, "f 1 2 4")),                   # faces before vertices
    (["# a comment", "o part", "v 0 0 0", "v 1 0 0", "v 0 1 0", "l 1 2", "f 1 2 3"], (5, "l 1 0")),
])
def test_valid_obj_passes_the_check_and_its_broken_twin_does_not(inputs, tmp_path, lines, twin):
    from ca2t_core.formats.objfile import check_obj_numbers
    good, bad = tmp_path / "good.obj", tmp_path / "bad.obj"
    good.write_text("\n".join(lines) + "\n")
    assert check_obj_numbers(good) is None
    changed = list(lines)
    changed[twin[0]] = twin[1]
    bad.write_text("\n".join(changed) + "\n")
    with pytest.raises(CA2TError, match=f"bad.obj: line {twin[0] + 1}"):
        check_obj_numbers(bad)


def test_a_full_disk_leaves_no_output(inputs, tmp_path):
    """A real full disk: a 64 KB tmpfs filled to a few KB (the tests run as root here; skipped,
    saying so, where none mounts). The places are checked (empty temporaries fit), the writes
    fail: nothing is left but the filler."""
    pytest.importorskip("bpy")
    import shutil
    disk = tmp_path / "disk"
    disk.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({r.stderr.strip() or r.returncode})")
    try:
        with open(disk / "filler", "wb") as f:
            try:
                f.write(b"\0" * (shutil.disk_usage(disk).free - 4096))
            except OSError:
                pass
        with pytest.raises(CA2TError):
            _transfer(inputs["obj"], inputs["photo"], disk / "out" / "o.glb", json_path=disk / "out" / "p.json",
                      urdf=disk / "out" / "urdf", checkpoint=inputs["checkpoint"])
        assert _listing(disk) == ["filler"]
    finally:
        subprocess.run(["umount", str(disk)], check=False)


@pytest.mark.parametrize("suffix, default", [(".ply", "z"), (".stl", "z"), (".obj", "y"), (".glb", "y")])
def test_up_option_reads_y_up_and_z_up_files_alike(inputs, tmp_path, suffix, default):
    """A file written +Y up read with ``--up y``, one written +Z up read with ``--up z``, and
    one written with the format's own up axis read without ``--up`` (+Y for OBJ and glTF, +Z
    for PLY and STL): each lands +Z up in Blender, as the mesh is. glTF is +Y up by definition
    (``--up z`` is refused for it, below)."""
    pytest.importorskip("bpy")
    import bpy
    import trimesh

    from ca2t_core.geometry.frame import canonical_to_partnet
    mesh = inputs["mesh"]
    cases = [("auto", default)] if suffix == ".glb" else [("y", "y"), ("z", "z"), ("auto", default)]
    for up, file_up in cases:
        path = tmp_path / f"{file_up}_up_read_{up}{suffix}"
        vertices = canonical_to_partnet(mesh.vertices) if file_up == "y" else mesh.vertices
        trimesh.Trimesh(vertices, mesh.faces, process=False).export(path)
        summary = _transfer(path, inputs["photo"], tmp_path / f"out_{up}.glb", checkpoint=inputs["checkpoint"],
                            up=up, refine=False)
        body = bpy.data.objects[summary["body"]]
        world = np.array([body.matrix_world @ v.co for v in body.ca2t.original_mesh.vertices])
        assert S.same_point_sets(world, mesh.vertices, atol=1e-5), (up, file_up)  # +Z up here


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
    (["--amount", "inf"], "--amount inf"),
    (["--amount", "0"], "--amount 0.0"),
    (["--amount", "10.5"], "--amount 10.5"),
    (["--threshold", "nan"], "--threshold nan"),
    (["--threshold", "2"], "--threshold 2.0"),
    (["--threshold", "-0.1"], "--threshold -0.1"),
    (["--threshold", "1"], "--threshold 1.0"),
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
    (["train", "--data", "OBJ", "--out", "OUT/m.pt", "--time-budget", "inf"], "--time-budget inf: must be"),
    (["render", "--objects", "OBJ", "--out", "OUT", "--per-object", "2", "--seed", "0",
      "--magnitude-range", "0", "inf"], "--magnitude-range 0.0 inf: must be"),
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


def test_outputs_that_link_to_an_input_are_refused(inputs, tmp_path):
    """An output that is a symbolic or hard link to the mesh, the photo or the checkpoint (or a
    folder link to the mesh's folder) names that input under another name: refused as the input
    itself is, the links and the inputs left as they are."""
    import shutil

    import trimesh
    m = inputs["mesh"]
    (tmp_path / "mesh_folder").mkdir()
    glb = tmp_path / "mesh_folder" / "cabinet.glb"
    trimesh.Trimesh(m.vertices, m.faces, process=False).export(glb)
    photo, ck = tmp_path / "photo.png", tmp_path / "tiny.pt"
    shutil.copyfile(inputs["photo"], photo)
    shutil.copyfile(inputs["checkpoint"], ck)
    (tmp_path / "sym.glb").symlink_to(glb)
    os.link(glb, tmp_path / "hard.glb")
    (tmp_path / "sym.json").symlink_to(photo)
    os.link(photo, tmp_path / "hard.json")
    os.link(ck, tmp_path / "hard_ck.glb")
    (tmp_path / "sym_ck.json").symlink_to(ck)
    (tmp_path / "linked_folder").symlink_to(tmp_path / "mesh_folder", target_is_directory=True)
    before = {p: p.read_bytes() for p in (glb, photo, ck)}
    listing = _listing(tmp_path)
    cases = [
        ({"out": tmp_path / "sym.glb"}, "--out .*sym.glb is the --mesh input"),
        ({"out": tmp_path / "hard.glb"}, "--out .*hard.glb is the --mesh input"),
        ({"json_path": tmp_path / "sym.json"}, "--json .*sym.json is the --image input"),
        ({"json_path": tmp_path / "hard.json"}, "--json .*hard.json is the --image input"),
        ({"out": tmp_path / "hard_ck.glb"}, "--out .*hard_ck.glb is the --checkpoint input"),
        ({"json_path": tmp_path / "sym_ck.json"}, "--json .*sym_ck.json is the --checkpoint input"),
        ({"urdf": tmp_path / "linked_folder"}, "--urdf .*linked_folder holds the --mesh input"),
    ]
    for kw, message in cases:
        kw = {"out": tmp_path / "new" / "o.glb", **kw}
        out = kw.pop("out")
        with pytest.raises(InputError, match=message):
            _transfer(glb, photo, out, checkpoint=ck, **kw)
        assert {p: p.read_bytes() for p in before} == before
        assert _listing(tmp_path) == listing, kw   # links kept, no folder made, no temporary left


def test_mjcf_folder_that_collides_is_refused(inputs, tmp_path):
    """``--mjcf`` gets the checks every output gets: not an input, not on or around another
    output, not a file, not a folder holding an input or other files."""
    obj, photo, ck = inputs["obj"], inputs["photo"], inputs["checkpoint"]
    (tmp_path / "afile").write_text("user file")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("user notes")
    cases = [
        ({"mjcf": obj}, "--mjcf .* is the --mesh input"),
        ({"mjcf": ck}, "--mjcf .* is the --checkpoint input"),
        ({"mjcf": obj.parent}, "--mjcf .* holds the --mesh input"),
        ({"mjcf": tmp_path / "m", "urdf": tmp_path / "m"}, "--mjcf .* and --urdf .* would overwrite each other"),
        ({"mjcf": tmp_path / "m", "urdf": tmp_path / "m" / "u"}, "would overwrite each other"),
        ({"mjcf": tmp_path / "m" / "inner", "urdf": tmp_path / "m"}, "--mjcf .* and --urdf .* would overwrite"),
        ({"mjcf": tmp_path / "m", "out": tmp_path / "m" / "o.glb"}, "--mjcf .* and --out .* would overwrite"),
        ({"mjcf": tmp_path / "m", "json_path": tmp_path / "m" / "p.json"}, "--mjcf .* and --json .* would"),
        ({"mjcf": tmp_path / "afile"}, "--mjcf .*afile is a file"),
        ({"mjcf": tmp_path / "full"}, "--mjcf .*full: the folder is not empty and holds no earlier export"),
    ]
    for kw, message in cases:
        out = kw.pop("out", tmp_path / "new" / "o.glb")
        with pytest.raises(InputError, match=message):
            _transfer(obj, photo, out, checkpoint=ck, **kw)
        assert _listing(tmp_path) == ["afile", "full", "full/notes.txt"], kw
    assert (tmp_path / "afile").read_text() == "user file"


@pytest.fixture
def world_dir():
    """A folder every user may enter (pytest's tmp_path is root's alone): the read-only folder
    test runs ``ca2t transfer`` as another user there when the tests run as root, who ignores
    permission bits."""
    import shutil
    import tempfile
    d = Path(tempfile.mkdtemp(prefix="ca2t-readonly-"))
    d.chmod(0o777)
    yield d
    for p in [d, *d.rglob("*")]:
        if p.is_dir() and not p.is_symlink():
            p.chmod(0o777)
    shutil.rmtree(d)


def test_a_read_only_output_folder_is_refused_before_any_work(inputs, world_dir):
    """All or nothing with a folder that cannot be written: ``--json`` in it is refused when the
    outputs are declared (a temporary is created in each output's folder first), before the
    network runs; the folders already made for ``--out`` are removed again and nothing is left.

    The tests may run as root, whom a read-only folder does not stop: then ``ca2t transfer``
    runs as the user ``nobody`` (uid 65534), for whom the folder is read-only."""
    import shutil
    d = world_dir
    files = {}
    for name, key in (("cabinet.obj", "obj"), ("photo.png", "photo"), ("tiny.pt", "checkpoint")):
        src = inputs[key]
        files[name] = d / name
        shutil.copyfile(src, files[name])
        files[name].chmod(0o644)
    ro = d / "readonly"
    ro.mkdir()
    ro.chmod(0o555)
    user = {"user": 65534, "group": 65534, "extra_groups": []} if os.geteuid() == 0 else {}
    env = dict(os.environ, HOME=str(d))
    # The probe runs as that user: it must import the project (the checkout and the
    # environment readable to it) and then fail to write in the folder, else there is nothing
    # to test here (said in the skip).
    probe_code = ("import sys\ntry:\n    import ca2t_core  # noqa: F401\nexcept Exception:\n"
                  "    print('NOIMPORT'); sys.exit(0)\ntry:\n"
                  f"    open({str(ro / 'probe')!r}, 'x')\nexcept PermissionError:\n"
                  "    print('READONLY'); sys.exit(0)\nprint('WRITABLE')\n")
    try:
        probe = subprocess.run([sys.executable, "-c", probe_code], cwd=S.ROOT, env=env, capture_output=True,
                               text=True, timeout=60, **user)
        said = probe.stdout.strip()
    except OSError as exc:  # the interpreter cannot be started as that user
        said = f"cannot start Python as uid {user.get('user')}: {exc}"
    if said != "READONLY":
        if (ro / "probe").exists():
            (ro / "probe").unlink()
        pytest.skip(f"no read-only folder to test with here ({said or probe.stderr.strip()[-200:]})")
    before = _listing(d)
    proc = subprocess.run([sys.executable, "-m", "ca2t_core", "transfer", "--mesh", str(files["cabinet.obj"]),
                           "--image", str(files["photo.png"]), "--checkpoint", str(files["tiny.pt"]),
                           "--out", str(d / "new" / "deeper" / "o.glb"), "--json", str(ro / "p.json")],
                          cwd=S.ROOT, env=env, capture_output=True, text=True, timeout=300, **user)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    err = proc.stderr.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    # the declaration's own message: refused at the check, not by a write after the network ran
    assert f"--json {ro / 'p.json'}: cannot write in {ro} (Permission denied)" in err, err
    assert _listing(d) == before                    # no --out, no new/deeper/, no temporary
    assert not (d / "new").exists()
