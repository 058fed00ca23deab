"""Procedural articulated objects in the spirit of PartNet-Mobility's large-part categories.

``generate_object(category, rng, name)`` draws one object, ``generate(count, seed)`` a
deterministic stream; ``ca2t generate`` (``command.py``) writes them as object folders.
Objects are :class:`~ca2t_core.geometry.articulated.ArticulatedObject` in the canonical frame (+Z up,
front faces -Y), in metres, with the body as the root link and every moving part hanging from
it by a joint whose positive values open the part.
"""
from .generator import CATEGORIES, category_of, generate, generate_object, object_name, object_rng

__all__ = ["CATEGORIES", "category_of", "generate", "generate_object", "object_name", "object_rng"]
