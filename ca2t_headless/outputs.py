"""All-or-nothing outputs of a headless command: every output checked before any work, written
under a temporary name next to its final place, renamed into place together at the end.

    plan = OutputPlan({"--mesh": mesh, "--image": image})
    with plan:                                         # on any error: every temporary removed
        glb = plan.file("--out", out)                  # the temporary path to write
        folder = plan.folder("--urdf", urdf, earlier=lambda f: (f / "mobility.urdf").is_file())
        ...write glb, fill folder...
        written = plan.commit()

Refused before any work, with the option's name: an output that is one of the inputs, two
outputs on one path (or one inside the other), a file path that is a folder, a folder path that is
a file or a folder that holds something other than an earlier export, a place that cannot be
written (the temporary is created there at once, so a read-only folder fails here and not after
the network ran). Standard library only.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from ca2t_core.errors import InputError


def _same(a: Path, b: Path) -> bool:
    if a == b:
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _inside(inner: Path, outer: Path) -> bool:
    return outer in inner.parents


class OutputPlan:
    def __init__(self, inputs: dict):
        """``inputs``: option name -> path (None entries are ignored) the outputs must not touch."""
        self.inputs = {k: Path(os.path.realpath(v)) for k, v in inputs.items() if v}
        self.outputs: list = []   # (option, final Path, temporary Path, is_folder)
        self.created: list = []   # folders made for the outputs, removed again on failure
        self.done = False

    # -- declaring outputs ------------------------------------------------------------------------
    def _check(self, option: str, path) -> Path:
        final = Path(os.path.realpath(path))
        for name, other in self.inputs.items():
            if _same(final, other):
                raise InputError(f"{option} {path} is the {name} input; write the result somewhere else")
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
            if not tmp.exists() or (not folder and tmp.stat().st_size == 0):
                raise InputError(f"{option} {final}: nothing was written")
        try:
            for option, final, tmp, folder in self.outputs:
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
        return [str(final) for _, final, _, _ in self.outputs]

    def discard(self) -> None:
        """Remove every temporary and every folder made for them."""
        for _, _, tmp, folder in self.outputs:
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
