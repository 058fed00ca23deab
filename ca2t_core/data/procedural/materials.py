"""Materials of procedural objects: named looks (wood, paint, metal, plastic, glass...) with
per-object colour jitter, written to the ``.mtl`` as Kd (diffuse), roughness and opacity.

A :class:`Palette` holds one object's materials by role (``body``, ``front``, ``handle``,
``interior``, ``glass``...), so every link of the object that uses a role shares one material
with one name (one ``newmtl`` per role).
"""
from __future__ import annotations

import numpy as np

from ...geometry.articulated import Material

# name -> (diffuse RGB, roughness, opacity)
LOOKS = {
    "oak": ((0.66, 0.48, 0.30), 0.6, 1.0),
    "walnut": ((0.36, 0.23, 0.14), 0.55, 1.0),
    "birch": ((0.85, 0.74, 0.56), 0.6, 1.0),
    "cherry": ((0.55, 0.27, 0.17), 0.5, 1.0),
    "ash_grey": ((0.62, 0.60, 0.56), 0.6, 1.0),
    "white_paint": ((0.90, 0.90, 0.88), 0.45, 1.0),
    "cream_paint": ((0.90, 0.86, 0.74), 0.45, 1.0),
    "grey_paint": ((0.55, 0.57, 0.60), 0.45, 1.0),
    "navy_paint": ((0.16, 0.22, 0.38), 0.45, 1.0),
    "sage_paint": ((0.55, 0.63, 0.52), 0.45, 1.0),
    "red_paint": ((0.70, 0.16, 0.13), 0.4, 1.0),
    "yellow_paint": ((0.88, 0.70, 0.25), 0.45, 1.0),
    "black_paint": ((0.08, 0.08, 0.09), 0.4, 1.0),
    "steel": ((0.72, 0.73, 0.75), 0.25, 1.0),
    "brushed_aluminium": ((0.80, 0.81, 0.82), 0.35, 1.0),
    "dark_steel": ((0.30, 0.31, 0.33), 0.3, 1.0),
    "brass": ((0.78, 0.60, 0.30), 0.25, 1.0),
    "chrome": ((0.85, 0.86, 0.88), 0.1, 1.0),
    "black_plastic": ((0.06, 0.06, 0.07), 0.4, 1.0),
    "white_plastic": ((0.92, 0.92, 0.91), 0.4, 1.0),
    "grey_plastic": ((0.45, 0.46, 0.48), 0.45, 1.0),
    "blue_plastic": ((0.15, 0.35, 0.70), 0.4, 1.0),
    "green_plastic": ((0.20, 0.55, 0.30), 0.4, 1.0),
    "red_plastic": ((0.75, 0.15, 0.15), 0.4, 1.0),
    "ceramic": ((0.95, 0.95, 0.94), 0.12, 1.0),
    "glass": ((0.62, 0.74, 0.78), 0.05, 0.35),
    "dark_glass": ((0.06, 0.07, 0.09), 0.08, 0.9),
    "screen": ((0.03, 0.04, 0.06), 0.15, 1.0),
    "rubber": ((0.04, 0.04, 0.04), 0.8, 1.0),
    "cardboard": ((0.68, 0.52, 0.34), 0.8, 1.0),
    "fabric_blue": ((0.18, 0.25, 0.42), 0.85, 1.0),
    "fabric_red": ((0.55, 0.12, 0.14), 0.85, 1.0),
    "fabric_black": ((0.10, 0.10, 0.11), 0.85, 1.0),
}

WOODS = ("oak", "walnut", "birch", "cherry", "ash_grey")
PAINTS = ("white_paint", "cream_paint", "grey_paint", "navy_paint", "sage_paint", "red_paint",
          "yellow_paint", "black_paint")
METALS = ("steel", "brushed_aluminium", "dark_steel", "brass", "chrome")
PLASTICS = ("black_plastic", "white_plastic", "grey_plastic", "blue_plastic", "green_plastic",
            "red_plastic")
APPLIANCE = ("white_paint", "steel", "brushed_aluminium", "black_paint", "grey_paint", "cream_paint")
FABRICS = ("fabric_blue", "fabric_red", "fabric_black", "black_plastic", "grey_plastic",
           "blue_plastic", "red_plastic")


def make_material(role: str, look: str, rng: np.random.Generator, jitter: float = 0.04) -> Material:
    """A Material named ``role`` with the look ``look``, colour jittered by up to ``jitter``."""
    rgb, rough, opacity = LOOKS[look]
    c = np.clip(np.asarray(rgb) * (1.0 + rng.uniform(-jitter, jitter, 3)) +
                rng.uniform(-jitter, jitter) * 0.5, 0.0, 1.0)
    r = float(np.clip(rough + rng.uniform(-0.08, 0.08), 0.02, 1.0))
    return Material(role, tuple(round(float(x), 4) for x in c), round(r, 3), opacity)


def shade(material: Material, factor: float, role: str) -> Material:
    """The same material darker (factor < 1) or lighter, under another role name (interiors)."""
    c = tuple(round(float(np.clip(x * factor, 0.0, 1.0)), 4) for x in material.diffuse)
    return Material(role, c, material.roughness, material.opacity)


class Palette:
    """One object's materials by role; ``palette[role]`` after ``palette.set(role, look)``."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.roles: dict = {}

    def set(self, role: str, choices) -> Material:
        """Give ``role`` a look drawn from ``choices`` (a name or a tuple of names)."""
        look = choices if isinstance(choices, str) else str(choices[int(self.rng.integers(len(choices)))])
        self.roles[role] = make_material(role, look, self.rng)
        return self.roles[role]

    def derive(self, role: str, base: str, factor: float) -> Material:
        """``role`` as a darker/lighter copy of ``base`` (e.g. a carcass interior)."""
        self.roles[role] = shade(self.roles[base], factor, role)
        return self.roles[role]

    def __getitem__(self, role: str) -> Material:
        return self.roles[role]
