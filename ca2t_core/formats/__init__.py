"""File formats: reading and writing what users and simulators hand over.

Owns Wavefront OBJ/MTL (``objfile``), the PartNet-Mobility object folder (``partnet``: the loader
that reads a real download and the writer of the generator's objects), the one photo loader
(``image_io``), the masks refinement scored against on the photo's pixels and the picture of them
(``photo_masks``), the simulator exports URDF (``urdf_export``) and MJCF (``mjcf_export``), the
checks of a user's mesh file (``mesh_files``) and the one rule for what a command writes
(``outputs``).

May import: ``geometry``, ``errors``, ``config``.
"""
