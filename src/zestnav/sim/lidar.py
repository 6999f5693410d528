"""Simulated VLP-16-like LiDAR and odometry with drift.

The LiDAR casts ``n_rings x points_per_ring`` rays (rings evenly spaced in elevation over
``[fov_lower_deg, fov_upper_deg]``, azimuths evenly spaced over 360°) from its pose against the
world's heightfield (:mod:`zestnav.sim.raycast`). Rings below the horizontal hit the ground
plane, so ground returns are included. A ray that hits nothing within ``max_range_m`` (or hits
closer than ``min_range_m``) returns no point; :meth:`Lidar.scan_full` also reports those rays.
Range noise is Gaussian along the ray.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.sim.config import LidarConfig, OdometryConfig, config_or_default
from zestnav.sim.raycast import cast_rays
from zestnav.sim.world import World, as_world
from zestnav.validation import as_pose2d, as_transform

__all__ = ["Lidar", "LidarScan", "lidar_directions", "Odometry", "pose_from_xyz_rpy", "planar_to_transform"]


def pose_from_xyz_rpy(xyz: ArrayLike, rpy: ArrayLike) -> NDArray[np.float64]:
    """4x4 pose from a translation and REP-103 roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(xyz, dtype=np.float64)
    return T


def planar_to_transform(state: ArrayLike) -> NDArray[np.float64]:
    """``T_map_base`` (4x4) of a planar pose ``(x, y, psi)`` on the ground plane (z = 0)."""
    s = as_pose2d(state, "state")
    return pose_from_xyz_rpy((s[0], s[1], 0.0), (0.0, 0.0, s[2]))


def lidar_directions(config: LidarConfig) -> NDArray[np.float64]:
    """Unit ray directions ``(n_rings * points_per_ring, 3)`` in the LiDAR frame, ring-major.

    Raises
    ------
    InputError
        If ``fov_lower_deg > fov_upper_deg``.
    """
    if config.fov_lower_deg > config.fov_upper_deg:
        raise InputError(
            f"lidar: fov_lower_deg ({config.fov_lower_deg}) must not exceed fov_upper_deg ({config.fov_upper_deg})"
        )
    if config.n_rings == 1:
        elev = np.array([0.5 * (config.fov_lower_deg + config.fov_upper_deg)])
    else:
        elev = np.linspace(config.fov_lower_deg, config.fov_upper_deg, config.n_rings)
    elev = np.deg2rad(elev)
    az = np.arange(config.points_per_ring) * (2 * np.pi / config.points_per_ring)
    E, A = np.meshgrid(elev, az, indexing="ij")
    d = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=-1)
    return d.reshape(-1, 3)


@dataclass(frozen=True)
class LidarScan:
    """All rays of one scan.

    Attributes
    ----------
    points_map : (N, 3) ndarray
        Returns of the valid rays (``valid``), map frame.
    ranges_m : (R,) ndarray
        Noisy range of every ray; ``inf`` where nothing was hit within range.
    valid : (R,) bool
        Rays that produced a point (hit, within ``[min_range_m, max_range_m]``).
    class_ids : (R,) int32
        Terrain class hit by each ray (0 = nothing).
    directions_map : (R, 3) ndarray
        Unit ray directions in the map frame.
    origin_map : (3,) ndarray
        Sensor origin in the map frame.
    """

    points_map: NDArray[np.float64]
    ranges_m: NDArray[np.float64]
    valid: NDArray[np.bool_]
    class_ids: NDArray[np.int32]
    directions_map: NDArray[np.float64]
    origin_map: NDArray[np.float64]


class Lidar:
    """VLP-16-like LiDAR.

    Parameters
    ----------
    config : LidarConfig, optional
        Ring pattern, ranges and noise (default ``LidarConfig()``).

    Raises
    ------
    InputError
        Not a ``LidarConfig``, ``fov_lower_deg > fov_upper_deg`` or ``min_range_m >= max_range_m``.
    """

    def __init__(self, config: LidarConfig | None = None) -> None:
        self.config = config_or_default(config, LidarConfig)
        if self.config.min_range_m >= self.config.max_range_m:
            raise InputError(f"lidar: min_range_m ({self.config.min_range_m}) must be below max_range_m "
                             f"({self.config.max_range_m}); no return could be kept")
        self.directions = lidar_directions(self.config)
        self.directions.setflags(write=False)

    @property
    def T_base_lidar(self) -> NDArray[np.float64]:
        """The configured mount pose (4x4) of the LiDAR in base_link."""
        return pose_from_xyz_rpy(self.config.mount_xyz_m, self.config.mount_rpy_rad)

    def scan_full(self, world: World, T_map_lidar: ArrayLike, rng: np.random.Generator | None = None) -> LidarScan:
        """Cast every ray; see :class:`LidarScan`.

        Parameters
        ----------
        world : World
        T_map_lidar : (4, 4) array_like
            LiDAR pose in the map frame.
        rng : numpy Generator, optional
            Source of the range noise; ``None`` gives noise-free ranges.

        Raises
        ------
        InputError
            Invalid transform, or ``world`` not a :class:`World`.
        """
        T = as_transform(T_map_lidar, "T_map_lidar")
        world = as_world(world)
        cfg = self.config
        d_map = np.ascontiguousarray(self.directions @ T[:3, :3].T)
        origin = np.ascontiguousarray(T[:3, 3])
        heights = np.ascontiguousarray(world.height_map, dtype=np.float64)
        t, iy, ix, _face = cast_rays(origin, d_map, heights, world.height_blocks, float(world.origin_xy[0]),
                                     float(world.origin_xy[1]), float(world.resolution_m), float(cfg.max_range_m))
        hit = np.isfinite(t)
        ranges = t.copy()
        if rng is not None and cfg.range_noise_std_m > 0:
            ranges[hit] += rng.normal(0.0, cfg.range_noise_std_m, size=int(hit.sum()))
        valid = hit & (ranges >= cfg.min_range_m) & (ranges <= cfg.max_range_m)
        cls = np.zeros(t.shape, dtype=np.int32)
        cls[hit] = world.class_map[iy[hit], ix[hit]]
        pts = origin[None, :] + d_map[valid] * ranges[valid, None]
        return LidarScan(points_map=pts, ranges_m=np.where(hit, ranges, np.inf), valid=valid,
                         class_ids=cls, directions_map=d_map, origin_map=origin)

    def scan(self, world: World, T_map_lidar: ArrayLike, rng: np.random.Generator | None = None) -> NDArray[np.float64]:
        """Points ``(N, 3)`` in the map frame of one scan (rays without a return give none).

        See :meth:`scan_full` for the parameters.
        """
        return self.scan_full(world, T_map_lidar, rng).points_map


class Odometry:
    """Wheel/visual odometry with optional drift, integrated from the true motion.

    Each :meth:`update` takes the new true pose, computes the true increment in the previous
    true pose's frame, corrupts it (translation error std ``translation_noise * |d|``; heading
    error std ``rotation_noise_rad_per_rad * |dpsi| + rotation_noise_rad_per_m * |d|``) and
    composes it onto the estimate, so the error grows like a random walk. With all noise set
    to 0 the estimate equals the true pose.

    Parameters
    ----------
    config : OdometryConfig, optional
    rng : numpy Generator, optional
        Noise source (required when any noise is non-zero; default ``default_rng(0)``).
    """

    def __init__(self, config: OdometryConfig | None = None, rng: np.random.Generator | None = None) -> None:
        self.config = config_or_default(config, OdometryConfig)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._true: NDArray[np.float64] | None = None
        self._est: NDArray[np.float64] | None = None

    def reset(self, state: ArrayLike) -> NDArray[np.float64]:
        """Start at the true pose ``state`` (the estimate equals it); returns the estimate."""
        s = as_pose2d(state, "state")
        self._true = s.copy()
        self._est = s.copy()
        return self._est.copy()

    @property
    def estimate(self) -> NDArray[np.float64]:
        """Current estimated pose ``(x, y, psi)``.

        Raises
        ------
        InputError
            Before :meth:`reset`.
        """
        if self._est is None:
            raise InputError("Odometry: call reset(state) first")
        return self._est.copy()

    def update(self, state: ArrayLike) -> NDArray[np.float64]:
        """Feed the new true pose; returns the new estimate ``(3,)``.

        Raises
        ------
        InputError
            Before :meth:`reset`, or an invalid pose.
        """
        s = as_pose2d(state, "state")
        if self._true is None or self._est is None:
            raise InputError("Odometry: call reset(state) first")
        p = self._true
        c, si = np.cos(p[2]), np.sin(p[2])
        dxw, dyw = s[0] - p[0], s[1] - p[1]
        dx = c * dxw + si * dyw
        dy = -si * dxw + c * dyw
        dpsi = float(np.arctan2(np.sin(s[2] - p[2]), np.cos(s[2] - p[2])))
        cfg = self.config
        dist = float(np.hypot(dx, dy))
        if cfg.translation_noise > 0 and dist > 0:
            dx += self.rng.normal(0.0, cfg.translation_noise * dist)
            dy += self.rng.normal(0.0, cfg.translation_noise * dist)
        rot_std = cfg.rotation_noise_rad_per_rad * abs(dpsi) + cfg.rotation_noise_rad_per_m * dist
        if rot_std > 0:
            dpsi += self.rng.normal(0.0, rot_std)
        e = self._est
        ce, se = np.cos(e[2]), np.sin(e[2])
        psi = e[2] + dpsi
        self._est = np.array([e[0] + ce * dx - se * dy, e[1] + se * dx + ce * dy,
                              float(np.arctan2(np.sin(psi), np.cos(psi)))])
        self._true = s.copy()
        return self._est.copy()
