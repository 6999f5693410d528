"""How often the loop's ground labels are wrong, by terrain class and distance, for each segmenter.

Run: ``.venv/bin/python benchmarks/bench_ground_labels.py [--scenarios outdoor] [--seed 0]
[--episodes 10] [--methods slic,felzenszwalb] [--period-s 2] [--figure PNG]``

Open-loop, no oracle noise: the ground-truth robot drives each episode of Table I's worlds
(``run_episode(..., "ground_truth")``, seeded as ``zest bench nav``) and its pose is taken every
``--period-s`` simulated seconds. At each pose the camera image is rendered and, for every
segmenter, segmented; each region gets the *noise-free* answer of the simulated oracle
(``region_truth``: the majority class's mean traversability, or the mixture's when no class covers
``oracle.sim.min_region_fraction``), and the depth points captured with the image (the episode
runner's stride and range) get their region's value exactly as the navigator gives them
(``point_values_from_labels`` with ``navigation.label_boundary_px``). Flat-ground points
(|z| < 0.08 m) are then checked against the true class under them:

- a passable class (short grass, gravel, tall grass, floor) is *wrong* when its value is below 0.3;
- a hazard (mud, water) is *wrong* when its value is above 0.5;
- a point on the face of a solid (rock, trunk, wall, boxes; z >= 0.08 m) is *wrong* when its value
  is above 0.5: the loop takes a raised cell labelled passable for vegetation it may drive through
  (``navigation.release_vegetation_veto``).

The table gives the wrong share (and the number of points) per class and range band, the mean
regions per image, the share of ground points that get a value at all (the boundary erosion
drops the rest), and the segmentation time per image (a machine-load-dependent figure: compare
the methods' ratio, not the values). Writes ``benchmarks/results/ground_labels.json``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from typing import Any

import numpy as np

from common import print_table, write_json

from zestnav.config import ZestConfig
from zestnav.navigation.episode import episode_seeds, make_scenario_world, pose_to_T, run_episode
from zestnav.oracle.simulated import region_truth
from zestnav.perception.camera import point_values_from_labels
from zestnav.perception.segmentation import make_segmenter
from zestnav.sim.render import CameraRenderer, T_base_optical_from_config, camera_from_config

BANDS_M = (0.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)
GROUND_Z_M = 0.08


def ground_truth_poses(cfg: ZestConfig, scenario: str, seed: int, episode: int, period_s: float) -> list[np.ndarray]:
    """Poses ``(x, y, psi)`` of the ground-truth robot every ``period_s`` of one episode."""
    poses: list[np.ndarray] = []
    k = max(1, int(round(period_s / cfg.navigation.control_period_s)))
    count = [0]

    def hook(t_s: float, state: np.ndarray, step: Any, nav: Any) -> None:
        if count[0] % k == 0:
            poses.append(np.array(state, dtype=float))
        count[0] += 1

    run_episode(scenario, "ground_truth", seed=seed, episode=episode, config=cfg, on_step=hook)
    return poses


def label_errors(cfg: ZestConfig, scenario: str, seed: int, episodes: int, methods: list[str],
                 period_s: float) -> tuple[dict[str, dict[str, Any]], list[Any]]:
    """Wrong-label counts per method, class and range band (see the module docstring).

    Returns ``(per_method, shown)``: for each method ``counts[class] = (bands, 2)`` array of
    (points, wrong points), regions per image, segmentation seconds, ground and labelled point
    totals and the frame count; and the three frames showing the most hazard pixels (one per
    episode at most) as ``(hazard_pixels, episode, rgb, {method: labels})``.
    """
    nav = cfg.navigation
    cam = camera_from_config(cfg.sim.camera)
    T_bo = T_base_optical_from_config(cfg.sim.camera)
    renderer = CameraRenderer(cam, cfg.sim.camera)
    segmenters = {m: make_segmenter(cfg.segmentation.replace(method=m)) for m in methods}
    out: dict[str, dict[str, Any]] = {
        m: {"counts": defaultdict(lambda: np.zeros((len(BANDS_M) - 1, 2), dtype=np.int64)),
            "regions": [], "seconds": [], "ground_points": 0, "labelled_points": 0} for m in methods}
    n_frames = 0
    shown: list[tuple[int, int, np.ndarray, dict[str, np.ndarray]]] = []  # (hazard pixels, episode, rgb, labels)
    for ep in range(episodes):
        world = make_scenario_world(scenario, episode_seeds(seed, scenario, ep)["world"], cfg)
        T = world.terrains
        truth = world.class_traversability()
        is_hazard, is_valid = T.lut("hazard"), T.lut("valid")
        best: tuple[int, int, np.ndarray, dict[str, np.ndarray]] | None = None  # this episode's figure frame
        for pose in ground_truth_poses(cfg, scenario, seed, ep, period_s):
            T_mo = pose_to_T(pose) @ T_bo
            frame = renderer.render(world, T_mo)
            depth = np.where(np.asarray(frame.depth) <= nav.depth_max_range_m, frame.depth, np.nan)
            p = cam.depth_to_points(depth, stride=nav.depth_stride_px) @ T_mo[:3, :3].T + T_mo[:3, 3]
            ground = np.abs(p[:, 2]) < GROUND_Z_M
            cls = world.class_at(p[:, :2])  # 0 (not a class) outside the world
            band = np.digitize(np.linalg.norm(p - T_mo[:3, 3], axis=1), BANDS_M) - 1
            n_frames += 1
            hazard_px = int(is_hazard[np.asarray(frame.class_ids)].sum())
            frame_labels: dict[str, np.ndarray] = {}
            for m, seg in segmenters.items():
                t0 = time.perf_counter()
                labels = np.asarray(seg.segment(frame.rgb), dtype=np.int32)
                out[m]["seconds"].append(time.perf_counter() - t0)
                n = int(labels.max())
                out[m]["regions"].append(n)
                frame_labels[m] = labels
                mean, _, _ = region_truth(labels, np.asarray(frame.class_ids), n, truth,
                                          cfg.oracle.sim.min_region_fraction)
                pv = point_values_from_labels(p, T_mo, cam, labels, mean, boundary_px=nav.label_boundary_px,
                                              keep_thin_regions=nav.label_keep_thin_regions)
                in_band = np.isfinite(pv) & (band >= 0) & (band < len(BANDS_M) - 1) & is_valid[cls]
                ok = ground & in_band
                out[m]["ground_points"] += int(ground.sum())
                out[m]["labelled_points"] += int((ground & np.isfinite(pv)).sum())
                for c in np.unique(cls[in_band]):
                    terrain = T[int(c)]
                    if terrain.solid:  # a face above the ground: wrong when labelled passable
                        sel = in_band & (cls == c) & (p[:, 2] >= GROUND_Z_M)
                        wrong = pv[sel] > 0.5
                        name = f"{terrain.name} (face)"
                    else:
                        sel = ok & (cls == c)
                        wrong = pv[sel] > 0.5 if terrain.hazard else pv[sel] < 0.3
                        name = terrain.name
                    if not sel.any():
                        continue
                    tab = out[m]["counts"][name]
                    np.add.at(tab[:, 0], band[sel], 1)
                    np.add.at(tab[:, 1], band[sel], wrong.astype(np.int64))
            if best is None or hazard_px > best[0]:  # the frame showing the most hazard pixels (for --figure)
                best = (hazard_px, ep, frame.rgb, frame_labels)
        if best is not None:
            shown.append(best)
    for m in methods:
        out[m]["frames"] = n_frames
    return out, sorted(shown, key=lambda f: -f[0])[:3]


def save_figure(path: str, scenario: str, shown: list[Any], methods: list[str]) -> None:
    """The camera images with each method's region boundaries (the frames with the most hazard pixels)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from skimage.segmentation import mark_boundaries

    fig, axes = plt.subplots(len(shown), 1 + len(methods), figsize=(4.2 * (1 + len(methods)), 3.3 * len(shown)),
                             squeeze=False, dpi=64)
    for row, (_, ep, rgb, labels) in zip(axes, shown):
        row[0].imshow(rgb)
        row[0].set_title(f"{scenario}, episode {ep}")
        for ax, m in zip(row[1:], methods):
            ax.imshow(mark_boundaries(rgb, labels[m], color=(1, 1, 0)))
            ax.set_title(f"{m}: {int(labels[m].max())} regions")
        for ax in row:
            ax.set_axis_off()
    fig.tight_layout()
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    plt.close(fig)
    from PIL import Image

    # 256 colours keep the textures readable at a third of the file size
    Image.fromarray(rgba[..., :3]).quantize(256).save(path, optimize=True)
    print(f"wrote {path}")


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", default="outdoor", help="comma-separated world kinds (default: outdoor)")
    ap.add_argument("--seed", type=int, default=0, help="Table I seed (default 0)")
    ap.add_argument("--episodes", type=int, default=10, help="episodes per scenario (default 10)")
    ap.add_argument("--methods", default="slic,felzenszwalb", help="segmenters to compare (segmentation.method)")
    ap.add_argument("--period-s", type=float, default=2.0, help="simulated seconds between poses (default 2)")
    ap.add_argument("--figure", default=None, help="also save the first scenario's segmentations here (PNG)")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.period_s <= 0:
        ap.error("--episodes must be >= 1 and --period-s > 0")
    cfg = ZestConfig()
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    doc: dict[str, Any] = {"seed": args.seed, "episodes": args.episodes,
                           "period_s": args.period_s, "bands_m": list(BANDS_M), "scenarios": {}}
    bands = [f"{a:g}-{b:g} m" for a, b in zip(BANDS_M[:-1], BANDS_M[1:])]
    for scenario in [s.strip() for s in args.scenarios.split(",") if s.strip()]:
        res, shown = label_errors(cfg, scenario, args.seed, args.episodes, methods, args.period_s)
        if args.figure and not doc["scenarios"]:
            save_figure(args.figure, scenario, shown, methods)
        rows, summary = [], []
        sc_doc: dict[str, Any] = {}
        names = sorted({name for m in methods for name in res[m]["counts"]})
        for name in names:
            for m in methods:
                tab = res[m]["counts"].get(name, np.zeros((len(BANDS_M) - 1, 2), dtype=np.int64))
                rows.append([name, m] + [f"{100 * w / n:.1f} % ({n})" if n else "-" for n, w in tab])
        for m in methods:
            r = res[m]
            summary.append([m, r["frames"], f"{np.mean(r['regions']):.1f}",
                            f"{r['labelled_points'] / max(r['ground_points'], 1):.2f}",
                            f"{1e3 * float(np.median(r['seconds'])):.1f}"])
            sc_doc[m] = {"frames": r["frames"], "mean_regions": float(np.mean(r["regions"])),
                         "labelled_share": r["labelled_points"] / max(r["ground_points"], 1),
                         "median_segment_ms": 1e3 * float(np.median(r["seconds"])),
                         "points_wrong": {k: v.tolist() for k, v in r["counts"].items()}}
        wrong = "value < 0.3 on passable ground, > 0.5 on a hazard or a solid's face"
        print_table(f"{scenario}: wrong ground labels ({wrong}), seed {args.seed}, {args.episodes} episodes",
                    ["class", "segmenter", *bands], rows)
        print_table(f"{scenario}: regions and labelled share", ["segmenter", "frames", "regions/image",
                    "ground points labelled", "segment ms (median)"], summary)
        doc["scenarios"][scenario] = sc_doc
    write_json("ground_labels", doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
