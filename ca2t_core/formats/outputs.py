"""The one rule for what a command writes: an output is never an input, a file an input reads or
a link to one; every output is checked before any work, written under a temporary name next to
its final place and renamed into place at the end; on failure nothing is left.

    plan = OutputPlan({"--mesh": mesh, "--image": image},       # inputs (a mesh's side files:
                      reads=side_inputs("--mesh", mesh))         #   its .mtl, textures, .bin)
    with plan:                                         # on any error: every temporary removed
        glb = plan.file("--out", out)                  # the temporary path to write
        folder = plan.folder("--urdf", urdf, earlier=lambda f: (f / "mobility.urdf").is_file())
        ...write glb, fill folder...
        written = plan.commit()

Refused before any work, with the option's name: an output that is one of the inputs (also
under another name, through a symbolic or a hard link), a file an input reads (``reads``), a
place inside a folder an input reads (``protected``: a dataset's ``samples/``, ``objects/``,
``cache/``), two outputs on one path (or one inside the other), a file path that is a folder, a
folder path that is a file or a folder that holds something other than an earlier export, a
place that cannot be written (the temporary is created there at once, so a read-only folder
fails here and not after the network ran).

Commands that write while they run (the trainers' checkpoints and logs) declare their places
with :meth:`OutputPlan.place` (checked, nothing kept) and write each file with
:func:`atomic_write` (temporary + rename, the temporary removed on failure). Used by every
command: ``transfer`` (and ``--batch``), ``render``, ``train``, ``train-critic``, ``evaluate``,
``generate``. Standard library only.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from ..errors import InputError


def _same(a: Path, b: Path) -> bool:
    if a == b:
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _inside(inner: Path, outer: Path) -> bool:
    return outer in inner.parents


def dataset_reads(option: str, root) -> tuple:
    """``(reads, protected)`` of a rendered dataset given as ``option``: its ``splits.json``, and
    its ``samples/``, ``objects/`` and ``cache/`` folders (what ``train`` / ``evaluate`` read)."""
    if not root:
        return {}, {}
    root = Path(root)
    reads = {f"{option}'s {name}": root / name for name in ("splits.json",)}
    protected = {f"{option}'s {name}/ folder": root / name for name in ("samples", "objects", "cache")}
    return reads, protected


def side_inputs(option: str, mesh) -> dict:
    """The files importing the mesh ``mesh`` reads besides itself, named for messages."""
    if not mesh:
        return {}
    from .mesh_files import side_files
    return {f"{option}'s file {p.name}": p for p in side_files(mesh)}


def atomic_write(path, data: bytes) -> None:
    """Write ``data`` to a hidden temporary name next to ``path``, then rename it into place; on
    any failure (a full disk) the temporary is removed and the error raised."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.ca2t-{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        _unlink(tmp)
        raise


def _unlink(path: Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


class OutputPlan:
    def __init__(self, inputs: dict, reads: dict | None = None, protected: dict | None = None):
        """``inputs``: option name -> path (None entries are ignored) the outputs must not touch;
        ``reads``: description -> a file an input reads (a mesh's ``.mtl``); ``protected``:
        description -> a folder an input reads whose files no output may be."""
        self.inputs = {k: Path(os.path.realpath(v)) for k, v in inputs.items() if v}
        self.reads = {k: Path(os.path.realpath(v)) for k, v in (reads or {}).items() if v}
        self.protected = {k: Path(os.path.realpath(v)) for k, v in (protected or {}).items() if v}
        self.outputs: list = []   # (option, final Path, temporary Path, is_folder)
        self.created: list = []   # folders made for the outputs, removed again on failure
        self.done = False

    # -- declaring outputs ------------------------------------------------------------------------
    def _check(self, option: str, path) -> Path:
        final = Path(os.path.realpath(path))
        for name, other in self.inputs.items():
            if _same(final, other):
                raise InputError(f"{option} {path} is the {name} input; write the result somewhere else")
        for name, other in self.reads.items():
            if _same(final, other):
                raise InputError(f"{option} {path} is {name}, which the input reads; write the "
                                 "result somewhere else")
        for name, folder in self.protected.items():
            if _same(final, folder) or _inside(final, folder):
                raise InputError(f"{option} {path} is inside {name}, which the input reads; write "
                                 "the result somewhere else")
        for name, other, _, folder in self.outputs:
            if _same(final, other) or (folder and _inside(final, other)) or _inside(other, final):
                raise InputError(f"{option} {path} and {name} {other} would overwrite each other; "
                                 "give each output its own path")
        return final

    def _parent(self, option: str, final: Path, path) -> None:
        """Make the missing folders above ``final`` (remembered, to remove on failure)."""
        missing = []
        parent = final.parent
        while not parent.exists():
            missing.append(parent)
            parent = parent.parent
        if not parent.is_dir():
            raise InputError(f"{option} {path}: {parent} is a file, not a folder")
        try:
            for folder in reversed(missing):
                folder.mkdir()
                self.created.append(folder)
        except OSError as exc:
            self.discard()
            raise InputError(f"{option} {path}: cannot make the folder {folder} ({exc.strerror})") from None

    def _temporary(self, final: Path) -> Path:
        # Same folder (so the rename is atomic), same suffix (exporters append their own).
        return final.with_name(f".{final.stem}.ca2t-{os.getpid()}-{len(self.outputs)}.tmp{final.suffix}")

    def file(self, option: str, path) -> Path:
        """Declare an output file; returns the temporary path to write it to."""
        final = self._check(option, path)
        if final.is_dir():
            raise InputError(f"{option} {path} is a folder; give a file name")
        self._parent(option, final, path)
        tmp = self._temporary(final)
        try:
            tmp.open("xb").close()  # can we write there? (root ignores permission bits: try it)
        except OSError as exc:
            self.discard()
            raise InputError(f"{option} {path}: cannot write in {final.parent} ({exc.strerror})") from None
        self.outputs.append((option, final, tmp, False))
        return tmp

    def place(self, option: str, path) -> Path:
        """Check an output file that the command writes itself while it runs (with
        :func:`atomic_write`): the same checks as :meth:`file`, a probe created and removed at
        once. Returns the final path; :meth:`discard` removes the folders made for it."""
        final = self._check(option, path)
        if final.is_dir():
            raise InputError(f"{option} {path} is a folder; give a file name")
        self._parent(option, final, path)
        probe = self._temporary(final)
        try:
            probe.open("xb").close()
        except OSError as exc:
            self.discard()
            raise InputError(f"{option} {path}: cannot write in {final.parent} ({exc.strerror})") from None
        _unlink(probe)
        self.outputs.append((option, final, None, False))
        return final

    def folder(self, option: str, path, earlier=None) -> Path:
        """Declare an output folder: new, empty, or ``earlier(folder)`` (an earlier export, which is
        replaced); returns the temporary folder to fill."""
        final = self._check(option, path)
        if final.exists() and not final.is_dir():
            raise InputError(f"{option} {path} is a file; give a new or empty folder")
        for option_in, other in self.inputs.items():
            if _inside(other, final):
                raise InputError(f"{option} {path} holds the {option_in} input; choose another folder")
        if final.is_dir() and any(final.iterdir()) and not (earlier and earlier(final)):
            raise InputError(f"{option} {path}: the folder is not empty and holds no earlier export; "
                             "choose a new or empty folder")
        self._parent(option, final, path)
        tmp = self._temporary(final)
        try:
            tmp.mkdir()
        except OSError as exc:
            self.discard()
            raise InputError(f"{option} {path}: cannot write in {final.parent} ({exc.strerror})") from None
        self.outputs.append((option, final, tmp, True))
        return tmp

    # -- finishing --------------------------------------------------------------------------------
    def commit(self) -> list:
        """Rename every temporary into place; returns the final paths (str)."""
        for option, final, tmp, folder in self.outputs:
            if tmp is not None and (not tmp.exists() or (not folder and tmp.stat().st_size == 0)):
                raise InputError(f"{option} {final}: nothing was written")
        try:
            for _option, final, tmp, folder in self.outputs:
                if tmp is None:
                    continue
                if folder and final.exists():
                    old = final.with_name(f".{final.name}.ca2t-{os.getpid()}.old")
                    os.rename(final, old)
                    os.rename(tmp, final)
                    shutil.rmtree(old, ignore_errors=True)
                else:
                    os.replace(tmp, final)
        except OSError as exc:
            raise InputError(f"{option} {final}: cannot write ({exc.strerror})") from None
        self.done = True
        return [str(final) for _, final, tmp, _ in self.outputs if tmp is not None]

    def discard(self) -> None:
        """Remove every temporary and every folder made for them."""
        for _, _, tmp, folder in self.outputs:
            if tmp is None:
                continue
            if folder:
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                try:
                    tmp.unlink()
                except OSError:
                    pass
        for folder in reversed(self.created):
            try:
                folder.rmdir()
            except OSError:
                pass
        self.created.clear()

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if not self.done:
            self.discard()
        if isinstance(exc, OSError):  # a full disk, a folder that went away: one line, no traceback
            raise InputError(f"cannot write the results ({exc.strerror or exc}); nothing was written") from None
        return False
