"""The map demo of ``zest demo --kind map``: a voxel map from a synthetic labelled scene.

The scene (all analytic, no simulator): a ground plane with rectangular patches of different
traversability (pavement, grass, gravel, mud, water), a wall, a box and a table whose top is
an overhang the robot passes under. A VLP-16-like LiDAR (16 rings over ±15°, 0.5 m above
ground) scans it from a few poses along a path; a forward depth camera (90°, ±45° around the
heading, up to 8 m) labels the points it sees with the true traversability plus noise, as a
multimodal LLM would. The points, their values and the sensor origins go into a
:class:`~zestnav.mapping.VoxelMap`, which is pillar-compressed into a grid; the demo prints a
summary and writes ``map_layers.png`` and ``voxel_map.npz``.

The scene-building code lives here, in the CLI, on purpose: it is demo material, not part of
the library. The map benchmark (``benchmarks/bench_map.py``) reuses :func:`make_scene` and
:func:`lidar_scan`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from zestnav.mapping import GridMap, VoxelMap
from zestnav.mapping.config import MapConfig
from zestnav.risk.config import RiskConfig
from zestnav.robot import RobotConfig

__all__ = ["Patch", "Solid", "Scene", "make_scene", "vlp16_directions", "lidar_scan", "camera_values",
           "depth_camera_directions", "run_map_demo"]


@dataclass(frozen=True)
class Patch:
    """A rectangle of the ground plane with one traversability."""

    name: str
    xmin: float
    xmax: float
    ymin: float
    ymax: float
    value: float


@dataclass(frozen=True)
class Solid:
    """An axis-aligned box; ``value`` is what a labeller would say about its surface."""

    name: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    value: float


@dataclass(frozen=True)
class Scene:
    """Ground plane at ``z = 0`` over ``extent`` with patches, plus solid boxes."""

    extent: tuple[float, float, float, float]
    ground_value: float
    patches: tuple[Patch, ...] = field(default_factory=tuple)
    solids: tuple[Solid, ...] = field(default_factory=tuple)

    def ground_truth(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """True traversability of the ground at ``(N, 2)`` positions (last patch wins)."""
        v = np.full(xy.shape[0], self.ground_value)
        for p in self.patches:
            inside = (xy[:, 0] >= p.xmin) & (xy[:, 0] < p.xmax) & (xy[:, 1] >= p.ymin) & (xy[:, 1] < p.ymax)
            v[inside] = p.value
        return v


def make_scene(size_m: float = 24.0) -> Scene:
    """The demo scene: ``size_m`` square, centred at the origin."""
    h = size_m / 2.0
    patches = (
        Patch("pavement", -h, h, -1.0, 1.0, 0.95),
        Patch("grass", -6.0, -1.0, 1.0, 6.0, 0.7),
        Patch("gravel", 1.0, 6.0, 1.0, 5.0, 0.55),
        Patch("mud", -3.0, 2.0, -6.0, -2.5, 0.15),
        Patch("water", 4.0, 8.0, -6.0, -3.0, 0.0),
    )
    solids = (
        Solid("wall", (8.0, -4.0, 0.0), (8.3, 4.0, 1.5), 0.0),
        Solid("box", (2.5, -2.2, 0.0), (3.3, -1.4, 0.6), 0.05),
        Solid("table top", (-4.0, -2.2, 0.8), (-2.8, -1.2, 0.85), 0.1),
        Solid("crate", (-10.8, 1.6, 0.0), (-10.0, 2.4, 0.7), 0.05),  # behind the camera: LiDAR only
    )
    return Scene(extent=(-h, h, -h, h), ground_value=0.8, patches=patches, solids=solids)


def vlp16_directions(n_rings: int = 16, points_per_ring: int = 1800, fov_deg: float = 15.0) -> NDArray[np.float64]:
    """Unit ray directions ``(n_rings * points_per_ring, 3)`` of a spinning LiDAR (sensor frame)."""
    elev = np.deg2rad(np.linspace(-fov_deg, fov_deg, n_rings))
    az = np.linspace(0.0, 2.0 * np.pi, points_per_ring, endpoint=False)
    e, a = np.meshgrid(elev, az, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)


def _ray_hits(scene: Scene, origin: NDArray, dirs: NDArray) -> tuple[NDArray, NDArray]:
    """Nearest hit distance per ray (inf = none) and what was hit (-1 ground, k = solid k)."""
    n = dirs.shape[0]
    t_best = np.full(n, np.inf)
    what = np.full(n, -2, dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = np.where(dirs[:, 2] < 0, -origin[2] / dirs[:, 2], np.inf)
        gx = origin[0] + tg * dirs[:, 0]
        gy = origin[1] + tg * dirs[:, 1]
        x0, x1, y0, y1 = scene.extent
        on = np.isfinite(tg) & (gx >= x0) & (gx < x1) & (gy >= y0) & (gy < y1)
        t_best[on] = tg[on]
        what[on] = -1
        inv = 1.0 / dirs
        for k, s in enumerate(scene.solids):
            lo = (np.asarray(s.lo) - origin) * inv
            hi = (np.asarray(s.hi) - origin) * inv
            tn = np.nanmax(np.minimum(lo, hi), axis=1)
            tf = np.nanmin(np.maximum(lo, hi), axis=1)
            hit = (tn <= tf) & (tn > 1e-6) & (tn < t_best)
            t_best[hit] = tn[hit]
            what[hit] = k
    return t_best, what


def lidar_scan(
    scene: Scene,
    origin: NDArray[np.float64],
    rng: np.random.Generator,
    *,
    directions: NDArray[np.float64] | None = None,
    max_return_m: float = 30.0,
    noise_m: float = 0.01,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Simulate one scan: returns ``(points_map (N, 3), hit_what (N,))`` for rays with a return.

    Rays that hit nothing within ``max_return_m`` give no point (sky), as a real LiDAR.
    """
    dirs = vlp16_directions() if directions is None else directions
    t, what = _ray_hits(scene, origin, dirs)
    ok = np.isfinite(t) & (t <= max_return_m)
    t = t[ok] + rng.normal(0.0, noise_m, size=int(ok.sum()))
    return origin + dirs[ok] * t[:, None], what[ok]


def depth_camera_directions(heading_rad: float, *, width: int = 360, hfov_deg: float = 90.0,
                            height_m: float = 0.45, near_m: float = 0.6, far_m: float = 8.5,
                            n_ground_rows: int = 160, n_upper_rows: int = 30) -> NDArray[np.float64]:
    """Unit rays of a synthetic forward depth camera looking along ``heading_rad``.

    Rows below the horizon are spaced evenly in ground distance (``near_m`` to ``far_m`` for a
    camera ``height_m`` above flat ground) so the labelled ground is dense out to ``far_m``;
    ``n_upper_rows`` more rows from -3 to +15 degrees see the obstacles.
    """
    az = np.deg2rad(np.linspace(-hfov_deg / 2, hfov_deg / 2, width)) + heading_rad
    el_ground = -np.arctan2(height_m, np.linspace(near_m, far_m, n_ground_rows))
    el = np.concatenate([el_ground, np.deg2rad(np.linspace(-3.0, 15.0, n_upper_rows))])
    e, a = np.meshgrid(el, az, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)


def _region_ids(scene: Scene, points: NDArray[np.float64], what: NDArray[np.int64]) -> NDArray[np.int64]:
    """Region of each point: patch index, ``len(patches)`` for default ground, then solids."""
    rid = np.full(points.shape[0], len(scene.patches), dtype=np.int64)
    ground = what < 0
    for k, p in enumerate(scene.patches):
        inside = (ground & (points[:, 0] >= p.xmin) & (points[:, 0] < p.xmax) & (points[:, 1] >= p.ymin)
                  & (points[:, 1] < p.ymax))
        rid[inside] = k
    for k in range(len(scene.solids)):
        rid[what == k] = len(scene.patches) + 1 + k
    return rid


def camera_values(
    scene: Scene,
    points: NDArray[np.float64],
    what: NDArray[np.int64],
    origin: NDArray[np.float64],
    heading_rad: float,
    rng: np.random.Generator,
    *,
    hfov_deg: float = 90.0,
    max_range_m: float = 8.0,
    noise: float = 0.08,
) -> NDArray[np.float64]:
    """Labels an oracle would give the points a forward camera sees: NaN outside the view.

    As with a real oracle, each *region* (patch or object) gets ONE noisy value per image
    (truth + N(0, noise)), shared by all its points.
    """
    d = points[:, :2] - origin[:2]
    ang = np.arctan2(d[:, 1], d[:, 0]) - heading_rad
    ang = (ang + np.pi) % (2 * np.pi) - np.pi
    seen = (np.abs(ang) <= np.deg2rad(hfov_deg) / 2 + 1e-9) & (np.hypot(d[:, 0], d[:, 1]) <= max_range_m)
    truths = np.array([p.value for p in scene.patches] + [scene.ground_value] + [s.value for s in scene.solids])
    answer = np.clip(truths + rng.normal(0.0, noise, size=truths.shape), 0.0, 1.0)
    vals = answer[_region_ids(scene, points, what)]
    vals[~seen] = np.nan
    return vals


def _poses(n: int = 6) -> NDArray[np.float64]:
    """(x, y, heading) of ``n`` scan poses along the demo path (x from -8 to 5 m, heading +x)."""
    xs = np.linspace(-8.0, 5.0, n) if n > 1 else np.array([-8.0])
    return np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], axis=1)


def build_demo_map(seed: int = 0, n_poses: int = 6) -> tuple[VoxelMap, Scene, NDArray[np.float64], dict[str, Any]]:
    """Scan the demo scene from every pose, fuse the labels; returns (map, scene, poses, timing).

    Per pose: one LiDAR scan (occupancy only, all around) and one depth-camera frame (occupancy
    and the oracle's per-region values, ahead only), both inserted with :meth:`VoxelMap.insert_scan`.
    """
    rng = np.random.default_rng(seed)
    scene = make_scene()
    vm = VoxelMap(MapConfig())
    VoxelMap().insert_scan([[1.0, 0.0, 0.0], [30.0, 0.0, 0.0]], [0.0, 0.0, 0.5], values=[0.5, 0.5])  # jit warm-up
    poses = _poses(n_poses)
    dirs = vlp16_directions()
    t_insert = 0.0
    n_points = 0
    n_value_voxels = 0
    for x, y, psi in poses:
        lidar_origin = np.array([x, y, 0.5])
        pts, _ = lidar_scan(scene, lidar_origin, rng, directions=dirs)
        cam_origin = np.array([x + 0.2, y, 0.45])
        cam_pts, what = lidar_scan(scene, cam_origin, rng, directions=depth_camera_directions(psi),
                                   max_return_m=8.0, noise_m=0.005)
        vals = camera_values(scene, cam_pts, what, cam_origin, psi, rng)
        t0 = time.perf_counter()
        vm.insert_scan(pts, lidar_origin)
        st = vm.insert_scan(cam_pts, cam_origin, values=vals)
        t_insert += time.perf_counter() - t0
        n_points += pts.shape[0] + cam_pts.shape[0]
        n_value_voxels += st.n_value_voxels
    return vm, scene, poses, {"insert_s": t_insert, "n_points": n_points, "n_value_obs": n_value_voxels}


def _plot(grid: GridMap, scene: Scene, poses: NDArray[np.float64], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LinearSegmentedColormap

    x0, x1, y0, y1 = grid.extent_xy
    h, w = grid.shape
    cxy = grid.cell_center(*np.meshgrid(np.arange(h), np.arange(w), indexing="ij")).reshape(-1, 2)
    truth = scene.ground_truth(cxy).reshape(h, w)
    for s in scene.solids:
        if s.lo[2] < 0.45:
            inside = ((cxy[:, 0] >= s.lo[0]) & (cxy[:, 0] < s.hi[0]) & (cxy[:, 1] >= s.lo[1])
                      & (cxy[:, 1] < s.hi[1])).reshape(h, w)
            truth[inside] = s.value
    known = grid["known"] > 0
    # (title, layer, colormap, (vmin, vmax) with None = 99th percentile, mask where no observation)
    panels = [
        ("ground truth traversability", truth, "RdYlGn", (0, 1), "none"),
        ("CVaR$_{0.9}$ (worst voxel per column)", grid["cvar"], "RdYlGn", (-0.5, 1), "count"),
        ("posterior mean $\\gamma$", grid["mean"], "RdYlGn", (0, 1), "count"),
        ("observation count $\\kappa-\\kappa_0$", grid["count"], "viridis", (0, None), "none"),
        ("variance $s^2$", grid["variance"], "magma_r", (0, None), "count"),
        ("occupancy: geometric veto (red >= 0.5)", grid["occupancy"], "occupancy", (0, 1), "known"),
        ("elevation (top occupied voxel, m)", grid["elevation"], "terrain", (0, 0.5), "none"),
        ("known (observed by a ray)", grid["known"], "Blues", (0, 1), "none"),
    ]
    occ_cmap = LinearSegmentedColormap.from_list(
        "occupancy", [(0.0, "#ffffff"), (0.499, "#e6e6e6"), (0.5, "#fc9272"), (1.0, "#67000d")])
    fig, axes = plt.subplots(2, 4, figsize=(19, 9.5), constrained_layout=True)
    for ax, (title, data, cmap, (vmin, vmax), mask) in zip(axes.ravel(), panels):
        arr = np.array(data, dtype=float)
        if mask == "count":
            arr = np.where(known & (grid["count"] > 0), arr, np.nan)
        elif mask == "known":
            arr = np.where(known, arr, np.nan)
        if vmax is None:
            finite = arr[np.isfinite(arr)]
            vmax = max(float(np.percentile(finite, 99)) if finite.size else 1.0, 1e-6)
        cm = (occ_cmap if cmap == "occupancy" else plt.get_cmap(cmap)).with_extremes(bad="#d9d9d9")
        im = ax.imshow(arr, origin="lower", extent=(x0, x1, y0, y1), cmap=cm, vmin=vmin, vmax=vmax,
                       interpolation="nearest")
        ax.plot(poses[:, 0], poses[:, 1], "o-", color="#1f77b4", ms=4, lw=1.2, mec="white", mew=0.6)
        ax.set_title(title, fontsize=11)
        ax.set_xlabel("x [m]", fontsize=9)
        ax.set_ylabel("y [m]", fontsize=9)
        ax.tick_params(labelsize=8)
        fig.colorbar(im, ax=ax, shrink=0.82)
    for p in scene.patches:
        axes[0, 0].text((p.xmin + p.xmax) / 2 if p.name != "pavement" else x0 + 2.0, (p.ymin + p.ymax) / 2,
                        p.name, ha="center", va="center", fontsize=8, color="black")
    for s in scene.solids:
        axes[0, 0].text((s.lo[0] + s.hi[0]) / 2, s.hi[1] + 0.5, s.name, ha="center", fontsize=8)
    fig.suptitle("ZeST-Nav map demo: synthetic scene -> NIG voxel map (0.1 m) -> pillar-compressed grid "
                 "(grey = no traversability observation / unknown; dots = scan poses; the camera looks +x)",
                 fontsize=12)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_map_demo(out_dir: Path, seed: int = 0, n_poses: int = 6) -> dict[str, Any]:
    """Build the demo map from ``n_poses`` scan poses, write ``map_layers.png`` and ``voxel_map.npz``;
    return a summary."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    vm, scene, poses, timing = build_demo_map(seed, n_poses)
    robot, risk = RobotConfig(), RiskConfig()
    vm.to_grid(robot, risk, center_xy=(0.0, 0.0), size_m=1.0)  # warm-up: jit load + CVaR table build
    t0 = time.perf_counter()
    grid = vm.to_grid(robot, risk, center_xy=(0.0, 0.0), size_m=24.0)
    t_grid = time.perf_counter() - t0
    png = out_dir / "map_layers.png"
    _plot(grid, scene, poses, png)
    npz = out_dir / "voxel_map.npz"
    vm.save(npz)
    # per-patch agreement of the grid with the truth (cells with observations)
    cxy = grid.cell_center(*np.meshgrid(np.arange(grid.shape[0]), np.arange(grid.shape[1]), indexing="ij"))
    cxy = cxy.reshape(-1, 2)
    patches = []
    count = grid["count"].ravel()
    for p in (*scene.patches, Patch("default ground", *scene.extent, scene.ground_value)):
        inside = (cxy[:, 0] >= p.xmin) & (cxy[:, 0] < p.xmax) & (cxy[:, 1] >= p.ymin) & (cxy[:, 1] < p.ymax)
        if p.name == "default ground":
            inside &= np.isclose(scene.ground_truth(cxy), scene.ground_value)
        sel = inside & (count > 0)
        patches.append({
            "name": p.name,
            "true": p.value,
            "cells_observed": int(sel.sum()),
            "mean": float(grid["mean"].ravel()[sel].mean()) if sel.any() else math.nan,
            "cvar": float(grid["cvar"].ravel()[sel].mean()) if sel.any() else math.nan,
        })
    return {
        "scans": int(poses.shape[0]),
        "points": int(timing["n_points"]),
        "insert_s": float(timing["insert_s"]),
        "points_per_s": float(timing["n_points"] / timing["insert_s"]) if timing["insert_s"] > 0 else math.nan,
        "voxels": vm.n_voxels,
        "occupied_voxels": int(vm.occupied_mask().sum()),
        "observed_voxels": vm.n_observed_voxels,
        "grid_shape": grid.shape,
        "grid_s": t_grid,
        "known_cells": int((grid["known"] > 0).sum()),
        "labelled_cells": int((grid["count"] > 0).sum()),
        "veto_cells": int((grid["occupancy"] >= 0.5).sum()),
        "patches": patches,
        "png": str(png),
        "npz": str(npz),
    }
