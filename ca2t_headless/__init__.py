"""The headless commands that need Blender: the add-on's path run in Blender's ``bpy`` module.

    ca2t transfer ...    (``transfer.py``)   mesh + photo in, animated glTF and prediction out
    ca2t demo            (``demo.py``)       ``transfer`` on ``examples/``, with a preview image

They sit next to ``blender_addon/`` (which they enable and drive) and above ``ca2t_core`` (which
imports neither). The ``ca2t`` command dispatches to them when this folder is next to
``ca2t_core``, i.e. in a checkout of the project. Nothing here imports ``bpy`` at module level,
so ``ca2t --help`` stays fast.
"""
