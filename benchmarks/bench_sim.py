"""Speed of the simulator's sensors: ``python benchmarks/bench_sim.py [--repeats N]``.

Renders 320 x 240 frames (90° HFOV, the default mount pose) and VLP-16 scans (16 x 720 rays) of
each generated world from its start pose, single-threaded, and prints a Markdown table of the
best and median wall time and the best process CPU time per call (CPU time is less disturbed
by other processes on a shared machine). The first call per kernel (numba compilation or cache
load) is timed separately and excluded.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np

from common import print_table, write_json


def _time(fn: Any, repeats: int) -> dict[str, float]:
    wall, cpu = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return {"best_wall_ms": 1e3 * min(wall), "median_wall_ms": 1e3 * statistics.median(wall),
            "best_cpu_ms": 1e3 * min(cpu)}


def run(repeats: int = 20,
        kinds: tuple[str, ...] = ("outdoor", "indoor", "mud_trap", "grass_passage")) -> dict[str, Any]:
    """Measure renderer and LiDAR speed; returns a JSON-able dict of rows."""
    from zestnav.perception.camera import PinholeCamera, optical_from_camera_link
    from zestnav.sim.config import LidarConfig, SimCameraConfig
    from zestnav.sim.generators import make_world
    from zestnav.sim.lidar import Lidar, planar_to_transform, pose_from_xyz_rpy
    from zestnav.sim.render import CameraRenderer

    cam_cfg = SimCameraConfig()
    cam = PinholeCamera.from_fov(320, 240, np.radians(90.0))
    renderer = CameraRenderer(cam, cam_cfg)
    lidar = Lidar(LidarConfig())
    T_base_opt = pose_from_xyz_rpy(cam_cfg.mount_xyz_m, cam_cfg.mount_rpy_rad) @ optical_from_camera_link()
    rows = []
    first: dict[str, float] = {}
    for kind in kinds:
        world = make_world(kind, 0)
        T_mb = planar_to_transform(world.start)
        T_mo = T_mb @ T_base_opt
        T_ml = T_mb @ lidar.T_base_lidar
        rng = np.random.default_rng(0)
        if not first:
            t0 = time.perf_counter()
            renderer.render(world, T_mo)
            first["render_first_call_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            lidar.scan(world, T_ml, rng)
            first["lidar_first_call_s"] = time.perf_counter() - t0
        else:
            renderer.render(world, T_mo)
            lidar.scan(world, T_ml, rng)
        rows.append({"world": kind, "sensor": "camera 320x240", **_time(lambda: renderer.render(world, T_mo), repeats)})
        rows.append({"world": kind, "sensor": f"lidar {lidar.directions.shape[0]} rays",
                     **_time(lambda: lidar.scan(world, T_ml, rng), repeats)})
    return {"rows": rows, "first_call": first, "repeats": repeats}


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: print the table, optionally write JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args(argv)
    res = run(args.repeats)
    print_table("Simulator sensors (single-threaded)",
                ["world", "sensor", "best wall ms", "median wall ms", "best CPU ms"],
                [[r["world"], r["sensor"], r["best_wall_ms"], r["median_wall_ms"], r["best_cpu_ms"]]
                 for r in res["rows"]])
    print(f"\nfirst calls (compile or cache load): render {res['first_call']['render_first_call_s']:.2f} s, "
          f"lidar {res['first_call']['lidar_first_call_s']:.2f} s; repeats {res['repeats']}")
    write_json("sim", res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
