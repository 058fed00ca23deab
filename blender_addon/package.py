#!/usr/bin/env python3
"""Build the Blender extension zip: ``dist/ca2t_articulation-<version>.zip``.

    python3 build.py addon [--wheels DIR]        (or: python3 blender_addon/package.py ...)

The zip holds one folder, ``ca2t_articulation/`` (Blender 4.2+ reads a manifest in a single top
folder; an older Blender installs that folder as one add-on, which says it needs 4.2 instead of
seven loose broken modules), with the add-on modules, ``torch_requirements.txt`` and
``blender_manifest.toml``, and the library as a wheel,
``wheels/ca2t_core-<version>+<content hash>-py3-none-any.whl`` (its modules and the shipped weights
``ca2t_core/weights/*``), listed in the manifest's ``wheels``: Blender installs it into its managed
extension site-packages and removes it on uninstall, as the extension rules require (no add-on
touches ``sys.path``). The content hash in the version makes a changed library
a new wheel, so installing a newer zip replaces it. With ``--wheels DIR``, every ``.whl`` of DIR
goes under ``wheels/`` too, so Blender installs them offline (e.g. ``pip download torch pillow
--only-binary=:all: --python-version 3.11 -d DIR``).
Installable with Edit > Preferences > Get Extensions > Install from Disk, or
``blender --command extension install-file -r user_default -e dist/ca2t_articulation-*.zip``.

Standard library only.
"""
from __future__ import annotations

import argparse
import base64
import hashlib
import io
import sys
import tomllib
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CORE = ROOT / "ca2t_core"
SKIP_DIRS = {"__pycache__"}
ADDON_SKIP = {"package.py"}
ADDON_DATA = {"torch_requirements.txt"}  # what "Install PyTorch" installs, pinned and hashed
# What of ca2t_core the extension needs: its Python modules and the shipped weights.
CORE_SUFFIXES = {".py"}
WEIGHT_SUFFIXES = {".pt", ".json"}


def _files(folder: Path, keep) -> list:
    out = []
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder)
        if path.is_file() and not (set(rel.parts) & SKIP_DIRS) and keep(rel):
            out.append((path, rel))
    return out


# Wheel platform tags -> Blender extension platforms.
PLATFORMS = (("manylinux", "x86_64", "linux-x64"), ("linux", "x86_64", "linux-x64"),
             ("manylinux", "aarch64", "linux-arm64"), ("win", "amd64", "windows-x64"),
             ("macosx", "arm64", "macos-arm64"), ("macosx", "x86_64", "macos-x64"))


def wheel_platforms(wheels: list) -> list:
    """The Blender platforms the platform-specific wheels are for (empty: pure Python only)."""
    found = set()
    for w in wheels:
        tag = w.stem.split("-")[-1].lower()
        if tag == "any":
            continue
        found |= {name for os_, arch, name in PLATFORMS if tag.startswith(os_) and tag.endswith(arch)}
    return sorted(found)


def manifest_text(wheels: list) -> str:
    """The manifest, with a ``wheels`` list (and ``platforms`` for platform-specific wheels)
    when wheels are bundled."""
    text = (HERE / "blender_manifest.toml").read_text()
    if wheels:
        lines = "wheels = [" + ", ".join(f'"./wheels/{w.name}"' for w in wheels) + "]\n"
        platforms = wheel_platforms(wheels)
        if platforms:
            lines += "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]\n"
        # Top-level keys must come before the first [table].
        head, sep, tail = text.partition("\n[")
        text = f"{head.rstrip()}\n\n{lines}{sep}{tail}" if sep else f"{text}\n{lines}"
    return text


def _version() -> str:
    text = (ROOT / "pyproject.toml").read_text()
    return tomllib.loads(text)["project"]["version"] if "[project]" in text else "0.0.0"


def core_wheel(files: list) -> tuple:
    """``(file name, bytes)`` of a pure-Python wheel of ``ca2t_core`` holding ``files``
    ((source Path, path inside ca2t_core) pairs), versioned ``<project version>+<content hash>``."""
    digest = hashlib.sha256()
    for src, rel in files:
        digest.update(rel.as_posix().encode() + b"\0" + src.read_bytes())
    version = f"{_version()}+{digest.hexdigest()[:12]}"
    info = f"ca2t_core-{version}.dist-info"
    meta = {f"{info}/METADATA": f"Metadata-Version: 2.1\nName: ca2t_core\nVersion: {version}\n",
            f"{info}/WHEEL": "Wheel-Version: 1.0\nGenerator: ca2t package.py\nRoot-Is-Purelib: true\n"
                             "Tag: py3-none-any\n",
            f"{info}/top_level.txt": "ca2t_core\n"}
    record, buf = [], io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        def put(name, data, method=zipfile.ZIP_DEFLATED):
            z.writestr(zipfile.ZipInfo(name, (2020, 1, 1, 0, 0, 0)), data, method)
            sha = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
            record.append(f"{name},sha256={sha},{len(data)}")
        for src, rel in files:
            big = rel.suffix in WEIGHT_SUFFIXES
            put(f"ca2t_core/{rel.as_posix()}", src.read_bytes(), zipfile.ZIP_STORED if big else zipfile.ZIP_DEFLATED)
        for name, text in meta.items():
            put(name, text.encode())
        record.append(f"{info}/RECORD,,")
        z.writestr(zipfile.ZipInfo(f"{info}/RECORD", (2020, 1, 1, 0, 0, 0)), "\n".join(record) + "\n")
    return f"ca2t_core-{version}-py3-none-any.whl", buf.getvalue()


def build(out_dir: Path, wheels_dir: Path | None = None) -> Path:
    manifest = tomllib.loads((HERE / "blender_manifest.toml").read_text())
    wheels = sorted(Path(wheels_dir).glob("*.whl")) if wheels_dir else []
    if wheels_dir and not wheels:
        sys.exit(f"no .whl files in {wheels_dir}; fill it with `pip download torch pillow "
                 f"--only-binary=:all: --python-version 3.11 -d {wheels_dir}`")
    weights = _files(CORE / "weights", lambda r: r.suffix in WEIGHT_SUFFIXES) if (CORE / "weights").is_dir() else []
    if not weights:
        print("warning: ca2t_core/weights/ has no weights; the extension will ask for a checkpoint",
              file=sys.stderr)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{manifest['id']}-{manifest['version']}.zip"
    tmp = path.with_suffix(".zip.tmp")
    core = _files(CORE, lambda r: r.suffix in CORE_SUFFIXES) + [(src, Path("weights") / rel) for src, rel in weights]
    core_name, core_bytes = core_wheel(core)
    top = manifest["id"] + "/"
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(top + "blender_manifest.toml", manifest_text([Path(core_name), *wheels]))
        for src, rel in _files(HERE, lambda r: (r.suffix == ".py" and r.name not in ADDON_SKIP)
                               or r.name in ADDON_DATA):
            z.write(src, top + rel.as_posix())
        z.writestr(f"{top}wheels/{core_name}", core_bytes, zipfile.ZIP_STORED)
        for w in wheels:
            z.write(w, f"{top}wheels/{w.name}", zipfile.ZIP_STORED)
    tmp.replace(path)
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--wheels", help="folder of .whl files (torch, pillow) to bundle for offline machines")
    p.add_argument("--out", default=str(ROOT / "dist"), help="output folder (default: dist/)")
    args = p.parse_args(argv)
    path = build(Path(args.out), Path(args.wheels) if args.wheels else None)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
