"""``ca2t render`` works from any folder and never mixes or misplaces a dataset: relative paths
are the caller's, an ``--out`` that is the objects folder or a file is refused, so is an empty
objects folder, and so is adding to a dataset made with another seed or resolution."""
import subprocess
import sys

import pytest

pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


def _ca2t(*argv, cwd):
    return subprocess.run([sys.executable, "-m", "ca2t_core", *argv], cwd=cwd, capture_output=True,
                          text=True, timeout=600, env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(S.ROOT)})


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    d = tmp_path_factory.mktemp("render_safety")
    assert _ca2t("generate", "--out", "objs", "--count", "1", "--seed", "0", "--quiet", cwd=d).returncode == 0
    proc = _ca2t("render", "--objects", "objs", "--out", "data", "--per-object", "1", "--seed", "0",
                 "--resolution", "32", "--use-bpy-module", "--quiet", "--no-masks", cwd=d)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return d


def test_relative_paths_are_the_callers(rendered):
    samples = sorted(p.name for p in (rendered / "data" / "samples").iterdir())
    assert len([s for s in samples if s.endswith(".png")]) == 1
    assert not (S.ROOT / "data").exists() and not (S.ROOT / "objs").exists()


@pytest.mark.parametrize("extra, message", [
    (["--seed", "1", "--resolution", "32"], "rendered with another --seed"),
    (["--seed", "0", "--resolution", "48"], "rendered at 32 px, not --resolution 48"),
])
def test_adding_to_a_dataset_of_another_seed_or_resolution_is_refused(rendered, extra, message):
    proc = _ca2t("render", "--objects", "objs", "--out", "data", "--per-object", "2", *extra,
                 "--use-bpy-module", "--quiet", "--no-masks", cwd=rendered)
    assert proc.returncode == 1 and message in proc.stderr, proc.stderr
    assert len(list((rendered / "data" / "samples").glob("*.png"))) == 1  # nothing added


def test_bad_out_and_empty_objects_are_refused(rendered, tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "afile").write_text("x")
    cases = [
        (["--objects", str(rendered / "objs"), "--out", str(rendered / "objs")], "inside --objects"),
        (["--objects", str(rendered / "objs"), "--out", str(rendered / "objs" / "d")], "inside --objects"),
        (["--objects", str(rendered / "objs"), "--out", "afile"], "is a file"),
        (["--objects", "empty", "--out", "d"], "holds no object folders"),
    ]
    for argv, message in cases:
        proc = _ca2t("render", *argv, "--per-object", "1", "--seed", "0", "--use-bpy-module", "--quiet",
                     cwd=tmp_path)
        assert proc.returncode == 1 and message in proc.stderr, (argv, proc.stderr)
    assert not (tmp_path / "d").exists() and not (rendered / "objs" / "d").exists()


def test_objects_that_all_fail_to_load_are_an_error_that_leaves_nothing(rendered, tmp_path):
    import shutil
    name = next(p.name for p in (rendered / "objs").iterdir() if p.is_dir())
    for k in range(2):
        broken = tmp_path / "broken" / f"{name}_{k}"
        shutil.copytree(rendered / "objs" / name, broken)
        (broken / "mobility.urdf").write_text("<robot> not closed")
    proc = _ca2t("render", "--objects", "broken", "--out", "d", "--per-object", "1", "--seed", "0",
                 "--resolution", "32", "--use-bpy-module", "--quiet", "--no-masks", cwd=tmp_path)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 1 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("ca2t render: error: --objects") and "none of its 2 object folder(s)" in lines[0]
    assert not (tmp_path / "d").exists()


def test_objects_inside_the_folders_the_render_writes_are_refused(rendered, tmp_path):
    import shutil
    shutil.copytree(rendered / "objs", tmp_path / "d" / "objects")
    proc = _ca2t("render", "--objects", "d/objects", "--out", "d", "--per-object", "1", "--seed", "0",
                 "--use-bpy-module", "--quiet", cwd=tmp_path)
    assert proc.returncode == 1 and "inside the objects/ folder of --out" in proc.stderr, proc.stderr
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == ["objects"]
