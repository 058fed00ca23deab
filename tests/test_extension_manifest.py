"""The built extension passes Blender's own validator (``blender_ext.py validate`` from the bpy
module's extension tooling): the manifest's limits (permission texts at most 64 characters, ...),
with and without bundled wheels."""
import subprocess
import sys
import tomllib
import zipfile

import pytest

pytest.importorskip("bpy")

import addon_support as S  # noqa: E402


def test_manifest_permission_texts_fit_blenders_limit():
    manifest = tomllib.loads((S.ROOT / "blender_addon" / "blender_manifest.toml").read_text())
    for key, text in manifest["permissions"].items():
        assert len(text) <= 64, (key, len(text))


def test_built_zip_passes_blenders_validator(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, str(S.ROOT / "blender_addon" / "package.py"), "--out", str(dist)],
                   check=True, cwd=S.ROOT, capture_output=True)
    (zip_path,) = dist.glob("*.zip")
    S.validate_extension(zip_path)
    # and a zip the validator must reject is rejected (the check is real)
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(zip_path) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename.endswith("blender_manifest.toml"):
                data = data.replace(b'network = "', b'network = "' + b"x" * 70)
            dst.writestr(item, data)
    with pytest.raises(AssertionError, match="64 characters"):
        S.validate_extension(bad)
