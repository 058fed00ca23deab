"""``python3 build.py test --fast`` is the quick lane: pytest with ``-m "not slow and not
blender_binary"``, and the files that drive Blender are marked slow (``conftest.SLOW_FILES``)."""
import re
import subprocess
from pathlib import Path

from conftest import SLOW_FILES

import build

TESTS = Path(__file__).resolve().parent


def test_fast_passes_the_marker_expression_to_pytest_and_not_the_flag(monkeypatch):
    calls = []
    monkeypatch.setattr(build, "setup", lambda: None)
    monkeypatch.setattr(build, "lint", lambda: 0)
    monkeypatch.setattr(subprocess, "run", lambda cmd, **kw: calls.append(cmd) or subprocess.CompletedProcess(cmd, 0))
    assert build.main(["test", "--fast", "-k", "motion"]) == 0
    (cmd,) = calls
    assert cmd[-4:] == ["-m", "not slow and not blender_binary", "-k", "motion"]
    assert "--fast" not in cmd
    calls.clear()
    assert build.main(["test", "-x"]) == 0
    assert "not slow and not blender_binary" not in calls[0] and calls[0][-1] == "-x"


def test_every_file_that_needs_blender_at_its_top_is_in_the_slow_set():
    files = {p.name for p in TESTS.glob("test_*.py")}
    assert SLOW_FILES <= files                       # no name left over from a renamed file
    top_level_blender = re.compile(r"^(?:bpy = )?pytest\.importorskip\(\"bpy\"\)|^import bpy", re.M)
    drives = {name for name in files if top_level_blender.search((TESTS / name).read_text())}
    assert drives - SLOW_FILES == set()
