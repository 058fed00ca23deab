"""Shared by the add-on and transfer tests: a real (untrained) CA2T-Net checkpoint, a small
articulated test object, a reference photo, the add-on enabled in this process's bpy, and a reader of .glb files.

The untrained network's prediction is arbitrary but real (it goes through the whole Predictor), so
the tests check that the result is consistent with whatever it predicted.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def tiny_checkpoint(path, seed: int = 0) -> Path:
    """Write an untrained CA2T-Net (the ``tiny`` preset) as a checkpoint the Predictor loads."""
    import torch

    from ca2t_core.config import preset
    from ca2t_core.model.network import CA2TNet
    torch.manual_seed(seed)
    config = preset("tiny")
    net = CA2TNet(config)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"model": net.state_dict(), "config": config.to_dict(), "baselines": None}, path)
    return path


def cabinet(seed: int = 0, door_width: float = 0.5):
    """A cabinet body with a door and a drawer front: an ``ArticulatedObject`` (canonical frame,
    raw units) from the project's procedural primitives; links body, door, drawer."""
    from ca2t_core.data.procedural.primitives import box
    from ca2t_core.geometry.articulated import ArticulatedObject, Joint, Link, Material
    wood = Material("wood", (0.55, 0.35, 0.2), 0.6)
    paint = Material("paint", (0.2, 0.4, 0.7), 0.4)
    body = box([-0.5, -0.3, 0.0], [0.5, 0.3, 1.2], wood)
    door = box([-0.5, -0.33, 0.4], [-0.5 + door_width, -0.305, 1.2], paint)
    drawer = box([0.05, -0.33, 0.05], [0.5, -0.305, 0.35], paint)
    links = [Link("link_0", body), Link("link_1", door, "link_0", "door"),
             Link("link_2", drawer, "link_0", "drawer")]
    joints = [Joint("joint_1", "revolute", "link_0", "link_1", np.array([0, 0, 1.0]),
                    np.array([-0.5, -0.33, 0.0]), 0.0, 1.6),
              Joint("joint_2", "prismatic", "link_0", "link_2", np.array([0, -1.0, 0]),
                    np.zeros(3), 0.0, 0.4)]
    return ArticulatedObject(f"cabinet_{seed}", "cabinet", links, joints)


def active_cabinet():
    """The test cabinet as a mesh object in the scene, selected and active."""
    import bpy
    obj = mesh_object(bpy, cabinet().mesh())
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    return obj


def transferred_cabinet(checkpoint, photo, predictor=None, refine: bool | None = None):
    """A fresh scene (``fresh_blender(checkpoint)``) whose cabinet, selected and active, was
    transferred with ``photo``; returns the body. ``predictor``: the one the add-on's cache hands
    out (default: it loads ``checkpoint``); ``refine``: the scene's Refine setting (default kept)."""
    import bpy
    fresh_blender(checkpoint)
    if predictor is not None:
        from blender_addon import background
        background.set_predictor(bpy.context, predictor)
    bpy.context.scene.ca2t.image_path = str(photo)
    if refine is not None:
        bpy.context.scene.ca2t.refine = refine
    obj = active_cabinet()
    assert bpy.ops.object.ca2t_transfer() == {"FINISHED"}
    return obj


def write_photo(path, size: int = 64, seed: int = 0) -> Path:
    """A small RGB PNG (a smooth random pattern; the untrained network reads anything)."""
    from PIL import Image
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / size
    rgb = np.stack([x, y, 0.5 + 0.5 * np.sin(6 * x + rng.uniform(0, 6))], axis=2)
    Image.fromarray((rgb * 255).astype(np.uint8)).save(path)
    return Path(path)


def square_block(rows_cols, resolution: int = 32) -> np.ndarray:
    """(R, R) float32 map of the network's square input, 1 in the block (r0, r1, c0, c1)."""
    m = np.zeros((resolution, resolution), np.float32)
    r0, r1, c0, c1 = rows_cols
    m[r0:r1, c0:c1] = 1.0
    return m


def block_in_photo(rows_cols, photo_size, resolution: int = 32) -> np.ndarray:
    """(H, W) bool: the pixels of a ``photo_size`` photo whose centre, placed in the square the
    photo is padded to and scaled to ``resolution``, falls in the block (worked out here, not
    with the library's mapping)."""
    h, w = photo_size
    s = max(h, w)
    ys = (np.arange(h) + (s - h) // 2 + 0.5) * resolution / s
    xs = (np.arange(w) + (s - w) // 2 + 0.5) * resolution / s
    r0, r1, c0, c1 = rows_cols
    return ((ys >= r0) & (ys < r1))[:, None] & ((xs >= c0) & (xs < c1))[None, :]


def heads_predictor(checkpoint, object_block, part_block):
    """A Predictor on ``checkpoint`` (the untrained tiny network) whose 2D heads say the object and
    the moving part are these blocks of the square input (``square_block``); no critic, no
    mask estimator."""
    from ca2t_core.model.predictor import Predictor

    class WithHeads(Predictor):
        def predict_points(self, *args):
            pp = super().predict_points(*args)
            pp.object_mask, pp.part_mask = square_block(object_block), square_block(part_block)
            return pp
    return WithHeads(checkpoint, critic=False, mask_estimator=False)


def tinted(shown: np.ndarray, photo: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels of ``shown`` that are ``photo``'s blended towards the moving part's
    tint (``photo_masks.draw_overlay``)."""
    from ca2t_core.formats.photo_masks import PART_TINT, TINT_ALPHA
    blend = np.round((1 - TINT_ALPHA) * photo.astype(float) + TINT_ALPHA * np.array(PART_TINT)).astype(np.uint8)
    return (shown == blend).all(2) & (shown != photo).any(2)


def mesh_object(bpy, mesh, name: str = "cabinet"):
    """A Blender mesh object from a ``ca2t_core`` Mesh (one material slot per material)."""
    me = bpy.data.meshes.new(name)
    me.from_pydata(mesh.vertices.tolist(), [], mesh.faces.tolist())
    for mat in mesh.materials:
        m = bpy.data.materials.new(mat.name)
        m.diffuse_color = (*mat.diffuse, 1.0)
        bsdf = m.node_tree.nodes.get("Principled BSDF") if m.node_tree else None
        if bsdf is not None:
            bsdf.inputs["Base Color"].default_value = (*mat.diffuse, 1.0)
        me.materials.append(m)
    me.polygons.foreach_set("material_index", mesh.material_ids.astype(np.int32))
    me.uv_layers.new(name="UVMap")
    me.update()
    obj = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def fresh_blender(checkpoint=None):
    """Empty factory scene with the source add-on enabled (``blender_addon``); ``checkpoint`` goes
    into its preferences. Returns the add-on preferences."""
    import addon_utils
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon_utils.enable("blender_addon", default_set=True, handle_error=None)
    prefs = bpy.context.preferences.addons["blender_addon"].preferences
    if checkpoint is not None:
        prefs.checkpoint = str(checkpoint)
    return prefs


# ---- reading a .glb without Blender (the exported file as another program sees it) ------------

_COMPONENTS = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}
_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def read_glb(path):
    """(json dict, accessor(i) -> ndarray) of a binary glTF file."""
    import json
    import struct
    data = Path(path).read_bytes()
    assert data[:4] == b"glTF", "not a binary glTF"
    n = struct.unpack("<I", data[12:16])[0]
    gltf = json.loads(data[20:20 + n])
    bin_start = 20 + n + 8
    blob = data[bin_start:]

    def accessor(i):
        acc = gltf["accessors"][i]
        view = gltf["bufferViews"][acc["bufferView"]]
        dtype = _COMPONENTS[acc["componentType"]]
        k = _SIZES[acc["type"]]
        off = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        stride = view.get("byteStride", 0)
        count = acc["count"]
        if stride and stride != k * np.dtype(dtype).itemsize:
            rows = [np.frombuffer(blob, dtype, k, off + r * stride) for r in range(count)]
            return np.array(rows)
        return np.frombuffer(blob, dtype, count * k, off).reshape(count, k) if k > 1 else \
            np.frombuffer(blob, dtype, count, off)

    return gltf, accessor


def trs_matrix(t=None, r=None, s=None) -> np.ndarray:
    """(4, 4) of a glTF node's translation, rotation (x, y, z, w quaternion), scale."""
    m = np.eye(4)
    if r is not None:
        x, y, z, w = r
        m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    if s is not None:
        m[:3, :3] = m[:3, :3] * np.asarray(s)
    if t is not None:
        m[:3, 3] = t
    return m


def glb_node_vertices_at_end(path, node_name: str) -> np.ndarray:
    """World-space vertices (Blender frame: +Z up) of the node named ``node_name`` at the last
    sample of the file's animation, composed down the node hierarchy."""
    gltf, accessor = read_glb(path)
    nodes = gltf["nodes"]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    anim = {}
    for a in gltf.get("animations", []):
        for ch in a["channels"]:
            sampler = a["samplers"][ch["sampler"]]
            anim[(ch["target"]["node"], ch["target"]["path"])] = accessor(sampler["output"])[-1]

    def local(i):
        n = nodes[i]
        if "matrix" in n:
            return np.array(n["matrix"]).reshape(4, 4).T
        return trs_matrix(anim.get((i, "translation"), n.get("translation")),
                          anim.get((i, "rotation"), n.get("rotation")),
                          anim.get((i, "scale"), n.get("scale")))

    idx = next(i for i, n in enumerate(nodes) if n.get("name") == node_name)
    m, i = local(idx), idx
    while i in parent:
        i = parent[i]
        m = local(i) @ m
    mesh = gltf["meshes"][nodes[idx]["mesh"]]
    pos = np.concatenate([accessor(p["attributes"]["POSITION"]) for p in mesh["primitives"]])
    world = pos.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    return np.stack([world[:, 0], -world[:, 2], world[:, 1]], axis=1)  # glTF +Y up -> Blender +Z up


def same_point_sets(a, b, atol: float) -> bool:
    """Every point of ``a`` has a point of ``b`` within ``atol`` and vice versa."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return bool(d.min(1).max() <= atol and d.min(0).max() <= atol)


def part_world_vertices(part, frame: int) -> np.ndarray:
    """(V, 3) world vertices of ``part`` at ``frame`` (the keys evaluated by Blender)."""
    import bpy
    bpy.context.scene.frame_set(int(frame))
    m = np.array(part.matrix_world)
    co = np.array([v.co for v in part.data.vertices], dtype=np.float64)
    return co @ m[:3, :3].T + m[:3, 3]


def validate_extension(zip_path) -> str:
    """Run Blender's own extension validator (``blender_ext.py validate``, shipped in the bpy
    module's ``bl_pkg``) on a built zip; raises AssertionError with its message when it rejects
    the zip. Returns its output."""
    import importlib.util
    import subprocess
    import sys
    spec = importlib.util.find_spec("bpy")
    assert spec is not None and spec.submodule_search_locations, "the bpy module is not installed"
    found = sorted(Path(next(iter(spec.submodule_search_locations))).glob(
        "*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    assert found, "blender_ext.py not found in the bpy module"
    proc = subprocess.run([sys.executable, str(found[-1]), "validate", str(zip_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"Blender's validator rejects {zip_path}:\n{proc.stdout}{proc.stderr}"
    return proc.stdout


# ---- an operator's interactive run without a window ------------------------------------------
# Background mode has no window: ``bpy.ops`` never calls ``invoke`` (``INVOKE_DEFAULT`` runs
# ``execute``) and an operator instance cannot be made from Python. The tests of interactive runs
# (Transfer, Add Joint, Install PyTorch) run the operator's own methods on a plain object with
# ``bpy.context`` plus these stand-ins, and deliver the timer ticks themselves.


class StandInWindowManager:
    """What ``invoke`` / ``modal`` ask of the window manager, recorded: timers, modal handlers,
    progress calls; no ``windows`` to redraw."""

    def __init__(self):
        self.timers, self.handlers, self.progress, self.windows = [], [], [], []

    def event_timer_add(self, step, window=None):
        assert window is not None
        self.timers.append(object())
        return self.timers[-1]

    def event_timer_remove(self, timer):
        self.timers.remove(timer)

    def modal_handler_add(self, operator):
        self.handlers.append(operator)
        return True

    def progress_begin(self, lo, hi):
        self.progress.append(("begin", lo, hi))

    def progress_update(self, value):
        self.progress.append(("update", value))

    def progress_end(self):
        self.progress.append(("end",))


class StandInWorkspace:
    """The workspace's status text, recorded."""

    def __init__(self):
        self.status = None

    def status_text_set(self, text):
        self.status = text


class UiContext:
    """``bpy.context`` as a UI run sees it: a ``window`` (None: no window, as in background
    mode), a stand-in window manager and workspace; everything else is ``bpy.context``'s."""

    def __init__(self, window="the window"):
        self.window = window
        self.window_manager = StandInWindowManager()
        self.workspace = StandInWorkspace()

    def __getattr__(self, name):
        import bpy
        return getattr(bpy.context, name)


def operator_as_object(cls, **attributes):
    """A plain object with the methods and class attributes of the operator class ``cls`` and of
    its bases from the add-on (not bpy's), ``attributes`` on top; its reports go to ``reports``."""
    package = cls.__module__.split(".")[0]
    ns = {}
    for klass in reversed(cls.__mro__):
        if klass.__module__.split(".")[0] == package:
            ns.update({k: v for k, v in vars(klass).items() if not k.startswith("__")})
    ns.update(attributes, report=lambda self, level, message: self.reports.append((level, message)))
    run = type(f"UiRun_{cls.__name__}", (), ns)()
    run.reports = []
    return run
