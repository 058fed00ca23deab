"""CA2T core library: articulated objects, geometry, metrics and the CA2T-Net model.

Nothing in this package imports `bpy`; the Blender side lives in `render_scripts/` and
`blender_addon/`. Modules that need torch (`ca2t_core.model`) import it themselves, so the
geometry, loader and generator run in any Python with numpy (Blender's own Python included).
"""
__version__ = "0.1.0"
