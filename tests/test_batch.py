"""``ca2t transfer --batch``: one process over a list; bad rows are reported and skipped, a killed
run resumes where it stopped, shards split the list. The network is a tiny untrained one."""
import json
import os
import signal
import subprocess
import sys

import pytest

pytest.importorskip("bpy")

import addon_support as S  # noqa: E402

ROWS, BAD = 20, {3, 7, 11, 16, 19}   # the five bad rows, of every kind


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    from ca2t_core.formats.objfile import write_mtl, write_obj
    from ca2t_core.geometry.articulated import Mesh
    from ca2t_core.geometry.frame import canonical_to_partnet
    d = tmp_path_factory.mktemp("batch")
    mesh = S.cabinet().mesh()
    write_obj(d / "cab.obj", Mesh(canonical_to_partnet(mesh.vertices), mesh.faces, mesh.material_ids,
                                  mesh.materials), "cab.mtl")
    write_mtl(d / "cab.mtl", mesh.materials)
    S.write_photo(d / "a.png", seed=1)
    S.write_photo(d / "b.png", seed=2)
    (d / "broken.png").write_text("not an image")
    (d / "empty.obj").write_text("# no faces\n")
    bad = {3: "cab.obj,missing.png", 7: "cab.obj,broken.png", 11: "missing.obj,a.png",
           16: "empty.obj,a.png", 19: "cab.obj"}
    lines = ["mesh,image"] + [bad.get(k, "cab.obj,a.png,b.png" if k == 1 else "cab.obj,a.png")
                              for k in range(1, ROWS + 1)]
    (d / "list.csv").write_text("\n".join(lines) + "\n")
    return {"dir": d, "list": d / "list.csv", "checkpoint": S.tiny_checkpoint(d / "tiny.pt")}


def _command(batch, out, *extra):
    return [sys.executable, "-m", "ca2t_core", "transfer", "--batch", str(batch["list"]),
            "--out", str(out), "--checkpoint", str(batch["checkpoint"]), *extra]


def _report(out, name="report.jsonl"):
    return [json.loads(line) for line in (out / name).read_text().splitlines()]


def test_bad_rows_are_reported_and_a_killed_batch_resumes(batch, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(_command(batch, out), cwd=S.ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    seen = 0
    for line in proc.stdout:  # kill it once four rows are reported (a row's line comes last)
        seen += line.startswith("{")
        if seen == 4:
            os.kill(proc.pid, signal.SIGKILL)
            break
    proc.wait(timeout=60)
    first = _report(out)
    assert 4 <= len(first) < ROWS
    rerun = subprocess.run(_command(batch, out), cwd=S.ROOT, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 1, rerun.stderr[-2000:]  # some rows failed
    assert "already done" in rerun.stderr
    entries = _report(out)
    # Finished rows were not done again; every row has its last word.
    ok_first = {e["row"] for e in first if e["status"] == "ok"}
    again = [e["row"] for e in entries[len(first):]]
    assert not ok_first & set(again)
    last = {e["row"]: e for e in entries}
    assert sorted(last) == list(range(1, ROWS + 1))
    assert {k for k, e in last.items() if e["status"] == "error"} == BAD
    messages = {k: last[k]["error"] for k in BAD}
    assert "missing.png does not exist" in messages[3]
    assert "cannot read the reference image" in messages[7]
    assert "missing.obj does not exist" in messages[11]
    assert "empty.obj" in messages[16]
    assert "needs a mesh and at least one image" in messages[19]
    for e in last.values():
        if e["status"] == "ok":
            folder = out / os.path.basename(e["folder"])
            assert (folder / "result.glb").is_file() and (folder / "prediction.json").is_file()
            assert (folder / "urdf" / "model.urdf").is_file() and (folder / "mjcf" / "model.xml").is_file()
    assert last[1]["joints"] == 2  # two photos, two joints
    # Run again: nothing left but the bad rows, which are tried again and fail the same way.
    third = subprocess.run(_command(batch, out), cwd=S.ROOT, capture_output=True, text=True, timeout=600)
    assert f"{ROWS - len(BAD)} already done" in third.stderr
    assert {e["row"] for e in _report(out)[len(entries):]} == BAD


def test_shards_split_the_list(batch, tmp_path):
    out = tmp_path / "out"
    small = tmp_path / "small.csv"
    small.write_text("mesh,image\n" + "\n".join(
        f"{batch['dir'] / 'cab.obj'},{batch['dir'] / 'a.png'}" for _ in range(3)) + "\n")
    for i in range(2):
        cmd = _command(batch, out, "--shard", f"{i}/2")
        cmd[cmd.index("--batch") + 1] = str(small)
        proc = subprocess.run(cmd, cwd=S.ROOT, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
    assert [e["row"] for e in _report(out, "report-0of2.jsonl")] == [1, 3]
    assert [e["row"] for e in _report(out, "report-1of2.jsonl")] == [2]
