"""The network behind an operator: the predictor cache and the prediction that runs in a worker
thread, for Transfer (``operators.OBJECT_OT_ca2t_transfer``) and Add Joint from Photo
(``joint_operators.OBJECT_OT_ca2t_add_joint``).

The predictor (torch model) is loaded once per (checkpoint, device, points, threshold) and kept
(``get_predictor``; ``load_predictor`` touches no bpy, so the worker thread loads it).

``PredictionInBackground`` is the skeleton both operators share; each supplies ``prepare`` (bpy,
main thread: check the inputs, read the arrays the network needs), ``work`` (no bpy: the network)
and ``finish`` (bpy: apply the prediction), and ``discard`` for what ``prepare`` made. Run from a
script (``EXEC_DEFAULT``, the headless ``ca2t transfer``) or without a window, ``execute`` runs
the three steps at once; from the UI (``INVOKE_DEFAULT``) ``work`` runs in a worker thread that
gets only arrays and the predictor's key, while a modal timer keeps Blender responsive and shows
progress. Esc cancels, and a body deleted (or the step undone) meanwhile ends the run with a
message. One such run at a time: ``running_poll`` greys out both operators while it goes.
"""
from __future__ import annotations

import sys
import threading
import traceback

import bpy

from ca2t_core.errors import CA2TError, InputError

from . import apply, preferences
from .result_poll import objects_in_object_mode

_PREDICTORS: dict = {}

_RUNNING: list = []  # the operator whose prediction runs in the background (at most one)


def _key(prefs) -> tuple:
    return (bpy.path.abspath(prefs.checkpoint) if prefs.checkpoint else "", prefs.device,
            int(prefs.points_per_part), round(float(prefs.threshold), 6))


def predictor_key(context) -> tuple:
    """``(key, threads)`` of the predictor the current preferences ask for (main thread)."""
    prefs = preferences.get(context)
    preferences.add_dependency_paths(prefs.site_packages)
    return _key(prefs), int(prefs.threads)


def get_predictor(context):
    """The cached ``Predictor`` for the current preferences (loads the weights once)."""
    return load_predictor(*predictor_key(context))


def load_predictor(key: tuple, threads: int):
    """The cached ``Predictor`` for ``key``, loaded (torch import, weights) when needed. No bpy:
    the interactive run calls it from its worker thread, so the UI does not freeze."""
    if key not in _PREDICTORS:
        try:
            import torch  # noqa: F401  (a clear message when it is missing)
        except ImportError:
            raise InputError("PyTorch is not available in Blender's Python: open Edit > "
                             "Preferences > Add-ons > CA2T Articulation and click 'Install "
                             "PyTorch', or set 'Extra Site-Packages' to a Python 3.11 environment "
                             "that has torch") from None
        if key[1] == "cuda" and not torch.cuda.is_available():
            raise InputError("the device preference is CUDA, but this torch sees no CUDA GPU: choose "
                             "CPU in the add-on preferences")
        from ca2t_core.model.predictor import Predictor
        _PREDICTORS.clear()  # one model in memory at a time
        _PREDICTORS[key] = Predictor(checkpoint=key[0] or None, device=key[1],
                                     points_per_part=key[2] or None, threshold=key[3])
    set_threads(threads)
    return _PREDICTORS[key]


def set_threads(threads: int) -> None:
    """Bound torch's threads to the preference (torch's default, every core, fights Blender and
    whatever else runs for them)."""
    torch = sys.modules.get("torch")
    if torch is not None and torch.get_num_threads() != int(threads):
        torch.set_num_threads(int(threads))


def set_predictor(context, predictor) -> None:
    """Use ``predictor`` for the current preferences (benchmarks, tests with other weights)."""
    prefs = preferences.get(context)
    _PREDICTORS.clear()
    _PREDICTORS[_key(prefs)] = predictor
    set_threads(prefs.threads)


def running_poll(cls) -> bool:
    """False, with the poll message set, while a prediction runs in the background."""
    if _RUNNING:
        cls.poll_message_set("A prediction is running: wait for it, or press Esc to cancel it")
        return False
    return True


def report_failure(op, exc, title: str) -> set:
    """Report ``exc`` on ``op``: a user error (``CA2TError``) with its message, anything else (a
    ``ValueError`` from inside the predictor included) as a bug of CA2T, its traceback in the
    console; ``title`` names the operator ("Transfer"). Returns ``{'CANCELLED'}``."""
    if not isinstance(exc, CA2TError):
        # the worker thread's exception carries its own traceback
        traceback.print_exception(type(exc), exc, exc.__traceback__)
        exc = f"{title} failed, a bug in CA2T ({type(exc).__name__}: {exc}); the console has the details"
    op.report({"ERROR"}, str(exc))
    return {"CANCELLED"}


class PredictionInBackground:
    """The steps of an operator that runs the network, and the run around them.

    A subclass (before ``bpy.types.Operator`` in its bases) sets ``what`` (the run in messages:
    "transfer cancelled") and ``title`` (the operator in failure reports: "Transfer failed, ...")
    and supplies:

    - ``prepare(context) -> (body, inputs)``: bpy, main thread. Check the inputs (raise a
      ``CA2TError`` to refuse, the scene unchanged) and read what the network needs; ``body`` is
      the object the result goes on, ``inputs`` what ``work`` gets (arrays and numbers, no bpy).
      What ``finish`` needs stays on the operator.
    - ``work(predictor, inputs) -> prediction``: a staticmethod with no bpy in it; from the UI it
      runs in the worker thread.
    - ``finish(context, body, prediction)``: bpy, main thread: apply the prediction.
    - ``discard()``: drop what ``prepare`` made (a baked mesh) when the run ends without
      ``finish`` using it; called again it does nothing.
    - ``applies_to(body)``: optional, the objects the result changes (default ``[body]``); a
      prediction that arrives while one of them is in Edit Mode waits for Object Mode.

    Every failure is reported (``report_failure``), never raised into the UI.
    """

    what = "prediction"
    title = "Prediction"

    _thread = None
    _timer = None
    _ticks = 0
    _body = None
    _outcome = None

    # -- what each operator supplies ------------------------------------------------------------
    def prepare(self, context) -> tuple:
        raise NotImplementedError

    @staticmethod
    def work(predictor, inputs):
        raise NotImplementedError

    def finish(self, context, body, prediction) -> None:
        raise NotImplementedError

    def discard(self) -> None:
        raise NotImplementedError

    def applies_to(self, body) -> list:
        return [body]

    def fail(self, exc) -> set:
        """Drop what was prepared and report ``exc``; returns ``{'CANCELLED'}``."""
        self.discard()
        return report_failure(self, exc, self.title)

    # -- synchronous path (scripts, headless, background mode) ----------------------------------
    def execute(self, context):
        wm = context.window_manager
        wm.progress_begin(0, 3)
        try:
            key = predictor_key(context)
            body, inputs = self.prepare(context)
            predictor = load_predictor(*key)
            wm.progress_update(1)
            prediction = self.work(predictor, inputs)
            wm.progress_update(2)
            self.finish(context, body, prediction)
        except Exception as exc:  # noqa: BLE001 - every failure is reported, never a traceback
            return self.fail(exc)
        finally:
            wm.progress_end()
        return {"FINISHED"}

    # -- interactive path: the network in a worker thread ---------------------------------------
    def invoke(self, context, event):
        if context.window is None:  # no event loop (background mode): nothing to keep responsive
            return self.execute(context)
        try:
            key = predictor_key(context)
            body, inputs = self.prepare(context)
        except Exception as exc:  # noqa: BLE001 - reported: a user error, or a bug as a bug
            return self.fail(exc)
        # The worker gets the key, the inputs and the step itself, never the operator: no bpy in it.
        work, outcome = type(self).work, {}

        def run():
            try:
                outcome["value"] = work(load_predictor(*key), inputs)  # torch and the weights load here
            except Exception as exc:  # reported in the main thread
                outcome["error"] = exc

        self._body, self._outcome = body, outcome
        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        self._ticks = 0
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        context.workspace.status_text_set("CA2T: predicting the articulation... (Esc to cancel)")
        _RUNNING.append(self)  # Transfer and Add Joint are greyed out until this run ends
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._end(context)  # the thread finishes on its own; its result is dropped
            self.discard()
            self.report({"INFO"}, f"{self.what} cancelled")  # the user's choice, not an error
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        self._ticks += 1
        context.window_manager.progress_update(min(95, self._ticks))
        body = self._body
        if not (apply._alive(body) and body.name in context.scene.objects):
            # The body was deleted, or the step undone (undo rebuilds every datablock).
            self._end(context)
            self.discard()
            self.report({"ERROR"}, f"the object went away while the {self.what} ran (deleted or undone); "
                                   "nothing was changed")
            return {"CANCELLED"}
        if self._thread.is_alive():
            return {"RUNNING_MODAL"}
        if "error" not in self._outcome and not objects_in_object_mode(self.applies_to(body)):
            # Edit Mode holds its own copy of the mesh and writes it back on leaving: a result
            # applied now would be half overwritten (a door left twice). It waits for Object Mode.
            if context.workspace is not None:
                context.workspace.status_text_set(f"CA2T: the {self.what} is ready: leave Edit Mode to "
                                                  "apply it (Esc drops it)")
            return {"RUNNING_MODAL"}
        self._end(context)
        if "error" in self._outcome:
            # A user error keeps its message; anything else is a bug, reported as one with its
            # traceback in the console (not as a weights problem: a fault in refinement is not
            # cured by replacing good weights).
            return self.fail(self._outcome["error"])
        try:
            self.finish(context, body, self._outcome["value"])
        except Exception as exc:  # noqa: BLE001 - every failure is reported, never a traceback
            return self.fail(exc)
        return {"FINISHED"}

    def cancel(self, context):
        """Blender ends the run (another file loaded, the window closed): the operators are not
        left greyed out, and what was prepared is dropped."""
        if self in _RUNNING:
            self._end(context)
            self.discard()

    def _end(self, context) -> None:
        """The run is over: not running any more, timer removed, progress and status ended."""
        if self in _RUNNING:
            _RUNNING.remove(self)
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
