"""Arrows only point down: ``ca2t_core`` (the bpy-free library) imports nothing from the Blender
side (``blender_addon``, ``render_scripts``, ``ca2t_headless``) nor ``bpy``; inside it each stage
imports only the stages below it (``STAGES``, as each subpackage's docstring says); no module of
the project imports itself through a circle of others; the ``ca2t`` command still reaches the
headless Blender commands."""
import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ABOVE = {"blender_addon", "render_scripts", "ca2t_headless", "bpy", "addon_utils", "mathutils"}


# What each stage of ca2t_core may import besides ``errors`` and ``config`` (the top-level
# plumbing every stage uses); the entry points (``cli``, ``__main__``) may import any.
STAGES = {
    "geometry": set(),
    "formats": {"geometry"},
    "data": {"geometry", "formats"},
    "refinement": {"geometry"},
    "editing": {"geometry", "refinement"},
    "model": {"geometry", "formats", "data", "refinement"},
}
TOP_LEVEL = {"__init__", "__main__", "cli", "config", "errors"}
PACKAGES = ("ca2t_core", "blender_addon", "ca2t_headless", "render_scripts")


def _imported_names(path: Path):
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _project_imports(path: Path, modules: set):
    """``(line, module)`` of every project module ``path`` imports, at any depth of the file
    (function-level imports included: a lazy import is still an arrow), relative ones resolved."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parts = parts[:len(parts) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            targets = [f"{base}.{alias.name}" for alias in node.names]
            targets = [t if t in modules else base for t in targets]
        else:
            continue
        for target in targets:
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name:
                yield node.lineno, target


def _all_modules() -> dict:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def test_ca2t_core_source_imports_nothing_from_the_blender_side():
    found = [f"{p.relative_to(ROOT)}:{line}: {name}"
             for p in sorted((ROOT / "ca2t_core").rglob("*.py"))
             for line, name in _imported_names(p) if name.split(".")[0] in ABOVE]
    assert not found, "ca2t_core imports the Blender side:\n" + "\n".join(found)


def test_only_the_entry_points_sit_at_the_top_of_ca2t_core():
    top = {p.stem for p in (ROOT / "ca2t_core").glob("*.py")}
    assert top == TOP_LEVEL, f"modules outside a stage: {sorted(top - TOP_LEVEL)}"
    stages = {p.parent.name for p in (ROOT / "ca2t_core").glob("*/__init__.py")}
    assert stages == set(STAGES), stages ^ set(STAGES)
    for stage in STAGES:
        doc = ast.get_docstring(ast.parse((ROOT / "ca2t_core" / stage / "__init__.py").read_text()))
        assert doc and "May import" in doc, f"ca2t_core/{stage}/__init__.py does not say what it may import"


def test_each_stage_imports_only_the_stages_below_it():
    modules = _all_modules()
    found = []
    for name, path in modules.items():
        parts = name.split(".")
        if parts[0] != "ca2t_core" or len(parts) < 3:
            continue
        stage = parts[1]
        for line, target in _project_imports(path, set(modules)):
            tparts = target.split(".")
            if tparts[0] != "ca2t_core" or len(tparts) < 2 or tparts[1] in ("errors", "config", stage):
                continue
            if tparts[1] not in STAGES[stage]:
                found.append(f"{path.relative_to(ROOT)}:{line}: {stage} imports {target}")
    assert not found, "imports against the stage order:\n" + "\n".join(found)


def test_no_import_circle_anywhere_in_the_project():
    modules = _all_modules()
    graph = {name: {t for _, t in _project_imports(path, set(modules))} for name, path in modules.items()}
    # Tarjan's strongly connected components: a component of more than one module is a circle.
    index, low, stack, on_stack, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"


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
