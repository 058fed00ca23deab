"""Making data: procedural objects, the renders made of them, and reading rendered sets back.

Owns the category-free object generator (``procedural``, ``ca2t generate``), the joints a part's
geometry allows (``joint_options``), what each rendered image shows (``render_plan``) and the room
it may be set in (``clutter``), the driver
that runs Blender on it (``render_driver``, ``ca2t render``) and the rendered set as the model
reads it (``dataset``).

May import: ``geometry``, ``formats``, ``errors``, ``config``. Nothing here imports torch at
module level: Blender's own Python runs ``render_plan`` while rendering.
"""
