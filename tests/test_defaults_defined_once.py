"""The movable threshold and the animation's frames are defined once
(``editing.articulation_plan``: ``MOVABLE_THRESHOLD`` from the model's ``Config``, ``REST_FRAME``
/ ``MOVED_FRAME``) and every default of ``ca2t transfer``, the add-on and ``KeyframeSettings``
is that definition, not a copy of its number."""
import argparse
import re
from pathlib import Path

from ca2t_core.config import Config
from ca2t_core.editing import articulation_plan as plan
from ca2t_headless import transfer

ROOT = Path(__file__).resolve().parents[1]


def test_the_command_line_and_the_keyframes_take_the_one_definition():
    p = argparse.ArgumentParser()
    transfer.add_arguments(p)
    args = p.parse_args(["--out", "o.glb"])
    assert args.threshold == plan.MOVABLE_THRESHOLD == Config().movable_threshold
    assert tuple(args.frames) == (plan.REST_FRAME, plan.MOVED_FRAME)
    keys = plan.KeyframeSettings()
    assert (keys.frame_start, keys.frame_end) == (plan.REST_FRAME, plan.MOVED_FRAME)


def test_no_other_module_writes_the_numbers_again():
    copies = re.compile(r"default=48\b|default=0\.5\b|\(1, 48\)|threshold=0\.5\b|threshold = 0\.5\b")
    found = [f"{path.relative_to(ROOT)}:{n}" for folder in ("ca2t_core", "ca2t_headless", "blender_addon")
             for path in sorted((ROOT / folder).rglob("*.py"))
             for n, line in enumerate(path.read_text().splitlines(), 1) if copies.search(line)]
    assert found == []
