"""Editing a result: the pure side of splitting a part off and keyframing it.

Owns the plan of a transfer in the object frame (``articulation_plan``: face split, pivot, keyframe
values, world matrices) and edits of a joint by hand (``joint_edit``: snap to the part's edge or
centre, the joints from geometry). The add-on only moves data between ``bpy`` and these functions.

May import: ``geometry``, ``refinement``, ``errors``, ``config``.
"""
