"""Camera renderer: RGB, depth and class-label images of a 2.5-D world by ray marching.

For every pixel the renderer takes the camera's unit ray in the optical frame
(``PinholeCamera.pixel_rays()``, so the renderer and the projection used by the mapping agree
exactly), rotates it into the map frame and casts it against the world's heightfield
(:func:`zestnav.sim.raycast.cast_ray`; ground plane z = 0, a column per cell up to its class's
height). A hit gives

- ``class_ids``: the class of the hit cell (0 = sky / nothing),
- ``depth``: the z coordinate of the hit point in the optical frame (``t * ray_z``, metres;
  ``inf`` where the ray hits nothing within ``max_range_m`` or leaves the world),
- ``rgb``: the class's base colour times ``1 + amplitude * noise`` where the noise is a
  deterministic two-octave value noise of the hit point's world position at the class's
  texture scale (top faces use (x, y), side faces (along-face, z)), Lambert shading of the face
  normal under a fixed sun plus ambient light, and a haze that grows with distance.

Sky pixels get a vertical gradient. Everything is deterministic: the same world and pose give
the same image, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.sim.config import SimCameraConfig, config_or_default
from zestnav.sim.raycast import cast_ray
from zestnav.sim.world import World, as_world
from zestnav.validation import as_transform

__all__ = ["CameraRenderer", "Frame", "camera_from_config", "T_base_optical_from_config"]

_SUN = np.array([0.45, 0.3, 0.84]) / np.linalg.norm([0.45, 0.3, 0.84])
_SKY_HORIZON = np.array([206.0, 221.0, 236.0])
_SKY_ZENITH = np.array([104.0, 150.0, 214.0])
_HAZE = np.array([188.0, 198.0, 210.0])


class _Camera(Protocol):
    width: int
    height: int

    def pixel_rays(self) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class Frame:
    """One rendered camera frame.

    Attributes
    ----------
    rgb : (H, W, 3) uint8
        Colour image.
    depth : (H, W) float32
        Depth along the optical axis, metres; ``inf`` for sky / no hit.
    class_ids : (H, W) int32
        Terrain class id per pixel; 0 = sky / nothing.
    """

    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]
    class_ids: NDArray[np.int32]


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _hash01(ix: int, iy: int, seed: int) -> float:
    h = (ix * 374761393 + iy * 668265263 + seed * 1442695041) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h = h ^ (h >> 16)
    return h / 4294967295.0


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _value_noise(u: float, v: float, seed: int) -> float:
    """Smooth value noise in [-1, 1] with unit lattice spacing."""
    fu = math.floor(u)
    fv = math.floor(v)
    iu = int(fu)
    iv = int(fv)
    a = u - fu
    b = v - fv
    a = a * a * (3.0 - 2.0 * a)
    b = b * b * (3.0 - 2.0 * b)
    n00 = _hash01(iu, iv, seed)
    n10 = _hash01(iu + 1, iv, seed)
    n01 = _hash01(iu, iv + 1, seed)
    n11 = _hash01(iu + 1, iv + 1, seed)
    n = (n00 * (1 - a) + n10 * a) * (1 - b) + (n01 * (1 - a) + n11 * a) * b
    return 2.0 * n - 1.0


@nb.njit(cache=True, nogil=True, error_model="numpy")
def texture_noise(u: float, v: float, scale: float, seed: int) -> float:
    """Two-octave value noise in about [-1, 1] at feature size ``scale`` (metres)."""
    s = 1.0 / scale
    return (0.65 * _value_noise(u * s, v * s, seed)
            + 0.35 * _value_noise(u * s * 2.7 + 17.3, v * s * 2.7 - 5.1, seed + 101))


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _render_kernel(rays: NDArray[np.float64], R: NDArray[np.float64], o: NDArray[np.float64],
                   heights: NDArray[np.float64], coarse: NDArray[np.float64], class_map: NDArray[np.int32],
                   x0: float, y0: float, res: float,
                   max_t: float, color_lut: NDArray[np.float64], amp_lut: NDArray[np.float64],
                   scale_lut: NDArray[np.float64], ambient: float, fog_m: float, sun: NDArray[np.float64],
                   sky_h: NDArray[np.float64], sky_z: NDArray[np.float64], haze: NDArray[np.float64],
                   rgb: NDArray[np.uint8], depth: NDArray[np.float32], cls: NDArray[np.int32]) -> None:
    H, W = rays.shape[0], rays.shape[1]
    hmax = heights.max()
    ox, oy, oz = o[0], o[1], o[2]
    for r in range(H):
        for c in range(W):
            rx, ry, rz = rays[r, c, 0], rays[r, c, 1], rays[r, c, 2]
            dx = R[0, 0] * rx + R[0, 1] * ry + R[0, 2] * rz
            dy = R[1, 0] * rx + R[1, 1] * ry + R[1, 2] * rz
            dz = R[2, 0] * rx + R[2, 1] * ry + R[2, 2] * rz
            t, iy, ix, face = cast_ray(ox, oy, oz, dx, dy, dz, heights, coarse, x0, y0, res, max_t, hmax)
            if face == 0:
                depth[r, c] = np.inf
                cls[r, c] = 0
                if dz >= 0.0:
                    e = math.sqrt(min(dz, 1.0))
                    for k in range(3):
                        rgb[r, c, k] = np.uint8(sky_h[k] * (1.0 - e) + sky_z[k] * e)
                else:
                    for k in range(3):
                        rgb[r, c, k] = np.uint8(haze[k])
                continue
            cid = class_map[iy, ix]
            cls[r, c] = cid
            depth[r, c] = np.float32(t * rz)
            px = ox + dx * t
            py = oy + dy * t
            pz = oz + dz * t
            if face == 1:
                nx, ny, nz = 0.0, 0.0, 1.0
                u, v = px, py
            elif face == 2:
                nx, ny, nz = (-1.0 if dx > 0 else 1.0), 0.0, 0.0
                u, v = py, pz
            else:
                nx, ny, nz = 0.0, (-1.0 if dy > 0 else 1.0), 0.0
                u, v = px, pz
            lam = nx * sun[0] + ny * sun[1] + nz * sun[2]
            if lam < 0.0:
                lam = 0.0
            shade = ambient + (1.0 - ambient) * lam
            amp = amp_lut[cid]
            sc = scale_lut[cid]
            n = texture_noise(u, v, sc, cid * 7919 + face)
            nch = texture_noise(u + 3.7, v - 1.3, sc * 1.7, cid * 104729 + 13)
            fog = 1.0 - math.exp(-t / fog_m)
            for k in range(3):
                val = color_lut[cid, k] * (1.0 + amp * n + 0.25 * amp * nch * (k - 1)) * shade
                val = val * (1.0 - fog) + haze[k] * fog
                if val < 0.0:
                    val = 0.0
                elif val > 255.0:
                    val = 255.0
                rgb[r, c, k] = np.uint8(val + 0.5 if val < 254.5 else 255.0)


class CameraRenderer:
    """Renders :class:`Frame` s of a :class:`World` through a pinhole camera.

    Parameters
    ----------
    camera : PinholeCamera
        ``zestnav.perception.camera.PinholeCamera`` (anything with ``width``, ``height`` and
        ``pixel_rays() -> (H, W, 3)`` unit rays in the optical frame).
    config : SimCameraConfig, optional
        ``max_range_m``, ``fog_distance_m`` and ``ambient`` (default ``SimCameraConfig()``).

    Raises
    ------
    InputError
        If ``camera.pixel_rays()`` does not return finite ``(height, width, 3)`` rays.
    """

    def __init__(self, camera: _Camera, config: SimCameraConfig | None = None) -> None:
        self.camera = camera
        self.config = config_or_default(config, SimCameraConfig)
        rays = np.asarray(camera.pixel_rays(), dtype=np.float64)
        if rays.shape != (int(camera.height), int(camera.width), 3) or not np.isfinite(rays).all():
            raise InputError(
                f"camera: pixel_rays() must return finite ({camera.height}, {camera.width}, 3) rays, got {rays.shape}"
            )
        self._rays = np.ascontiguousarray(rays)
        self._rays.setflags(write=False)

    def render(self, world: World, T_map_optical: ArrayLike) -> Frame:
        """Render the world seen from the optical frame pose ``T_map_optical``.

        Parameters
        ----------
        world : World
        T_map_optical : (4, 4) array_like
            Pose of the camera's optical frame (z forward, x right, y down) in the map frame.

        Returns
        -------
        Frame
            ``rgb (H, W, 3) uint8``, ``depth (H, W) float32`` (inf = sky), ``class_ids (H, W) int32``.

        Raises
        ------
        InputError
            Invalid transform, or ``world`` not a :class:`World`.
        """
        T = as_transform(T_map_optical, "T_map_optical")
        world = as_world(world)
        h, w = self._rays.shape[:2]
        rgb = np.empty((h, w, 3), np.uint8)
        depth = np.empty((h, w), np.float32)
        cls = np.empty((h, w), np.int32)
        terr = world.terrains
        cfg = self.config
        _render_kernel(
            self._rays, np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]),
            np.ascontiguousarray(world.height_map, dtype=np.float64), world.height_blocks,
            np.ascontiguousarray(world.class_map),
            float(world.origin_xy[0]), float(world.origin_xy[1]), float(world.resolution_m), float(cfg.max_range_m),
            np.ascontiguousarray(terr.lut("color"), dtype=np.float64), np.ascontiguousarray(terr.lut("tex_amp")),
            np.ascontiguousarray(terr.lut("tex_scale")), float(cfg.ambient), float(cfg.fog_distance_m),
            _SUN, _SKY_HORIZON, _SKY_ZENITH, _HAZE, rgb, depth, cls,
        )
        return Frame(rgb=rgb, depth=depth, class_ids=cls)


def camera_from_config(config: SimCameraConfig | None = None) -> Any:
    """The ``PinholeCamera`` of a :class:`SimCameraConfig` (resolution and horizontal FOV)."""
    from zestnav.perception.camera import PinholeCamera

    cfg = config if config is not None else SimCameraConfig()
    return PinholeCamera.from_fov(cfg.width_px, cfg.height_px, math.radians(cfg.hfov_deg))


def T_base_optical_from_config(config: SimCameraConfig | None = None) -> NDArray[np.float64]:
    """``T_base_optical`` (4x4): the mount pose of the camera link composed with the fixed
    camera-link → optical rotation of ``zestnav.perception.camera``."""
    from zestnav.perception.camera import optical_from_camera_link
    from zestnav.sim.lidar import pose_from_xyz_rpy

    cfg = config if config is not None else SimCameraConfig()
    return pose_from_xyz_rpy(cfg.mount_xyz_m, cfg.mount_rpy_rad) @ np.asarray(optical_from_camera_link())
