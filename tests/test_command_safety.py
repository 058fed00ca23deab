"""Every command as safe as ``ca2t transfer``: no code runs from a file given as a checkpoint, no
output lands on an input or a file an input reads, a refused or failed run is one ``error:`` line
and leaves no partial output, a full disk (a real one: a small tmpfs) included."""
import hashlib
import json
import os
import pickle
import shutil
import subprocess
import threading
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from ca2t_core.cli import main

from synthetic_data import make_dataset

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("safety_ds") / "data", n_objects=6, views=3, resolution=32)


def _tree(folder: Path) -> dict:
    """path -> md5 of every file under ``folder`` (what an input must still be afterwards)."""
    return {str(p.relative_to(folder)): hashlib.md5(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _one_error_line(capsys, command: str) -> str:
    """The refusal: exit status checked by the caller, stderr exactly one ``error:`` line (the
    dataset's warnings aside)."""
    err = [line for line in capsys.readouterr().err.splitlines()
           if line.strip() and ": warning:" not in line]
    assert len(err) == 1 and err[0].startswith(f"ca2t {command}: error: "), err
    assert "Traceback" not in err[0] and "weights_only" not in err[0] and "re-export it with" not in err[0]
    return err[0]


class _Runs:
    """A pickle whose loading runs code: it would create ``marker``."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').close()",))


def _evil(path: Path, marker: Path, kind: str) -> Path:
    if kind == "torch":   # a torch zip file whose pickle holds the call
        torch.save({"format": "ca2t-net-checkpoint/1", "model": _Runs(marker), "config": {}}, path)
    else:                 # a plain pickle saved under a .pt name
        path.write_bytes(pickle.dumps(_Runs(marker)))
    return path


def _commands(data, tmp, ck):
    """(command name, argv) of every command that reads the checkpoint file ``ck``."""
    return {
        "train --resume": ("train", ["train", "--data", str(data), "--out", str(ck), "--resume",
                                     "--preset", "tiny", "--max-steps", "1", "--no-progress"]),
        "train --init": ("train", ["train", "--data", str(data), "--out", str(tmp / "m.pt"), "--init", str(ck),
                                   "--preset", "tiny", "--max-steps", "1", "--no-progress",
                                   "--cache-dir", str(tmp / "cache")]),
        "train-critic --resume": ("train-critic", ["train-critic", "--data", str(data), "--out", str(ck),
                                                   "--resume", "--max-steps", "1", "--no-progress"]),
        "evaluate --checkpoint": ("evaluate", ["evaluate", "--data", str(data), "--checkpoint", str(ck),
                                               "--json", str(tmp / "e.json"), "--no-progress"]),
        "evaluate --critic": ("evaluate", ["evaluate", "--data", str(data), "--critic", str(ck),
                                           "--json", str(tmp / "e.json"), "--no-progress",
                                           "--max-samples", "1"]),
    }


COMMANDS = ["train --resume", "train --init", "train-critic --resume", "evaluate --checkpoint",
            "evaluate --critic"]


@pytest.mark.parametrize("kind", ["torch", "pickle"])
@pytest.mark.parametrize("case", COMMANDS)
def test_no_command_runs_code_from_a_checkpoint(data, tmp_path, capsys, case, kind):
    marker = tmp_path / "code_ran"
    ck = _evil(tmp_path / "c.pt", marker, kind)
    before = _tree(data)
    command, argv = _commands(data, tmp_path, ck)[case]
    assert main(argv) == 1
    line = _one_error_line(capsys, command)
    assert not marker.exists(), "loading the file ran its code"
    assert "not a" in line and "nothing of it was loaded" in line, line
    assert _tree(data) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.pt"]   # nothing written


@pytest.mark.parametrize("content", ["random", "empty", "zip", "folder"])
@pytest.mark.parametrize("case", COMMANDS)
def test_files_that_are_not_checkpoints_are_one_line(data, tmp_path, capsys, case, content):
    ck = tmp_path / "c.pt"
    if content == "random":
        ck.write_bytes(np.random.default_rng(0).bytes(5000))
    elif content == "empty":
        ck.write_bytes(b"")
    elif content == "zip":
        shutil.make_archive(str(tmp_path / "c"), "zip", str(data / "objects"))
        (tmp_path / "c.zip").rename(ck)
    else:
        ck.mkdir()
    command, argv = _commands(data, tmp_path, ck)[case]
    status = main(argv)
    if content == "folder" and case.endswith("--resume"):
        assert status == 1   # --out is a folder: refused as an output place
    else:
        assert status == 1
    line = _one_error_line(capsys, command)
    assert str(ck) in line or "c.pt" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.pt"]


def test_a_checkpoint_of_another_model_is_one_line_counting_what_differs(data, tmp_path, capsys):
    from ca2t_core.config import preset
    from ca2t_core.model.network import CA2TNet
    config = preset("tiny")
    state = CA2TNet(config).state_dict()
    state.pop(next(iter(state)))
    torch.save({"model": state, "config": config.to_dict(), "baselines": {}}, tmp_path / "c.pt")
    assert main(["evaluate", "--data", str(data), "--checkpoint", str(tmp_path / "c.pt"),
                 "--json", str(tmp_path / "e.json"), "--no-progress"]) == 1
    line = _one_error_line(capsys, "evaluate")
    assert "1 missing tensors" in line


# ---- outputs never land on what an input reads ------------------------------------------------
def _dataset_outputs(data, tmp):
    sample = sorted((data / "samples").glob("*.json"))[0]
    link = tmp / "link.json"
    link.symlink_to(data / "splits.json")
    hard = tmp / "hard.json"
    os.link(data / "splits.json", hard)
    points = data / "objects" / "obj000" / "points.npz"
    train = ["train", "--data", str(data), "--preset", "tiny", "--max-steps", "1", "--no-progress",
             "--cache-dir", str(tmp / "cache")]
    critic = ["train-critic", "--data", str(data), "--max-steps", "1", "--no-progress"]
    evaluate = ["evaluate", "--data", str(data), "--no-progress", "--max-samples", "1", "--refine-mode", "raw"]
    return [
        ("train", train + ["--out", str(data / "splits.json")], "splits.json"),
        ("train", train + ["--out", str(tmp / "m.pt"), "--export-fp16", str(sample)], "samples/"),
        ("train", train + ["--out", str(link)], "splits.json"),
        ("train", train + ["--out", str(points)], "objects/"),
        ("train-critic", critic + ["--out", str(data / "splits.json")], "splits.json"),
        ("train-critic", critic + ["--out", str(hard)], "splits.json"),
        ("evaluate", evaluate + ["--json", str(data / "splits.json")], "splits.json"),
        ("evaluate", evaluate + ["--json", str(sample)], "samples/"),
        ("evaluate", evaluate + ["--json", str(tmp / "e.json"), "--grid", str(hard)], "splits.json"),
        ("evaluate", evaluate + ["--json", str(data / "cache" / "x.json")], "cache/"),
    ]


def test_outputs_over_the_dataset_s_files_are_refused(data, tmp_path, capsys):
    before = _tree(data)
    cases = _dataset_outputs(data, tmp_path)
    for command, argv, named in cases:
        assert main(argv) == 1, argv
        line = _one_error_line(capsys, command)
        assert named in line and "which the input reads" in line, line
    assert _tree(data) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hard.json", "link.json"]


def test_train_given_a_folder_as_out_leaves_nothing(data, tmp_path, capsys):
    (tmp_path / "runs").mkdir()
    assert main(["train", "--data", str(data), "--out", str(tmp_path / "runs"), "--preset", "tiny",
                 "--max-steps", "1", "--no-progress"]) == 1
    assert "is a folder" in _one_error_line(capsys, "train")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]
    assert not any((tmp_path / "runs").iterdir())


def test_a_refused_train_critic_leaves_no_folder(data, tmp_path, capsys):
    bare = tmp_path / "bare"
    bare.mkdir()       # a dataset folder without splits.json: refused after the outputs were checked
    assert main(["train-critic", "--data", str(bare), "--out", str(tmp_path / "new" / "deeper" / "c.pt"),
                 "--max-steps", "1", "--no-progress"]) == 1
    _one_error_line(capsys, "train-critic")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bare"]


# ---- corrupt dataset files -----------------------------------------------------------------
def _copy(data, tmp) -> Path:
    d = tmp / "copy"
    shutil.copytree(data, d, ignore=shutil.ignore_patterns("cache"))
    return d


@pytest.mark.parametrize("damage, named", [
    ("points", "points.npz"),        # BadZipFile
    ("points_nan", "points.npz"),
    ("no_motion", "'motion'"),       # KeyError
    ("bad_motion", "motion"),
    ("sample_not_json", ".json"),
    ("splits", "splits.json"),
])
@pytest.mark.parametrize("command", ["evaluate", "train"])
def test_corrupt_dataset_files_are_one_line(data, tmp_path, capsys, damage, named, command):
    d = _copy(data, tmp_path)
    split = json.loads((d / "splits.json").read_text())
    sid = split["o_split"]["val" if command == "evaluate" else "train"][0]
    obj = json.loads((d / "samples" / f"{sid}.json").read_text())["object"]
    if damage == "points":
        (d / "objects" / obj / "points.npz").write_bytes(b"PK\x03\x04 not really a zip")
    elif damage == "points_nan":
        z = dict(np.load(d / "objects" / obj / "points.npz"))
        z["seg_points"][3, 1] = np.nan
        np.savez(d / "objects" / obj / "points.npz", **z)
    elif damage in ("no_motion", "bad_motion"):
        meta = json.loads((d / "samples" / f"{sid}.json").read_text())
        if damage == "no_motion":
            del meta["motion"]
        else:
            meta["motion"]["axis"] = [0, 0, 0]
        (d / "samples" / f"{sid}.json").write_text(json.dumps(meta))
    elif damage == "sample_not_json":
        (d / "samples" / f"{sid}.json").write_text("{ not json")
    else:
        (d / "splits.json").write_text('{"o_split": 3}')
    out = tmp_path / "out"
    out.mkdir()
    argv = (["evaluate", "--data", str(d), "--json", str(out / "e.json"), "--refine-mode", "raw"]
            if command == "evaluate" else
            ["train", "--data", str(d), "--out", str(out / "m.pt"), "--preset", "tiny", "--max-steps", "1"])
    assert main(argv + ["--no-progress"]) == 1
    assert named in _one_error_line(capsys, command)
    assert not any(out.iterdir())


# ---- a real full disk: a 64 KB tmpfs -----------------------------------------------------------
@pytest.fixture
def small_disk(tmp_path):
    """A 64 KB tmpfs (the tests run as root here); skipped, with the reason, where none mounts."""
    place = tmp_path / "disk"
    place.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(place)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({r.stderr.strip() or r.returncode}): "
                    "a real full disk needs root or a user namespace")
    yield place
    subprocess.run(["umount", str(place)], check=False)


def _fill(place: Path, leave: int) -> None:
    """Fill ``place`` until about ``leave`` bytes are free."""
    free = shutil.disk_usage(place).free
    with open(place / "filler", "wb") as f:
        try:
            f.write(b"\0" * max(0, free - leave))
        except OSError:
            pass


def test_train_on_a_full_disk_leaves_nothing(data, small_disk, tmp_path, capsys):
    # the checkpoint of the tiny preset is some MB: it cannot fit in 64 KB
    assert main(["train", "--data", str(data), "--out", str(small_disk / "m.pt"), "--preset", "tiny",
                 "--max-steps", "1", "--no-progress", "--cache-dir", str(tmp_path / "cache")]) == 1
    line = _one_error_line(capsys, "train")
    assert "m.pt" in line and "space" in line, line
    assert sorted(p.name for p in small_disk.iterdir()) == []


def test_train_critic_on_a_full_disk_leaves_nothing(data, small_disk, capsys):
    assert main(["train-critic", "--data", str(data), "--out", str(small_disk / "c.pt"),
                 "--max-steps", "1", "--no-progress"]) == 1
    _one_error_line(capsys, "train-critic")
    assert sorted(p.name for p in small_disk.iterdir()) == []


def test_evaluate_on_a_full_disk_leaves_no_partial_json(data, small_disk, capsys):
    _fill(small_disk, 1024)     # room for the probe, not for the table
    assert main(["evaluate", "--data", str(data), "--json", str(small_disk / "e.json"), "--max-samples", "2",
                 "--refine-mode", "raw", "--no-progress"]) == 1
    _one_error_line(capsys, "evaluate")
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler"]


def _render_writer():
    import importlib.util
    path = Path(__file__).resolve().parents[1] / "render_scripts" / "writer.py"
    spec = importlib.util.spec_from_file_location("render_writer", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_render_writes_leave_no_temporaries_on_a_full_disk(small_disk):
    from ca2t_core.data import render_plan as rp
    writer = _render_writer()
    _fill(small_disk, 2048)
    with pytest.raises(OSError):
        rp.atomic_write(small_disk / "points.npz", b"\1" * 100_000)
    with pytest.raises(OSError):
        rp.atomic_write(small_disk / "splits.json", b"x" * 50_000)
    (small_disk / "samples").mkdir()
    with pytest.raises(OSError):
        writer.commit_sample(small_disk / "samples", "o_0000", np.random.default_rng(0).integers(
            0, 255, (200, 200, 3), dtype=np.uint8), "{}")
    assert sorted(p.name for p in small_disk.rglob("*")) == ["filler", "samples"]


# ---- batches that share a folder --------------------------------------------------------------
def test_two_batches_on_one_folder_do_each_row_once(tmp_path, capsys):
    from ca2t_headless.batch import run_batch
    rows = 8
    (tmp_path / "list.csv").write_text("mesh,image\n" + "".join(f"m{k}.obj,p.png\n" for k in range(rows)))
    out = tmp_path / "out"
    calls, lock = [], threading.Lock()
    first_started, second_done = threading.Event(), threading.Event()

    def transfer(mesh, images, glb, **kw):
        with lock:
            calls.append((threading.current_thread().name, Path(mesh).name))
        if threading.current_thread().name == "first" and not first_started.is_set():
            first_started.set()
            assert second_done.wait(60)    # hold the first row until the second run is over
        Path(glb).parent.mkdir(parents=True, exist_ok=True)
        Path(glb).write_bytes(b"glb")
        return {"prediction": {}}

    args = SimpleNamespace(out=str(out), batch=str(tmp_path / "list.csv"), shard=None, urdf_frame="blender",
                           checkpoint=None, device="cpu", points_per_part=0, threshold=0.5, frames=(1, 48),
                           loop=False, amount=1.0, seed=0)
    status = {}

    def second():
        try:
            status["second"] = run_batch(args, transfer, lambda: None)
        finally:
            second_done.set()
    first = threading.Thread(target=lambda: status.update(first=run_batch(args, transfer, lambda: None)),
                             name="first")
    first.start()
    assert first_started.wait(60)
    other = threading.Thread(target=second, name="second")
    other.start()
    other.join(60)
    first.join(60)
    assert status == {"first": 0, "second": 0}
    assert sorted(m for _, m in calls) == sorted(f"m{k}.obj" for k in range(rows))   # each row once
    lines = [json.loads(line) for line in (out / "report.jsonl").read_text().splitlines()]
    assert sorted(e["row"] for e in lines) == list(range(1, rows + 1))                # one line each
    err = capsys.readouterr().err
    assert "7 ok, 0 failed, 0 already done, 1 taken by another run" in err
    assert "1 ok, 0 failed, 7 already done" in err


# ---- meshes: NaN / inf in every format, side files, folders -------------------------------------
def _mesh_file(folder: Path, suffix: str, bad=None) -> Path:
    """A small mesh (tetrahedron) in ``suffix``'s format ("ply-ascii", "stl-ascii" for the text
    forms); ``bad``: the value put into one coordinate."""
    import trimesh
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    if bad is not None:
        v[2, 1] = bad
    m = trimesh.Trimesh(v, np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]), process=False)
    kind, _, form = suffix.partition("-")
    path = folder / f"part.{kind}"
    with np.errstate(all="ignore"):   # the exporters' normals of a NaN face
        _export(m, folder, path, kind, form)
    return path


def _export(m, folder, path, kind, form) -> None:
    if kind == "gltf":
        for name, blob in m.export(file_type="gltf").items():
            (folder / ("part.gltf" if name == "model.gltf" else name)).write_bytes(blob)
    elif kind == "ply":
        m.export(path, encoding="ascii" if form else "binary")
    elif kind == "stl":
        m.export(path, file_type="stl_ascii" if form else "stl")
    else:
        m.export(path)


MESH_FORMATS = ["ply", "ply-ascii", "stl", "stl-ascii", "glb", "gltf"]


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
@pytest.mark.parametrize("suffix", MESH_FORMATS)
def test_nan_and_inf_vertices_are_refused_in_every_mesh_format(tmp_path, suffix, bad):
    from ca2t_core.errors import ObjectFolderError
    from ca2t_core.formats.mesh_files import check_mesh_numbers
    good = _mesh_file(tmp_path, suffix)
    assert check_mesh_numbers(good) is None   # the same file with finite numbers passes
    broken = tmp_path / "broken"
    broken.mkdir()
    with pytest.raises(ObjectFolderError, match=r"vertex 3 is \(0.0 (nan|inf|-inf) 0.0\)"):
        check_mesh_numbers(_mesh_file(broken, suffix, bad))


def test_transfer_refuses_a_nan_ply_in_one_line(tmp_path, capsys):
    from PIL import Image
    mesh = _mesh_file(tmp_path, "ply", float("nan"))
    Image.new("RGB", (64, 64), "grey").save(tmp_path / "p.png")
    assert main(["transfer", "--mesh", str(mesh), "--image", str(tmp_path / "p.png"),
                 "--out", str(tmp_path / "o.glb")]) == 1
    assert "vertex 3 is (0.0 nan 0.0)" in _one_error_line(capsys, "transfer")
    assert not (tmp_path / "o.glb").exists()


def test_transfer_never_writes_over_a_mesh_s_side_files(tmp_path):
    from PIL import Image

    from ca2t_core.errors import InputError
    from ca2t_headless.transfer import transfer
    (tmp_path / "tex").mkdir()
    Image.new("RGB", (8, 8), "red").save(tmp_path / "tex" / "wood.png")
    (tmp_path / "cab.mtl").write_text("newmtl wood\nKd 1 1 1\nmap_Kd tex/wood.png\n")
    (tmp_path / "cab.obj").write_text("mtllib cab.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl wood\nf 1 2 3\n")
    gltf = _mesh_file(tmp_path, "gltf")
    Image.new("RGB", (64, 64), "grey").save(tmp_path / "p.png")
    (tmp_path / "alias.mtl").symlink_to(tmp_path / "cab.mtl")
    before = _tree(tmp_path)
    cases = [(tmp_path / "cab.obj", {"json_path": tmp_path / "cab.mtl"}, "cab.mtl"),
             (tmp_path / "cab.obj", {"json_path": tmp_path / "tex" / "wood.png"}, "wood.png"),
             (tmp_path / "cab.obj", {"json_path": tmp_path / "alias.mtl"}, "cab.mtl"),
             (gltf, {"json_path": tmp_path / "gltf_buffer_0.bin"}, "gltf_buffer_0.bin")]
    for mesh, kw, named in cases:
        with pytest.raises(InputError, match=f"is --mesh's file {named}, which the input reads"):
            transfer(mesh, tmp_path / "p.png", tmp_path / "o.glb", **kw)
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("which", ["--mesh", "--image", "--checkpoint"])
def test_a_folder_given_as_an_input_file_is_named_a_folder(tmp_path, capsys, which):
    from PIL import Image
    mesh = _mesh_file(tmp_path, "glb")
    Image.new("RGB", (64, 64), "grey").save(tmp_path / "p.png")
    (tmp_path / "folder").mkdir()
    given = {"--mesh": str(mesh), "--image": str(tmp_path / "p.png"), "--checkpoint": None}
    given[which] = str(tmp_path / "folder")
    argv = ["transfer", "--out", str(tmp_path / "o.glb")] + [a for k, v in given.items() if v for a in (k, v)]
    assert main(argv) == 1
    line = _one_error_line(capsys, "transfer")
    assert "is a folder" in line and "does not exist" not in line


def test_a_batch_list_that_the_batch_would_write_is_refused(tmp_path):
    from ca2t_core.errors import InputError
    from ca2t_headless.batch import run_batch
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.jsonl").write_text("mesh,image\n")
    args = SimpleNamespace(out=str(out), batch=str(out / "report.jsonl"), shard=None)
    with pytest.raises(InputError, match="is a file the batch writes"):
        run_batch(args, None, None)
    assert (out / "report.jsonl").read_text() == "mesh,image\n"
