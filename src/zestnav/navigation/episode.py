"""The simulated episode: a world, its sensors and robot, one navigator, one simulation clock.

:func:`run_episode` steps a simulation clock in integer ticks of ``sim.dt_s``; the camera,
LiDAR, control and the navigator's own periods are multiples of it, so an episode is a pure
function of (config, scenario, method, seed, episode index): no wall-clock quantity enters it
(the RRT* budget is iterations only in sim-clock mode, every random stream is seeded from
:func:`episode_seeds`). Methods compared on the same (seed, scenario, episode) see the same
world, the same sensor noise streams and the same oracle noise streams.
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from zestnav.errors import InputError
from zestnav.navigation.methods import get_method

__all__ = ["EpisodeResult", "EpisodeRecord", "episode_seeds", "check_noise_replicate", "run_episode", "SCENARIOS",
           "make_scenario_world", "pose_to_T", "Outcome"]

#: Scenario names accepted by ``zest bench nav`` (the world generator kinds of zestnav.sim).
SCENARIOS = ("outdoor", "indoor", "mud_trap", "grass_passage", "easy")

Outcome = Literal["success", "collision", "hazard", "timeout"]


def check_noise_replicate(noise_replicate: Any) -> int:
    """``noise_replicate`` as an ``int`` (:func:`episode_seeds`).

    Raises
    ------
    InputError
        Not an integer >= 0 (a bool, a fraction, a negative number).
    """
    if isinstance(noise_replicate, bool) or int(noise_replicate) != noise_replicate or noise_replicate < 0:
        raise InputError(f"noise_replicate: expected an integer >= 0, got {noise_replicate!r}")
    return int(noise_replicate)


def episode_seeds(seed: int, scenario: str, episode: int, noise_replicate: int = 0) -> dict[str, int]:
    """Independent seeds for one episode, derived from ``(seed, scenario, episode)`` only.

    ``world`` picks the world; ``lidar``, ``oracle``, ``path_oracle`` and ``nav`` seed the
    sensor noise, the oracle noise and the planner/controller. The scenario enters through a
    CRC32 of its name (stable across machines and Python runs, unlike ``hash``).

    ``noise_replicate`` > 0 keeps the world and draws every other stream afresh from
    ``(seed, scenario, episode, noise_replicate)``: the same world with independent noise (how much of
    a comparison between two runs is chance). 0 gives the seeds of every earlier run.

    Raises
    ------
    InputError
        A negative ``noise_replicate``.
    """
    noise_replicate = check_noise_replicate(noise_replicate)
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, zlib.crc32(scenario.encode()), int(episode)])
    w, lidar, oracle, path_oracle, nav = (int(x) for x in ss.generate_state(5, dtype=np.uint32))
    if noise_replicate:
        rs = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, zlib.crc32(scenario.encode()), int(episode),
                                     int(noise_replicate)])
        lidar, oracle, path_oracle, nav = (int(x) for x in rs.generate_state(4, dtype=np.uint32))
    return {"world": w, "lidar": lidar, "oracle": oracle, "path_oracle": path_oracle, "nav": nav}


def pose_to_T(state: NDArray[np.float64]) -> NDArray[np.float64]:
    """Planar pose (x, y, psi) → 4x4 ``T_map_base`` (z = 0)."""
    x, y, psi = (float(v) for v in state)
    c, s = np.cos(psi), np.sin(psi)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[0, 3], T[1, 3] = x, y
    return T


def _mount_T(xyz: Any, rpy: Any) -> NDArray[np.float64]:
    from zestnav.sim import pose_from_xyz_rpy

    return pose_from_xyz_rpy(xyz, rpy)


def make_scenario_world(scenario: str, world_seed: int, config: Any = None) -> Any:
    """The world of a scenario for a seed (``zestnav.sim.make_world``)."""
    from zestnav.sim import make_world

    if scenario not in SCENARIOS:
        raise InputError(f"scenario: unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}")
    if config is None:
        return make_world(scenario, seed=world_seed)
    return make_world(scenario, seed=world_seed, config=config.sim.world, robot=config.robot)


@dataclass(frozen=True)
class EpisodeResult:
    """Outcome and metrics of one episode (what the benchmark tables aggregate).

    ``time_s`` and ``path_length_m`` are simulated time and driven distance until the episode
    ended; ``wall_s`` is the CPU wall time it took (reported separately, never in results that
    must be reproducible); ``noise_replicate`` the noise replicate it was run with
    (:func:`episode_seeds`; in :meth:`to_dict` only when not 0). ``hazard_terrain`` names the hazard terrain the
    footprint entered (``"water"``, ``"mud/water"``; empty unless the outcome is ``"hazard"``) and ``stalled`` marks a
    timeout ended by ``navigation.stuck_timeout_s`` without progress rather than by ``sim.episode_timeout_s``; both are
    in :meth:`to_dict` only when set (records written before session 39 carry them only in ``message``).
    ``status_s`` is the simulated time spent under each navigator status (:class:`NavStep`'s ``status``:
    ``"tracking"``, ``"no_path"``, ``"vetoed"``, ``"looking"``, ...) and ``tier_s`` under each planning tier
    (``"strict"``, ``"relaxed"``, ...), seconds; each sums to ``time_s``, plus the last step ``sim.dt_s`` when a
    collision, a hazard or a stall ended the episode during it (``zest bench time`` reads them).
    """

    scenario: str
    method: str
    episode: int
    seed: int
    outcome: Outcome
    time_s: float
    path_length_m: float
    n_queries: int
    n_answers: int
    tokens: int
    n_replans: int
    n_plan_failures: int
    min_goal_distance_m: float
    wall_s: float
    message: str = ""
    noise_replicate: int = 0
    hazard_terrain: str = ""
    stalled: bool = False
    status_s: dict[str, float] = field(default_factory=dict)
    tier_s: dict[str, float] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """Whether the goal was reached."""
        return self.outcome == "success"

    def to_dict(self, include_wall: bool = False) -> dict[str, Any]:
        """JSON-ready dict (``wall_s`` only when asked)."""
        d = {k: getattr(self, k) for k in ("scenario", "method", "episode", "seed", "outcome", "time_s",
                                           "path_length_m", "n_queries", "n_answers", "tokens", "n_replans",
                                           "n_plan_failures", "min_goal_distance_m", "message")}
        d["time_s"] = round(float(d["time_s"]), 6)
        d["path_length_m"] = round(float(d["path_length_m"]), 6)
        d["min_goal_distance_m"] = round(float(d["min_goal_distance_m"]), 6)
        if self.noise_replicate:
            d["noise_replicate"] = int(self.noise_replicate)
        if self.hazard_terrain:
            d["hazard_terrain"] = str(self.hazard_terrain)
        if self.stalled:
            d["stalled"] = True
        if self.status_s:
            d["status_s"] = {k: round(float(v), 6) for k, v in sorted(self.status_s.items())}
        if self.tier_s:
            d["tier_s"] = {k: round(float(v), 6) for k, v in sorted(self.tier_s.items())}
        if include_wall:
            d["wall_s"] = round(float(self.wall_s), 3)
        return d


@dataclass
class EpisodeRecord:
    """What the per-episode figure needs (kept only when ``record=True``).

    ``marked_image`` and ``labels`` are the last image sent to the oracle and its regions;
    ``answer_values`` are the values of the last answer fused, one per region of ``answer_labels``, the
    regions of the image that answer was for (with an answer in flight, an earlier image than
    ``labels``': pair the values with ``answer_labels``, never with ``labels``).
    """

    world: Any
    trajectory: NDArray[np.float64]
    paths: list[tuple[float, NDArray[np.float64]]] = field(default_factory=list)
    grid: Any = None
    marked_image: NDArray[np.uint8] | None = None
    camera_rgb: NDArray[np.uint8] | None = None
    answer_values: NDArray[np.float64] | None = None
    labels: NDArray[np.int32] | None = None
    answer_labels: NDArray[np.int32] | None = None
    frames: list[dict[str, Any]] = field(default_factory=list)


def _make_oracle(config: Any, world: Any, seed: int, backend: str | None) -> Any:
    """The region oracle of ``config.oracle`` (``backend`` overrides its choice); non-sim backends
    answer on the rendered marked images exactly as the simulated one does."""
    from zestnav.oracle import make_oracle

    ocfg = config.oracle if backend is None else config.oracle.replace(backend=backend)
    return make_oracle(ocfg, class_traversability=world.class_traversability(), seed=seed)


def run_episode(
    scenario: str,
    method: str,
    *,
    seed: int = 0,
    episode: int = 0,
    config: Any = None,
    world: Any = None,
    oracle_backend: str | None = None,
    record: bool = False,
    frame_period_s: float | None = None,
    on_step: Callable[[float, NDArray[np.float64], Any, Any], None] | None = None,
    noise_replicate: int = 0,
) -> tuple[EpisodeResult, EpisodeRecord | None]:
    """Run one closed-loop episode on a simulation clock.

    Parameters
    ----------
    scenario : str
        World kind (:data:`SCENARIOS`); ignored for world generation when ``world`` is given.
    method : str
        Navigation method (see :mod:`zestnav.navigation.methods`).
    seed, episode : int
        Select the world and every random stream (:func:`episode_seeds`).
    config : ZestConfig, optional
    world : World, optional
        Use this world instead of generating one.
    oracle_backend : {"sim", "openai", "replay"}, optional
        Default ``config.oracle.backend``. Non-sim backends see the rendered marked images; the
        CoNVOI-style method sends its drawn candidates to the same backend
        (:func:`~zestnav.navigation.convoi.make_path_choice_oracle`; it has no ``replay``).
    record : bool
        Keep what the per-episode figure needs (trajectory, paths, final grid, last marked image).
    frame_period_s : float, optional
        With ``record``, also keep a snapshot every this many simulated seconds (animation).
    on_step : callable, optional
        ``on_step(t_s, state, nav_step, navigator)`` after every control tick: the simulated time,
        the pose ``(x, y, psi)`` (a copy), the :class:`~zestnav.navigation.navigator.NavStep` and
        the navigator itself (read its ``grid``, ``relaxed_grid``, ``tier``, ``plan_status`` and
        ``stats``; do not change it). For traces and diagnostics; an exception it raises ends
        the episode and propagates.
    noise_replicate : int
        0 (default): the random streams of ``(seed, scenario, episode)``; > 0: the same world with
        independent sensor, oracle and planner noise (:func:`episode_seeds`).

    Returns
    -------
    (EpisodeResult, EpisodeRecord or None)

    Raises
    ------
    ConfigError
        The oracle backend cannot serve the method (``convoi`` with ``replay``), or is not configured.
    InputError
        A negative ``noise_replicate``.
    """
    from zestnav.config import ZestConfig
    from zestnav.navigation.convoi import make_path_choice_oracle
    from zestnav.navigation.navigator import ZestNavigator
    from zestnav.sim import Lidar, Robot
    from zestnav.sim.render import CameraRenderer, T_base_optical_from_config, camera_from_config
    from zestnav.sim.robot import footprint_classes, reached_goal

    t_wall = time.perf_counter()
    cfg = config if config is not None else ZestConfig()
    spec = get_method(method)
    seeds = episode_seeds(seed, scenario, episode, noise_replicate)
    if world is None:
        world = make_scenario_world(scenario, seeds["world"], cfg)
    sim = cfg.sim
    nav = cfg.navigation
    dt = sim.dt_s

    def ticks(period: float) -> int:
        return max(1, int(round(period / dt)))

    k_cam, k_lidar, k_ctrl = ticks(nav.camera_period_s), ticks(nav.lidar_period_s), ticks(nav.control_period_s)
    n_max = int(np.ceil(sim.episode_timeout_s / dt))
    k_stuck = ticks(nav.stuck_timeout_s)

    camera = camera_from_config(sim.camera)
    T_base_optical = T_base_optical_from_config(sim.camera)
    lidar_cfg = sim.lidar.replace(points_per_ring=nav.budget.lidar_points_per_ring)
    T_base_lidar = _mount_T(lidar_cfg.mount_xyz_m, lidar_cfg.mount_rpy_rad)
    lidar = Lidar(lidar_cfg)
    renderer = CameraRenderer(camera, sim.camera)
    robot = Robot(cfg.robot, sim.robot)
    rng_lidar = np.random.default_rng(seeds["lidar"])

    oracle = _make_oracle(cfg, world, seeds["oracle"], oracle_backend) if spec.fusion != "none" else None
    path_oracle = (make_path_choice_oracle(cfg, world.class_traversability(), seeds["path_oracle"], oracle_backend)
                   if spec.grid == "convoi" else None)
    gt_grid = None
    if spec.grid == "ground_truth":
        gt_grid = world.ground_truth_grid(cfg.mapping.resolution_m, sigmas=sim.world.ground_truth_sigmas,
                                          count=sim.world.ground_truth_count)
        # the upper bound knows what is impassable: hazards (mud, water) are obstacles like solids
        if "hazard" in gt_grid:
            gt_grid = gt_grid.with_layers(occupancy=np.maximum(gt_grid["occupancy"], gt_grid["hazard"]))
    navigator = ZestNavigator(cfg, oracle, camera, T_base_optical, T_base_lidar, method=spec,
                              goal_xy=world.goal[:2], ground_truth_grid=gt_grid, path_oracle=path_oracle,
                              bounds_xy=world.extent_xy, seed=seeds["nav"])

    state = np.array(world.start, dtype=np.float64)
    traj = [state.copy()]
    rec = EpisodeRecord(world=world, trajectory=np.empty((0, 3))) if record else None
    k_frame = ticks(frame_period_s) if (record and frame_period_s) else 0
    length = 0.0
    outcome: Outcome = "timeout"
    hazard_terrain, stalled = "", False
    # simulated time under each status and tier: the step's status holds until the next control tick
    status_ticks: dict[str, int] = {}
    tier_ticks: dict[str, int] = {}
    status, tier = "tracking", "strict"
    message = ""
    command = np.zeros(2)
    last_path_id = None
    min_goal = float(np.hypot(*(world.goal[:2] - state[:2])))
    anchor_xy, anchor_k = state[:2].copy(), 0
    last_scan = None
    k = 0
    try:
        for k in range(n_max + 1):
            t = k * dt
            if reached_goal(state, world):
                outcome = "success"
                break
            T_mb = pose_to_T(state)
            sense = spec.grid != "ground_truth"  # the upper bound plans on the true map: no sensing needed
            if sense and k % k_lidar == 0:
                pts = lidar.scan(world, T_mb @ T_base_lidar, rng_lidar)
                navigator.on_scan(t, pts, T_mb)
                last_scan = pts
            if sense and k % k_cam == 0:
                T_mo = T_mb @ T_base_optical
                frame = renderer.render(world, T_mo)
                depth = np.where(np.asarray(frame.depth) <= nav.depth_max_range_m, frame.depth, np.nan)
                p_opt = camera.depth_to_points(depth, stride=nav.depth_stride_px)
                p_map = p_opt @ T_mo[:3, :3].T + T_mo[:3, 3]
                navigator.on_scan(t, p_map, T_mb, T_base_sensor=T_base_optical)
                if nav.label_depth_stride_px is not None and nav.label_depth_stride_px != nav.depth_stride_px:
                    # the points given the answer's values: the depth image at its own stride
                    p_opt = camera.depth_to_points(depth, stride=nav.label_depth_stride_px)
                    p_map = p_opt @ T_mo[:3, :3].T + T_mo[:3, 3]
                if nav.label_lidar_points and last_scan is not None:
                    # the scan captured with the image (same tick when the periods are multiples)
                    labelled = np.vstack([p_map, last_scan])
                    navigator.on_image(t, frame.rgb, T_mb, labelled, frame.class_ids, depth=frame.depth)
                else:
                    # the labelled points come from this depth image, so the labels need no occlusion test; the
                    # depth image goes along only when the navigator reads it (the blind-view check, the region split)
                    navigator.on_image(t, frame.rgb, T_mb, p_map, frame.class_ids,
                                       depth=frame.depth if navigator.needs_depth_image else None)
                if rec is not None:
                    rec.camera_rgb = frame.rgb
            if k % k_ctrl == 0:
                out = navigator.step(t, state)
                command = out.command
                status, tier = str(out.status), str(navigator.tier)
                if on_step is not None:
                    on_step(t, state.copy(), out, navigator)
                if rec is not None and out.path is not None and id(out.path) != last_path_id:
                    rec.paths.append((t, np.array(out.path)))
                    last_path_id = id(out.path)
            if rec is not None and k_frame and k % k_frame == 0:
                rec.frames.append({"t": t, "state": state.copy(), "path": None if navigator.path is None
                                   else np.array(navigator.path), "grid": navigator.grid,
                                   "trajectory": np.array(traj)})
            if k == n_max:
                break
            res = robot.step(state, command, dt, world)
            status_ticks[status] = status_ticks.get(status, 0) + 1
            tier_ticks[tier] = tier_ticks.get(tier, 0) + 1
            length += float(res.distance_m)
            state = np.asarray(res.state, dtype=np.float64)
            traj.append(state.copy())
            min_goal = min(min_goal, float(np.hypot(*(world.goal[:2] - state[:2]))))
            if res.event == "collision":
                outcome, message = "collision", f"collision at ({state[0]:.2f}, {state[1]:.2f}), t={t:.1f}s"
                break
            if res.event == "hazard":
                ids = footprint_classes(world, state, robot.samples)
                names = sorted({world.terrains[int(c)].name for c in np.unique(ids)
                                if int(c) in world.terrains and world.terrains[int(c)].hazard})
                hazard_terrain = '/'.join(names)
                outcome, message = "hazard", (f"stuck in {hazard_terrain or 'a hazard'} at ({state[0]:.2f}, "
                                              f"{state[1]:.2f}), t={t:.1f}s")
                break
            if np.hypot(*(state[:2] - anchor_xy)) > 0.5:
                anchor_xy, anchor_k = state[:2].copy(), k
            elif k - anchor_k >= k_stuck:
                outcome, message = "timeout", f"no progress for {nav.stuck_timeout_s:g}s at t={t:.1f}s"
                stalled = True
                break
        else:
            pass
        if outcome == "timeout" and not message:
            message = f"goal not reached in {sim.episode_timeout_s:g}s"
    finally:
        navigator.close()
    t_end = min(k, n_max) * dt
    st = navigator.stats
    result = EpisodeResult(
        scenario=scenario, method=spec.name, episode=int(episode), seed=int(seed), outcome=outcome,
        time_s=float(t_end), path_length_m=float(length), n_queries=st.n_queries, n_answers=st.n_answers,
        tokens=st.tokens, n_replans=st.n_replans, n_plan_failures=st.n_plan_failures,
        min_goal_distance_m=min_goal, wall_s=time.perf_counter() - t_wall, message=message,
        noise_replicate=int(noise_replicate), hazard_terrain=hazard_terrain, stalled=stalled,
        status_s={k: n * dt for k, n in status_ticks.items()}, tier_s={k: n * dt for k, n in tier_ticks.items()})
    if rec is not None:
        if rec.camera_rgb is None:
            rec.camera_rgb = renderer.render(world, pose_to_T(state) @ T_base_optical).rgb
        rec.trajectory = np.array(traj)
        full = navigator.full_grid()
        rec.grid = full if full is not None else navigator.grid
        rec.marked_image = navigator.last_marked_image
        rec.answer_values = navigator.last_answer_values
        rec.labels = navigator.last_labels
        rec.answer_labels = navigator.last_answer_labels
        if navigator.path is not None and (not rec.paths or rec.paths[-1][1] is not navigator.path):
            rec.paths.append((t_end, np.array(navigator.path)))
        rec.frames = rec.frames
    return result, rec
