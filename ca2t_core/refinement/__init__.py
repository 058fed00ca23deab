"""Checking an answer against the mesh and the photo: the joint chosen among the mesh's own.

Owns the joint candidates drawn from the mesh's geometry (``joint_candidates``), snapping a
predicted joint onto them (``snap``), render-and-compare of silhouettes and label masks
(``render_compare``), the camera fitted to the object's silhouette from many starts
(``camera_fit``), the drawings the joint critic checks (``hypothesis_view``), refinement,
which puts them together (``refine``), and the chance that its first answer is right
(``confidence``). The critic itself is a network and lives in ``model``;
refinement is handed one and only calls its ``score``.

May import: ``geometry``, ``errors``, ``config``. numpy only: no scipy, no torch.
"""
