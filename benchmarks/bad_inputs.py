"""Bad inputs through the real command line: how many end as a refusal should.

    PYTHONPATH=. .venv/bin/python benchmarks/bad_inputs.py [--only WORD] [--keep DIR]

Each case runs ``python -m ca2t_core ...`` in a fresh process on files made for it (a malicious
pickle as a checkpoint, outputs over inputs and their side files, NaN / inf in every mesh format,
corrupt dataset files, random and empty checkpoints, decompression bombs, a full disk, two
batches at once, folders as files, a render of broken objects, a thin photo) and is handled when
it ends with exit 1 or 2, exactly one ``ca2t <command>: error:`` line on stderr (warnings
aside), its inputs byte-identical and no new file where it writes (a thin photo, which is no
error, must instead transfer with exit 0; two batches at once must do each row once). Prints one
line per case and the tally. The full-disk cases mount a 64 KB tmpfs (root); where that is
refused they are counted as skipped. Needs the bpy module for the ``transfer`` cases.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def tree(*folders) -> dict:
    out = {}
    for folder in folders:
        for p in sorted(Path(folder).rglob("*")):
            if p.is_file() and not p.is_symlink():
                out[str(p)] = hashlib.md5(p.read_bytes()).hexdigest()
            elif p.is_dir() or p.is_symlink():
                out[str(p)] = "dir" if p.is_dir() else "link"
    return out


def ca2t(*argv, timeout=900):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "ca2t_core", *map(str, argv)], capture_output=True,
                          text=True, timeout=timeout, env=env, cwd=str(ROOT))


class Runs:
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').close()",))


def build(work: Path) -> dict:
    """Every input the cases use, under ``work``."""
    import numpy as np
    import torch
    from PIL import Image

    from ca2t_core.formats.objfile import write_mtl, write_obj
    from ca2t_core.geometry.articulated import Mesh
    from ca2t_core.geometry.frame import canonical_to_partnet

    import addon_support as S
    from synthetic_data import make_dataset
    f = {}
    f["data"] = make_dataset(work / "data", n_objects=6, views=3, resolution=32)
    mesh_dir = work / "mesh"
    mesh_dir.mkdir()
    cab = S.cabinet().mesh()
    write_obj(mesh_dir / "cabinet.obj", Mesh(canonical_to_partnet(cab.vertices), cab.faces, cab.material_ids,
                                             cab.materials), "cabinet.mtl")
    write_mtl(mesh_dir / "cabinet.mtl", cab.materials)
    f["obj"], f["mtl"] = mesh_dir / "cabinet.obj", mesh_dir / "cabinet.mtl"
    f["photo"] = S.write_photo(mesh_dir / "photo.png", seed=3)
    f["ck"] = S.tiny_checkpoint(work / "ck" / "tiny.pt", seed=1)
    import trimesh
    tri = trimesh.Trimesh(cab.vertices, cab.faces, process=False)
    for name, blob in tri.export(file_type="gltf").items():
        (mesh_dir / ("cabinet.gltf" if name == "model.gltf" else name)).write_bytes(blob)
    f["gltf"], f["bin"] = mesh_dir / "cabinet.gltf", mesh_dir / "gltf_buffer_0.bin"
    tri.export(mesh_dir / "cabinet.glb")
    f["glb"] = mesh_dir / "cabinet.glb"
    # meshes with a NaN / inf
    bad = work / "bad_meshes"
    bad.mkdir()
    v = np.asarray(cab.vertices, float).copy()
    v[5, 1] = np.nan
    w = v.copy()
    w[5, 1] = np.inf
    with np.errstate(all="ignore"):
        for name, verts, kw in [("nan.ply", v, {"encoding": "binary"}), ("nan_ascii.ply", v, {"encoding": "ascii"}),
                                ("inf.stl", w, {"file_type": "stl"}), ("nan_ascii.stl", v, {"file_type": "stl_ascii"}),
                                ("nan.glb", v, {})]:
            trimesh.Trimesh(verts, cab.faces, process=False).export(bad / name, **kw)
        for name, blob in trimesh.Trimesh(v, cab.faces, process=False).export(file_type="gltf").items():
            (bad / ("nan.gltf" if name == "model.gltf" else name)).write_bytes(blob)
    text = f["obj"].read_text().splitlines()
    k = next(i for i, line in enumerate(text) if line.startswith("v "))
    for name, value in (("nan.obj", "v 0 nan 0"), ("inf.obj", "v inf 0 0")):
        (bad / name).write_text("\n".join(text[:k] + [value] + text[k + 1:]) + "\n")
    f["bad"] = bad
    # checkpoints
    cks = work / "cks"
    cks.mkdir()
    f["marker"] = work / "CODE_RAN"
    torch.save({"format": "ca2t-net-checkpoint/1", "model": Runs(f["marker"]), "config": {}}, cks / "evil_torch.pt")
    (cks / "evil_pickle.pt").write_bytes(pickle.dumps(Runs(f["marker"])))
    (cks / "random.pt").write_bytes(np.random.default_rng(0).bytes(20000))
    (cks / "empty.pt").write_bytes(b"")
    f["cks"] = cks
    # images
    imgs = work / "images"
    imgs.mkdir()
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    (imgs / "bomb.png").write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 100000, 100000,
                                                                                     8, 2, 0, 0, 0))
                                    + chunk(b"IDAT", zlib.compress(b"\0" * 1000)) + chunk(b"IEND", b""))
    thin = np.full((40, 20000, 3), 180, np.uint8)
    Image.fromarray(thin).save(imgs / "thin.png")
    f["imgs"] = imgs
    (work / "a_folder").mkdir()
    f["folder"] = work / "a_folder"
    return f


def corrupt_copy(f, work: Path, name: str, damage) -> Path:
    d = work / f"data_{name}"
    shutil.copytree(f["data"], d, ignore=shutil.ignore_patterns("cache"))
    damage(d)
    return d


def cases(f, work: Path) -> list:
    """(name, argv, inputs (folders that must stay), output folder (must gain nothing))."""
    data, ck, obj, photo = f["data"], f["ck"], f["obj"], f["photo"]
    out = work / "out"
    out.mkdir(exist_ok=True)
    tiny = ["--preset", "tiny", "--max-steps", "1", "--no-progress", "--cache-dir", str(work / "train_cache")]
    c = []

    def reads(path):
        return ["train", "--data", data, "--out", out / "m.pt", "--init", path] + tiny

    # 1. code from a checkpoint (and 6. random / empty ones)
    for kind in ("evil_torch", "evil_pickle", "random", "empty"):
        p = f["cks"] / f"{kind}.pt"
        resume = out / f"{kind}_resume.pt"
        c += [(f"checkpoint {kind}: train --init", reads(p), [data, f["cks"]], out),
              (f"checkpoint {kind}: evaluate --checkpoint", ["evaluate", "--data", data, "--checkpoint", p, "--json",
                                                             out / "e.json", "--no-progress"], [data, f["cks"]], out),
              (f"checkpoint {kind}: transfer --checkpoint", ["transfer", "--mesh", obj, "--image", photo, "--out",
                                                             out / "o.glb", "--checkpoint", p], [f["cks"]], out)]
        if kind.startswith("evil") or kind == "random":
            c += [(f"checkpoint {kind}: train --resume", ["train", "--data", data, "--out", resume, "--resume"] + tiny,
                   [data], out, p),
                  (f"checkpoint {kind}: train-critic --resume", ["train-critic", "--data", data, "--out", resume,
                                                                 "--resume", "--max-steps", "1", "--no-progress"],
                   [data], out, p),
                  (f"checkpoint {kind}: evaluate --critic", ["evaluate", "--data", data, "--critic", p, "--json",
                                                            out / "e.json", "--no-progress", "--max-samples", "1"],
                   [data, f["cks"]], out)]
    # 2. outputs over inputs and side files
    sample = sorted((data / "samples").glob("*.json"))[0]
    link = work / "link_to_splits.json"
    if not link.exists():
        link.symlink_to(data / "splits.json")
    tr = ["transfer", "--mesh", obj, "--image", photo, "--checkpoint", ck]
    m = [obj.parent]
    c += [("output over input: transfer --json MESH.mtl", tr + ["--out", out / "o.glb", "--json", f["mtl"]], m, out),
          ("output over input: transfer --json the photo", tr + ["--out", out / "o.glb", "--json", photo], m, out),
          ("output over input: transfer --json a glTF's .bin", ["transfer", "--mesh", f["gltf"], "--image", photo,
                                                                "--checkpoint", ck, "--out", out / "o.glb", "--json",
                                                                f["bin"]], m, out),
          ("output over input: transfer --out the .glb mesh", ["transfer", "--mesh", f["glb"], "--image", photo,
                                                               "--checkpoint", ck, "--out", f["glb"]], m, out),
          ("output over input: train --out splits.json",
           ["train", "--data", data, "--out", data / "splits.json"] + tiny, [data], out),
          ("output over input: train --out a sample", ["train", "--data", data, "--out", sample] + tiny, [data], out),
          ("output over input: train --out a link to splits.json", ["train", "--data", data, "--out", link] + tiny,
           [data], out),
          ("output over input: train-critic --out splits.json", ["train-critic", "--data", data, "--out",
                                                                 data / "splits.json", "--max-steps", "1",
                                                                 "--no-progress"], [data], out),
          ("output over input: evaluate --json splits.json",
           ["evaluate", "--data", data, "--json", data / "splits.json", "--no-progress"], [data], out),
          ("output over input: evaluate --json a sample", ["evaluate", "--data", data, "--json", sample,
                                                           "--no-progress"], [data], out),
          ("output over input: evaluate --grid points.npz", ["evaluate", "--data", data, "--json", out / "e.json",
                                                             "--grid", data / "objects" / "obj000" / "points.npz",
                                                             "--no-progress"], [data], out),
          ("output over input: train --out FOLDER", ["train", "--data", data, "--out", f["folder"]] + tiny,
           [data, f["folder"]], out)]
    # 3. NaN / inf in every mesh format
    for p in sorted(f["bad"].glob("*")):
        if p.suffix in (".obj", ".ply", ".stl", ".glb", ".gltf"):
            c.append((f"NaN/inf mesh: {p.name}", ["transfer", "--mesh", p, "--image", photo, "--out", out / "o.glb",
                                                  "--checkpoint", ck], [f["bad"]], out))
    # 4. corrupt dataset files
    import numpy as np

    def points(d):
        (d / "objects" / "obj005" / "points.npz").write_bytes(b"PK\x03\x04 cut")

    def motion(d):
        split = json.loads((d / "splits.json").read_text())
        for sid in split["o_split"]["val"][:1] + split["o_split"]["train"][:1]:
            m = json.loads((d / "samples" / f"{sid}.json").read_text())
            del m["motion"]
            (d / "samples" / f"{sid}.json").write_text(json.dumps(m))

    def splits(d):
        (d / "splits.json").write_text("{ not json")

    def nan_points(d):
        z = dict(np.load(d / "objects" / "obj005" / "points.npz"))
        z["shape_points"][0, 0] = np.nan
        np.savez(d / "objects" / "obj005" / "points.npz", **z)

    def bomb(d):
        split = json.loads((d / "splits.json").read_text())
        shutil.copy(f["imgs"] / "bomb.png", d / "samples" / f"{split['o_split']['val'][0]}.png")
    for name, damage in (("points", points), ("motion", motion), ("splits", splits), ("nan_points", nan_points),
                         ("bomb", bomb)):
        d = corrupt_copy(f, work, name, damage)
        c.append((f"corrupt dataset ({name}): evaluate", ["evaluate", "--data", d, "--json", out / "e.json",
                                                          "--no-progress", "--refine-mode", "raw"], [d], out))
        if name in ("points", "motion", "nan_points"):
            c.append((f"corrupt dataset ({name}): train",
                      ["train", "--data", d, "--out", out / "m.pt"] + tiny, [d], out))
    # 8. images
    c.append(("decompression bomb: transfer --image", ["transfer", "--mesh", obj, "--image", f["imgs"] / "bomb.png",
                                                       "--out", out / "o.glb", "--checkpoint", ck], [f["imgs"]], out))
    # 9. folders as files, a render of broken objects
    c += [("folder as --mesh", ["transfer", "--mesh", f["folder"], "--image", photo, "--out", out / "o.glb"],
           [f["folder"]], out),
          ("folder as --image", ["transfer", "--mesh", obj, "--image", f["folder"], "--out", out / "o.glb"],
           [f["folder"]], out)]
    broken = work / "broken_objects"
    if not broken.exists():
        for k in range(2):
            (broken / f"p0_{k:05d}").mkdir(parents=True)
            (broken / f"p0_{k:05d}" / "mobility.urdf").write_text("<robot> not closed")
    c.append(("render: every object folder broken", ["render", "--objects", broken, "--out", out / "dataset",
                                                     "--per-object", "1", "--seed", "0", "--use-bpy-module",
                                                     "--quiet", "--no-masks"], [broken], out))
    return c


def judge(proc, command: str) -> str:
    err = [line for line in proc.stderr.splitlines() if line.strip() and ": warning:" not in line]
    if proc.returncode not in (1, 2):
        return f"exit {proc.returncode}"
    if len(err) != 1 or not err[0].startswith(f"ca2t {command}: error: "):
        return f"{len(err)} stderr lines: {err[-1][:100] if err else ''}"
    return ""


def run_case(case, f, work: Path) -> tuple:
    name, argv, inputs, out = case[:4]
    resume_from = case[4] if len(case) > 4 else None
    if resume_from is not None:   # the checkpoint given as --out --resume (an output place too)
        target = Path(argv[argv.index("--out") + 1])
        shutil.copy(resume_from, target)
    before, out_before = tree(*inputs), tree(out)
    if f["marker"].exists():
        f["marker"].unlink()
    proc = ca2t(*argv)
    problem = judge(proc, argv[0])
    if f["marker"].exists():
        problem = "CODE RAN from the file; " + problem
    if tree(*inputs) != before:
        problem += "; an input changed"
    if tree(out) != out_before:
        problem += f"; output left: {sorted(set(tree(out)) - set(out_before))[:3]}"
    if resume_from is not None:
        Path(argv[argv.index("--out") + 1]).unlink(missing_ok=True)
    return name, problem.strip("; "), proc.stderr.strip().splitlines()[-1:] if proc.stderr.strip() else []


def full_disk_cases(f, work: Path) -> list:
    """(name, problem or '', skipped) of the four writers on a 64 KB tmpfs."""
    disk = work / "disk"
    disk.mkdir(exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)], capture_output=True, text=True)
    if r.returncode:
        return [(f"full disk: {n}", "", True) for n in ("train", "train-critic", "evaluate", "transfer")]
    results = []
    try:
        data, tiny = f["data"], ["--preset", "tiny", "--max-steps", "1", "--no-progress"]
        runs = [("train", ["train", "--data", data, "--out", disk / "m.pt", "--cache-dir", work / "disk_cache"] + tiny),
                ("train-critic", ["train-critic", "--data", data, "--out", disk / "c.pt", "--max-steps", "1",
                                  "--no-progress"]),
                ("evaluate", ["evaluate", "--data", data, "--json", disk / "e.json", "--no-progress",
                              "--refine-mode", "raw", "--max-samples", "2"]),
                ("transfer", ["transfer", "--mesh", f["obj"], "--image", f["photo"], "--checkpoint", f["ck"],
                              "--out", disk / "o.glb", "--json", disk / "p.json"])]
        for name, argv in runs:
            with open(disk / "filler", "wb") as fill:
                try:
                    fill.write(b"\0" * max(0, shutil.disk_usage(disk).free - 3000))
                except OSError:
                    pass
            proc = ca2t(*argv)
            problem = judge(proc, argv[0])
            left = sorted(p.name for p in disk.iterdir() if p.name != "filler")
            if left:
                problem += f"; left {left}"
            (disk / "filler").unlink()
            results.append((f"full disk: {name}", problem.strip("; "), False))
    finally:
        subprocess.run(["umount", str(disk)], check=False)
    return results


def concurrent_batches(f, work: Path) -> tuple:
    rows = 6
    lst = work / "batch.csv"
    lst.write_text("mesh,image\n" + "".join(f"{f['obj']},{f['photo']}\n" for _ in range(rows)))
    out = work / "batch_out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    argv = [sys.executable, "-m", "ca2t_core", "transfer", "--batch", str(lst), "--out", str(out),
            "--checkpoint", str(f["ck"]), "--no-refine"]
    a = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    b = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    a.communicate(timeout=1800)
    b.communicate(timeout=1800)
    lines = (out / "report.jsonl").read_text().splitlines()
    done = sorted(json.loads(line)["row"] for line in lines)
    problem = "" if done == list(range(1, rows + 1)) else f"report rows {done} for {rows} rows"
    return "two batches at once on one folder", problem


def thin_photo(f, work: Path) -> tuple:
    import resource
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    proc = ca2t("transfer", "--mesh", f["obj"], "--image", f["imgs"] / "thin.png", "--checkpoint", f["ck"],
                "--out", work / "thin.glb")
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    problem = "" if proc.returncode == 0 else f"exit {proc.returncode}: {proc.stderr.strip()[-200:]}"
    note = f"peak RSS of the children so far {max(peak, before) / 1e3:.0f} MB"
    return "thin photo 20000 x 40 (transfers)", problem, note


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", help="run the cases whose name holds this word")
    p.add_argument("--keep", help="work in this folder (kept) instead of a temporary one")
    args = p.parse_args()
    work = Path(args.keep or tempfile.mkdtemp(prefix="ca2t_bad_"))
    work.mkdir(parents=True, exist_ok=True)
    f = build(work)
    handled = failed = skipped = 0
    for case in cases(f, work):
        if args.only and args.only not in case[0]:
            continue
        name, problem, last = run_case(case, f, work)
        ok = not problem
        handled += ok
        failed += not ok
        shown = f"\n       {last[0][:160]}" if last else ""
        print(f"{'ok  ' if ok else 'FAIL'} {name}" + (f": {problem}" if problem else "") + shown, flush=True)
    if not args.only or "disk" in args.only:
        for name, problem, skip in full_disk_cases(f, work):
            skipped += skip
            handled += not skip and not problem
            failed += not skip and bool(problem)
            mark = "skip" if skip else "ok  " if not problem else "FAIL"
            print(f"{mark} {name}" + (f": {problem}" if problem else ""), flush=True)
    if not args.only or "batch" in args.only:
        name, problem = concurrent_batches(f, work)
        handled += not problem
        failed += bool(problem)
        print(f"{'ok  ' if not problem else 'FAIL'} {name}" + (f": {problem}" if problem else ""), flush=True)
    if not args.only or "thin" in args.only:
        name, problem, note = thin_photo(f, work)
        handled += not problem
        failed += bool(problem)
        print(f"{'ok  ' if not problem else 'FAIL'} {name}" + (f": {problem}" if problem else f" ({note})"), flush=True)
    print(f"bad inputs: {handled} handled, {failed} not, {skipped} skipped, of {handled + failed + skipped}")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if not failed else 1


if __name__ == "__main__":
    sys.exit(main())
