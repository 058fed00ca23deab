"""The bundled example, as every new user first sees it: with the shipped weights, the door of
``examples/photo.png`` (a photo-like Cycles render) opens about its true vertical hinge."""
import json
import math
from pathlib import Path

import numpy as np

from ca2t_core.data.procedural import generate_object
from ca2t_core.geometry.motion import MotionParams
from ca2t_core.model.predictor import Predictor

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_the_demo_door_opens_about_its_true_hinge():
    meta = json.loads((EXAMPLES / "example.json").read_text())
    # the example's cabinet, rebuilt as make_example.py built it (canonical frame, +Z up)
    obj = generate_object(meta["category"], np.random.default_rng(meta["seed"]), "cabinet")
    mesh = obj.mesh()
    link_of_face = np.concatenate([np.full(len(link.mesh.faces), link.name, dtype=object) for link in obj.links])
    pred = Predictor().predict(str(EXAMPLES / meta["photo"]), mesh.vertices, mesh.faces)
    truth = MotionParams.from_dict(meta["motion"]).canonical()
    assert pred.motion.type == truth.type == "revolute"
    angle = math.degrees(math.acos(float(np.clip(pred.motion.axis @ truth.axis, -1.0, 1.0))))
    assert angle <= 10.0, f"hinge axis {np.round(pred.motion.axis, 2)} is {angle:.1f} deg off the true one"
    moving = pred.moving_faces()
    assert moving.any()
    assert (link_of_face[moving] == meta["link"]).mean() > 0.8, "the door is what moves"
    # the hinge line: within a tenth of the object's size of the true one
    gap = np.cross(pred.motion.origin - truth.origin, truth.axis)
    assert np.linalg.norm(gap) < 0.1 * np.ptp(mesh.vertices, 0).max()
