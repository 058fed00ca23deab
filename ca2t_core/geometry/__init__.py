"""Geometry: the object frame and its motions, numpy only.

Owns the canonical frame and the normalization into it (``frame``), a part's motion and how it
moves points (``motion``), cameras and their pose bins (``camera``, ``pose_bins``), the articulated
object in memory (``articulated``), surface sampling (``sampling``), pseudo-parts of a one-piece
mesh (``pseudo_parts``), which points lie near others (``neighbours``) and the inertia of a link
(``inertial``).

May import: ``ca2t_core.errors`` and ``ca2t_core.config`` only. Every other stage builds on it.
"""
