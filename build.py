#!/usr/bin/env python3
"""One entry point for the project: set up, demo, test, build the Blender extension.

    python3 build.py setup            make .venv and install the project (and its pinned deps)
    python3 build.py demo             set up when needed, then run the main job on examples/
    python3 build.py test [ARGS]      set up when needed, lint (ruff), then run the test suite (ARGS go
                                      to pytest)
    python3 build.py test --fast [ARGS]   the same with only the tests that need no Blender scene,
                                      rendering or training (pytest -m "not slow")
    python3 build.py lint             ruff over the project, as the test command runs it
    python3 build.py test-bpy42 [ARGS]  the add-on tests again on Blender 4.2 LTS (bpy==4.2.23,
                                      in .venv-bpy42, which shares .venv's other packages)
    python3 build.py test-user-blender [ARGS]  the add-on as a user runs it, in .venv-user: bpy,
                                      numpy, exactly what Install PyTorch installs and pytest;
                                      none of .venv's packages
    python3 build.py addon [--wheels DIR]   write dist/ca2t_articulation-<version>.zip
    python3 build.py torch-requirements [--wheels DIR]   write blender_addon/torch_requirements.txt,
                                      what the add-on's "Install PyTorch" installs: the torch,
                                      Pillow and dependencies of .venv, each wheel's sha256

Only the standard library is used here, so this runs on a fresh machine with nothing installed.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import re
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
PY = VENV / "bin" / "python"
STAMP = VENV / ".ca2t-setup"
# Blender 4.2 LTS, the manifest's minimum: a second environment for the add-on tests.
BPY42 = "bpy==4.2.23"
VENV42 = ROOT / ".venv-bpy42"
PY42 = VENV42 / "bin" / "python"
# The tests that drive the add-on (run on both Blender versions); the rest is Blender-independent
# or renders datasets, and runs once, on 5.0.
ADDON_TESTS = ("tests/test_addon*.py", "tests/test_extension*.py", "tests/test_joints.py",
               "tests/test_transfer.py")
# A user's Blender: bpy and the numpy its Python ships, blender_addon/torch_requirements.txt as
# Install PyTorch installs it, pytest; a venv of its own (nothing of .venv, no system packages).
VENV_USER = ROOT / ".venv-user"
PY_USER = VENV_USER / "bin" / "python"
USER_TESTS = ("tests/test_user_blender.py",)


def _requirements_hash() -> str:
    return hashlib.sha256((ROOT / "pyproject.toml").read_bytes() + TORCH_REQUIREMENTS.read_bytes()).hexdigest()


def _pins_file() -> Path:
    """A pip constraints file with the ``name==version`` lines of ``TORCH_REQUIREMENTS`` (no
    hashes: pip takes none in constraints), so that setting up installs torch, Pillow and their
    dependencies at the very versions the add-on's Install PyTorch pins, and not whatever newer
    release of one of them the index has today."""
    pins = [line.split()[0] for line in TORCH_REQUIREMENTS.read_text().splitlines()
            if re.match(r"^[A-Za-z0-9][A-Za-z0-9._-]*==\S+", line)]
    path = VENV / "ca2t-pins.txt"
    path.write_text("\n".join(pins) + "\n")
    return path


def _run(cmd: list, **kw) -> None:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    subprocess.run([str(c) for c in cmd], check=True, cwd=kw.pop("cwd", ROOT), **kw)


def setup(force: bool = False) -> None:
    """Create .venv and install the project into it; a no-op when already up to date."""
    if sys.version_info[:2] != (3, 11):
        sys.exit(f"CA2T needs Python 3.11 (bpy==5.0.1 is built for it); this is {sys.version.split()[0]}")
    if not force and STAMP.exists() and STAMP.read_text() == _requirements_hash() and PY.exists():
        return
    if not PY.exists():
        print(f"creating {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    # torch is named with its exact version first so pip takes the local CPU build; it and its
    # dependencies are held to the pinned versions the tests check the add-on's install against.
    pins = _pins_file()
    _run([PY, "-m", "pip", "install", "-q", "--upgrade", "pip"])
    _run([PY, "-m", "pip", "install", "-c", pins, "torch==2.13.0"])
    _run([PY, "-m", "pip", "install", "-c", pins, "-e", f"{ROOT}[model,blender,test]"])
    STAMP.write_text(_requirements_hash())


def lint() -> int:
    """ruff over the project, with the rules pyproject.toml selects (pyflakes, isort, bugbear, ...)."""
    setup()
    return subprocess.run([str(VENV / "bin" / "ruff"), "check", str(ROOT)], cwd=ROOT).returncode


# The quick lane: the tests marked neither slow (Blender scenes, renders, training; tests/conftest.py
# says which) nor blender_binary.
FAST_MARKERS = "not slow and not blender_binary"


def test(pytest_args: list[str]) -> int:
    if "--fast" in pytest_args:
        pytest_args = ["-m", FAST_MARKERS, *(a for a in pytest_args if a != "--fast")]
    setup()
    if lint():
        print("ruff found the problems above; fix them (`ruff check --fix` sorts imports)", flush=True)
        return 1
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # -rs: the summary names every skipped test and why (a missing fixture, no blender binary)
    proc = subprocess.run([str(PY), "-m", "pytest", "-rs", *pytest_args], cwd=ROOT, env=env)
    return proc.returncode


def setup_bpy42() -> None:
    """Make ``.venv-bpy42``: bpy 4.2 of its own, every other package from ``.venv`` (a ``.pth``
    adds .venv's site-packages after its own, so its bpy comes first)."""
    setup()
    stamp = VENV42 / ".ca2t-setup"
    exit_fix = hashlib.sha256((ROOT / "ca2t_headless" / "bpy_module_exit.py").read_bytes()).hexdigest()
    if stamp.exists() and stamp.read_text() == BPY42 + _requirements_hash() + exit_fix and PY42.exists():
        return
    if not PY42.exists():
        print(f"creating {VENV42}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV42)
    _run([PY42, "-m", "pip", "install", "-q", BPY42, "numpy==1.26.4"])
    site = subprocess.run([str(PY42), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    main_site = subprocess.run([str(PY), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip()
    Path(site, "ca2t_main_venv.pth").write_text(f"import site; site.addsitedir({main_site!r})\n")
    # bpy 4.2 segfaults at exit once an update= callback was registered; every process of this
    # environment leaves with its own status before Blender's teardown (the module says why).
    Path(site, "ca2t_bpy_module_exit.py").write_bytes((ROOT / "ca2t_headless" / "bpy_module_exit.py").read_bytes())
    Path(site, "ca2t_bpy_module_exit.pth").write_text("import ca2t_bpy_module_exit; ca2t_bpy_module_exit.install()\n")
    stamp.write_text(BPY42 + _requirements_hash() + exit_fix)


def test_bpy42(pytest_args: list[str]) -> int:
    setup_bpy42()
    import glob
    files = sorted(f for pattern in ADDON_TESTS for f in glob.glob(str(ROOT / pattern)))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([str(PY42), "-m", "pytest", *files, *pytest_args], cwd=ROOT, env=env)
    return proc.returncode


def _pins(group: str) -> dict:
    """``{name: "name==version"}`` of a pyproject.toml group: ``dependencies`` or an extra's name."""
    import tomllib
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = project["dependencies"] if group == "dependencies" else project["optional-dependencies"][group]
    return {_canonical(re.split(r"[=<>!~\[ ]", r, maxsplit=1)[0]): r for r in reqs}


def setup_user_blender() -> None:
    """Make ``.venv-user`` afresh when its inputs changed: bpy (the ``blender`` extra) with the
    numpy of the core dependencies (Blender's own Python ships numpy, and bpy's own requirements),
    then ``TORCH_REQUIREMENTS`` the way the add-on's Install PyTorch installs it (hash-checked,
    wheels only), then pytest (the ``test`` extra's pin) and nothing else of that extra."""
    if sys.version_info[:2] != (3, 11):
        sys.exit(f"CA2T needs Python 3.11 (bpy==5.0.1 is built for it); this is {sys.version.split()[0]}")
    stamp = VENV_USER / ".ca2t-setup"
    want = _requirements_hash()
    if stamp.exists() and stamp.read_text() == want and PY_USER.exists():
        return
    print(f"creating {VENV_USER}", flush=True)
    venv.EnvBuilder(with_pip=True, clear=True).create(VENV_USER)  # clear: no package left from before
    _run([PY_USER, "-m", "pip", "install", "-q", _pins("blender")["bpy"], _pins("dependencies")["numpy"]])
    _run([PY_USER, "-m", "pip", "install", "-q", "--require-hashes", "--only-binary=:all:", "-r", TORCH_REQUIREMENTS])
    _run([PY_USER, "-m", "pip", "install", "-q", _pins("test")["pytest"]])
    stamp.write_text(want)


def test_user_blender(pytest_args: list[str]) -> int:
    setup_user_blender()
    _run([PY_USER, "-m", "pip", "list", "--format=freeze"])  # the log says what the run had
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([str(PY_USER), "-m", "pytest", "-rs", *USER_TESTS, *pytest_args], cwd=ROOT, env=env)
    return proc.returncode


def demo() -> int:
    setup()
    from_here = [str(PY), "-m", "ca2t_core", "demo"]
    print("+", " ".join(from_here), flush=True)
    return subprocess.run(from_here, cwd=ROOT).returncode


def addon(wheels: str | None) -> int:
    setup()
    cmd = [str(PY), str(ROOT / "blender_addon" / "package.py")]
    if wheels:
        cmd += ["--wheels", wheels]
    return subprocess.run(cmd, cwd=ROOT).returncode


TORCH_REQUIREMENTS = ROOT / "blender_addon" / "torch_requirements.txt"
TORCH_ROOTS = ("torch", "pillow")  # what "Install PyTorch" installs; their dependencies come along


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def tested_versions(roots=TORCH_ROOTS) -> dict:
    """``{name: version}`` of ``roots`` and everything they require, as installed in .venv
    (``pip show``: the dependencies its environment markers select)."""
    found, todo = {}, list(roots)
    while todo:
        name = todo.pop(0)
        if _canonical(name) in found:
            continue
        out = subprocess.run([str(PY), "-m", "pip", "show", name], capture_output=True, text=True,
                             check=True).stdout
        fields = dict(line.split(": ", 1) for line in out.splitlines() if ": " in line)
        found[_canonical(name)] = fields["Version"]
        todo += [r.strip() for r in fields.get("Requires", "").split(",") if r.strip()]
    return found


def torch_requirements(wheels: str | None = None) -> int:
    """Write ``TORCH_REQUIREMENTS``: one ``name==version`` line per package of
    :func:`tested_versions` with the sha256 of its wheel, as ``pip download`` gets it for this
    machine (the tested local build: ``torch==2.13.0+cpu``), and of every matching wheel in
    ``wheels`` (other platforms' wheels, e.g. from ``pip download --platform win_amd64
    --only-binary=:all: --no-deps``). The line pins the public version, the hashes pick the files."""
    setup()
    versions = tested_versions()
    hashes: dict = {name: set() for name in versions}
    tags: set = set()
    with tempfile.TemporaryDirectory() as tmp:
        _run([PY, "-m", "pip", "download", "--no-deps", "--only-binary=:all:", "-d", tmp,
              *(f"{name}=={version}" for name, version in versions.items())])
        for folder in [Path(tmp)] + ([Path(wheels)] if wheels else []):
            for whl in sorted(folder.glob("*.whl")):
                parts = whl.name[:-len(".whl")].split("-")
                name, version = _canonical(parts[0]), parts[1]
                if name in versions and version.split("+")[0] == versions[name].split("+")[0]:
                    hashes[name].add(hashlib.sha256(whl.read_bytes()).hexdigest())
                    tags.add(f"{parts[-3]}-{parts[-1].split('.')[-1]}")  # python, newest platform tag
    missing = sorted(name for name, found in hashes.items() if not found)
    if missing:
        sys.exit(f"no wheel found for {', '.join(missing)}")
    lines = ["# What the add-on's Install PyTorch button installs (pip install --require-hashes -r this file):",
             "# torch, Pillow and their dependencies at the versions the project is tested with, each",
             "# with the sha256 of its wheels. Made from .venv by `python3 build.py torch-requirements",
             "# [--wheels DIR]` (DIR: more platforms' wheels); do not edit by hand.",
             "# Wheels hashed: " + ", ".join(sorted(tags)), ""]
    for name in sorted(versions):
        pin = f"{name}=={versions[name].split('+')[0]}"
        lines.append(" \\\n".join([pin, *(f"    --hash=sha256:{h}" for h in sorted(hashes[name]))]))
    TORCH_REQUIREMENTS.write_text("\n".join(lines) + "\n")
    print(f"wrote {TORCH_REQUIREMENTS} ({len(versions)} packages)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("setup", help="create .venv and install everything")
    p.add_argument("--force", action="store_true", help="reinstall even when up to date")
    sub.add_parser("demo", help="set up when needed and run the demo on examples/")
    sub.add_parser("test", help="set up when needed, lint and run the test suite (--fast: the quick lane)",
                   add_help=False)
    sub.add_parser("lint", help="ruff over the project (part of test)")
    sub.add_parser("test-bpy42", help="the add-on tests on Blender 4.2 LTS (bpy 4.2)", add_help=False)
    sub.add_parser("test-user-blender", add_help=False,
                   help="the add-on in a user's Blender: bpy, numpy, Install PyTorch's packages, pytest")
    p = sub.add_parser("addon", help="build the Blender extension zip into dist/")
    p.add_argument("--wheels", help="folder of wheels to bundle for offline machines")
    p = sub.add_parser("torch-requirements", help="write blender_addon/torch_requirements.txt (pinned, hashed)")
    p.add_argument("--wheels", help="a folder of other platforms' wheels to hash as well")
    args, rest = parser.parse_known_args(argv)
    if args.command == "setup":
        setup(force=args.force)
        return 0
    if args.command == "demo":
        return demo()
    if args.command == "test":
        return test(rest)
    if args.command == "lint":
        return lint()
    if args.command == "test-bpy42":
        return test_bpy42(rest)
    if args.command == "test-user-blender":
        return test_user_blender(rest)
    if args.command == "addon":
        return addon(args.wheels)
    if args.command == "torch-requirements":
        return torch_requirements(args.wheels)
    return 2


if __name__ == "__main__":
    sys.exit(main())
