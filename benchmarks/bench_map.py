"""Map benchmark: VoxelMap insertion vs OctoMap, occupied-voxel agreement, pillar compression.

Run: ``.venv/bin/python benchmarks/bench_map.py`` (or ``make bench``). Needs the ``bench``
extra for OctoMap (``octomap-python``, ``import octomap``; ``pyoctomap`` is tried as well);
without it our own figures are still reported.

1. One VLP-16-like scan (16 rings over ±15°, 1800 points per ring = 28,800 rays) of a
   synthetic enclosed scene, 0.1 m voxels, 10 m max range, inserted into an empty map:
   points per second of ``VoxelMap.insert_scan`` and ``OcTree.insertPointCloud(points,
   origin, maxrange=10)`` in the same process, best of several repeats.
2. A 10-scan drive through the scene into one map, same comparison.
3. IoU of the two occupied-voxel sets after 1 and after 10 scans, and the IoU against our
   counts under OctoMap's log-odds rule (which isolates the decision rule from the ray work).
4. Pillar compression (``VoxelMap.to_grid``) of a 40 m x 40 m map at 0.1 m, in ms; and the
   navigator's occluded-solid input (the returns above the band up to 2 m) in the same pass
   against a second compression with a 2 m band.
"""

from __future__ import annotations

import math
import time

import numpy as np

from common import best_of, print_table, write_json  # benchmarks/common.py, beside this script

from zestnav.cli.demo_map import Patch, Scene, Solid, lidar_scan, make_scene, vlp16_directions
from zestnav.mapping import VoxelMap
from zestnav.mapping.config import MapConfig
from zestnav.risk.config import RiskConfig
from zestnav.robot import RobotConfig

RES = 0.1
MAX_RANGE = 10.0


def _octomap():
    try:
        import octomap  # octomap-python

        return octomap, "octomap-python"
    except ImportError:
        pass
    try:
        import pyoctomap as octomap

        return octomap, "pyoctomap"
    except ImportError:
        return None, None


def enclosed_scene() -> Scene:
    """The demo scene closed by 4 m perimeter walls, so every ray of a scan returns."""
    base = make_scene(24.0)
    walls = (
        Solid("north", (-12.0, 11.7, 0.0), (12.0, 12.0, 4.0), 0.0),
        Solid("south", (-12.0, -12.0, 0.0), (12.0, -11.7, 4.0), 0.0),
        Solid("east", (11.7, -12.0, 0.0), (12.0, 12.0, 4.0), 0.0),
        Solid("west", (-12.0, -12.0, 0.0), (-11.7, 12.0, 4.0), 0.0),
    )
    return Scene(extent=base.extent, ground_value=base.ground_value, patches=base.patches,
                 solids=base.solids + walls)


def octree_occupied_keys(tree, res: float) -> np.ndarray:
    """Integer voxel indices of OctoMap's occupied leaves (pruned leaves expanded)."""
    out = []
    for it in tree.begin_leafs():
        if not tree.isNodeOccupied(it):
            continue
        size = it.getSize()
        c = np.asarray(it.getCoordinate(), dtype=np.float64)
        n = max(1, int(round(size / res)))
        lo = np.floor((c - size / 2.0) / res + 0.5).astype(np.int64)
        g = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
        out.append(lo + g)
    return np.concatenate(out) if out else np.zeros((0, 3), np.int64)


def interleaved_best(fns: dict, repeats: int) -> dict:
    """Time several callables in alternation (a, b, a, b, ...) so load changes hit all alike."""
    times: dict = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: {"min_s": min(v), "median_s": float(np.median(v)), "mean_s": float(np.mean(v))}
            for k, v in times.items()}


def iou(a: np.ndarray, b: np.ndarray) -> tuple[float, int, int, int]:
    sa = {tuple(r) for r in a.tolist()}
    sb = {tuple(r) for r in b.tolist()}
    inter = len(sa & sb)
    union = len(sa | sb)
    return (inter / union if union else 1.0), len(sa), len(sb), inter


def logodds_occupied_keys(vm: VoxelMap, l_hit: float, l_miss: float) -> np.ndarray:
    """Our counts under OctoMap's rule (unclamped): occupied if hits*l_hit + misses*l_miss > 0."""
    alpha, beta = vm.counts()
    c = vm.config
    lo = (alpha - c.alpha0) * l_hit + (beta - c.beta0) * l_miss
    return vm.voxel_keys()[lo > 0]


def bench_insertion(octomap) -> dict:
    scene = enclosed_scene()
    rng = np.random.default_rng(0)
    dirs = vlp16_directions(16, 1800, 15.0)
    origins = [np.array([x, 0.3 * math.sin(x), 0.5]) for x in np.linspace(-8.0, 6.0, 10)]
    scans = [lidar_scan(scene, o, rng, directions=dirs, max_return_m=100.0)[0] for o in origins]
    n1 = scans[0].shape[0]
    cfg = MapConfig(resolution_m=RES, max_range_m=MAX_RANGE)

    def ours_one():
        vm = VoxelMap(cfg)
        vm.insert_scan(scans[0], origins[0])
        return vm

    def ours_seq():
        vm = VoxelMap(cfg)
        for p, o in zip(scans, origins):
            vm.insert_scan(p, o)
        return vm

    res: dict = {"points_per_scan": int(n1), "rays_per_scan": int(dirs.shape[0]), "n_scans_sequence": len(scans),
                 "resolution_m": RES, "max_range_m": MAX_RANGE}
    ours_one()  # jit warm-up
    n_all = sum(s.shape[0] for s in scans)
    if octomap is None:
        t_one = best_of(ours_one, repeats=7, warmup=1)
        t_seq = best_of(ours_seq, repeats=3, warmup=0)
    vm1, vm10 = ours_one(), ours_seq()

    def oct_one():
        t = octomap.OcTree(RES)
        t.insertPointCloud(scans[0], origins[0], maxrange=MAX_RANGE)
        return t

    def oct_seq():
        t = octomap.OcTree(RES)
        for p, o in zip(scans, origins):
            t.insertPointCloud(p, o, maxrange=MAX_RANGE)
        return t

    if octomap is not None:
        oct_one()
        one = interleaved_best({"ours": ours_one, "octomap": oct_one}, repeats=7)
        seq = interleaved_best({"ours": ours_seq, "octomap": oct_seq}, repeats=3)
        t_one, o_one = one["ours"], one["octomap"]
        t_seq, o_seq = seq["ours"], seq["octomap"]
    res["ours"] = {"one_scan": t_one, "sequence": t_seq,
                   "points_per_s_one": n1 / t_one["min_s"],
                   "points_per_s_sequence": n_all / t_seq["min_s"],
                   "voxels_after_sequence": vm10.n_voxels, "bytes_after_sequence": vm10.nbytes}
    if octomap is None:
        res["octomap"] = None
        return res
    t1, t10 = oct_one(), oct_seq()
    l_hit, l_miss = t1.getProbHitLog(), t1.getProbMissLog()
    k1, k10 = octree_occupied_keys(t1, RES), octree_occupied_keys(t10, RES)
    res["octomap"] = {"one_scan": o_one, "sequence": o_seq,
                      "points_per_s_one": n1 / o_one["min_s"],
                      "points_per_s_sequence": n_all / o_seq["min_s"],
                      "leaf_nodes_after_sequence": int(t10.getNumLeafNodes()),
                      "bytes_after_sequence": int(t10.memoryUsage()),
                      "prob_hit": t1.getProbHit(), "prob_miss": t1.getProbMiss(),
                      "clamp": [t1.getClampingThresMin(), t1.getClampingThresMax()],
                      "occupancy_thres": t1.getOccupancyThres()}
    res["speedup_one"] = res["ours"]["points_per_s_one"] / res["octomap"]["points_per_s_one"]
    res["speedup_sequence"] = res["ours"]["points_per_s_sequence"] / res["octomap"]["points_per_s_sequence"]
    for name, vm, keys in (("one_scan", vm1, k1), ("sequence", vm10, k10)):
        j, na, nb, ni = iou(vm.occupied_keys(), keys)
        jl, *_ = iou(logodds_occupied_keys(vm, l_hit, l_miss), keys)
        res[f"iou_{name}"] = {"iou_counts_rule": j, "ours_occupied": na, "octomap_occupied": nb,
                              "intersection": ni, "iou_logodds_rule_on_our_counts": jl}
    return res


def bench_pillar() -> dict:
    """A 40 m x 40 m map at 0.1 m built from a 5 x 5 grid of labelled scans, then to_grid."""
    rng = np.random.default_rng(1)
    patches = tuple(Patch(f"p{i}", -20 + 8 * (i % 5), -20 + 8 * (i % 5) + 6, -20 + 8 * (i // 5),
                          -20 + 8 * (i // 5) + 6, float(v)) for i, v in enumerate(rng.random(25)))
    solids = tuple(Solid(f"b{i}", (x, y, 0.0), (x + 0.8, y + 0.8, 0.3 + rng.random()), 0.05)
                   for i, (x, y) in enumerate(rng.uniform(-19, 18, size=(30, 2))))
    scene = Scene(extent=(-20.0, 20.0, -20.0, 20.0), ground_value=0.8, patches=patches, solids=solids)
    vm = VoxelMap(MapConfig(resolution_m=RES, max_range_m=MAX_RANGE))
    dirs = vlp16_directions(16, 1800, 15.0)
    centers = np.linspace(-16.0, 16.0, 5)
    for x in centers:
        for y in centers:
            o = np.array([x, y, 0.5])
            pts, what = lidar_scan(scene, o, rng, directions=dirs, max_return_m=100.0)
            truth = scene.ground_truth(pts[:, :2])
            truth[what >= 0] = 0.05
            vals = np.clip(truth + rng.normal(0, 0.05, size=truth.shape), 0, 1)
            vm.insert_scan(pts, o, values=vals)
    robot, risk = RobotConfig(), RiskConfig()
    vm.to_grid(robot, risk, center_xy=(0.0, 0.0), size_m=40.0)  # warm-up (jit, CVaR table)
    t_full = best_of(lambda: vm.to_grid(robot, risk, center_xy=(0.0, 0.0), size_m=40.0), repeats=7, warmup=1)
    t_win = best_of(lambda: vm.to_grid(robot, risk, center_xy=(0.0, 0.0), size_m=20.0), repeats=7, warmup=1)
    # the navigator's occluded-solid cue: the returns above the band, in the same pass ...
    t_above = best_of(lambda: vm.to_grid(robot, risk, center_xy=(0.0, 0.0), size_m=20.0, above_band_height_m=2.0),
                      repeats=7, warmup=1)
    # ... against a second compression with a 2 m robot (how the navigator got them before)
    tall = robot.replace(height_m=2.0)
    t_two = best_of(lambda: (vm.to_grid(robot, risk, center_xy=(0.0, 0.0), size_m=20.0),
                             vm.to_grid(tall, risk, center_xy=(0.0, 0.0), size_m=20.0)), repeats=7, warmup=1)
    g = vm.to_grid(robot, risk, center_xy=(0.0, 0.0), size_m=40.0)
    return {"grid_shape": list(g.shape), "voxels": vm.n_voxels, "observed_voxels": vm.n_observed_voxels,
            "known_cells": int((g["known"] > 0).sum()), "labelled_cells": int((g["count"] > 0).sum()),
            "full_40m": t_full, "window_20m": t_win, "window_20m_above_band": t_above,
            "window_20m_two_passes": t_two}


def main() -> int:
    octomap, octo_name = _octomap()
    if octomap is None:
        print("NOTE: OctoMap Python bindings not installed (pip install octomap-python); "
              "reporting ZeST-Nav figures only.")
    t0 = time.time()
    ins = bench_insertion(octomap)
    pil = bench_pillar()
    rows = [["ZeST-Nav VoxelMap", "1 scan", ins["points_per_scan"], ins["ours"]["one_scan"]["min_s"] * 1e3,
             ins["ours"]["points_per_s_one"] / 1e3, "-"],
            ["ZeST-Nav VoxelMap", "10 scans", ins["points_per_scan"] * 10, ins["ours"]["sequence"]["min_s"] * 1e3,
             ins["ours"]["points_per_s_sequence"] / 1e3, "-"]]
    if ins["octomap"]:
        o = ins["octomap"]
        rows[0][5] = f"{ins['speedup_one']:.1f}x"
        rows[1][5] = f"{ins['speedup_sequence']:.1f}x"
        rows += [[f"OctoMap ({octo_name})", "1 scan", ins["points_per_scan"], o["one_scan"]["min_s"] * 1e3,
                  o["points_per_s_one"] / 1e3, "1x"],
                 [f"OctoMap ({octo_name})", "10 scans", ins["points_per_scan"] * 10, o["sequence"]["min_s"] * 1e3,
                  o["points_per_s_sequence"] / 1e3, "1x"]]
    print_table(f"Insertion: VLP-16-like scan ({ins['rays_per_scan']} rays), {RES} m voxels, {MAX_RANGE} m max range "
                "(best of alternating repeats)", ["map", "work", "points", "time ms", "k points/s", "speed-up"], rows)
    if ins["octomap"]:
        irows = []
        for name in ("one_scan", "sequence"):
            d = ins[f"iou_{name}"]
            irows.append([name.replace("_", " "), d["ours_occupied"], d["octomap_occupied"], d["intersection"],
                          f"{d['iou_counts_rule']:.4f}", f"{d['iou_logodds_rule_on_our_counts']:.5f}"])
        print_table("Occupied-voxel agreement with OctoMap", ["after", "ours occupied", "OctoMap occupied",
                    "both", "IoU (our Beta rule)", "IoU (OctoMap log-odds rule on our counts)"], irows)
    print_table("Pillar compression (VoxelMap.to_grid, all layers incl. CVaR)",
                ["window", "grid cells", "voxels in map", "best ms", "median ms"],
                [["40 m x 40 m", f"{pil['grid_shape'][0]}x{pil['grid_shape'][1]}", pil["voxels"],
                  pil["full_40m"]["min_s"] * 1e3, pil["full_40m"]["median_s"] * 1e3],
                 ["20 m x 20 m", "200x200", pil["voxels"], pil["window_20m"]["min_s"] * 1e3,
                  pil["window_20m"]["median_s"] * 1e3],
                 ["20 m, + above band (one pass)", "200x200", pil["voxels"],
                  pil["window_20m_above_band"]["min_s"] * 1e3, pil["window_20m_above_band"]["median_s"] * 1e3],
                 ["20 m, + 2 m band (two passes)", "200x200", pil["voxels"],
                  pil["window_20m_two_passes"]["min_s"] * 1e3, pil["window_20m_two_passes"]["median_s"] * 1e3]])
    write_json("map", {"reference": octo_name, "insertion": ins, "pillar": pil, "wall_s": time.time() - t0})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
