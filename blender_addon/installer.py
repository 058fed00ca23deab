"""The background install behind "Install PyTorch": commands run one after the other in a child
process that never blocks Blender (no bpy in here).

``CommandRunner.poll()`` is the whole step: it reads what the child printed so far (a reader
thread collects the lines, so a full pipe never stalls pip), moves the progress on, starts the
next command when one ends, and returns the state: ``ready``, ``running``, ``done``, ``failed``
or ``cancelled``. The preferences' operator calls it from a modal timer (or in a loop, from a
script); ``cancel()`` terminates the child. pip prints no progress bar into a pipe, so the
fraction follows its phases (collecting, downloading, installing) and the status says which
line pip printed last and for how long it has been running.
"""
from __future__ import annotations

import os
import queue
import subprocess
import sys
import threading
import time

# The share of the bar each phase of a pip install reaches when pip prints a line starting so.
_PHASES = (("Looking in indexes", 0.05), ("Collecting", 0.1), ("Downloading", 0.2),
           ("Installing collected packages", 0.85), ("Successfully installed", 1.0))
_TAIL = 40  # output lines kept for the failure message


def pip_commands(python: str, target: str, requirements: str, index_url: str, extra_index_url: str) -> list:
    """The commands of an install: ``ensurepip`` (Blender's Python may have no pip), then
    ``pip install --target`` of the ``requirements`` file in hash-checking mode: every package
    pinned, every wheel checked against its sha256 there (``--require-hashes``), wheels only."""
    return [[python, "-m", "ensurepip"],
            [python, "-m", "pip", "install", "--upgrade", "--no-input", "--disable-pip-version-check",
             "--target", target, "--index-url", index_url, "--extra-index-url", extra_index_url,
             "--require-hashes", "--only-binary=:all:", "-r", requirements]]


class CommandRunner:
    """Run ``commands`` (argument lists) in turn in child processes; ``weights`` is each
    command's share of the progress bar (default: equal). A command that exits non-zero ends the
    run as ``failed``, except those whose index is in ``optional``: the run goes on past them
    (ensurepip fails where pip is already there, or where Blender's Python may not change)."""

    def __init__(self, commands, weights=None, optional=()):
        self.commands = [list(c) for c in commands]
        w = list(weights) if weights is not None else [1.0] * len(self.commands)
        total = sum(w) or 1.0
        self.weights = [x / total for x in w]
        self.optional = set(optional)
        self.state = "ready"
        self.status = ""       # one line for the panel: what the child is doing
        self.message = ""      # the outcome, once it is over
        self.fraction = 0.0    # 0..1 over every command
        self.lines: list = []  # the last output lines
        self.returncode = None
        self._step = -1
        self._step_fraction = 0.0
        self._proc = None
        self._reader = None
        self._queue: queue.Queue = queue.Queue()
        self._started = 0.0

    # -- driving ---------------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return self.state == "running"

    @property
    def pid(self):
        return self._proc.pid if self._proc is not None else None

    def start(self) -> CommandRunner:
        if self.state != "ready":
            raise RuntimeError(f"the runner is {self.state}, not ready")
        self.state = "running"
        self._started = time.monotonic()
        self._next()
        return self

    def poll(self) -> str:
        """One non-blocking step: take the new output, finish or advance; returns the state."""
        if self.state != "running":
            return self.state
        self._drain()
        if self._proc.poll() is None or self._reader.is_alive():
            return self.state
        self._drain()
        code = self._proc.returncode
        if code != 0 and self._step not in self.optional:
            self.returncode = code
            last = next((ln for ln in reversed(self.lines) if ln.strip()), "no output")
            self._end("failed", f"exit code {code}: {last.strip()}")
        elif self._step + 1 < len(self.commands):
            self._next()
        else:
            self.returncode = 0
            self.fraction = 1.0
            self._end("done", "finished")
        return self.state

    def wait(self, timeout: float | None = None, interval: float = 0.1) -> str:
        """Poll until the run is over (scripts, background mode); ``timeout`` seconds at most."""
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() == "running":
            if end is not None and time.monotonic() > end:
                break
            time.sleep(interval)
        return self.state

    def cancel(self, reason: str = "cancelled") -> bool:
        """Terminate the child (killed if it does not stop within 5 s); False when nothing ran."""
        if self.state != "running":
            return False
        proc = self._proc
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        self.returncode = proc.returncode
        self._drain()
        self._end("cancelled", f"{reason} (process {proc.pid} stopped)")
        return True

    # -- internals -------------------------------------------------------------------------------
    def _next(self) -> None:
        self._step += 1
        self._step_fraction = 0.0
        self.fraction = sum(self.weights[:self._step])
        cmd = self.commands[self._step]
        self.status = f"Running {os.path.basename(cmd[0])} {' '.join(cmd[1:3])}"
        env = dict(os.environ, PYTHONUNBUFFERED="1", PIP_NO_INPUT="1")
        kwargs = {"creationflags": subprocess.CREATE_NO_WINDOW} if sys.platform == "win32" else {}
        try:
            self._proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, text=True, bufsize=1, env=env,
                                          errors="replace", **kwargs)
        except OSError as exc:
            self._proc = None
            self._end("failed", f"cannot start {cmd[0]}: {exc.strerror or exc}")
            return
        self._reader = threading.Thread(target=self._read, args=(self._proc, self._queue), daemon=True)
        self._reader.start()

    @staticmethod
    def _read(proc, out: queue.Queue) -> None:
        for line in proc.stdout:
            out.put(line.rstrip("\r\n"))
        proc.stdout.close()

    def _drain(self) -> None:
        while True:
            try:
                line = self._queue.get_nowait()
            except queue.Empty:
                break
            self._line(line)

    def _line(self, line: str) -> None:
        self.lines = (self.lines + [line])[-_TAIL:]
        text = line.strip()
        if not text:
            return
        for prefix, share in _PHASES:
            if text.startswith(prefix):
                self._step_fraction = max(self._step_fraction, share)
        self.fraction = sum(self.weights[:self._step]) + self.weights[self._step] * self._step_fraction
        self.status = text if len(text) <= 90 else text[:87] + "..."

    def _end(self, state: str, message: str) -> None:
        self.state = state
        self.message = message
        self._step_fraction = 0.0

    def elapsed(self) -> float:
        """Seconds since ``start()`` (0 before)."""
        return time.monotonic() - self._started if self._started else 0.0
