"""MPPI benchmark: ZeST-Nav's fused numba MPPI next to pytorch_mppi on the CPU, same problem.

Problem: a 200 x 200 grid (20 m at 0.1 m) with a smooth CVaR field in [0.3, 0.9], counts in
[0, 10] with never-observed patches (count 0), a few lethal blobs (occupancy 1) off the path,
and a curved reference path of ~15 m. K = 2000 samples, N = 50 steps, dt = 0.05 s; both
controllers run closed loop from the same start, each command applied for one dt with the
exact unicycle, for ``--steps`` steps after ``--warmup`` warm-up steps (the first call also
compiles our kernels: its time is reported separately).

Ours: ``zestnav.control.MPPI`` with its full cost — footprint CVaR and count (mean over the
rotated footprint rectangle of ``planning.footprint``), speed-conditioned action term with
``f(n)``, tracking, terminal cost, lethal / off-map penalty, limits and rate limits.
pytorch_mppi (``pytorch_mppi.MPPI``): the same unicycle (midpoint rule) and the same cost terms
as a batched torch running cost (``step_dependent_dynamics=True`` so the cost indexes the
reference by step), with the footprint done the same way in torch (per-heading-bin cell
offsets gathered from the layers) — or, with ``--torch-point``, a single-cell point look-up
instead of the footprint. It clamps (v, omega) to the bounds but has no rate limits, and it
always adds its information term lambda * u^T Sigma^-1 eps. float32 (torch's default).

Single core: NUMBA_NUM_THREADS / OMP / MKL / OpenBLAS threads = 1 (set before the imports) and
``torch.set_num_threads(1)``. ``--parallel`` additionally times our ``parallel=True`` kernel in a
subprocess with 2 numba threads. The machine is shared, so we report both the wall-clock median
and the median CPU time of the calling thread (``time.thread_time``) per control step.

Run: ``.venv/bin/python benchmarks/bench_mppi.py [--steps 100] [--parallel] [--torch-point]``.
"""

from __future__ import annotations

import os

_THREADS = os.environ.get("ZEST_BENCH_NUMBA_THREADS", "1")
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"
os.environ["NUMBA_NUM_THREADS"] = _THREADS

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from common import print_table, write_json  # noqa: E402

from zestnav.control import MPPI, MPPIConfig, unicycle_rollout  # noqa: E402
from zestnav.mapping.grid import GridMap  # noqa: E402
from zestnav.planning.config import PlannerConfig  # noqa: E402
from zestnav.planning.footprint import FootprintModel, grid_layers, lethal_mask  # noqa: E402
from zestnav.robot import RobotConfig  # noqa: E402

K_SAMPLES = 2000
N_STEPS = 50


def make_problem(seed: int = 0) -> tuple[GridMap, np.ndarray, np.ndarray]:
    """Grid, reference path (M, 3) and start state."""
    rng = np.random.default_rng(seed)
    h = w = 200
    res = 0.1
    yy, xx = np.mgrid[0:h, 0:w] * res
    cvar = 0.6 + 0.15 * np.sin(xx / 1.7) * np.cos(yy / 2.3) + 0.1 * np.sin((xx + yy) / 0.9)
    cvar = np.clip(cvar + 0.03 * rng.standard_normal((h, w)), 0.3, 0.9)
    count = np.clip(5.0 + 4.0 * np.sin(xx / 3.1 + 1.0) * np.sin(yy / 2.7), 0.0, 10.0)
    for _ in range(12):  # never-observed patches
        cx, cy, r = rng.uniform(0, 20), rng.uniform(0, 20), rng.uniform(0.5, 1.5)
        count[(xx - cx) ** 2 + (yy - cy) ** 2 < r * r] = 0.0
    t = np.linspace(0.0, 1.0, 120)
    path = np.stack([2.0 + 15.0 * t, 10.0 + 4.0 * np.sin(2.0 * np.pi * t), np.zeros_like(t)], axis=1)
    d = np.gradient(path[:, :2], axis=0)
    path[:, 2] = np.arctan2(d[:, 1], d[:, 0])
    occ = np.zeros((h, w))
    placed = 0
    while placed < 15:  # lethal blobs at least 0.8 m from the path
        cx, cy, r = rng.uniform(0, 20), rng.uniform(0, 20), rng.uniform(0.3, 0.8)
        if np.min(np.hypot(path[:, 0] - cx, path[:, 1] - cy)) < r + 0.8:
            continue
        occ[(xx + 0.05 - cx) ** 2 + (yy + 0.05 - cy) ** 2 < r * r] = 1.0
        placed += 1
    grid = GridMap.from_arrays(res, (0.0, 0.0), cvar=cvar, count=count, occupancy=occ)
    return grid, path, path[0].copy()


def bench_config() -> MPPIConfig:
    return MPPIConfig(num_samples=K_SAMPLES, horizon=N_STEPS, dt_s=0.05)


def _summary(wall: list[float], cpu: list[float]) -> dict[str, float]:
    return {
        "wall_median_s": statistics.median(wall),
        "wall_p90_s": float(np.percentile(wall, 90)),
        "cpu_median_s": statistics.median(cpu),
        "hz_wall_median": 1.0 / statistics.median(wall),
        "hz_cpu_median": 1.0 / statistics.median(cpu),
    }


def run_ours(grid, path, start, steps: int, warmup: int, parallel: bool = False) -> dict:
    cfg = bench_config().replace(parallel=parallel)
    ctrl = MPPI(cfg, seed=0)
    t0 = time.perf_counter()
    ctrl.step(start, grid, path)
    first = time.perf_counter() - t0
    ctrl.reset()
    state = start.copy()
    wall, cpu, dist, lethal = [], [], [], 0
    for i in range(warmup + steps):
        tw, tc = time.perf_counter(), time.thread_time()
        res = ctrl.step(state, grid, path)
        dw, dc = time.perf_counter() - tw, time.thread_time() - tc
        if i >= warmup:
            wall.append(dw)
            cpu.append(dc)
            dist.append(res.distance_to_path_m)
            lethal += int(res.rollout_lethal[0])
        state = unicycle_rollout(state, [res.command], cfg.dt_s)[-1]
    out = _summary(wall, cpu)
    out.update(first_call_s=first, mean_distance_to_path_m=float(np.mean(dist)),
               progress_m=float(res.path_progress_m), lethal_states=lethal)
    return out


def run_torch(grid, path, start, steps: int, warmup: int, point: bool = False) -> dict:
    import torch
    from pytorch_mppi import MPPI as TorchMPPI

    torch.set_num_threads(1)
    cfg = bench_config()
    robot, pc = RobotConfig(), PlannerConfig()
    dtype = torch.float32
    dt = cfg.dt_s
    cvar_np, count_np, _ = grid_layers(grid)
    leth_np = lethal_mask(grid, pc.cvar_lethal, occupancy_lethal=pc.occupancy_lethal,
                          unknown_cvar_lethal=pc.unknown_cvar_lethal)
    h, w = cvar_np.shape
    cvar_t = torch.tensor(cvar_np.ravel(), dtype=dtype)
    count_t = torch.tensor(count_np.ravel(), dtype=dtype)
    leth_t = torch.tensor(leth_np.ravel().astype(np.float32), dtype=dtype)
    fp = FootprintModel.from_robot(robot, pc.footprint_scale, grid.resolution_m, pc.n_heading_bins)
    off = torch.tensor(fp.offsets, dtype=torch.long)  # (B, C, 2)
    valid = torch.arange(off.shape[1])[None, :] < torch.tensor(fp.n_cells)[:, None]  # (B, C)
    n_bins = off.shape[0]
    ox, oy = (float(v) for v in grid.origin_xy)
    res = float(grid.resolution_m)
    q = torch.tensor(cfg.q, dtype=dtype)
    qn = torch.tensor(cfg.q_terminal, dtype=dtype)
    r = torch.tensor(cfg.r, dtype=dtype)
    v_max = float(robot.max_speed_mps)
    w_max = float(robot.max_yaw_rate_radps)
    ref_holder: dict[str, torch.Tensor] = {}

    def footprint(s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        ix = torch.floor((s[:, 0] - ox) / res).long()
        iy = torch.floor((s[:, 1] - oy) / res).long()
        if point:
            inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
            flat = iy.clamp(0, h - 1) * w + ix.clamp(0, w - 1)
            return cvar_t[flat], count_t[flat], (leth_t[flat] > 0) | ~inside
        t = s[:, 2] / (2 * math.pi)
        k = torch.floor((t - torch.floor(t)) * n_bins + 0.5).long() % n_bins
        o = off[k]  # (K, C, 2)
        m = valid[k]
        cy = iy[:, None] + o[..., 0]
        cx = ix[:, None] + o[..., 1]
        inside = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h)
        flat = cy.clamp(0, h - 1) * w + cx.clamp(0, w - 1)
        mk = (m & inside).to(dtype)
        cnt = mk.sum(1).clamp(min=1.0)
        cv = (cvar_t[flat] * mk).sum(1) / cnt
        n = (count_t[flat] * mk).sum(1) / cnt
        bad = ((leth_t[flat] * mk).sum(1) > 0) | ((m & ~inside).any(1))
        return cv, n, bad

    def dynamics(s: torch.Tensor, u: torch.Tensor, t: int) -> torch.Tensor:
        v, om = u[:, 0], u[:, 1]
        pm = s[:, 2] + 0.5 * om * dt
        return torch.stack([s[:, 0] + v * torch.cos(pm) * dt, s[:, 1] + v * torch.sin(pm) * dt,
                            s[:, 2] + om * dt], dim=1)

    def running_cost(s: torch.Tensor, u: torch.Tensor, t: int) -> torch.Tensor:
        ref_x, ref_u = ref_holder["x"], ref_holder["u"]
        e = s - ref_x[t + 1]
        e2 = torch.remainder(e[:, 2] + math.pi, 2 * math.pi) - math.pi
        track = q[0] * e[:, 0] ** 2 + q[1] * e[:, 1] ** 2 + q[2] * e2 ** 2
        cv, n, bad = footprint(s)
        f = (1.0 - torch.exp((cfg.n0 - n) * cfg.w2)).clamp(0.0, 1.0)
        du = u - ref_u[t][None, :] * f[:, None]
        act = r[0] * du[:, 0] ** 2 + r[1] * du[:, 1] ** 2
        return track + act - cfg.w1 * cv + cfg.lethal_penalty * bad.to(dtype)

    def terminal_cost(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        ref_x = ref_holder["x"]
        e = states[..., -1, :] - ref_x[-1]
        e2 = torch.remainder(e[..., 2] + math.pi, 2 * math.pi) - math.pi
        return qn[0] * e[..., 0] ** 2 + qn[1] * e[..., 1] ** 2 + qn[2] * e2 ** 2

    sigma = torch.diag(torch.tensor([cfg.noise_sigma_v_mps ** 2, cfg.noise_sigma_omega_radps ** 2],
                                    dtype=dtype))
    torch.manual_seed(0)
    ctrl = TorchMPPI(dynamics, running_cost, 3, sigma, num_samples=K_SAMPLES, horizon=N_STEPS,
                     device="cpu", terminal_state_cost=terminal_cost, lambda_=cfg.temperature,
                     u_min=torch.tensor([cfg.v_min_mps, -w_max], dtype=dtype),
                     u_max=torch.tensor([v_max, w_max], dtype=dtype), step_dependent_dynamics=True)
    # the same reference resampling as ours (from our controller's result; not timed)
    ref_ctrl = MPPI(MPPIConfig(num_samples=1, horizon=N_STEPS), seed=0)

    def set_reference(state: np.ndarray) -> float:
        rr = ref_ctrl.step(state, grid, path)
        ref_holder["x"] = torch.tensor(rr.reference, dtype=dtype)
        ref_holder["u"] = torch.tensor(rr.reference_controls, dtype=dtype)
        return rr.distance_to_path_m

    state = start.copy()
    set_reference(state)
    t0 = time.perf_counter()
    ctrl.command(torch.tensor(state, dtype=dtype))
    first = time.perf_counter() - t0
    wall, cpu, dist, lethal = [], [], [], 0
    for i in range(warmup + steps):
        d = set_reference(state)
        tw, tc = time.perf_counter(), time.thread_time()
        u = ctrl.command(torch.tensor(state, dtype=dtype)).numpy().astype(np.float64)
        dw, dc = time.perf_counter() - tw, time.thread_time() - tc
        if i >= warmup:
            wall.append(dw)
            cpu.append(dc)
            dist.append(d)
            _, _, bad = footprint(torch.tensor(state[None, :], dtype=dtype))
            lethal += int(bad[0])
        state = unicycle_rollout(state, [u], dt)[-1]
    out = _summary(wall, cpu)
    out.update(first_call_s=first, mean_distance_to_path_m=float(np.mean(dist)),
               progress_m=float(ref_ctrl.step(state, grid, path).path_progress_m), lethal_states=lethal,
               torch_version=torch.__version__, footprint="point" if point else "footprint")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100, help="timed control steps per controller")
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--parallel", action="store_true", help="also time our parallel kernel (2 threads)")
    ap.add_argument("--torch-point", action="store_true", help="pytorch_mppi with a point look-up")
    ap.add_argument("--only-ours-parallel", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    grid, path, start = make_problem()

    if args.only_ours_parallel:  # subprocess mode of --parallel
        print(json.dumps(run_ours(grid, path, start, args.steps, args.warmup, parallel=True)))
        return 0

    results: dict[str, dict] = {}
    results["zestnav_numba"] = run_ours(grid, path, start, args.steps, args.warmup)
    try:
        import pytorch_mppi  # noqa: F401
        import torch  # noqa: F401
    except ImportError as exc:
        print(f"pytorch_mppi not available ({exc}); install: .venv/bin/pip install torch==2.13.0 && "
              ".venv/bin/pip install pytorch-mppi — reporting our numbers only")
    else:
        results["pytorch_mppi_footprint"] = run_torch(grid, path, start, args.steps, args.warmup)
        if args.torch_point:
            results["pytorch_mppi_point"] = run_torch(grid, path, start, args.steps, args.warmup, point=True)
    if args.parallel:
        env = dict(os.environ, ZEST_BENCH_NUMBA_THREADS="2")
        out = subprocess.run([sys.executable, __file__, "--only-ours-parallel", "--steps", str(args.steps),
                              "--warmup", str(args.warmup)], env=env, capture_output=True, text=True)
        if out.returncode == 0:
            results["zestnav_numba_parallel_2threads"] = json.loads(out.stdout.strip().splitlines()[-1])
        else:
            print("parallel run failed:", out.stderr[-2000:])

    ours = results["zestnav_numba"]
    rows = []
    for name, r in results.items():
        rows.append([name, r["hz_wall_median"], r["wall_median_s"] * 1e3, r["wall_p90_s"] * 1e3,
                     r["hz_cpu_median"], r["cpu_median_s"] * 1e3, r["cpu_median_s"] / ours["cpu_median_s"],
                     r["first_call_s"], r["mean_distance_to_path_m"], r["progress_m"], r["lethal_states"]])
    print_table(f"MPPI control rate, K={K_SAMPLES}, N={N_STEPS}, one core ({args.steps} steps after "
                f"{args.warmup} warm-up)",
                ["controller", "Hz (wall median)", "ms wall median", "ms wall p90", "Hz (CPU median)",
                 "ms CPU median", "CPU time / ours", "first call s", "mean dist to path m", "progress m",
                 "lethal states"], rows)
    write_json("mppi", {"K": K_SAMPLES, "N": N_STEPS, "dt_s": 0.05, "steps": args.steps,
                        "warmup": args.warmup, "results": results})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
