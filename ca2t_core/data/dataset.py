"""Reads a rendered dataset (``ca2t render``) for training and evaluation.

Layout (``docs/ARCHITECTURE.md``, Rendered dataset): ``DIR/samples/<id>.png`` + ``<id>.json``,
``DIR/objects/<object>/points.npz``, ``DIR/splits.json``.

Training must not wait on PNG decoding, so every image is decoded and resized once into a uint8
cache ``DIR/cache/images_<res>.npy`` (N, res, res, 3) over all samples in sorted id order, with
``images_<res>.ids.json`` listing those ids; a changed sample list rebuilds it. The cache is
memory-mapped; object point clouds are held in memory.

This module imports numpy and PIL only (no torch), so the evaluation and baselines can use it too.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.image_io import load_image
from ..geometry.motion import MOTION_TYPES, MotionParams
from ..geometry.pose_bins import encode_poses

__all__ = ["ImageCache", "MaskCache", "ObjectPoints", "RenderedDataset", "SPLITS", "ViewGroups",
           "camera_matrix_np", "choose", "collate_groups", "label_mask_path", "list_sample_ids",
           "load_split", "motion_type_index", "present_samples", "read_label_mask",
           "split_samples", "training_camera"]

SPLITS = ("i_split", "o_split")


@dataclass
class ObjectPoints:
    """The rest-state point data of one object, normalized frame (``points.npz``)."""

    name: str
    shape_points: np.ndarray   # (S, 3) float32
    shape_labels: np.ndarray   # (S,) int64 link index
    seg_points: np.ndarray     # (G, 3) float32
    seg_labels: np.ndarray     # (G,) int64 link index
    part_points: np.ndarray    # (L, K, 3) float32, K points per link
    link_names: list           # (L,) str
    link_parents: np.ndarray   # (L,) int64, -1 for the root
    link_areas: np.ndarray     # (L,) float64, normalized units^2
    normalization: np.ndarray  # (4,) center xyz, scale

    @classmethod
    def load(cls, path) -> ObjectPoints:
        path = Path(path)
        import zipfile
        if not path.is_file():
            raise InputError(f"{path} is missing; re-render the dataset with `ca2t render`")
        try:
            with np.load(path, allow_pickle=False) as z:
                d = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
            why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise InputError(f"{path}: cannot read the object's points ({why[:120]}); re-render the "
                             "dataset with `ca2t render`") from None
        missing = {"shape_points", "shape_labels", "seg_points", "seg_labels", "part_points",
                   "link_names"} - set(d)
        if missing:
            raise InputError(f"{path}: missing arrays {sorted(missing)}; re-render the dataset")
        _check_points(path, d)
        n_links = len(d["link_names"])
        return cls(
            name=path.parent.name,
            shape_points=d["shape_points"].astype(np.float32),
            shape_labels=d["shape_labels"].astype(np.int64),
            seg_points=d["seg_points"].astype(np.float32),
            seg_labels=d["seg_labels"].astype(np.int64),
            part_points=d["part_points"].astype(np.float32),
            link_names=[str(n) for n in d["link_names"]],
            link_parents=d.get("link_parents", np.full(n_links, -1)).astype(np.int64),
            link_areas=d.get("link_areas", np.ones(n_links)).astype(np.float64),
            normalization=d.get("normalization", np.array([0.0, 0.0, 0.0, 1.0])).astype(np.float64),
        )

    def area_shares(self) -> np.ndarray:
        """(L,) each link's share of the object's surface area."""
        a = np.maximum(self.link_areas, 0.0)
        return a / max(a.sum(), 1e-12)


def _check_points(path, d: dict) -> None:
    """Refuse a ``points.npz`` whose arrays have the wrong shapes, NaNs or labels of no link."""
    n_links = len(d["link_names"])
    for key in ("shape_points", "seg_points"):
        a = d[key]
        if a.ndim != 2 or a.shape[1] != 3 or not len(a) or not np.issubdtype(a.dtype, np.number) \
                or not np.isfinite(a).all():
            raise InputError(f"{path}: {key} must be (N, 3) finite numbers, not {a.shape} {a.dtype}; "
                             "re-render the dataset")
    p = d["part_points"]
    if p.ndim != 3 or p.shape[0] != n_links or p.shape[2] != 3 or not np.issubdtype(p.dtype, np.number) \
            or not np.isfinite(p).all():
        raise InputError(f"{path}: part_points must be ({n_links}, K, 3) finite numbers, not {p.shape}; "
                         "re-render the dataset")
    for key, points in (("shape_labels", "shape_points"), ("seg_labels", "seg_points")):
        a = d[key]
        if a.shape != (len(d[points]),) or not np.issubdtype(a.dtype, np.integer) \
                or (len(a) and (a.min() < 0 or a.max() >= n_links)):
            raise InputError(f"{path}: {key} must give one link index (0..{n_links - 1}) per point; "
                             "re-render the dataset")


SAMPLE_KEYS = ("object", "link", "pose", "motion")
POSE_KEYS = ("azimuth", "elevation", "inplane", "fov", "distance")


def read_sample_json(path) -> dict:
    """The ground truth of one sample (``samples/<id>.json``), checked: the keys ``train`` and
    ``evaluate`` read (``object``, ``link``, ``pose`` with its angles, fov and distance, a valid
    ``motion``) are there; an ``InputError`` naming the file and what is wrong otherwise."""
    path = Path(path)
    try:
        m = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the sample ({exc}); render it again with `ca2t render`") from None
    try:
        if not isinstance(m, dict):
            raise ValueError("not a JSON object")
        missing = [k for k in SAMPLE_KEYS if k not in m]
        if missing:
            raise ValueError(f"no {', '.join(repr(k) for k in missing)}")
        if not isinstance(m["object"], str) or "/" in m["object"] or m["object"] in ("", ".", ".."):
            raise ValueError(f"'object' {m['object']!r} is not an object folder name")
        pose = m["pose"]
        if not isinstance(pose, dict) or not all(isinstance(pose.get(k), (int, float)) and
                                                 np.isfinite(pose[k]) for k in POSE_KEYS):
            raise ValueError(f"'pose' needs finite numbers {', '.join(POSE_KEYS)}")
        with np.errstate(all="ignore"):
            motion = MotionParams.from_dict(m["motion"])
        if not (np.isfinite(motion.axis).all() and np.isfinite(motion.origin).all()
                and np.isfinite(motion.magnitude)):
            raise ValueError("'motion' needs a finite axis, origin and magnitude")
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise InputError(f"{path}: not a sample of `ca2t render` ({exc}); render it again with "
                         "`ca2t render` or remove it") from None
    return m


def list_sample_ids(root) -> list:
    """Sorted ids of every complete sample (PNG and JSON both present) in ``root/samples``."""
    samples = Path(root) / "samples"
    if not samples.is_dir():
        raise InputError(f"{root}: no samples/ folder; point --data at a folder written by `ca2t render`")
    pngs = {p.stem for p in samples.glob("*.png")}
    return sorted(p.stem for p in samples.glob("*.json") if p.stem in pngs)


def load_split(root, split: str, part: str) -> list:
    """Sample ids of ``split`` ('o_split', 'i_split' or 'all') and ``part`` ('train', 'val'),
    those present on disk (see :func:`split_samples` for the ones missing)."""
    return split_samples(root, split, part)[0]


def present_samples(root, split: str, part: str, command: str) -> tuple:
    """``(ids, missing)`` of :func:`split_samples` for a command that works on what is there:
    the ids ``splits.json`` lists without a PNG and JSON in ``samples/`` are named in one
    warning line on stderr (prefixed with ``command``), and none present is an error."""
    import sys
    ids, missing = split_samples(root, split, part)
    if missing:
        listed = len(ids) + len(missing)
        first = ", ".join(missing[:5]) + (", ..." if len(missing) > 5 else "")
        where = f"{Path(root) / 'samples'} (no PNG or no JSON): {first}"
        if not ids:
            raise InputError(f"none of the {listed} {split} {part} samples listed in splits.json is in "
                             f"{where}; render the dataset again with `ca2t render` (it renders what "
                             "is missing) or pick another --split")
        print(f"{command}: warning: {len(missing)} of the {listed} {split} {part} samples listed in "
              f"splits.json are missing from {where}; using the {len(ids)} present", file=sys.stderr)
    return ids, missing


def split_samples(root, split: str, part: str) -> tuple:
    """``(present, missing)``: the ids ``splits.json`` lists for ``split`` / ``part`` whose PNG and
    JSON are both in ``root/samples``, and those it lists without them (in its order). ``all``
    is every complete sample, none missing."""
    if split == "all":
        return list_sample_ids(root), []
    if split not in SPLITS:
        raise InputError(f"unknown split {split!r}; use one of {', '.join(SPLITS)} or all")
    path = Path(root) / "splits.json"
    if not path.is_file():
        raise InputError(f"{path} is missing; render the dataset with `ca2t render` (it writes the splits)")
    try:
        splits = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the splits ({exc}); rewrite them with "
                         "`ca2t render ... --splits-only`") from None
    if not isinstance(splits, dict) or not isinstance(splits.get(split), dict) \
            or not isinstance(splits[split].get(part), list) \
            or not all(isinstance(i, str) for i in splits[split][part]):
        raise InputError(f"{path}: no {split}/{part} list of sample ids; rewrite the splits with "
                         "`ca2t render ... --splits-only`")
    present = set(list_sample_ids(root))
    listed = splits[split][part]
    return [i for i in listed if i in present], [i for i in listed if i not in present]


def motion_type_index(name: str) -> int:
    """0 revolute, 1 prismatic (the type head's classes)."""
    return MOTION_TYPES.index(name)


class _SampleCache:
    """One array row per sample of a dataset, in sorted id order, memory-mapped from
    ``DIR/cache/<kind>_<res>.npy`` with ``<kind>_<res>.ids.json`` listing the ids; a changed
    sample list rebuilds it (atomically: tmp files + rename). Subclasses fill :meth:`build`."""

    kind = ""

    def __init__(self, root, resolution: int, cache_dir=None, progress: bool = True):
        self.root = Path(root)
        self.resolution = int(resolution)
        self.dir = Path(cache_dir) if cache_dir else self.root / "cache"
        self.ids = list_sample_ids(root)
        self.row = {sid: i for i, sid in enumerate(self.ids)}
        self.path = self.dir / f"{self.kind}_{self.resolution}.npy"
        self.ids_path = self.dir / f"{self.kind}_{self.resolution}.ids.json"
        if not self._valid():
            self.dir.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_name(self.path.name + f".tmp{os.getpid()}.npy")
            self.build(tmp, progress)
            os.replace(tmp, self.path)
            tmp_ids = self.ids_path.with_name(self.ids_path.name + f".tmp{os.getpid()}")
            tmp_ids.write_text(json.dumps(self.ids))
            os.replace(tmp_ids, self.ids_path)
        self.array = np.load(self.path, mmap_mode="r")

    def _valid(self) -> bool:
        if not (self.path.is_file() and self.ids_path.is_file()):
            return False
        try:
            return json.loads(self.ids_path.read_text()) == self.ids
        except ValueError:
            return False

    def build(self, tmp: Path, progress: bool = True) -> None:
        raise NotImplementedError

    def __getitem__(self, sid: str) -> np.ndarray:
        return self.array[self.row[sid]]


class ImageCache(_SampleCache):
    """uint8 (N, res, res, 3) images of every sample of a dataset, memory-mapped."""

    kind = "images"

    def build(self, tmp: Path, progress: bool = True) -> None:
        """Decode and resize every sample image into ``tmp``."""
        from tqdm import tqdm
        out = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8,
                                        shape=(len(self.ids), self.resolution, self.resolution, 3))
        for i, sid in enumerate(tqdm(self.ids, desc=f"image cache {self.resolution}px",
                                     disable=not progress, unit="img")):
            out[i] = load_image(self.root / "samples" / f"{sid}.png", self.resolution)
        out.flush()
        del out


class MaskCache(_SampleCache):
    """uint8 (N, res, res) label masks (0 background, 1 static, 2 moving; 255 = no mask file)
    of every sample, nearest-neighbour resized from ``samples/<id>_mask.png``, memory-mapped
    (``DIR/cache/masks_<res>.npy``, rebuilt when the sample list changes)."""

    kind = "masks"

    def build(self, tmp: Path, progress: bool = True) -> None:
        from tqdm import tqdm
        r = self.resolution
        out = np.full((len(self.ids), r, r), 255, np.uint8)
        for i, sid in enumerate(tqdm(self.ids, desc=f"mask cache {r}px", disable=not progress, unit="img")):
            labels = read_label_mask(self.root, sid, r)
            if labels is not None:
                out[i] = labels
        np.save(tmp, out)


def label_mask_path(root, sid: str) -> Path:
    """``samples/<id>_mask.png`` of a rendered dataset."""
    return Path(root) / "samples" / f"{sid}_mask.png"


def read_label_mask(root, sid: str, resolution: int | None = None):
    """uint8 (H, W) label mask of a sample (0 background, 1 static, 2 moving), nearest-neighbour
    resized to ``resolution`` when given; None when the sample has no mask file."""
    path = label_mask_path(root, sid)
    if not path.is_file():
        return None
    from PIL import Image
    with Image.open(path) as im:
        im = im.convert("L")
        if resolution:
            im = im.resize((int(resolution), int(resolution)), Image.NEAREST)
        return np.asarray(im)


def training_camera(rng: np.random.Generator, pose: dict, radius: float, config) -> np.ndarray:
    """(3, 4) float32 camera (``network.camera_matrices``) of a training sample's pixel-aligned
    features: the true pose with Gaussian angle noise (``camera_noise_deg``; half in-plane) and,
    for ``camera_guess_share`` of the draws, the inference camera's fov and framing distance
    around the rest state's ``radius``, else the true fov and distance."""
    import math
    s = float(config.camera_noise_deg)
    angles = np.array([pose["azimuth"], pose["elevation"], pose["inplane"]]) + rng.normal(0, 1, 3) * [s, s, s / 2]
    if rng.random() < float(config.camera_guess_share):
        fov = float(np.mean(config.fov_range))
        distance = radius / math.sin(math.radians(fov) / 2.0) * 1.12
    else:
        fov, distance = float(pose["fov"]), float(pose["distance"])
    return camera_matrix_np(angles, fov, distance)


def camera_matrix_np(angles, fov: float, distance: float) -> np.ndarray:
    """numpy twin of ``network.camera_matrices`` for one camera: (3, 4) float32."""
    from ..geometry.camera import look_rotation
    r = look_rotation(*angles)
    loc = distance * r[:, 2]
    view = np.concatenate([r.T, (-r.T @ loc)[:, None]], 1)
    f = 1.0 / np.tan(np.radians(fov) / 2.0)
    return (view * np.array([f, -f, -1.0])[:, None]).astype(np.float32)


class RenderedDataset:
    """The samples ``ids`` of a rendered dataset: per-sample targets as arrays, object points in
    memory, images through :class:`ImageCache`.

    Arrays (N = len(ids)): ``angles`` (N, 3) degrees az/el/in-plane, ``pose_bins`` (N, 3) int64,
    ``pose_offsets`` (N, 3) in bin widths, ``motion_type`` (N,) int64, ``axis`` (N, 3) unit,
    ``origin`` (N, 3), ``magnitude`` (N,) (canonical sign: >= 0; radians or normalized units),
    ``object_index`` (N,) into ``object_names``.
    """

    def __init__(self, root, config, ids=None, cache_dir=None, progress: bool = True,
                 images: bool = True):
        self.root = Path(root)
        self.config = config
        self.ids = list(list_sample_ids(root) if ids is None else ids)
        if not self.ids:
            raise InputError(f"{root}: no samples to read (empty split?)")
        self.meta = []
        for sid in self.ids:
            self.meta.append(read_sample_json(self.root / "samples" / f"{sid}.json"))
        self.object_names = sorted({m["object"] for m in self.meta})
        obj_row = {n: i for i, n in enumerate(self.object_names)}
        self.objects = [ObjectPoints.load(self.root / "objects" / n / "points.npz")
                        for n in self.object_names]
        self.object_index = np.array([obj_row[m["object"]] for m in self.meta], dtype=np.int64)

        self.angles = np.array([[m["pose"]["azimuth"], m["pose"]["elevation"], m["pose"]["inplane"]]
                                for m in self.meta], dtype=np.float64)
        self.pose_bins, self.pose_offsets = encode_poses(*self.angles.T, config)
        motions = [MotionParams.from_dict(m["motion"]).canonical() for m in self.meta]
        self.motion_type = np.array([motion_type_index(m.type) for m in motions], dtype=np.int64)
        self.axis = np.array([m.axis for m in motions], dtype=np.float64)
        self.origin = np.array([m.origin for m in motions], dtype=np.float64)
        self.magnitude = np.array([m.magnitude for m in motions], dtype=np.float64)
        self.magnitude_target = self.magnitude_scaled()
        # Per sample, (L,) bool: which links of its object move (the segmentation target).
        self.moving_links = []
        for m, oi in zip(self.meta, self.object_index, strict=True):
            names = self.objects[oi].link_names
            moving = set(m.get("moving_links") or [m["link"]])
            self.moving_links.append(np.array([n in moving for n in names], dtype=bool))
        self.cache = ImageCache(root, config.resolution, cache_dir, progress) if images else None
        self.mask_cache = None
        if images and float(getattr(config, "lambda_mask", 0.0)) > 0:
            self.mask_cache = MaskCache(root, config.mask_resolution, cache_dir, progress)
        self.radius = np.array([float(np.linalg.norm(o.shape_points, axis=1).max()) for o in self.objects])

    def __len__(self) -> int:
        return len(self.ids)

    def image(self, i: int) -> np.ndarray:
        """(res, res, 3) uint8."""
        return np.asarray(self.cache[self.ids[i]])

    def mask(self, i: int) -> np.ndarray:
        """(r, r) uint8 labels (0 / 1 / 2, 255 unknown), r = ``config.mask_resolution``."""
        if self.mask_cache is None:
            r = int(self.config.mask_resolution)
            return np.full((r, r), 255, np.uint8)
        return np.asarray(self.mask_cache[self.ids[i]])

    def camera(self, i: int, rng: np.random.Generator) -> np.ndarray:
        """(3, 4) float32 training camera of sample ``i`` (:func:`training_camera`)."""
        return training_camera(rng, self.meta[i]["pose"], self.radius[self.object_index[i]], self.config)

    def magnitude_scaled(self) -> np.ndarray:
        """(N,) the magnitude head's target: magnitude times the per-type scale of the config."""
        scale = np.where(self.motion_type == 0, self.config.revolute_magnitude_scale,
                         self.config.prismatic_magnitude_scale)
        return self.magnitude * scale

    def seg_target(self, i: int, labels: np.ndarray) -> np.ndarray:
        """(M,) int64 1 where a point of link ``labels`` (M,) moves in sample ``i``."""
        return self.moving_links[i][labels].astype(np.int64)

    def samples_of_object(self) -> list:
        """Per object row, the (k,) int64 sample indices showing it."""
        order = np.argsort(self.object_index, kind="stable")
        bounds = np.searchsorted(self.object_index[order], np.arange(len(self.objects) + 1))
        return [order[bounds[j]:bounds[j + 1]] for j in range(len(self.objects))]


def choose(rng: np.random.Generator, n_available: int, n: int) -> np.ndarray:
    """(n,) indices into n_available: without replacement when possible."""
    return rng.choice(n_available, size=n, replace=n > n_available)


class ViewGroups:
    """Training items: groups of up to ``config.views_per_object`` views of one object, so a batch
    encodes each object's shape cloud once. Regrouped per epoch (``set_epoch``); every random
    draw derives from ``(seed, epoch, item)``, so an epoch reads the same however it is split
    across processes or resumed."""

    def __init__(self, data: RenderedDataset, seed: int = 0, train: bool = True):
        self.data = data
        self.seed = int(seed)
        self.train = train
        self.set_epoch(0)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)
        k = max(1, int(self.data.config.views_per_object))
        rng = np.random.default_rng([self.seed, self.epoch, 7])
        groups = []
        for idx in self.data.samples_of_object():
            idx = rng.permutation(idx) if self.train else idx
            groups += [idx[s:s + k] for s in range(0, len(idx), k)]
        self.groups = groups

    def __len__(self) -> int:
        return len(self.groups)

    def __getitem__(self, g: int) -> dict:
        cfg, data = self.data.config, self.data
        idx = self.groups[g]
        rng = np.random.default_rng([self.seed, self.epoch, int(g), 11])
        obj = data.objects[data.object_index[idx[0]]]
        sp = choose(rng, len(obj.shape_points), cfg.shape_points)
        q = np.stack([choose(rng, len(obj.seg_points), cfg.seg_points) for _ in idx])
        labels = obj.seg_labels[q]
        return {
            "images": np.stack([data.image(i) for i in idx]),                 # (k, R, R, 3) uint8
            "shape_points": obj.shape_points[sp],                              # (S, 3)
            "shape_labels": obj.shape_labels[sp],                              # (S,)
            "query_points": obj.seg_points[q],                                 # (k, M, 3)
            "query_labels": labels,                                            # (k, M)
            "seg": np.stack([data.seg_target(i, label) for i, label in zip(idx, labels, strict=True)]),
            "pose_bins": data.pose_bins[idx],
            "pose_offsets": data.pose_offsets[idx].astype(np.float32),
            "angles": data.angles[idx],
            "motion_type": data.motion_type[idx],
            "axis": data.axis[idx].astype(np.float32),
            "origin": data.origin[idx].astype(np.float32),
            "magnitude": data.magnitude_target[idx].astype(np.float32),
            "index": np.asarray(idx, dtype=np.int64),
            "cameras": np.stack([data.camera(i, rng) for i in idx]),                 # (k, 3, 4)
            "masks": np.stack([data.mask(i) for i in idx]),                          # (k, r, r)
        }


def collate_groups(items: list) -> dict:
    """Concatenate view groups: per-view arrays along the batch, one shape cloud per group;
    ``image_object`` (B,) maps each view to its group's row of ``shape_points``."""
    out = {}
    per_view = [k for k in items[0] if k not in ("shape_points", "shape_labels")]
    for k in per_view:
        out[k] = np.concatenate([it[k] for it in items])
    out["shape_points"] = np.stack([it["shape_points"] for it in items])
    out["shape_labels"] = np.stack([it["shape_labels"] for it in items])
    out["image_object"] = np.concatenate([np.full(len(it["index"]), j, dtype=np.int64)
                                          for j, it in enumerate(items)])
    return out
