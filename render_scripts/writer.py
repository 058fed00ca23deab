"""Image files in and out of the renderer, and the atomic commit of a sample.

numpy and the standard library only: Debian's Blender 3.4 Python has no PIL. Blender writes each
render as an uncompressed TGA (the cheapest format to read back without PIL or the compositor);
we write the final PNG ourselves with zlib.

A sample is committed in this order: ``.<id>.png.tmp<pid>``, ``.<id>.json.tmp<pid>`` (and the mask),
then the PNG is renamed into place and the JSON last: a sample counts as finished when its JSON
exists, so a process killed at any point leaves no sample that looks finished but is not.
"""
from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

import numpy as np

PNG_LEVEL = 3  # zlib level: 3 is within a few % of 9's size at a fraction of its time here


def read_tga(path) -> np.ndarray:
    """(H, W, 4) uint8 RGBA from an uncompressed 32-bit TGA (Blender's ``TARGA_RAW``)."""
    raw = np.fromfile(str(path), dtype=np.uint8)
    id_len, cmap_type, kind = int(raw[0]), int(raw[1]), int(raw[2])
    width, height = struct.unpack("<HH", raw[12:16].tobytes())
    bpp, descriptor = int(raw[16]), int(raw[17])
    if kind != 2 or cmap_type != 0 or bpp != 32:
        raise ValueError(f"{path}: expected an uncompressed 32-bit TGA (type 2), got type {kind}, {bpp} bpp")
    start = 18 + id_len
    img = raw[start:start + width * height * 4].reshape(height, width, 4)[..., [2, 1, 0, 3]]
    if not descriptor & 0x20:  # origin at the bottom-left: flip to top-down rows
        img = img[::-1]
    return np.ascontiguousarray(img)


def _chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)


def encode_png(img: np.ndarray, level: int = PNG_LEVEL) -> bytes:
    """PNG bytes of an (H, W, 3) RGB or (H, W) grey uint8 image (8 bit, the Up filter on every
    row: backgrounds and flat shading compress well row to row)."""
    img = np.ascontiguousarray(img, dtype=np.uint8)
    if img.ndim == 2:
        colour, channels = 0, 1
    elif img.ndim == 3 and img.shape[2] == 3:
        colour, channels = 2, 3
    else:
        raise ValueError(f"encode_png takes (H, W) or (H, W, 3) uint8, got {img.shape}")
    h, w = img.shape[:2]
    rows = img.reshape(h, w * channels)
    up = rows.copy()
    up[1:] -= rows[:-1]  # uint8 wrap-around is the PNG Up filter's modulo-256 difference
    filtered = np.empty((h, w * channels + 1), dtype=np.uint8)
    filtered[:, 0] = 2
    filtered[0, 0] = 0  # the first row has nothing above it: filter None
    filtered[:, 1:] = up
    filtered[0, 1:] = rows[0]
    header = struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header)
            + _chunk(b"IDAT", zlib.compress(filtered.tobytes(), level)) + _chunk(b"IEND", b""))


def _tmp(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp{os.getpid()}")


def commit_sample(samples_dir, sid: str, rgb: np.ndarray, json_text: str, mask: np.ndarray = None) -> None:
    """Write one sample atomically: ``<sid>.png`` (+ ``<sid>_mask.png``), then ``<sid>.json``."""
    folder = Path(samples_dir)
    files = [(folder / f"{sid}.png", encode_png(rgb))]
    if mask is not None:
        files.append((folder / f"{sid}_mask.png", encode_png(mask)))
    files.append((folder / f"{sid}.json", json_text.encode("utf-8")))
    try:
        for path, data in files:
            with open(_tmp(path), "wb") as f:
                f.write(data)
    except BaseException:   # a full disk: no temporary left behind
        for path, _ in files:
            try:
                os.remove(_tmp(path))
            except OSError:
                pass
        raise
    for path, _ in files:  # JSON last: the commit marker
        os.replace(_tmp(path), path)


def sample_done(samples_dir, sid: str, masks: bool = False, names: set | None = None) -> bool:
    """Whether sample ``sid`` is finished (PNG and JSON, and the mask when ``masks``).

    ``names``: a listing of ``samples_dir`` taken once, to avoid a stat per sample.
    """
    wanted = [f"{sid}.png", f"{sid}.json"] + ([f"{sid}_mask.png"] if masks else [])
    if names is not None:
        return all(n in names for n in wanted)
    return all((Path(samples_dir) / n).is_file() for n in wanted)


def remove_stale_temporaries(samples_dir, sids: set, names: set) -> int:
    """Delete leftover ``.<sid>...tmp<pid>`` files of a killed run for the samples ``sids`` (only
    those: other shards may be writing theirs right now). Returns how many were removed."""
    removed = 0
    for n in names:
        if n.startswith(".") and ".tmp" in n:
            stem = n[1:].rpartition(".tmp")[0].rpartition(".")[0]  # ".<sid>.png.tmp<pid>"
            stem = stem[:-5] if stem.endswith("_mask") else stem
            if stem in sids:
                try:
                    os.remove(Path(samples_dir) / n)
                    removed += 1
                except FileNotFoundError:
                    pass
    return removed
