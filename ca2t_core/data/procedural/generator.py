"""Procedural articulated objects: the category registry, one object from a category and a
seeded stream of objects.

Object ``i`` of ``generate(count, seed)`` draws everything from its own generator seeded with
``np.random.SeedSequence(seed, spawn_key=(i,))``, so the same seed gives the same objects byte
for byte whatever ``count`` is, and object ``i`` can be made alone. Categories go round-robin in
the order of :data:`CATEGORIES`, so any run of ``len(CATEGORIES)`` consecutive objects holds every
category once.
"""
from __future__ import annotations

import numpy as np

from ...geometry.articulated import ArticulatedObject
from ..joint_options import randomize_joints
from . import appliances, assembly, containers, fixtures, storage
from .builder import GenerationError, ObjectBuilder

__all__ = ["ALL_KINDS", "ASSEMBLY", "CATEGORIES", "JOINT_SHARE", "MAX_TRIES", "category_of", "generate",
           "generate_object", "object_name", "object_rng"]

# category -> (function filling an ObjectBuilder from an rng, label of the body link)
CATEGORIES = {
    "StorageFurniture": (storage.storage_furniture, "body"),
    "DrawerChest": (storage.drawer_chest, "body"),
    "Wardrobe": (storage.wardrobe, "body"),
    "Table": (storage.table, "body"),
    "Refrigerator": (appliances.refrigerator, "body"),
    "Microwave": (appliances.microwave, "body"),
    "Oven": (appliances.oven, "body"),
    "Dishwasher": (appliances.dishwasher, "body"),
    "WashingMachine": (appliances.washing_machine, "body"),
    "Safe": (appliances.safe, "body"),
    "Laptop": (containers.laptop, "base"),
    "Box": (containers.box, "body"),
    "Chest": (containers.chest, "body"),
    "TrashCan": (containers.trash_can, "body"),
    "Suitcase": (containers.suitcase, "body"),
    "KitchenPot": (containers.kitchen_pot, "body"),
    "Toilet": (fixtures.toilet, "body"),
    "Door": (fixtures.door, "frame"),
    "Window": (fixtures.window, "frame"),
    "Faucet": (fixtures.faucet, "body"),
}

# The category-free assemblies (``assembly.py``): every third object of a stream.
ASSEMBLY = "Assembly"
ALL_KINDS = dict(CATEGORIES, **{ASSEMBLY: (assembly.assembly, "body")})
# Share of the parts of a category object whose joint ``generate`` redraws from every joint the
# part's geometry allows (``joint_options``); assemblies always draw theirs.
JOINT_SHARE = 0.7

MAX_TRIES = 20


def object_name(seed: int, index: int) -> str:
    """Folder name of object ``index`` of seed ``seed``: ``p<seed>_<index:05d>``."""
    return f"p{seed}_{index:05d}"


def object_rng(seed: int, index: int) -> np.random.Generator:
    """The generator object ``index`` of seed ``seed`` draws from (independent of the count)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(index),)))


def category_of(index: int) -> str:
    """Every third object (index 2, 5, 8, ...) is an assembly; the others go round the
    categories, so any 30 consecutive objects hold every category once."""
    names = list(CATEGORIES)
    if index % 3 == 2:
        return ASSEMBLY
    return names[(2 * (index // 3) + index % 3) % len(names)]


def generate_object(category: str, rng: np.random.Generator, name: str,
                    joint_share: float = 0.0) -> ArticulatedObject:
    """One object of ``category`` (or ``Assembly``) drawn from ``rng``, named ``name``
    (canonical frame, metres). ``joint_share``: share of its parts whose joint is redrawn from
    every joint the part allows (``joint_options.randomize_joints``); assemblies use 1.

    A draw that breaks a rule (no moving part with 5% of the surface area) is redrawn from the
    same ``rng``, so the result stays a function of the rng's state.
    """
    if category not in ALL_KINDS:
        raise KeyError(f"unknown category {category!r}; known: {', '.join(ALL_KINDS)}")
    fill, body_label = ALL_KINDS[category]
    last = None
    for _ in range(MAX_TRIES):
        builder = ObjectBuilder(name, category, body_label)
        fill(builder, rng)
        try:
            obj = builder.build()
        except GenerationError as exc:
            last = exc
            continue
        share = 1.0 if category == ASSEMBLY else float(joint_share)
        return randomize_joints(obj, rng, share) if share > 0 else obj
    raise GenerationError(f"{category}: no valid object in {MAX_TRIES} draws ({last})")


def generate(count: int, seed: int, start: int = 0, joint_share: float = JOINT_SHARE):
    """Objects ``start .. start + count - 1`` of seed ``seed``, one at a time."""
    for i in range(start, start + count):
        yield generate_object(category_of(i), object_rng(seed, i), object_name(seed, i), joint_share)
