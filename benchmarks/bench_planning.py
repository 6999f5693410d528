"""RRT* benchmark: ZeST-Nav's numba RRT* next to OMPL's RRT* on the same cost and validity.

Maps: 200 x 200 cells (20 m at 0.1 m) with random rectangular obstacles (about 20-25 % of the
area) and smoothly varying CVaR / counts. Start (1, 1), goal (19, 19), goal tolerance 0.2 m.

For each map and seed we measure
- time to the first path (ours: ``stop_at_first_solution``; OMPL: ``solve`` with
  ``PlannerTerminationCondition`` "exact solution found"),
- the path cost after fixed wall-clock budgets (0.1 s, 0.5 s, 1 s) divided by the optimum of the
  16-connected grid search (A*) on the same cost (so ratios slightly below 1 are possible:
  any-angle paths can beat paths through cell centres).

OMPL gets exactly our problem: R^2 state space over the map, a StateValidityChecker = our node
validity (footprint valid at every heading), a MotionValidator = our segment validity (footprint
along the segment heading, every crossed cell), and an OptimizationObjective whose motionCost is
our segment integral (stateCost 0). Its callbacks are Python calls into the same numba kernels.
Range (steer step) and goal bias are set to ours. Our RRT* result is reported *before* and
*after* shortcut smoothing; OMPL's raw RRT* path is reported (its simplifier is not part of
RRT*).

Run: ``.venv/bin/python benchmarks/bench_planning.py [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np
from common import print_table, write_json

from zestnav.mapping.grid import GridMap
from zestnav.planning import CostField, PlannerConfig, grid_search, plan
from zestnav.planning import _kernels as K

START = (1.0, 1.0, math.pi / 4)
GOAL = (19.0, 19.0)
BUDGETS = (0.1, 0.5, 1.0)


def clutter_map(seed: int, size: int = 200, res: float = 0.1, target: float = 0.22) -> GridMap:
    """Random rectangles until ``target`` of the area is occupied; smooth CVaR and counts."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((size, size))
    while occ.mean() < target:
        cy, cx = rng.integers(0, size, 2)
        hy, hx = rng.integers(2, 14, 2)
        occ[max(0, cy - hy):cy + hy, max(0, cx - hx):cx + hx] = 1.0
        occ[:20, :20] = 0.0
        occ[-20:, -20:] = 0.0
    yy, xx = np.mgrid[0:size, 0:size] * res
    p = rng.uniform(0, 2 * np.pi, 4)
    cvar = 0.55 + 0.3 * np.sin(xx / 2.3 + p[0]) * np.cos(yy / 3.1 + p[1])
    count = 3.0 + 3.0 * np.sin(xx / 4.1 + p[2]) * np.sin(yy / 2.7 + p[3])
    return GridMap.from_arrays(res, (0.0, 0.0), cvar=cvar, count=count, occupancy=occ)


# ---------------------------------------------------------------------------------- ours
def run_ours(grid: GridMap, seed: int, cfg: PlannerConfig) -> dict:
    out = {}
    c0 = time.process_time()
    first = plan(grid, START, GOAL, cfg.replace(stop_at_first_solution=True, max_iterations=10**7,
                                                time_budget_s=5.0, smoothing_iterations=0), seed=seed)
    out["first_cpu_s"] = time.process_time() - c0 if first.ok else float("nan")
    out["first_s"] = first.time_s if first.ok else float("nan")
    out["first_iterations"] = first.iterations
    for b in BUDGETS:
        r = plan(grid, START, GOAL, cfg.replace(max_iterations=10**7, max_nodes=400_000, time_budget_s=b),
                 seed=seed)
        out[f"cost_{b}"] = r.cost if r.ok else float("inf")
        out[f"raw_{b}"] = r.cost_before_smoothing if r.ok else float("inf")
        out[f"iters_{b}"] = r.iterations
        out[f"time_{b}"] = r.time_s
    return out


# ---------------------------------------------------------------------------------- OMPL
def make_ompl(grid: GridMap, cfg: PlannerConfig):
    """Return ``solve(budget_s, seed, first_only) -> (cost, time_s, iterations)`` or raise ImportError."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    field = CostField.from_grid(grid, cfg)
    ctx, prm = field.ctx, field.prm
    seg = K.segment_cost
    x0, x1, y0, y1 = grid.extent_xy

    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, x0)
    bounds.setHigh(0, x1)
    bounds.setLow(1, y0)
    bounds.setHigh(1, y1)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    memo: dict = {}

    def seg_cost(s1, s2) -> float:
        key = (s1[0], s1[1], s2[0], s2[1])
        c = memo.get(key)
        if c is None:
            if len(memo) > 200_000:
                memo.clear()
            c = seg(ctx, prm, key[0], key[1], key[2], key[3])
            memo[key] = c
        return c

    valid = field.node_valid_grid()          # precomputed: a Python look-up per call
    h, w = valid.shape
    res = grid.resolution_m

    class Validity(ob.StateValidityChecker):
        def isValid(self, s):
            ix = int(math.floor((s[0] - x0) / res))
            iy = int(math.floor((s[1] - y0) / res))
            return 0 <= ix < w and 0 <= iy < h and bool(valid[iy, ix])

    class Motion(ob.MotionValidator):
        def checkMotion(self, s1, s2, *args):
            return seg_cost(s1, s2) >= 0.0

    class Objective(ob.OptimizationObjective):
        def stateCost(self, s):
            return ob.Cost(0.0)

        def motionCost(self, s1, s2):
            c = seg_cost(s1, s2)
            return ob.Cost(c if c >= 0.0 else math.inf)

    checker = Validity(si)
    mval = Motion(si)
    si.setStateValidityChecker(checker)
    si.setMotionValidator(mval)
    si.setup()
    keep = [checker, mval]

    def solve(budget_s: float, seed: int, first_only: bool):
        ou.RNG.setSeed(seed + 1)
        start = space.allocState()
        start[0], start[1] = START[0], START[1]
        goal = space.allocState()
        goal[0], goal[1] = GOAL
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(start, goal, cfg.goal_tolerance_m)
        obj = Objective(si)
        if first_only:
            obj.setCostThreshold(ob.Cost(math.inf))  # any solution satisfies -> stop at the first
        pdef.setOptimizationObjective(obj)
        planner = og.RRTstar(si)
        planner.setRange(cfg.step_m)
        planner.setGoalBias(cfg.goal_bias)
        planner.setProblemDefinition(pdef)
        planner.setup()
        keep.extend([obj, planner, pdef])
        t0 = time.perf_counter()
        planner.solve(budget_s)
        dt = time.perf_counter() - t0
        cost = float("inf")
        if pdef.hasExactSolution():
            path = pdef.getSolutionPath()
            pts = np.array([[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())])
            cost = field.path_cost(pts)
        return cost, dt, int(planner.numIterations())

    return solve, keep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one map, one seed")
    ap.add_argument("--maps", type=int, default=3)
    ap.add_argument("--seeds", type=int, default=2)
    args = ap.parse_args()
    n_maps, n_seeds = (1, 1) if args.quick else (args.maps, args.seeds)
    cfg = PlannerConfig()
    load = os.getloadavg()

    # warm up numba (compile or load the cache) outside the measurements
    warm = clutter_map(99)
    plan(warm, START, GOAL, cfg.replace(max_iterations=300))
    grid_search(warm, START, GOAL)

    ompl_note = None
    try:
        import ompl  # noqa: F401
    except Exception as exc:  # noqa: BLE001 - report exactly why the reference is missing
        ompl_note = f"ompl could not be imported: {type(exc).__name__}: {exc}"

    rows_raw = []
    for m in range(n_maps):
        grid = clutter_map(m)
        ref = grid_search(grid, START, GOAL)
        if not ref.ok:
            print(f"map {m}: grid search found no path ({ref.message}); skipped")
            continue
        solver = None
        if ompl_note is None:
            try:
                solver, _keep = make_ompl(grid, cfg)
            except Exception as exc:  # noqa: BLE001
                ompl_note = f"ompl set-up failed: {type(exc).__name__}: {exc}"
        for seed in range(n_seeds):
            ours = run_ours(grid, seed, cfg)
            rec = {"map": m, "seed": seed, "occupied": float(grid["occupancy"].mean()),
                   "grid_opt_cost": ref.cost, "grid_time_s": ref.time_s, "ours": ours}
            if solver is not None:
                o = {}
                c0 = time.process_time()
                c, dt, it = solver(5.0, seed, True)
                o["first_cpu_s"] = time.process_time() - c0 if math.isfinite(c) else float("nan")
                o["first_s"] = dt if math.isfinite(c) else float("nan")
                o["first_iterations"] = it
                for b in BUDGETS:
                    c, dt, it = solver(b, seed, False)
                    o[f"cost_{b}"] = c
                    o[f"iters_{b}"] = it
                    o[f"time_{b}"] = dt
                rec["ompl"] = o
            rows_raw.append(rec)

    def med(vals):
        vals = [v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]
        return statistics.median(vals) if vals else float("nan")

    rows = []
    summary = {}
    for who in ("ours", "ompl"):
        recs = [r for r in rows_raw if who in r]
        if not recs:
            continue
        s = {"first_path_s_median": med([r[who]["first_s"] for r in recs]),
             "first_path_s_max": max(r[who]["first_s"] for r in recs),
             "first_path_cpu_s_median": med([r[who]["first_cpu_s"] for r in recs]),
             "first_path_cpu_s_max": max(r[who]["first_cpu_s"] for r in recs)}
        for b in BUDGETS:
            s[f"found_{b}"] = sum(math.isfinite(r[who][f"cost_{b}"]) for r in recs)
            s[f"ratio_{b}_median"] = med([r[who][f"cost_{b}"] / r["grid_opt_cost"] for r in recs])
            s[f"ratio_{b}_max"] = max(r[who][f"cost_{b}"] / r["grid_opt_cost"] for r in recs)
            s[f"iterations_{b}_median"] = med([r[who][f"iters_{b}"] for r in recs])
            if who == "ours":
                s[f"raw_ratio_{b}_median"] = med([r[who][f"raw_{b}"] / r["grid_opt_cost"] for r in recs])
        summary[who] = s
        rows.append([("ZeST-Nav RRT* (numba, smoothed)" if who == "ours" else "OMPL RRT* (Python callbacks)"),
                     f"{s['first_path_s_median'] * 1e3:.1f} / {s['first_path_s_max'] * 1e3:.1f}",
                     f"{s['first_path_cpu_s_median'] * 1e3:.1f} / {s['first_path_cpu_s_max'] * 1e3:.1f}"]
                    + [f"{s[f'ratio_{b}_median']:.4f} (max {s[f'ratio_{b}_max']:.3f}; {s[f'found_{b}']}/{len(recs)} "
                       f"found; {s[f'iterations_{b}_median']:.0f} it)" for b in BUDGETS])
        if who == "ours":
            rows.append(["ZeST-Nav RRT* raw tree path", "", ""]
                        + [f"{s[f'raw_ratio_{b}_median']:.4f}" for b in BUDGETS])
    both = [r for r in rows_raw if "ompl" in r]
    if both:
        summary["ours_not_worse_than_ompl"] = {
            str(b): f"{sum(r['ours'][f'cost_{b}'] <= r['ompl'][f'cost_{b}'] for r in both)}/{len(both)}"
            for b in BUDGETS}
        summary["ours_raw_not_worse_than_ompl"] = {
            str(b): f"{sum(r['ours'][f'raw_{b}'] <= r['ompl'][f'cost_{b}'] for r in both)}/{len(both)}"
            for b in BUDGETS}
        summary["first_path_speedup_median"] = med([r["ompl"]["first_s"] / r["ours"]["first_s"] for r in both])
    print_table(f"RRT* on {n_maps} cluttered 200x200 maps x {n_seeds} seeds (cost / 16-connected A* optimum, "
                "median)", ["planner", "first path wall ms (median / max)", "first path CPU ms (median / max)"]
                + [f"cost ratio @ {b} s" for b in BUDGETS], rows)
    print(f"\nload average at start (1/5/15 min): {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} "
          f"on {os.cpu_count()} cores")
    print(f"\ngrid-search reference: A*, 16-connected, same footprint cost; median time "
          f"{med([r['grid_time_s'] for r in rows_raw]) * 1e3:.1f} ms")
    if both:
        print("runs where our smoothed cost <= OMPL's: "
              + ", ".join(f"{b} s: {v}" for b, v in summary["ours_not_worse_than_ompl"].items())
              + "; raw tree path: "
              + ", ".join(f"{b} s: {v}" for b, v in summary["ours_raw_not_worse_than_ompl"].items())
              + f"; first-path speed-up (median of OMPL/ours): {summary['first_path_speedup_median']:.0f}x")
    if ompl_note:
        print(f"\nOMPL: {ompl_note}")
    write_json("bench_planning", {"config": cfg.model_dump(), "budgets_s": BUDGETS, "start": START, "goal": GOAL,
                                  "grid_connectivity": 16, "ompl_note": ompl_note, "load_average": load,
                                  "summary": summary, "runs": rows_raw})


if __name__ == "__main__":
    main()
