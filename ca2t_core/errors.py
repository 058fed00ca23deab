"""Project errors: what a user can cause, with a message that says what to do."""
from __future__ import annotations

__all__ = ["CA2TError", "InputError", "ObjectFolderError", "WeightsError"]


class CA2TError(Exception):
    """Base class of every error a user can cause (bad input, missing weights, ...)."""


class ObjectFolderError(CA2TError):
    """An articulated-object folder (PartNet-Mobility layout) that cannot be read.

    The message names the file and the problem, e.g.
    ``objects/7128/mobility.urdf: joint 'joint_2' has a NaN in <axis xyz>``.
    """

    def __init__(self, path, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class InputError(CA2TError):
    """Bad input to a command or to the predictor (image unreadable, mesh without faces, ...)."""


class WeightsError(CA2TError):
    """Missing or incompatible model weights."""
