"""Every package the project imports is declared where it is needed, and the default Transfer
runs without what is declared nowhere.

- ``ca2t_core`` imports the core dependencies of pyproject.toml and torch (the ``model`` extra)
  only; ``ca2t_headless`` and ``render_scripts`` also bpy (the ``blender`` extra); the test
  extra's tools are the tests' alone.
- The add-on and every ``ca2t_core`` module it reaches (lazy imports inside functions counted)
  import only what a user's Blender has: Blender's own modules and numpy, plus what Install
  PyTorch installs (``blender_addon/torch_requirements.txt``).
- A ``ca2t transfer`` with refinement on, and ``ca2t generate``, run with the packages of no
  declaration (scipy) and of the extras they do not need blocked.

Imports are read from the source (``ast``), at any depth of a file.
"""
import ast
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIRST_PARTY = {"ca2t_core", "blender_addon", "ca2t_headless", "render_scripts"}
# Modules that are no distribution's name: the distribution that provides each.
PROVIDED_BY = {"PIL": "pillow", "bmesh": "bpy", "mathutils": "bpy", "bpy_extras": "bpy", "addon_utils": "bpy",
               "gpu": "bpy", "gpu_extras": "bpy", "blf": "bpy", "bl_math": "bpy", "idprop": "bpy",
               "aud": "bpy", "freestyle": "bpy", "imbuf": "bpy"}
# What every Blender's Python has: Blender's own modules and numpy.
BLENDER_SHIPS = {"bpy", "numpy"}


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _names(requirements) -> set:
    return {_canonical(re.split(r"[=<>!~\[; ]", r, maxsplit=1)[0]) for r in requirements}


PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
CORE = _names(PROJECT["dependencies"])
EXTRAS = {k: _names(v) for k, v in PROJECT["optional-dependencies"].items()}
INSTALL_PYTORCH = {_canonical(m.group(1)) for m in re.finditer(
    r"^([A-Za-z0-9][A-Za-z0-9._-]*)==", (ROOT / "blender_addon" / "torch_requirements.txt").read_text(), re.M)}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for pkg in FIRST_PARTY for p in sorted((ROOT / pkg).rglob("*.py"))}
# render_scripts run as scripts: their siblings are imported by their bare names
SCRIPT_SIBLINGS = {p.stem for p in (ROOT / "render_scripts").glob("*.py")}


def imports(module: str):
    """``(line, absolute module name)`` of every import in ``module``'s file, relative ones resolved;
    ``from a import b`` gives ``a.b`` when that is a project module, else ``a``."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
            for alias in node.names:
                full = f"{base}.{alias.name}"
                yield node.lineno, full if full in MODULES else base


def third_party(module: str) -> set:
    """``(top-level module, line)`` of the imports of ``module`` that are neither the standard
    library nor the project."""
    out = set()
    for line, name in imports(module):
        top = name.split(".")[0]
        if top in FIRST_PARTY or top in sys.stdlib_module_names:
            continue
        if module.startswith("render_scripts.") and top in SCRIPT_SIBLINGS:
            continue
        out.add((top, line))
    return out


def distribution(top: str) -> str:
    return _canonical(PROVIDED_BY.get(top, top))


def reached_from(prefix: str) -> set:
    """The project modules under ``prefix`` and every project module they import, transitively."""
    seen, todo = set(), [m for m in MODULES if m == prefix or m.startswith(prefix + ".")]
    while todo:
        module = todo.pop()
        if module in seen:
            continue
        seen.add(module)
        for _, name in imports(module):
            parts = name.split(".")
            todo += [p for p in (".".join(parts[:k]) for k in range(1, len(parts) + 1)) if p in MODULES]
    return seen


def undeclared(modules, allowed: set) -> list:
    return sorted(f"{m}, line {line}: {top} (distribution {distribution(top)})"
                  for m in modules for top, line in third_party(m) if distribution(top) not in allowed)


def test_the_extras_are_the_model_the_blender_side_and_the_tests():
    assert CORE == {"numpy", "pillow", "tqdm"}
    assert EXTRAS["model"] == {"torch"} and EXTRAS["blender"] == {"bpy"}
    assert {"ca2t", "pytest"} <= EXTRAS["test"]


def test_the_library_imports_only_the_core_dependencies_and_torch():
    library = [m for m in MODULES if m.split(".")[0] == "ca2t_core"]
    assert len(library) > 40
    found = undeclared(library, CORE | EXTRAS["model"])
    assert not found, "ca2t_core imports what pyproject.toml's dependencies and the model extra do not declare:\n" + \
        "\n".join(found)


def test_the_blender_side_imports_only_the_core_dependencies_and_the_extras():
    side = [m for m in MODULES if m.split(".")[0] in ("ca2t_headless", "render_scripts")]
    found = undeclared(side, CORE | EXTRAS["model"] | EXTRAS["blender"])
    assert not found, "undeclared in pyproject.toml:\n" + "\n".join(found)


def test_the_addon_imports_only_what_blender_and_install_pytorch_provide():
    reached = reached_from("blender_addon")
    assert "ca2t_core.refinement.joint_candidates" in reached and "ca2t_core.model.predictor" in reached
    found = undeclared(reached, BLENDER_SHIPS | INSTALL_PYTORCH)
    assert not found, ("the add-on reaches imports that neither Blender ships nor Install PyTorch installs "
                       "(blender_addon/torch_requirements.txt):\n" + "\n".join(found))


def test_the_check_finds_an_undeclared_import(tmp_path, monkeypatch):
    """An ``import scipy`` added to a refinement module is reported, for the library and the add-on."""
    path = tmp_path / "joint_candidates.py"
    path.write_text(MODULES["ca2t_core.refinement.joint_candidates"].read_text() + "\nimport scipy.ndimage\n")
    monkeypatch.setitem(MODULES, "ca2t_core.refinement.joint_candidates", path)
    assert [f for f in undeclared(["ca2t_core.refinement.joint_candidates"], CORE | EXTRAS["model"])
            if "scipy" in f]
    assert [f for f in undeclared(reached_from("blender_addon"), BLENDER_SHIPS | INSTALL_PYTORCH) if "scipy" in f]


# ---- running without what is declared nowhere ----------------------------------------------------

def _blocking(tmp_path, names) -> dict:
    """An environment whose Python cannot import ``names`` (a sitecustomize sets them to None in
    ``sys.modules``, as a Python without them behaves: ModuleNotFoundError)."""
    site = tmp_path / "blocked"
    site.mkdir()
    (site / "sitecustomize.py").write_text(
        "import sys\n" + "".join(f"sys.modules[{n!r}] = None\n" for n in names))
    import os
    return dict(os.environ, PYTHONPATH=f"{site}{os.pathsep}{ROOT}")


def _ca2t(args, env, timeout=600):
    return subprocess.run([sys.executable, "-m", "ca2t_core", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)


NOWHERE = ("scipy", "scipy.ndimage", "scipy.spatial")
TEST_TOOLS = ("trimesh", "yourdfpy", "urdf_parser_py", "mujoco")


def test_transfer_with_refinement_runs_without_scipy(tmp_path):
    pytest.importorskip("bpy")
    env = _blocking(tmp_path, NOWHERE + TEST_TOOLS)
    check = subprocess.run([sys.executable, "-c", "import scipy"], env=env, capture_output=True, text=True)
    assert check.returncode != 0 and "ModuleNotFoundError" in check.stderr
    out = tmp_path / "o.glb"
    proc = _ca2t(["transfer", "--mesh", str(ROOT / "examples" / "cabinet.obj"),
                  "--image", str(ROOT / "examples" / "photo.png"), "--out", str(out),
                  "--json", str(tmp_path / "o.json")], env)   # refinement is on unless --no-refine
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert out.is_file() and out.read_bytes()[:4] == b"glTF"
    import json
    prediction = json.loads((tmp_path / "o.json").read_text())
    assert len(prediction["hypotheses"]) > 1   # refinement ranked the geometry's candidates


def test_generate_and_help_run_with_the_core_dependencies_alone(tmp_path):
    env = _blocking(tmp_path, NOWHERE + TEST_TOOLS + ("torch", "bpy"))
    assert _ca2t(["--help"], env, 120).returncode == 0
    proc = _ca2t(["generate", "--out", str(tmp_path / "objects"), "--count", "2", "--seed", "3", "--quiet"], env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert len(list((tmp_path / "objects").glob("*/mobility.urdf"))) == 2


def test_a_command_missing_an_extra_names_the_extra(capsys):
    import argparse

    from ca2t_core import cli

    def needs_torch(args):
        raise ModuleNotFoundError("No module named 'torch'", name="torch")
    args = argparse.Namespace(command="train", _run=needs_torch)
    assert cli._main(args) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("ca2t train: error: needs torch") and "pip install 'ca2t[model]'" in err
    assert len(err.splitlines()) == 1

    def needs_scipy(args):   # what no extra provides stays a bug, with its traceback
        raise ModuleNotFoundError("No module named 'scipy'", name="scipy")
    with pytest.raises(ModuleNotFoundError):
        cli._main(argparse.Namespace(command="train", _run=needs_scipy))
