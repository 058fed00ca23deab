"""When an operator on a transfer result may run: the active object holds a result (its body, a
part or the axis arrow) and neither the body nor any of its parts is in Edit Mode; the poll
messages that say so, and ``ResultOperator``, the base of the operators with that poll.

Shared by the result operators (``operators``), the joint operators (``joint_operators``), the fix
buttons (``joint_fix``), the exports (``export``) and the background prediction (``background``),
which waits for Object Mode before it applies a result.
"""
from __future__ import annotations

from . import apply

# Why an operator on a result is greyed out when the active object holds none.
RESULT_NEEDED = ("Make a transferred object active (its body, part or axis arrow): run Transfer "
                 "Articulation first")


# Why an operator on a result is greyed out outside Object Mode.
OBJECT_MODE_NEEDED = ("Switch to Object Mode first (Tab): in Edit Mode the mesh being edited would "
                      "overwrite the result")


def objects_in_object_mode(objects) -> bool:
    """True when none of ``objects`` (and of the result objects of those that hold one) is in
    Edit Mode or another mode."""
    result = []
    for obj in objects:
        if apply._alive(obj):
            result.extend(apply.result_objects(apply.result_body(obj) or obj))
    return all(getattr(o, "mode", "OBJECT") == "OBJECT" for o in result)


def in_object_mode(context, body=None) -> bool:
    """True when the scene is in Object Mode and neither ``body`` nor any of its parts is in
    another mode. A result changed in Edit Mode would be undone half-way when Edit Mode writes
    its copy of the mesh back (a reverted body losing the part's faces)."""
    if context.mode != "OBJECT":
        return False
    return body is None or objects_in_object_mode([body])


class ResultOperator:
    """Operators that act on an existing transfer result (the active object's body), in Object
    Mode only: they swap and split meshes, which Edit Mode would overwrite."""

    @classmethod
    def poll(cls, context):
        body = apply.result_body(context.active_object)
        if body is None:
            cls.poll_message_set(RESULT_NEEDED)
            return False
        if not in_object_mode(context, body):
            cls.poll_message_set(OBJECT_MODE_NEEDED)
            return False
        return True

    def body(self, context):
        return apply.result_body(context.active_object)
