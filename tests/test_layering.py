"""Arrows only point down: ``ca2t_core`` (the bpy-free library) imports nothing from the Blender
side (``blender_addon``, ``render_scripts``, ``ca2t_headless``) nor ``bpy``; the ``ca2t`` command
still reaches the headless Blender commands."""
import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ABOVE = {"blender_addon", "render_scripts", "ca2t_headless", "bpy", "addon_utils", "mathutils"}


def _imported_names(path: Path):
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module


def test_ca2t_core_source_imports_nothing_from_the_blender_side():
    found = [f"{p.relative_to(ROOT)}:{line}: {name}"
             for p in sorted((ROOT / "ca2t_core").rglob("*.py"))
             for line, name in _imported_names(p) if name.split(".")[0] in ABOVE]
    assert not found, "ca2t_core imports the Blender side:\n" + "\n".join(found)


def test_importing_every_ca2t_core_module_loads_no_blender_side_module():
    code = ("import importlib, pkgutil, sys, ca2t_core\n"
            "for m in pkgutil.walk_packages(ca2t_core.__path__, 'ca2t_core.'):\n"
            "    if m.name != 'ca2t_core.__main__': importlib.import_module(m.name)\n"
            "from ca2t_core.cli import build_parser; build_parser()\n"
            f"print(sorted(n for n in sys.modules if n.split('.')[0] in {sorted(ABOVE - {'ca2t_headless'})!r}))\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "[]"


def test_ca2t_command_still_dispatches_to_transfer_and_demo(tmp_path):
    # From another folder, as ``python -m ca2t_core`` and as the installed ``ca2t`` script (which
    # maps only ca2t_core): the Blender side is found in the checkout.
    runs = [([sys.executable, "-m", "ca2t_core"], {"PYTHONPATH": str(ROOT)})]
    script = Path(sys.executable).with_name("ca2t")
    if script.is_file():
        runs.append(([str(script)], {}))
    for prefix, env in runs:
        for command in ("transfer", "demo"):
            proc = subprocess.run([*prefix, command, "--help"], cwd=tmp_path, capture_output=True,
                                  text=True, timeout=120, env={"PATH": "/usr/bin:/bin", **env})
            assert proc.returncode == 0, proc.stderr[-2000:]
            assert "--checkpoint" in proc.stdout
