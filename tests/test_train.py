"""`ca2t train`: end to end on a tiny synthetic dataset, exact resume, two-process DDP, export."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from ca2t_core.cli import main
from ca2t_core.config import Config, preset
from ca2t_core.model.train import export_weights, lr_at

from synthetic_data import make_dataset

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("train_ds"), n_objects=6, views=6, resolution=40)


def train(data_dir, out, *extra):
    return main(["train", "--data", str(data_dir), "--out", str(out), "--preset", "tiny",
                 "--no-progress", "--cache-dir", str(Path(out).parent / "cache"), *extra])


def records(log):
    return [json.loads(line) for line in Path(log).read_text().splitlines()]


def test_train_writes_checkpoint_log_and_curve(data_dir, tmp_path):
    out = tmp_path / "run" / "ca2t.pt"
    assert train(data_dir, out, "--epochs", "3") == 0
    ck = torch.load(out, weights_only=True)
    cfg = Config.from_dict(ck["config"])
    assert cfg.preset == "tiny" and cfg.resolution == preset("tiny").resolution
    assert ck["state"]["epoch"] == 3 and ck["state"]["step"] > 0
    assert ck["baselines"]["freqmot"]["type"] in ("revolute", "prismatic")
    assert len(ck["baselines"]["randmot"]["angles"]) == ck["baselines"]["train_samples"]
    log = records(out.with_name("ca2t.log.jsonl"))
    assert log[0]["event"] == "config" and log[0]["config"]["preset"] == "tiny"
    epochs = [r for r in log if r["event"] == "epoch"]
    assert [r["epoch"] for r in epochs] == [0, 1, 2]
    assert all(0 <= r["val"]["pose_acc30"] <= 1 and "seg" in r["train_loss"] for r in epochs)
    steps = [r for r in log if r["event"] == "step"]
    assert steps and all(r["samples_per_s"] > 0 and "loader_s" in r for r in steps)
    # the last 1/6 of training runs at the final learning rate
    assert steps[0]["lr"] == cfg.lr and steps[-1]["lr"] == cfg.lr_final
    png = Image.open(out.with_name("ca2t.loss.png"))
    assert png.size[0] > 100
    assert len(np.unique(np.asarray(png).reshape(-1, 3), axis=0)) > 3   # curves drawn, not blank
    # shippable weights: fp16, loadable, small
    size = export_weights(out, tmp_path / "w.pt")
    w = torch.load(tmp_path / "w.pt", weights_only=True)
    assert size < 30e6
    assert all(v.dtype == torch.float16 for v in w["model"].values() if v.is_floating_point())
    assert w["config"] == ck["config"] and w["baselines"] == ck["baselines"]


def test_samples_missing_from_disk_are_named_not_dropped_silently(data_dir, tmp_path, capsys):
    """A split listing samples that samples/ lacks trains on the rest with one warning line per
    part (train, val) that names them; with every train or every val sample gone it refuses."""
    import shutil
    data = tmp_path / "data"
    shutil.copytree(data_dir, data, ignore=shutil.ignore_patterns("cache"))
    split = json.loads((data / "splits.json").read_text())["o_split"]
    train_ids, val_ids = split["train"], split["val"]
    gone_train, gone_val = train_ids[2], val_ids[0]
    (data / "samples" / f"{gone_train}.png").unlink()
    (data / "samples" / f"{gone_val}.json").unlink()
    capsys.readouterr()
    assert train(data, tmp_path / "run" / "ca2t.pt", "--max-steps", "1") == 0
    warning = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert len(warning) == 2
    assert warning[0].startswith(f"ca2t train: warning: 1 of the {len(train_ids)} o_split train samples")
    assert gone_train in warning[0] and f"using the {len(train_ids) - 1} present" in warning[0]
    assert warning[1].startswith(f"ca2t train: warning: 1 of the {len(val_ids)} o_split val samples")
    assert gone_val in warning[1] and f"using the {len(val_ids) - 1} present" in warning[1]
    log = records(tmp_path / "run" / "ca2t.log.jsonl")[0]
    assert (log["train_samples"], log["val_samples"]) == (len(train_ids) - 1, len(val_ids) - 1)
    for sid in val_ids:
        (data / "samples" / f"{sid}.json").unlink(missing_ok=True)
    assert train(data, tmp_path / "run2" / "ca2t.pt", "--max-steps", "1") == 1
    err = capsys.readouterr().err
    assert "error: none of the" in err and "o_split val samples" in err and "Traceback" not in err
    for sid in train_ids:
        (data / "samples" / f"{sid}.json").unlink(missing_ok=True)
    assert train(data, tmp_path / "run3" / "ca2t.pt", "--max-steps", "1") == 1
    err = capsys.readouterr().err
    assert "error: none of the" in err and "o_split train samples" in err and "Traceback" not in err
    assert not (tmp_path / "run2").exists() or not (tmp_path / "run2" / "ca2t.pt").exists()


def test_resume_continues_exactly(data_dir, tmp_path):
    straight = tmp_path / "a" / "ca2t.pt"
    assert train(data_dir, straight, "--epochs", "4", "--max-steps", "10") == 0
    split = tmp_path / "b" / "ca2t.pt"
    assert train(data_dir, split, "--epochs", "4", "--max-steps", "4") == 0   # stops mid-epoch
    assert torch.load(split, weights_only=True)["state"]["batch"] > 0
    assert train(data_dir, split, "--epochs", "4", "--max-steps", "10", "--resume") == 0
    a = torch.load(straight, weights_only=True)
    b = torch.load(split, weights_only=True)
    assert a["state"]["step"] == b["state"]["step"] == 10
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    assert records(split.with_name("ca2t.log.jsonl"))[0]["event"] == "config"
    assert any(r["event"] == "resume" for r in records(split.with_name("ca2t.log.jsonl")))


def test_time_budget_schedule():
    cfg = preset("paper")                       # 50 + 10 epochs: the last 1/6 at 1e-4
    assert lr_at(0.0, cfg) == 1e-3 and lr_at(0.83, cfg) == 1e-3
    assert lr_at(0.84, cfg) == 1e-4 and lr_at(1.0, cfg) == 1e-4


def test_time_budget_stops_training_and_the_checkpoint_resumes(data_dir, tmp_path):
    """``--time-budget`` end to end: with no --epochs the budget alone ends training (the check
    runs after every step, so a budget far below one step's time stops after the first), the
    checkpoint is written with the time used, and ``--resume`` continues from it."""
    out = tmp_path / "run" / "ca2t.pt"
    cfg = preset("tiny")
    # --max-steps 20 only bounds the run should the budget not stop it
    assert train(data_dir, out, "--time-budget", "1e-6", "--max-steps", "20") == 0
    ck = torch.load(out, weights_only=True)
    assert ck["state"]["step"] == 1, "the spent budget stops training after the step that spent it"
    assert ck["state"]["time_used"] >= 1e-6 * 60 and ck["trained"]["time_used_s"] == ck["state"]["time_used"]
    # the budget is spent: the step ran in its last 1/6, at the final learning rate
    assert [g["lr"] for g in ck["optimizer"]["param_groups"]] == [cfg.lr_final]
    saved = [r["reason"] for r in records(out.with_name("ca2t.log.jsonl")) if r["event"] == "checkpoint"]
    assert saved[-2:] == ["stop", "end"]
    first = ck["state"]["time_used"]
    # resumed with a budget it is far from spending: it goes on from step 1 at the first rate
    assert train(data_dir, out, "--resume", "--time-budget", "600", "--max-steps", "3") == 0
    ck = torch.load(out, weights_only=True)
    assert ck["state"]["step"] == 3 and ck["state"]["time_used"] > first
    assert [g["lr"] for g in ck["optimizer"]["param_groups"]] == [cfg.lr]
    log = records(out.with_name("ca2t.log.jsonl"))
    resume = [r for r in log if r["event"] == "resume"]
    assert len(resume) == 1 and resume[0]["state"]["step"] == 1


def test_bad_override_is_a_user_error(data_dir, tmp_path, capsys):
    assert train(data_dir, tmp_path / "x.pt", "--set", "no_such_field=1") != 0
    assert "Config fields" in capsys.readouterr().err


@pytest.mark.slow
def test_two_process_ddp_on_cpu(data_dir, tmp_path):
    out = tmp_path / "ddp" / "ca2t.pt"
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           "-m", "ca2t_core", "train", "--data", str(data_dir), "--out", str(out), "--preset", "tiny",
           "--max-steps", "3", "--no-progress", "--cache-dir", str(tmp_path / "cache")]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    ck = torch.load(out, weights_only=True)
    assert ck["state"]["step"] == 3 and ck["trained"]["world_size"] == 2
    log = records(out.with_name("ca2t.log.jsonl"))
    assert log[0]["world_size"] == 2
    assert not any(k.startswith("module.") for k in ck["model"])
