"""The bpy side of applying a prediction: read the mesh, split the part, pivot, keyframe, revert.

Everything that is not moving data in and out of Blender is in ``ca2t_core.editing.articulation_plan``.
The operators (``operators``, ``joint_operators``, ``joints``) call these functions; so do the tests,
through the operators.

Frames: the mesh is read with modifiers applied (evaluated depsgraph) and put into world space
before prediction, so the prediction's motion is in world coordinates and world units. The part
object keeps its mesh relative to the pivot with no rotation or scale; it is parented to the body
with the world frame at transfer time as its parent space (``matrix_parent_inverse`` = the body's
inverse world matrix), so its keyed ``location`` / ``rotation_axis_angle`` are that world frame's
values and the part ends where it was in the world.
"""
from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass, field

import bmesh
import bpy
import numpy as np
from mathutils import Matrix

from ca2t_core.editing import articulation_plan as plan
from ca2t_core.errors import InputError
from ca2t_core.formats import prediction_json
from ca2t_core.geometry.motion import MotionParams
from ca2t_core.geometry.pseudo_parts import renumbered

from . import records
from .records import suspended_updates

CANDIDATE_ATTRIBUTE = "ca2t_candidate"  # FACE int attribute: candidate part of joined objects


def _np(matrix) -> np.ndarray:
    return np.array(matrix, dtype=np.float64)


def _matrix(a) -> Matrix:
    return Matrix([list(map(float, row)) for row in np.asarray(a).reshape(4, 4)])


# ---- fast array access -------------------------------------------------------------------------
# The generic attributes (``position``, ``.corner_vert``, ``.corner_edge``, ``.edge_verts``) copy
# as one block; the older per-element properties (``vertices.co``, ``loops.vertex_index``) go
# through RNA per item and are ~100x slower on a 1M-face mesh.


def _get(collection, key, n, k, dtype):
    a = np.empty(n * k, dtype)
    collection.foreach_get(key, a)
    return a.reshape(n, k) if k > 1 else a


def _topology(mesh):
    """(positions (V, 3) float32, corner_vert (L,) int32, corner_edge (L,) int32,
    edge_verts (E, 2) int32, loop_start (P,) int32, loop_total (P,) int32)."""
    a = mesh.attributes
    co = _get(a["position"].data, "vector", len(mesh.vertices), 3, np.float32)
    corner_vert = _get(a[".corner_vert"].data, "value", len(mesh.loops), 1, np.int32)
    corner_edge = _get(a[".corner_edge"].data, "value", len(mesh.loops), 1, np.int32)
    edge_verts = _get(a[".edge_verts"].data, "value", len(mesh.edges), 2, np.int32)
    loop_start = _get(mesh.polygons, "loop_start", len(mesh.polygons), 1, np.int32)
    loop_total = np.diff(np.append(loop_start, len(mesh.loops))).astype(np.int32)
    return co, corner_vert, corner_edge, edge_verts, loop_start, loop_total


def _triangles(mesh, corner_vert, loop_total):
    """(triangles (T, 3) int64 vertex indices, tri_polygon (T,) int64)."""
    if len(loop_total) and np.all(loop_total == 3):  # already triangles: no triangulation needed
        return corner_vert.reshape(-1, 3).astype(np.int64), np.arange(len(loop_total), dtype=np.int64)
    lt = mesh.loop_triangles
    loops = _get(lt, "loops", len(lt), 3, np.int32)
    tri_polygon = _get(mesh.loop_triangle_polygons, "value", len(lt), 1, np.int32)
    return corner_vert[loops].astype(np.int64), tri_polygon.astype(np.int64)


# ---- reading the mesh ------------------------------------------------------------------------


@dataclass
class SourceMesh:
    """The evaluated mesh of an object, baked, and the arrays the predictor reads.

    ``mesh``: a new Mesh datablock in object space with modifiers applied (becomes the body's mesh
    after the split); ``world``: (4, 4) the object's matrix_world; ``vertices``: (V, 3) float64
    world space; ``triangles``: (T, 3) int64; ``tri_polygon``: (T,) int64 polygon of each
    triangle; ``tri_area``: (T,) float64 world area; ``candidates``: (T,) int64 candidate part per
    triangle when the object was joined from several (else None: loose parts decide);
    ``topology``: the baked mesh's ``_topology`` arrays, read once for the split as well.
    """

    mesh: bpy.types.Mesh
    world: np.ndarray
    vertices: np.ndarray
    triangles: np.ndarray
    tri_polygon: np.ndarray
    tri_area: np.ndarray
    candidates: np.ndarray | None
    n_polygons: int
    topology: tuple | None = field(default=None, repr=False)
    body_candidate: int | None = None  # the active mesh's largest loose part, never split off
    live_modifiers: list = field(default_factory=list)  # not baked: they stay on body and part
    candidate_names: list = field(default_factory=list)  # per candidate: its object's name, or ""


# Modifiers that work the same on the split part as on the whole mesh (no other object, no
# vertex group, no data of their own): where the render differs from the viewport they stay live.
LIVE_MODIFIER_TYPES = {"SUBSURF", "BEVEL", "TRIANGULATE", "WEIGHTED_NORMAL", "SMOOTH", "SOLIDIFY",
                       "DECIMATE", "EDGE_SPLIT", "WIREFRAME", "REMESH", "WELD"}


def _renders_differently(mod) -> bool:
    return mod.show_viewport != mod.show_render or (
        mod.type == "SUBSURF" and mod.render_levels != mod.levels)


def live_modifiers(obj) -> list:
    """Names of the modifiers at the end of ``obj``'s stack that stay live on the body and on the
    part (copied) instead of being baked into the split: from the first one that renders
    differently from the viewport (a Subsurf with another render level, a render-only Bevel) to
    the end, when all of them are of ``LIVE_MODIFIER_TYPES``; else none (everything is baked
    and the render shows the viewport's result)."""
    mods = list(obj.modifiers)
    start = next((i for i, m in enumerate(mods) if _renders_differently(m)), None)
    if start is None or any(m.type not in LIVE_MODIFIER_TYPES for m in mods[start:]):
        return []
    return [m.name for m in mods[start:]]


def copy_modifiers(src, dst, names) -> None:
    """Add copies of ``src``'s modifiers ``names`` (in order, every setting) to ``dst``."""
    for name in names:
        mod = src.modifiers.get(name)
        if mod is None:
            continue
        new = dst.modifiers.new(mod.name, mod.type)
        for prop in mod.bl_rna.properties:
            if prop.is_readonly or prop.identifier in ("rna_type", "name", "type"):
                continue
            try:
                setattr(new, prop.identifier, getattr(mod, prop.identifier))
            except (AttributeError, TypeError, ValueError):
                pass  # a setting this modifier type does not take here


def _bake(obj, depsgraph, live=()) -> bpy.types.Mesh:
    """A new Mesh: ``obj``'s evaluated mesh (modifiers, shape keys) in its object space, the
    modifiers ``live`` left out (they stay on the objects)."""
    shown = [(m, m.show_viewport) for m in obj.modifiers if m.name in live]
    try:
        if shown:
            for mod, _ in shown:
                mod.show_viewport = False
            depsgraph.update()
        evaluated = obj.evaluated_get(depsgraph)
        mesh = bpy.data.meshes.new_from_object(evaluated, preserve_all_data_layers=True, depsgraph=depsgraph)
    finally:
        for mod, value in shown:
            mod.show_viewport = value
        if shown:
            depsgraph.update()
    mesh.name = obj.data.name + ".ca2t_baked"
    return mesh


def _bake_joined(context, obj, others, depsgraph) -> bpy.types.Mesh:
    """``obj``'s and ``others``' evaluated meshes joined into one new Mesh in ``obj``'s object
    space, each object's faces tagged with its index (FACE attribute ``CANDIDATE_ATTRIBUTE``).

    Copies are joined, never the user's objects: their meshes, modifiers, parents and children
    stay as they are, so a failed transfer leaves the scene as it was."""
    temps, meshes, joined = [], [], None
    try:
        for i, o in enumerate([obj, *others]):
            mesh = _bake(o, depsgraph)
            meshes.append(mesh)
            attr = mesh.attributes.new(CANDIDATE_ATTRIBUTE, "INT", "FACE")
            attr.data.foreach_set("value", np.full(len(mesh.polygons), i, np.int32))
            temp = bpy.data.objects.new(o.name + ".ca2t_candidate", mesh)
            temp.matrix_world = o.matrix_world
            context.scene.collection.objects.link(temp)
            temps.append(temp)
        context.view_layer.update()
        with context.temp_override(active_object=temps[0], selected_editable_objects=temps,
                                   selected_objects=temps, object=temps[0]):
            bpy.ops.object.join()
        joined = temps[0].data
    finally:
        for temp in temps:  # the join removed all but the first; the first goes now
            if _alive(temp):
                bpy.data.objects.remove(temp)
        for mesh in meshes:
            if _alive(mesh) and mesh != joined and mesh.users == 0:
                bpy.data.meshes.remove(mesh)
    return joined


def _alive(datablock) -> bool:
    try:
        return datablock.name is not None  # a freed datablock raises ReferenceError on any read
    except ReferenceError:
        return False


def not_editable(obj) -> str | None:
    """Why Transfer cannot change ``obj`` (a sentence saying what to do), or None. A linked
    object, or one whose mesh is linked, is read-only here and is read again from its library
    on reopening (a part added beside it would double what it shows); a library override keeps
    its mesh in the library, so the split cannot be stored."""
    fix = ("make it local first (Object > Relations > Make Local > Selected Objects and Data), "
           "or transfer in the library's own file")
    if obj.library is not None:
        return f"'{obj.name}' is linked from the library '{obj.library.filepath}': {fix}"
    if obj.override_library is not None:
        return f"'{obj.name}' is a library override (its mesh stays in the library): {fix}"
    data = obj.data
    if data is not None and (data.library is not None or data.override_library is not None):
        return f"the mesh '{data.name}' of '{obj.name}' comes from a library: {fix}"
    return None


def read_source(obj: bpy.types.Object, depsgraph, others=(), context=None) -> SourceMesh:
    """Bake ``obj``'s evaluated mesh (modifiers, shape keys) and read it as arrays; with
    ``others`` (other selected meshes), copies of all of them joined, one candidate part each."""
    if obj is None or obj.type != "MESH":
        raise InputError("select a mesh object (the object at rest) and make it active")
    live = [] if others else live_modifiers(obj)  # joined copies: everything baked
    mesh = _bake_joined(context or bpy.context, obj, others, depsgraph) if others else _bake(obj, depsgraph, live)
    if len(mesh.polygons) == 0:
        bpy.data.meshes.remove(mesh)
        raise InputError(f"'{obj.name}' has no faces; transfer needs a surface mesh "
                         "(add faces or pick another object)")
    world = _np(obj.matrix_world)
    topology = _topology(mesh)
    co, corner_vert, _, _, _, loop_total = topology
    vertices = plan.transform_points(world, co.astype(np.float64))
    triangles, tri_polygon = _triangles(mesh, corner_vert, loop_total)
    areas = plan.triangle_areas(vertices, triangles)
    candidates, body_candidate = None, None
    attr = mesh.attributes.get(CANDIDATE_ATTRIBUTE)
    if attr is not None and attr.domain == "FACE":
        per_polygon = np.empty(len(mesh.polygons), np.int32)
        attr.data.foreach_get("value", per_polygon)
        mesh.attributes.remove(attr)
        tri_object = per_polygon[tri_polygon].astype(np.int64)
        candidates, body_candidate = joined_candidates(vertices, triangles, areas, tri_object)
        objects = [obj, *others]
        n_own = int(candidates[tri_object == 0].max()) + 1 if (tri_object == 0).any() else 0
        names = [""] * n_own + [objects[k].name for k in np.unique(tri_object[tri_object != 0])]
    else:
        names = []
    return SourceMesh(mesh, world, vertices, triangles, tri_polygon, areas, candidates,
                      len(mesh.polygons), topology, body_candidate=body_candidate, live_modifiers=live,
                      candidate_names=names)


def joined_candidates(vertices, triangles, areas, tri_object) -> tuple:
    """(candidate part per triangle (T,) int64 ids 0..P-1, the body's candidate) of a mesh joined
    from the active object (``tri_object`` 0) and the other selected ones (1, 2, ...): the
    active mesh's own loose parts (``pseudo_parts``, as for a mesh alone; the largest, id 0, is
    the body) and then one candidate per other object."""
    from ca2t_core.geometry.pseudo_parts import pseudo_parts
    tri_object = np.asarray(tri_object, dtype=np.int64)
    own = tri_object == 0
    out = np.empty(len(tri_object), np.int64)
    first = 0
    body = None
    if own.any():
        out[own] = pseudo_parts(vertices, triangles[own], areas=areas[own])
        first, body = int(out[own].max()) + 1, 0
    if (~own).any():  # contiguous ids (objects may have been dropped)
        out[~own] = first + np.unique(tri_object[~own], return_inverse=True)[1].reshape(-1)
    return out, body


def _show_modifiers(body, visibility) -> None:
    """Set ``body``'s modifiers' viewport and render visibility from ``visibility``
    ([name, show_viewport, show_render] lists; modifiers since removed are skipped)."""
    for name, show_viewport, show_render in visibility:
        mod = body.modifiers.get(name)
        if mod is not None:
            mod.show_viewport, mod.show_render = show_viewport, show_render


@contextlib.contextmanager
def at_rest(objects):
    """Within the block, each result body among ``objects`` shows its original mesh and
    modifiers, as before its transfer, so that :func:`read_source` bakes the whole object at
    rest while the result (part, keys, fields) stays; everything is put back on leaving. This
    is how Transfer Again reads its input without reverting the earlier result first: a failed
    or cancelled run leaves that result as it was."""
    saved = []
    try:
        for body in objects:
            result = body.ca2t
            if result.role != "BODY" or result.original_mesh is None:
                continue
            saved.append((body, body.data, [(m.name, m.show_viewport, m.show_render) for m in body.modifiers]))
            body.data = result.original_mesh
            _show_modifiers(body, json.loads(result.hidden_modifiers or "[]"))
        yield
    finally:
        for body, data, modifiers in reversed(saved):
            body.data = data
            _show_modifiers(body, modifiers)


def rest_state(objects) -> tuple:
    """A fingerprint of what :func:`read_source` reads of ``objects`` at rest: each one's mesh
    (the original of a result body), its vertex positions and face count, its modifiers and the
    result it holds. A background transfer compares it when its prediction arrives, so that a
    mesh edited meanwhile (Edit Mode, another transfer, a revert) never gets a result made for
    the mesh it was."""
    import hashlib
    state = []
    for obj in objects:
        r = obj.ca2t
        mesh = r.original_mesh if r.role == "BODY" and r.original_mesh is not None else obj.data
        digest = hashlib.blake2b(digest_size=16)
        if mesh is not None:
            co = _get(mesh.attributes["position"].data, "vector", len(mesh.vertices), 3, np.float32)
            digest.update(co.tobytes())
            digest.update(_get(mesh.polygons, "loop_start", len(mesh.polygons), 1, np.int32).tobytes())
        part = r.part.as_pointer() if r.part is not None else 0
        state.append((obj.as_pointer(), mesh.as_pointer() if mesh is not None else 0,
                      len(mesh.polygons) if mesh is not None else 0, digest.hexdigest(),
                      tuple((m.name, m.type) for m in obj.modifiers), r.role, part, r.hidden_modifiers))
    return tuple(state)


def hide_merged(body, others) -> None:
    """Hide the other selected objects whose faces the result now holds (the body's and the
    part's meshes show them); Revert shows them again as they were."""
    r = body.ca2t
    r.merged.clear()
    for obj in others:
        item = r.merged.add()
        item.obj = obj
        item.hidden, item.hide_viewport, item.hide_render = obj.hide_get(), obj.hide_viewport, obj.hide_render
        obj.hide_set(True)
        obj.hide_render = True


def load_image_array(path: str, box=None) -> np.ndarray:
    """(S, S, 3) uint8 RGB of the reference photo through the project's one image loader
    (``ca2t_core.formats.image_io.load_photo``: EXIF orientation, transparency on grey, 16-bit as
    display values, padded to a square). Blender's own loader is not used: it ignores EXIF and
    reads 16-bit files as linear floats. ``box``: the Object Box (``object_box``), ``[x0, y0, x1,
    y1]`` pixels of the upright photo, or None; the photo turns grey outside it (and its margin)
    before the padding, as ``load_photo(path, box)`` does. A box outside the photo or with no area
    raises ``InputError`` naming the Object Box."""
    from ca2t_core.formats.image_io import check_box, grey_outside_box, load_photo, read_image, to_square
    path = bpy.path.abspath(path or "")
    if not path:
        raise InputError("no reference image: pick the photo of the object with its part moved")
    if box is None:
        return load_photo(path)
    rgb = read_image(path)
    h, w = rgb.shape[:2]
    return to_square(grey_outside_box(rgb, check_box(box, w, h, "the Object Box")))


def object_box(scene) -> tuple | None:
    """The scene's Object Box ``(x0, y0, x1, y1)`` when Use Object Box is on, else None."""
    s = scene.ca2t
    return tuple(int(v) for v in s.object_box) if s.use_object_box else None


# ---- splitting -------------------------------------------------------------------------------


def _mesh_subset(mesh: bpy.types.Mesh, keep: np.ndarray, name: str, exact: bool = False,
                 topology: tuple | None = None) -> bpy.types.Mesh:
    """A new mesh holding only the polygons of ``mesh`` where ``keep`` (P,) is True, in order.

    Materials, UV maps, colours and every other generic attribute come along. The array path
    handles a plain mesh in a fraction of bmesh's time (1M faces: ~0.3 s instead of ~1 s per
    side); custom normals and vertex-group weights are not generic attributes, so ``exact`` (or
    custom normals) takes bmesh, which keeps all of it. ``topology``: ``_topology(mesh)`` when
    the caller has read it.
    """
    if exact or mesh.has_custom_normals:
        return _mesh_subset_bmesh(mesh, keep, name)
    return _mesh_subset_arrays(mesh, keep, name, topology)


def _mesh_subset_bmesh(mesh, keep, name):
    out = mesh.copy()
    out.name = name
    bm = bmesh.new()
    bm.from_mesh(out)
    bm.faces.ensure_lookup_table()
    faces = bm.faces
    drop = [faces[i] for i in np.flatnonzero(~keep)]
    if drop:
        bmesh.ops.delete(bm, geom=drop, context="FACES")
    bm.to_mesh(out)
    bm.free()
    return out


# foreach_get key, components per element and dtype of each generic attribute type.
_ATTRIBUTE_LAYOUT = {
    "FLOAT": ("value", 1, np.float32), "INT": ("value", 1, np.int32),
    "BOOLEAN": ("value", 1, bool), "INT8": ("value", 1, np.int8),
    "FLOAT_VECTOR": ("vector", 3, np.float32), "FLOAT2": ("vector", 2, np.float32),
    "INT32_2D": ("value", 2, np.int32), "FLOAT_COLOR": ("color", 4, np.float32),
    "BYTE_COLOR": ("color", 4, np.float32), "QUATERNION": ("value", 4, np.float32),
}


def _rows(a: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``a[index]`` for a C-contiguous (N, k) array, gathered as whole rows (one k-item block
    each) instead of item by item: the same bytes, several times faster."""
    a = np.ascontiguousarray(a)
    block = np.dtype((np.void, a.dtype.itemsize * a.shape[1]))
    return a.view(block).reshape(-1)[index].view(a.dtype).reshape(-1, a.shape[1])


def _mesh_subset_arrays(mesh, keep, name, topology=None):
    co, corner_vert, corner_edge, edge_verts, loop_start, loop_total = topology or _topology(mesh)
    keep = np.asarray(keep, bool)
    polys = np.flatnonzero(keep)
    totals = loop_total[polys]
    if len(totals) and (totals == 3).all() and np.array_equal(loop_start[polys], 3 * polys):
        loops = np.empty((len(polys), 3), np.int64)   # triangles in order: their corners directly
        for k in range(3):
            loops[:, k] = 3 * polys + k
        loops = loops.reshape(-1)
    else:
        loops = np.flatnonzero(np.repeat(keep, loop_total))
    # int32 throughout: what foreach_set takes, without a copy to convert.
    verts, vert_new = renumbered(corner_vert[loops], len(co), np.int32)
    edges, edge_new = renumbered(corner_edge[loops], len(edge_verts), np.int32)
    vmap = np.full(len(co), -1, np.int32)
    vmap[verts] = np.arange(len(verts), dtype=np.int32)

    out = bpy.data.meshes.new(name)
    out.vertices.add(len(verts))
    out.edges.add(len(edges))
    out.loops.add(len(loops))
    out.polygons.add(len(polys))
    a = out.attributes
    a["position"].data.foreach_set("vector", _rows(co, verts).ravel())
    a[".edge_verts"].data.foreach_set("value", vmap[_rows(edge_verts, edges)].ravel())
    a[".corner_vert"].data.foreach_set("value", vert_new)
    a[".corner_edge"].data.foreach_set("value", edge_new)
    out.polygons.foreach_set("loop_start", (np.cumsum(totals) - totals).astype(np.int32))
    index = {"POINT": verts, "EDGE": edges, "FACE": polys, "CORNER": loops}
    for attr in mesh.attributes:
        layout = _ATTRIBUTE_LAYOUT.get(attr.data_type)
        if attr.name.startswith(".") or attr.name == "position" or layout is None \
                or attr.domain not in index:
            continue  # internal topology layers and positions are written above
        key, k, dtype = layout
        values = _get(attr.data, key, len(attr.data), k, dtype)[index[attr.domain]]
        target = out.attributes.get(attr.name) or out.attributes.new(attr.name, attr.data_type, attr.domain)
        target.data.foreach_set(key, values.ravel())
    for mat in mesh.materials:
        out.materials.append(mat)
    for src, dst in ((mesh.uv_layers, out.uv_layers),):
        if src.active is not None and src.active.name in dst:
            dst.active = dst[src.active.name]
    if mesh.color_attributes.active_color_name in out.color_attributes:
        out.color_attributes.active_color_name = mesh.color_attributes.active_color_name
    out.update()
    return out


def _link_like(obj: bpy.types.Object, like: bpy.types.Object) -> None:
    for coll in like.users_collection:
        coll.objects.link(obj)
    if not like.users_collection:
        bpy.context.scene.collection.objects.link(obj)


def _parent_keep_world(child, parent, parent_space_world: np.ndarray) -> None:
    """Parent ``child`` so that its basis is expressed in the frame ``parent_space_world``."""
    child.parent = parent
    child.matrix_parent_inverse = _matrix(np.linalg.inv(parent_space_world))


@dataclass
class SplitPlan:
    """What applying a prediction will do, decided before the scene changes: the polygons that
    move (``selected`` (n_polygons,) bool), the joint (``motion``, canonical, world), its
    ``pivot`` (3,), the candidate part of every polygon and their face counts, and the
    prediction as stored on the body."""

    selected: np.ndarray
    motion: MotionParams
    pivot: np.ndarray
    moving_parts: np.ndarray
    part_counts: np.ndarray
    shares: np.ndarray
    prediction_json: str
    names: list = field(default_factory=list)  # per candidate part: its object's name, or ""


def plan_split(source: SourceMesh, prediction) -> SplitPlan:
    """Step 1 of :func:`apply_prediction`, pure: which polygons move and where the pivot is.
    Refuses a prediction that does not fit the mesh or moves all of it or nothing."""
    tri_parts = np.asarray(prediction.face_parts, dtype=np.int64)
    if len(tri_parts) != len(source.triangles):
        raise InputError("the prediction does not match the mesh (face count changed); run "
                         "Transfer again")
    moving_parts = plan.select_moving_parts(prediction.moving_parts, prediction.part_probabilities)
    body = getattr(source, "body_candidate", None)
    if body is not None and body < len(moving_parts) and moving_parts[body]:
        # Selected Meshes as Parts: the active mesh is the body, whatever moves.
        moving_parts[body] = False
        if not moving_parts.any():
            prob = np.array(prediction.part_probabilities, dtype=np.float64)
            prob[body] = -np.inf
            moving_parts[int(np.argmax(prob))] = True
    tri_moving = plan.moving_triangles(tri_parts, moving_parts)
    selected = plan.polygon_selection(source.tri_polygon, tri_moving, source.tri_area, source.n_polygons)
    if selected.all() or not selected.any():
        raise InputError("the predicted part covers the whole mesh or nothing of it; check that "
                         "the object is the one in the photo, or split it into loose parts")
    motion = prediction.motion.canonical()
    part_vertices = source.vertices[source.triangles[selected[source.tri_polygon]].reshape(-1)]
    poly_parts = plan.polygon_parts(source.tri_polygon, tri_parts, source.tri_area, source.n_polygons)
    labels = None
    if getattr(prediction, "hypotheses", None):
        from .hypothesis_words import hypothesis_labels
        labels = hypothesis_labels(source.vertices, source.triangles, tri_parts,
                                   [h.to_dict() if hasattr(h, "to_dict") else h for h in prediction.hypotheses],
                                   prediction.normalization, getattr(source, "candidate_names", ()))
    return SplitPlan(selected=selected, motion=motion, pivot=plan.pivot_point(motion, part_vertices),
                     moving_parts=moving_parts,
                     part_counts=np.bincount(poly_parts, minlength=len(moving_parts)),
                     shares=getattr(prediction, "part_movable_share", prediction.part_probabilities),
                     prediction_json=packed_prediction(prediction, poly_parts, moving_parts, labels),
                     names=list(getattr(source, "candidate_names", ())))


def split_meshes(body, source: SourceMesh, split: SplitPlan):
    """Step 2: the part's and the body's new meshes from the baked ``source.mesh`` (removed
    here). The part's mesh lives in world units relative to the pivot (no rotation, no scale).
    Returns (part mesh, body mesh); the scene is not touched yet."""
    name = body.data.name
    exact = len(body.vertex_groups) > 0  # vertex-group weights only survive the bmesh path
    part_mesh = _mesh_subset(source.mesh, split.selected, name + ".ca2t_part", exact, source.topology)
    body_mesh = _mesh_subset(source.mesh, ~split.selected, name + ".ca2t_body", exact, source.topology)
    bpy.data.meshes.remove(source.mesh)
    to_part = np.eye(4)
    to_part[:3, 3] = -split.pivot
    part_mesh.transform(_matrix(to_part @ source.world))
    if np.linalg.det(source.world[:3, :3]) < 0 and hasattr(part_mesh, "flip_normals"):
        part_mesh.flip_normals()  # a mirrored object had its winding flipped by the transform
    return part_mesh, body_mesh


def swap_body_mesh(body, body_mesh, live=()) -> tuple:
    """Step 3: ``body`` shows ``body_mesh``; its original mesh is kept (Revert puts it back) and
    the modifiers baked into the split are hidden (not those in ``live``, which stay as they
    are). Returns (original mesh, the hidden modifiers as [name, show_viewport, show_render]
    lists)."""
    original = body.data
    original.use_fake_user = True
    hidden = []
    for mod in body.modifiers:
        if mod.name not in live and (mod.show_viewport or mod.show_render):
            hidden.append([mod.name, mod.show_viewport, mod.show_render])
            mod.show_viewport = mod.show_render = False
    body.data = body_mesh
    return original, hidden


def make_part_objects(body, part_mesh, world: np.ndarray, live=()) -> tuple:
    """Step 4: the part object (its material links and the ``live`` modifiers copied from the
    body) and the axis helper, both in the body's collections and parented to it keeping
    ``world``. Returns (part, arrow)."""
    part = bpy.data.objects.new(body.name + "_part", part_mesh)
    copy_modifiers(body, part, live)
    _link_like(part, body)
    for i, slot in enumerate(body.material_slots):
        if slot.link == "OBJECT" and i < len(part.material_slots):
            part.material_slots[i].link = "OBJECT"
            part.material_slots[i].material = slot.material
    _parent_keep_world(part, body, world)
    part.rotation_mode = "AXIS_ANGLE"
    arrow = bpy.data.objects.new(body.name + "_axis", None)
    arrow.empty_display_type = "SINGLE_ARROW"
    _link_like(arrow, body)
    _parent_keep_world(arrow, body, world)
    arrow.hide_render = True
    return part, arrow


def store_result(body, part, arrow, original, hidden: list, split: SplitPlan, prediction,
                 image_path: str) -> None:
    """Step 5: the result's fields on ``body`` (the joint, camera, normalization, candidate
    parts, the packed prediction) and the roles of the part and the helper."""
    result = body.ca2t
    motion, pose = split.motion, prediction.pose
    with suspended_updates():
        result.role = "BODY"
        result.part, result.arrow = part, arrow
        result.original_mesh = original
        result.hidden_modifiers = json.dumps(hidden)
        result.mesh_pivot = split.pivot
        result.motion_type = motion.type
        result.axis = motion.axis
        result.pivot = split.pivot
        result.magnitude = motion.magnitude
        result.azimuth, result.elevation, result.inplane = records.pose_angles(pose)
        result.fov, result.cam_distance = pose.fov, pose.distance
        result.norm_center = prediction.normalization.center
        result.norm_scale = prediction.normalization.scale
        result.image_path = image_path
        result.parts.clear()
        for i, (probability, share, moving) in enumerate(zip(prediction.part_probabilities, split.shares,
                                                             split.moving_parts, strict=True)):
            item = result.parts.add()
            item.index, item.probability, item.movable_share = i, float(probability), float(share)
            item.moving, item.faces = bool(moving), int(split.part_counts[i])
            item.name = split.names[i] if i < len(split.names) else ""
        result.prediction_json = split.prediction_json
        for obj, role in ((part, "PART"), (arrow, "ARROW")):
            obj.ca2t.role = role
            obj.ca2t.body = body


def _plain_fields(result) -> dict:
    """The result's non-collection properties (pointers included; arrays copied, as Blender's
    are views of the live values), to put back on a rollback."""
    fields = {}
    for prop in result.bl_rna.properties:
        if prop.identifier == "rna_type" or prop.type == "COLLECTION" or prop.is_readonly:
            continue
        value = getattr(result, prop.identifier)
        fields[prop.identifier] = tuple(value) if getattr(prop, "is_array", False) else value
    return fields


def _ids(collection) -> set:
    return {datablock.as_pointer() for datablock in collection}


def apply_prediction(context, body: bpy.types.Object, source: SourceMesh, prediction,
                     image_path: str = "", split: SplitPlan | None = None) -> bpy.types.Object:
    """Split the predicted part off ``body``, pivot it, keyframe it, store the result on ``body``.

    ``source`` is ``read_source(body)``; ``prediction`` a ``ca2t_core.model.predictor.Prediction``
    made on ``source.vertices`` / ``source.triangles`` (world space); ``split`` its
    :func:`plan_split` when the caller made it already. ``body`` holds no result. Returns the
    part object. The steps: plan the split (pure; refuses before anything changes), split the
    meshes, swap the body's mesh, make the part and its axis helper, store the result, keyframe,
    record. All or nothing: when any step fails, even half-way, what the steps did is taken back
    (every object, mesh and action made since the start removed, the body's mesh, modifiers and
    fields as they were) and the error goes on to the caller.
    """
    split = plan_split(source, prediction) if split is None else split
    result = body.ca2t
    fields_before = _plain_fields(result)
    data_before, fake_user_before = body.data, body.data.use_fake_user
    modifiers_before = [(m.name, m.show_viewport, m.show_render) for m in body.modifiers]
    known = {kind: _ids(getattr(bpy.data, kind)) for kind in ("objects", "actions", "meshes", "images")}
    try:
        part_mesh, body_mesh = split_meshes(body, source, split)
        live = getattr(source, "live_modifiers", ())
        original, hidden = swap_body_mesh(body, body_mesh, live)
        part, arrow = make_part_objects(body, part_mesh, source.world, live)
        store_result(body, part, arrow, original, hidden, split, prediction, image_path)
        from . import mask_overlay  # the masks refinement scored against, drawn on the photo (None: Refine off)
        result.mask_preview = mask_overlay.mask_overlay_image(body.name + " masks", prediction, image_path)
        rekey(body, context.scene)
        records.add_record(body)  # one record per joint; a fresh transfer starts from none (revert)
    except BaseException:
        with suspended_updates():
            for name in ("parts", "joints", "merged"):
                getattr(result, name).clear()  # a body without a result has none of these
            body.data = data_before
            data_before.use_fake_user = fake_user_before
            _show_modifiers(body, modifiers_before)
            for name, value in fields_before.items():
                setattr(result, name, value)
            for kind in ("objects", "actions", "meshes", "images"):  # what the steps made, users first
                collection = getattr(bpy.data, kind)
                for datablock in [d for d in collection if d.as_pointer() not in known[kind]]:
                    collection.remove(datablock)
        raise
    return part


def pack_prediction(d: dict) -> str:
    """The prediction dict as stored on the object (``prediction_json.pack``: the face lists
    packed into one array)."""
    return prediction_json.pack(d)


def packed_prediction(prediction, poly_parts, split, labels=None) -> str:
    """``pack_prediction(prediction_dict(prediction, poly_parts, split))`` without the face lists
    in between (``prediction_json.packed``); ``labels``: one row text per hypothesis."""
    return prediction_json.packed(prediction, poly_parts, split, labels)


def unpack_prediction(text: str) -> dict:
    """The stored prediction with every part's ``faces`` (polygon indices) back in place
    (``prediction_json.unpack``: one of another format is refused with the reason)."""
    return prediction_json.unpack(text)


def prediction_dict(prediction, poly_parts, split) -> dict:
    """``prediction.to_dict()`` with each part's ``faces`` as polygon indices of the mesh (the
    faces of the imported file, ``poly_parts`` (n_polygons,) the part of each), not of the
    triangles the network saw, and ``split``: whether the add-on split it off (``split`` (P,)
    bool, the predicted moving parts after ``select_moving_parts``)."""
    d = prediction.to_dict()
    for i, part in enumerate(d.get("parts", [])):
        part["faces"] = np.flatnonzero(poly_parts == i).tolist()
        part["split"] = bool(split[i])
    return d


# ---- keyframes -------------------------------------------------------------------------------


def keyframe_settings(scene) -> plan.KeyframeSettings:
    s = scene.ca2t
    return plan.KeyframeSettings(s.frame_start, max(s.frame_end, s.frame_start + 1), s.loop,
                                 s.extrapolate)


def current_motion(body) -> MotionParams:
    """The (possibly edited) motion on ``body``, world space at transfer time."""
    r = body.ca2t
    axis = np.array(r.axis, dtype=np.float64)
    if np.linalg.norm(axis) < 1e-9:
        axis = np.array([0.0, 0.0, 1.0])
    return MotionParams(r.motion_type, axis, np.array(r.pivot), r.magnitude)


def action_fcurves(obj) -> list:
    """The F-curves of ``obj``'s action (slotted actions of Blender 4.4+ and the older API)."""
    ad = obj.animation_data
    if ad is None or ad.action is None:
        return []
    action = ad.action
    slot = getattr(ad, "action_slot", None)
    if slot is not None and hasattr(action, "layers"):
        try:
            from bpy_extras.anim_utils import action_get_channelbag_for_slot
            bag = action_get_channelbag_for_slot(action, slot)
            if bag is not None:
                return list(bag.fcurves)
        except ImportError:
            pass
    return list(getattr(action, "fcurves", []))


def rekey(body, scene) -> None:
    """Make the part's keyframes, pivot and arrow show the motion stored on ``body``."""
    r = body.ca2t
    part, arrow = r.part, r.arrow
    if part is None:
        return
    motion = current_motion(body)
    pivot = np.array(r.pivot, dtype=np.float64)
    # Move the mesh so the part's origin sits on the (edited) pivot; the world shape stays.
    shift = np.array(r.mesh_pivot) - pivot
    if np.abs(shift).max() > 0:
        if part.mode == "EDIT":  # a panel edit while the part is in Edit Mode: its copy moves
            bm = bmesh.from_edit_mesh(part.data)
            bmesh.ops.translate(bm, verts=bm.verts, vec=shift.tolist())
            bmesh.update_edit_mesh(part.data)
        else:
            part.data.transform(Matrix.Translation(shift.tolist()))
        with suspended_updates():
            r.mesh_pivot = pivot
    settings = keyframe_settings(scene)
    if part.animation_data and part.animation_data.action:
        old = part.animation_data.action
        part.animation_data_clear()
        if old.users == 0:
            bpy.data.actions.remove(old)
    part.rotation_mode = "AXIS_ANGLE"
    for frame, value in plan.keyframes(motion.magnitude, settings):
        loc, aa = plan.part_transform(motion.type, motion.axis, pivot, value)
        part.location = loc
        part.rotation_axis_angle = aa
        part.keyframe_insert("location", frame=frame, group="CA2T")
        part.keyframe_insert("rotation_axis_angle", frame=frame, group="CA2T")
    for fc in action_fcurves(part):
        for kp in fc.keyframe_points:
            kp.interpolation = "LINEAR"
    if part.animation_data and part.animation_data.action:
        part.animation_data.action.name = part.name + "_motion"
    # The scene's frame range is the user's: the keys go where the panel says, the range stays.
    if arrow is not None:
        dims = np.array(part.dimensions)
        arrow.empty_display_size = float(max(dims.max() * 0.6, 1e-3))
        arrow.matrix_basis = _matrix(plan.axis_arrow_matrix(motion.axis, pivot, 1.0))
    scene.frame_set(scene.frame_current)


# ---- revert ----------------------------------------------------------------------------------


def result_body(obj) -> bpy.types.Object | None:
    """The body of the transfer ``obj`` belongs to (itself, its part or its arrow), or None."""
    if obj is None:
        return None
    if obj.ca2t.role == "BODY":
        return obj
    if obj.ca2t.role in ("PART", "ARROW") and obj.ca2t.body is not None:
        return obj.ca2t.body
    return None


def result_objects(body) -> list:
    """``body`` and the parts and axis arrows of all its joints that still exist, each once."""
    r = body.ca2t
    objects = [body, r.part, r.arrow] + [o for j in r.joints for o in (j.part, j.arrow)]
    return [o for o in dict.fromkeys(objects) if o is not None and _alive(o) and o.name in bpy.data.objects]


def _remove_with_its_data(obj) -> None:
    """Remove ``obj`` and, when nothing else uses them, its mesh and its action."""
    data = obj.data
    action = obj.animation_data.action if obj.animation_data else None
    bpy.data.objects.remove(obj)
    if data is not None and data.users == 0:
        bpy.data.meshes.remove(data)
    if action is not None and action.users == 0:
        bpy.data.actions.remove(action)


def revert(body) -> None:
    """Rejoin: delete the part and the arrow, give ``body`` back its original mesh and modifiers."""
    r = body.ca2t
    if r.role != "BODY":
        return
    objects = [r.part, r.arrow] + [o for j in r.joints for o in (j.part, j.arrow)]
    for obj in dict.fromkeys(o for o in objects if o is not None):  # every joint's, once each
        if obj.name not in bpy.data.objects:
            continue
        _remove_with_its_data(obj)
    if r.original_mesh is not None:
        baked = body.data
        body.data = r.original_mesh
        body.data.use_fake_user = False
        if baked is not None and baked != body.data and baked.users == 0:
            bpy.data.meshes.remove(baked)
    _show_modifiers(body, json.loads(r.hidden_modifiers or "[]"))
    for item in r.merged:  # the other selected objects, shown again as they were
        obj = item.obj
        if obj is not None and obj.name in bpy.data.objects:
            obj.hide_render = item.hide_render
            obj.hide_viewport = item.hide_viewport
            if obj.name in bpy.context.view_layer.objects:
                obj.hide_set(item.hidden)
    r.merged.clear()
    with suspended_updates():
        r.role = "NONE"
        r.part = r.arrow = None
        r.original_mesh = None
        r.hidden_modifiers = ""
        r.parts.clear()
        r.prediction_json = ""
        r.mask_preview = None  # the overlay, nobody's now, is not saved with the file
        r.joints.clear()
        r.loaded_joint = r.active_joint = 0


# ---- Transfer Again: the earlier result set aside until the new one stands ---------------------


def _group_values(group) -> dict:
    """Every writable property of the PropertyGroup ``group``, collections as lists of dicts
    (arrays copied: Blender's are views of the live values)."""
    values = {}
    for prop in group.bl_rna.properties:
        if prop.identifier == "rna_type":
            continue
        value = getattr(group, prop.identifier)
        if prop.type == "COLLECTION":
            values[prop.identifier] = [_group_values(item) for item in value]
        elif not prop.is_readonly:
            values[prop.identifier] = tuple(value) if getattr(prop, "is_array", False) else value
    return values


def _set_group_values(group, values: dict) -> None:
    for name, value in values.items():
        if isinstance(value, list):
            collection = getattr(group, name)
            collection.clear()
            for item in value:
                _set_group_values(collection.add(), item)
        else:
            setattr(group, name, value)


@dataclass
class SetAside:
    """An earlier result taken off its body by :func:`set_aside`: the fields, the baked mesh
    and modifier states, and its objects (unlinked from their collections, renamed so the new
    result takes their names), with what :func:`put_back` needs to restore them."""

    body: bpy.types.Object
    values: dict
    data: bpy.types.Mesh
    modifiers: list
    fake_user: bool
    objects: list  # (object, its collections)
    names: list  # (datablock, its name)


def set_aside(body) -> SetAside | None:
    """Take the result off ``body`` as :func:`revert` does (the original mesh and modifiers
    shown, the merged objects shown, no result fields), but keep everything it deletes: a
    failed Transfer Again puts it back with :func:`put_back`, a successful one deletes it with
    :func:`discard_aside`. None when ``body`` holds no result."""
    r = body.ca2t
    if r.role != "BODY":
        return None
    aside = SetAside(body, _group_values(r), body.data, [(m.name, m.show_viewport, m.show_render)
                                                         for m in body.modifiers],
                     r.original_mesh.use_fake_user if r.original_mesh is not None else False, [], [])
    for obj in result_objects(body):
        if obj == body:
            continue
        aside.objects.append((obj, list(obj.users_collection)))
        action = obj.animation_data.action if obj.animation_data else None
        for block in (obj, obj.data, action):
            if block is not None:
                aside.names.append((block, block.name))
                block.name = block.name[:50] + ".ca2t_aside"
        for coll in obj.users_collection:
            coll.objects.unlink(obj)
    if r.original_mesh is not None and body.data is not None and body.data != r.original_mesh:
        aside.names.append((body.data, body.data.name))
        body.data.name = body.data.name[:50] + ".ca2t_aside"
    with suspended_updates():
        for name in ("part", "arrow"):
            setattr(r, name, None)
        r.joints.clear()
    aside.data.use_fake_user = True  # kept through revert, which removes a baked mesh nobody uses
    revert(body)  # the objects are unlinked and not referenced: revert only swaps the mesh back
    aside.data.use_fake_user = False
    return aside


def put_back(aside: SetAside | None) -> None:
    """Undo :func:`set_aside`: the earlier result on its body as it was."""
    if aside is None:
        return
    body = aside.body
    r = body.ca2t
    with suspended_updates():
        for obj, collections in aside.objects:
            for coll in collections:
                if obj.name not in coll.objects:
                    coll.objects.link(obj)
        for block, name in aside.names:
            block.name = name
        body.data = aside.data
        _set_group_values(r, aside.values)
        if r.original_mesh is not None:
            r.original_mesh.use_fake_user = aside.fake_user
        _show_modifiers(body, aside.modifiers)
        for item in r.merged:  # hidden again, as while the result stood
            if item.obj is not None and item.obj.name in bpy.context.view_layer.objects:
                item.obj.hide_set(True)
                item.obj.hide_render = True


def discard_aside(aside: SetAside | None) -> None:
    """Delete what :func:`set_aside` kept (the new result stands): the objects, their meshes
    and actions, the earlier baked mesh."""
    if aside is None:
        return
    for obj, _ in aside.objects:
        if not _alive(obj):
            continue
        _remove_with_its_data(obj)
    if _alive(aside.data) and aside.data.users == 0:
        bpy.data.meshes.remove(aside.data)
    overlays = [aside.values.get("mask_preview")] + [j.get("mask_preview") for j in aside.values.get("joints", [])]
    for image in dict.fromkeys(o for o in overlays if o is not None):
        if _alive(image) and image.users == 0:
            bpy.data.images.remove(image)


def resplit(context, body, moving) -> bpy.types.Object:
    """Split again with the candidate parts ``moving`` (P,) bool chosen by the user, keeping the
    (possibly edited) motion; no network run. The stored prediction stays the network's."""
    from ca2t_core.geometry.camera import CameraPose
    from ca2t_core.geometry.frame import Normalization
    from ca2t_core.model.predictor import Prediction  # numpy-only module level: no torch needed
    r = body.ca2t
    d = unpack_prediction(r.prediction_json)
    motion, image_path, overlay = current_motion(body), r.image_path, r.mask_preview
    names = [item.name for item in r.parts]
    revert(body)
    source = read_source(body, context.evaluated_depsgraph_get())
    poly_parts = np.full(source.n_polygons, -1, np.int64)
    for i, part in enumerate(d["parts"]):
        poly_parts[np.asarray(part["faces"], dtype=np.int64)] = i
    if (poly_parts < 0).any():
        bpy.data.meshes.remove(source.mesh)
        raise InputError("the mesh changed since Transfer; run Transfer Articulation again")
    parts = d["parts"]
    prediction = Prediction(
        pose=CameraPose.from_dict(d["pose"]), motion=motion,
        motion_normalized=MotionParams.from_dict(d["motion_normalized"]),
        normalization=Normalization.from_dict(d["normalization"]),
        part_probabilities=np.array([p["probability"] for p in parts]),
        part_movable_share=np.array([p.get("movable_share", p["probability"]) for p in parts]),
        moving_parts=np.asarray(moving, bool), face_parts=poly_parts[source.tri_polygon])
    part = apply_prediction(context, body, source, prediction, image_path)
    # Keep the network's prediction on record, with the user's choice of parts.
    for p, item, name in zip(d["parts"], r.parts, names, strict=True):
        p["split"] = bool(item.moving)
        item.name = name
    with suspended_updates():
        r.prediction_json = pack_prediction(d)
        r.mask_preview = overlay  # the same photo and masks: the overlay stays
        if len(r.joints):
            r.joints[min(r.loaded_joint, len(r.joints) - 1)].mask_preview = overlay
    return part


# ---- camera ----------------------------------------------------------------------------------


def predicted_camera_matrix(body) -> np.ndarray:
    """(4, 4) world matrix of the predicted camera stored on ``body``."""
    from ca2t_core.geometry.frame import Normalization
    r = body.ca2t
    return plan.camera_matrix_world(records.stored_pose(r), Normalization(tuple(r.norm_center), r.norm_scale))


def match_camera(context, body) -> bpy.types.Object:
    """A camera at the predicted pose and FOV, the reference image as its background; made the
    scene camera. Reuses the body's camera when it has one.

    The render size stays the user's: the photo is fitted into the camera frame (``FIT``) and the
    camera's sensor fit and lens put the predicted field of view (the padded square's, so the
    photo's longer side) on the photo as FIT draws it (``photo_camera``), for wide, tall and
    square photos alike. Match Camera again after changing the render size."""
    from . import photo_camera
    r = body.ca2t
    cam = r.camera
    if cam is None or cam.type != "CAMERA":
        cam = bpy.data.objects.new(body.name + "_camera", bpy.data.cameras.new(body.name + "_camera"))
        _link_like(cam, body)
        r.camera = cam
    pose = records.stored_pose(r)
    cam.matrix_world = _matrix(predicted_camera_matrix(body))
    data = cam.data
    data.shift_x = data.shift_y = 0.0
    data.clip_start = 0.01 / max(r.norm_scale, 1e-9)
    data.clip_end = 100.0 / max(r.norm_scale, 1e-9)
    scene = context.scene
    scene.camera = cam
    path = bpy.path.abspath(r.image_path or scene.ca2t.image_path)
    image = None
    if path:
        try:
            image = bpy.data.images.load(path, check_existing=True)
        except RuntimeError:
            image = None
    size = photo_camera.photo_size(path) if path else None
    if size is None and image is not None and min(image.size) > 0:
        size = tuple(image.size)
    render = scene.render
    frame = (render.resolution_x * render.pixel_aspect_x, render.resolution_y * render.pixel_aspect_y)
    data.sensor_fit, data.lens = photo_camera.sensor_and_lens(pose.fov, size or (1, 1), frame,
                                                              data.sensor_width, data.sensor_height)
    if image is not None:
        data.show_background_images = True
        bg = data.background_images[0] if len(data.background_images) else data.background_images.new()
        bg.image = image
        bg.alpha = 0.6
        bg.display_depth = "FRONT"
        bg.frame_method = "FIT"  # the camera above is made for the photo as FIT places it
    return cam
