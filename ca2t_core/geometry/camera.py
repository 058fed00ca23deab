"""The camera pose the pose branch predicts, and the matrices that go with it.

Conventions (``docs/conventions.md``, Camera pose): the camera sits at
``distance * (sin(az) cos(el), -cos(az) cos(el), sin(el))`` from the object centre (the origin of
the normalized frame), looks at the centre with world +Z as up, then rolls by the in-plane angle
about its optical axis. ``az = el = inplane = 0`` is Blender's Front view (camera on -Y looking
towards +Y). Angles are in degrees; ``fov`` is the *vertical* field of view (a Blender camera must
use ``sensor_fit = 'VERTICAL'`` for the same image).

Camera frame: Blender/OpenGL, the camera looks along its local -Z, local +X is right in the image
and local +Y is up.

In-plane sign: a positive ``inplane`` rotates the image content counter-clockwise by that angle
(the camera itself rolls clockwise as seen by someone looking through it). With ``inplane = 90``
a point that was right of the image centre appears above it.

Image coordinates of :meth:`CameraPose.project`: pixels, x right, y down, origin at the top-left
corner of the top-left pixel (so that pixel's centre is (0.5, 0.5)).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CameraPose", "UNIT_BOX_RADIUS", "fit_distance", "look_rotation", "project_points", "rotation_error_deg",
           "rotation_errors_deg", "sample_camera_pose"]

# Below this cos(elevation) the camera looks (almost) straight down or up, where azimuth and
# in-plane rotate about the same axis and cannot be told apart.
_POLE_COS = 1e-7


def look_rotation(azimuth, elevation, inplane) -> np.ndarray:
    """Camera-to-world rotations for angles in degrees; scalars give (3, 3), arrays (N,) give
    (N, 3, 3). Columns are the camera's +X (right), +Y (up) and +Z (backwards) in world axes."""
    az, el, ip = (np.radians(np.asarray(a, dtype=np.float64)) for a in (azimuth, elevation, inplane))
    az, el, ip = np.broadcast_arrays(az, el, ip)
    ca, sa, ce, se = np.cos(az), np.sin(az), np.cos(el), np.sin(el)
    zero = np.zeros_like(az)
    # z: from the centre towards the camera. x: the horizontal "right" (z x up, closed form, so it
    # stays defined at the poles). y = z x x.
    z = np.stack([sa * ce, -ca * ce, se], axis=-1)
    x = np.stack([ca, sa, zero], axis=-1)
    y = np.cross(z, x)
    # Content rotates counter-clockwise by +inplane  <=>  the camera rolls by -inplane about +Z.
    c, s = np.cos(ip)[..., None], np.sin(ip)[..., None]
    x_r = c * x - s * y
    y_r = s * x + c * y
    return np.stack([x_r, y_r, z], axis=-1)


@dataclass(frozen=True)
class CameraPose:
    """Azimuth, elevation, in-plane rotation and vertical field of view in degrees; ``distance``
    from the camera to the object centre in normalized units."""

    azimuth: float
    elevation: float
    inplane: float
    fov: float
    distance: float

    def __post_init__(self):
        for name in ("azimuth", "elevation", "inplane", "fov", "distance"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ValueError(f"camera {name} must be finite, got {v}")
            object.__setattr__(self, name, v)
        if not 0.0 < self.fov < 180.0:
            raise ValueError(f"camera fov must be in (0, 180) degrees, got {self.fov}")
        if self.distance <= 0.0:
            raise ValueError(f"camera distance must be positive, got {self.distance}")

    # ---- (de)serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {"azimuth": self.azimuth, "elevation": self.elevation, "inplane": self.inplane,
                "fov": self.fov, "distance": self.distance}

    @classmethod
    def from_dict(cls, d: dict) -> CameraPose:
        return cls(d["azimuth"], d["elevation"], d["inplane"], d["fov"], d["distance"])

    def angles(self) -> np.ndarray:
        """(3,) azimuth, elevation, in-plane in degrees."""
        return np.array([self.azimuth, self.elevation, self.inplane])

    # ---- extrinsics --------------------------------------------------------------------------
    def direction(self) -> np.ndarray:
        """(3,) unit vector from the object centre towards the camera."""
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        return np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])

    def location(self) -> np.ndarray:
        """(3,) camera position in the object frame, normalized units."""
        return self.distance * self.direction()

    def rotation(self) -> np.ndarray:
        """(3, 3) camera-to-world rotation (the pose the Pose Acc30 metric compares)."""
        return _cached_rotation(float(self.azimuth), float(self.elevation), float(self.inplane)).copy()

    def camera_to_world(self) -> np.ndarray:
        """(4, 4) camera-to-world transform (Blender's ``camera.matrix_world``)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation()
        m[:3, 3] = self.location()
        return m

    def view_matrix(self) -> np.ndarray:
        """(4, 4) world-to-camera transform, the inverse of :meth:`camera_to_world`."""
        r = self.rotation()
        m = np.eye(4)
        m[:3, :3] = r.T
        m[:3, 3] = -r.T @ self.location()
        return m

    @classmethod
    def from_camera_to_world(cls, matrix, fov: float) -> CameraPose:
        """The pose of a (4, 4) camera-to-world matrix that looks at the origin.

        The rotation's columns are normalized first (a Blender ``matrix_world`` may carry scale).
        Straight above or below the object (``|elevation|`` = 90) azimuth and in-plane rotate
        about the same axis; there in-plane is reported as 0 and the whole turn as azimuth.
        """
        m = np.asarray(matrix, dtype=np.float64)
        t = m[:3, 3]
        distance = float(np.linalg.norm(t))
        if distance <= 0.0:
            raise ValueError("the camera sits at the object centre; its pose is undefined")
        r = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0)
        d = t / distance
        elevation = math.degrees(math.asin(float(np.clip(d[2], -1.0, 1.0))))
        if math.hypot(d[0], d[1]) > _POLE_COS:
            azimuth = math.degrees(math.atan2(d[0], -d[1]))
            # Roll = angle of the actual camera +X against the un-rolled one, about the optical axis.
            base = look_rotation(azimuth, elevation, 0.0)
            x = base.T @ r[:, 0]
            inplane = -math.degrees(math.atan2(x[1], x[0]))
        else:
            # At the pole the un-rolled +X is (cos az, sin az, 0): all the turn goes to azimuth.
            azimuth = math.degrees(math.atan2(r[1, 0], r[0, 0]))
            inplane = 0.0
        return cls(azimuth, elevation, _wrap180(inplane), fov, distance)

    # ---- intrinsics --------------------------------------------------------------------------
    def focal_px(self, height: int) -> float:
        """Focal length in pixels for an image ``height`` pixels tall (vertical fov)."""
        return 0.5 * height / math.tan(math.radians(self.fov) / 2.0)

    def intrinsics(self, width: int, height: int) -> np.ndarray:
        """(3, 3) pinhole matrix K for pixel coordinates x right, y down (square pixels)."""
        f = self.focal_px(height)
        return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])

    def lens_mm(self, sensor_mm: float = 36.0) -> float:
        """Blender ``camera.data.lens`` giving this fov with ``sensor_fit = 'VERTICAL'`` and a
        sensor ``sensor_mm`` tall (``camera.data.sensor_height``)."""
        return 0.5 * sensor_mm / math.tan(math.radians(self.fov) / 2.0)

    def projection_matrix(self, aspect: float = 1.0, near: float = 0.01, far: float = 100.0) -> np.ndarray:
        """(4, 4) OpenGL perspective matrix: camera frame -> clip space, NDC in [-1, 1]^3.

        ``aspect`` = width / height; the fov is vertical.
        """
        f = 1.0 / math.tan(math.radians(self.fov) / 2.0)
        return np.array([
            [f / aspect, 0.0, 0.0, 0.0],
            [0.0, f, 0.0, 0.0],
            [0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)],
            [0.0, 0.0, -1.0, 0.0],
        ])

    def project(self, points, width: int, height: int):
        """Project (N, 3) object-frame points into a ``width`` x ``height`` image.

        Returns ``uv`` (N, 2) float64 pixel coordinates (x right, y down, origin at the top-left
        pixel corner) and ``depth`` (N,) float64, the distance along the viewing direction
        (positive in front of the camera; points with depth <= 0 get NaN uv).
        """
        uv, depth = project_points([self], np.asarray(points, dtype=np.float64).reshape(-1, 3), width, height)
        return uv[0], depth[0]


def project_points(poses, points, width: int, height: int):
    """:meth:`CameraPose.project` for a list of R ``poses`` at once: ``points`` (N, 3) seen by
    every pose, or (R, N, 3), one set per pose. Returns ``uv`` (R, N, 2) and ``depth`` (R, N),
    the very numbers a call per pose gives (render-and-compare draws hundreds of views a photo,
    and one call for many costs little more than one for one)."""
    p = np.asarray(points, dtype=np.float64)
    view = np.stack([pose.view_matrix() for pose in poses])
    turned = np.matmul(p, np.transpose(view[:, :3, :3], (0, 2, 1)))
    # The translation added per column: the same sums as adding the (3,) row, several times faster.
    x, y, z = (turned[..., k] + view[:, k, 3][:, None] for k in range(3))
    depth = -z
    f = np.array([pose.focal_px(height) for pose in poses])[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = width / 2.0 + f * x / depth
        w = height / 2.0 - f * y / depth
    uv = np.stack([u, w], axis=-1)
    behind = depth <= 0
    if behind.any():
        uv[behind] = np.nan
    return uv, depth


@functools.lru_cache(maxsize=4096)
def _cached_rotation(azimuth: float, elevation: float, inplane: float) -> np.ndarray:
    """:func:`look_rotation` of one camera, remembered: render-and-compare projects thousands of
    times at a few hundred cameras, and building the rotation cost more than the projection."""
    return look_rotation(azimuth, elevation, inplane)


def _wrap180(deg: float) -> float:
    """An angle in degrees wrapped to [-180, 180)."""
    return (float(deg) + 180.0) % 360.0 - 180.0


def rotation_error_deg(pose_a: CameraPose, pose_b: CameraPose) -> float:
    """Geodesic angle in degrees (0..180) between the camera rotations of two poses.

    Only the rotation counts (azimuth, elevation, in-plane); fov and distance do not. This is the
    error the Pose Acc30 metric thresholds.
    """
    return float(rotation_errors_deg(pose_a.angles()[None], pose_b.angles()[None])[0])


def rotation_errors_deg(angles_a, angles_b) -> np.ndarray:
    """Vectorised :func:`rotation_error_deg`: (N, 3) azimuth/elevation/in-plane in degrees each,
    returns (N,) float64 degrees."""
    a = np.asarray(angles_a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(angles_b, dtype=np.float64).reshape(-1, 3)
    ra = look_rotation(a[:, 0], a[:, 1], a[:, 2])
    rb = look_rotation(b[:, 0], b[:, 1], b[:, 2])
    rel = np.einsum("nji,njk->nik", ra, rb)  # Ra^T Rb
    cos = (np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0
    # |axis * sin| from the skew part; atan2 keeps small angles exact where arccos would not.
    sin = 0.5 * np.linalg.norm(np.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0],
                                         rel[:, 1, 0] - rel[:, 0, 1]], axis=1), axis=1)
    return np.degrees(np.arctan2(sin, cos))


# Bounding radius of the normalized rest state: the unit box [-0.5, 0.5]^3.
UNIT_BOX_RADIUS = math.sqrt(3.0) / 2.0


def fit_distance(points_or_radius, fov_deg: float, margin: float = 1.1, aspect: float = 1.0) -> float:
    """Camera distance that keeps a shape fully in frame from any direction.

    ``points_or_radius``: (N, 3) points in the normalized frame (e.g. the articulated state, which
    may leave the unit box) or a bounding radius around the origin. The bounding sphere of radius
    r fits a cone of half-angle a at distance ``r / sin(a)``; a is half the narrower of the
    vertical fov and the horizontal one (``aspect`` = width / height). ``margin`` > 1 leaves a
    border. Returns normalized units.
    """
    if np.ndim(points_or_radius) == 0:
        r = float(points_or_radius)
    else:
        p = np.asarray(points_or_radius, dtype=np.float64).reshape(-1, 3)
        if len(p) == 0:
            raise ValueError("fit_distance needs at least one point")
        r = float(np.linalg.norm(p, axis=1).max())
    if not r > 0:
        raise ValueError(f"bounding radius must be positive, got {r}")
    half_v = math.radians(fov_deg) / 2.0
    half_h = math.atan(math.tan(half_v) * aspect)
    return r / math.sin(min(half_v, half_h)) * margin


def sample_camera_pose(rng: np.random.Generator, config, distance=None) -> CameraPose:
    """A training pose: azimuth, elevation, in-plane and fov uniform in the ``config`` ranges.

    ``distance``: normalized units; None fits the unit box (:func:`fit_distance` of
    ``UNIT_BOX_RADIUS``) for the sampled fov; a callable ``distance(fov_deg) -> float`` lets the
    caller fit the actual (articulated) shape.
    """
    az = rng.uniform(*config.azimuth_range)
    el = rng.uniform(*config.elevation_range)
    ip = rng.uniform(*config.inplane_range)
    fov = rng.uniform(*config.fov_range)
    if distance is None:
        d = fit_distance(UNIT_BOX_RADIUS, fov)
    elif callable(distance):
        d = float(distance(fov))
    else:
        d = float(distance)
    return CameraPose(az, el, ip, fov, d)
