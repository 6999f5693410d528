"""The closed ZeST loop as one reusable component (paper Fig. 1; DESIGN §1).

:class:`ZestNavigator` is sensor-agnostic: whatever drives it (the simulator's episode runner,
a ROS node, a bag player) calls

- :meth:`ZestNavigator.on_scan` with each range scan (map frame points and the pose at capture),
- :meth:`ZestNavigator.on_image` with each camera image, the pose and the points captured with it,
- :meth:`ZestNavigator.step` at the control rate, which polls the asynchronous oracle, fuses the
  answers that have *arrived by then* with the points and pose captured with their image, rebuilds
  the 2-D grid, replans (periodically, and at once when the current path turns invalid on a new
  grid) and runs MPPI.

All times are the caller's clock in seconds. With ``oracle.queries.clock = "sim"`` the oracle's
latency passes in that clock: an answer to an image captured at ``t`` with latency ``L`` is
fused at the first :meth:`step` with ``time_s >= t + L``, never earlier.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from zestnav.errors import InputError
from zestnav.mapping.grid import GridMap
from zestnav.navigation.config import NavigatorConfig
from zestnav.navigation.convoi import (
    PathChoiceOracle,
    PathChoiceRequest,
    candidate_arcs,
    draw_candidates,
    project_paths,
)
from zestnav.navigation.grid_rules import (
    SHADOW_MAX_MEAN,
    VEGETATION_REACH_M,
    clamp_goal_to_grid,
    connected_to,
    cvar_margin,
    denoise_lethal_islands,
    disc_mask,
    fill_unobserved,
    hazard_prior,
    inferred_cells,
    nearest_hazard_shadow,
    obstacle_shadow,
    release_vegetation_veto,
    soft_cvar_margin,
    supported_lethal,
    within_m,
)
from zestnav.navigation.last_value import LastValueLayer
from zestnav.navigation.methods import MethodSpec, get_method
from zestnav.navigation.outline_checks import body_window, command_enters_lethal, rect_mask, swept_onto_lethal
from zestnav.navigation.policy import make_query_policy
from zestnav.validation import as_float_array, as_pose2d, as_transform

__all__ = ["ZestNavigator", "NavStep", "NavigatorStats", "ImageContext", "FusionRecord", "is_blind_view",
           "path_heading_error"]

#: Count claimed by grids that carry no epistemic uncertainty (geometric / CoNVOI baselines).
SATURATED_COUNT = 1000.0
# the fallback tiers, in the order they are tried when the strict grid has no path (``ZestNavigator._replan``)
_FALLBACK_TIERS = ("relaxed", "tight", "uninferred", "squeeze", "far_label", "unshadowed")
# the same with unshadowed_shortcut_ratio on: the grid without the hazard shadow's guesses first
_FALLBACK_TIERS_UNSHADOWED_FIRST = ("unshadowed",) + tuple(t for t in _FALLBACK_TIERS if t != "unshadowed")


@dataclass(frozen=True, eq=False)
class ImageContext:
    """What was captured with an image; travels through the oracle untouched (DESIGN §1).

    Attributes
    ----------
    capture_time_s : float
    T_map_base : (4, 4) float
        Robot pose at capture.
    T_map_optical : (4, 4) float
        Camera optical frame pose at capture.
    points_map : (N, 3) float
        Points captured with the image (map frame), to which the answer's values are given.
    labels : (H, W) int32 or None
        Region label image of the query (None for a path-choice query).
    paths_map : (K, M, 3) float or None
        Candidate paths of a path-choice query (CoNVOI-style), map frame.
    image_index : int
    depth : (H, W) float or None
        Depth image (optical z, metres) captured with the image: points hidden behind the
        surface it saw get no value (``point_values_from_labels``'s occlusion check).
    """

    capture_time_s: float
    T_map_base: NDArray[np.float64]
    T_map_optical: NDArray[np.float64]
    points_map: NDArray[np.float64]
    labels: NDArray[np.int32] | None = None
    paths_map: NDArray[np.float64] | None = None
    image_index: int = 0
    depth: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class FusionRecord:
    """One fused (or rejected) oracle answer: when it was captured, arrived and was used."""

    request_id: str
    capture_time_s: float
    arrival_time_s: float
    fused_time_s: float
    n_points: int
    error: str | None = None


@dataclass
class NavigatorStats:
    """Counters of one navigator's life (read them; the navigator updates them).

    ``tier_plans`` counts the plans adopted from each fallback tier (keys ``relaxed``, ``tight``,
    ``uninferred``, ``squeeze``, ``far_label``); ``n_relaxed_plans``, ``n_tight_plans``,
    ``n_uninferred_plans``, ``n_squeeze_plans`` and ``n_far_label_plans`` read it.
    """

    n_images: int = 0
    n_queries: int = 0
    n_blind_images: int = 0
    n_answers: int = 0
    n_failed_answers: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    n_scans: int = 0
    n_grids: int = 0
    n_replans: int = 0
    n_invalid_path_replans: int = 0
    n_plan_failures: int = 0
    n_grid_search_fallbacks: int = 0
    n_escapes: int = 0
    tier_plans: dict[str, int] = field(default_factory=lambda: dict.fromkeys(_FALLBACK_TIERS, 0))
    n_kept_paths: int = 0
    #: cells of the collision monitor made lethal in the fallback tiers' grids (fallback_monitor_cells_m), summed
    #: over the grids built
    n_monitor_cells: int = 0
    n_command_vetoes: int = 0
    n_veto_backoffs: int = 0
    #: escape manoeuvres (escape_after_s) searched, those found and driven, and those the monitor cut short
    n_escape_searches: int = 0
    n_escape_manoeuvres: int = 0
    n_escape_aborts: int = 0
    n_relaxed_shortcuts: int = 0
    #: plans on the grid without the hazard shadow taken instead of a long strict detour (unshadowed_shortcut_ratio)
    n_unshadowed_shortcuts: int = 0
    #: test plans of the relaxed and unshadowed shortcuts, taken or not; not counted in n_replans
    n_shortcut_probes: int = 0
    n_rotations: int = 0
    #: control ticks held by the look-before-entering check (unseen_check_m), and its releases after unseen_wait_s
    n_unseen_holds: int = 0
    n_unseen_releases: int = 0
    #: looks along a bank (bank_scan_m) started, and the control ticks spent in them
    n_bank_scans: int = 0
    n_scan_ticks: int = 0
    plan_statuses: dict[str, int] = field(default_factory=dict)
    fusions: list[FusionRecord] = field(default_factory=list)
    uncertain_fractions: list[float] = field(default_factory=list)

    @property
    def tokens(self) -> int:
        """Prompt + completion tokens (reported by the backend, or estimated)."""
        return self.prompt_tokens + self.completion_tokens

    @property
    def n_relaxed_plans(self) -> int:
        """Plans adopted from the relaxed tier (fallbacks and shortcuts): ``tier_plans["relaxed"]``."""
        return self.tier_plans["relaxed"]

    @property
    def n_tight_plans(self) -> int:
        """Plans adopted from the tight tier: ``tier_plans["tight"]``."""
        return self.tier_plans["tight"]

    @property
    def n_uninferred_plans(self) -> int:
        """Plans adopted from the uninferred tier: ``tier_plans["uninferred"]``."""
        return self.tier_plans["uninferred"]

    @property
    def n_squeeze_plans(self) -> int:
        """Plans adopted from the squeeze tier: ``tier_plans["squeeze"]``."""
        return self.tier_plans["squeeze"]

    @property
    def n_far_label_plans(self) -> int:
        """Plans adopted from the far-label tier: ``tier_plans["far_label"]``."""
        return self.tier_plans["far_label"]


@dataclass(frozen=True, eq=False)
class NavStep:
    """Result of :meth:`ZestNavigator.step`.

    Attributes
    ----------
    command : (2,) float
        ``(v, omega)`` in m/s and rad/s.
    path : (M, 3) float or None
        Current reference path (map frame) or None when there is none.
    rollout : (N+1, 3) float or None
        MPPI's optimal predicted states, when the controller ran.
    replanned : bool
        Whether a new plan was computed in this step.
    status : str
        ``"tracking"``, ``"no_path"`` (recovery: turn in place to look around), ``"waiting"``
        (CoNVOI-style: no path chosen yet), ``"goal"`` (within tolerance: stop), ``"vetoed"``
        (the collision monitor, ``navigation.command_check_s``, replaced the controller's command
        by a turn in place or a stop), ``"rotating"`` (``navigation.rotate_to_path_rad``: turning in
        place to face the path before driving along it), ``"looking"`` (``navigation.unseen_check_m``: held
        before unlabelled ground, standing or turning towards the path), ``"backing"``
        (``navigation.veto_backoff_after_s``: a vetoed robot without progress backs off), ``"scanning"``
        (``navigation.bank_scan_m``: turning in place to look along a hazard's edge, or waiting for the answer),
        ``"escaping"`` (``navigation.escape_after_s``: a vetoed robot without progress drives a searched
        sequence of small moves until it faces its path).
    """

    command: NDArray[np.float64]
    path: NDArray[np.float64] | None
    rollout: NDArray[np.float64] | None
    replanned: bool
    status: str


def is_blind_view(depth: ArrayLike, near_m: float, fraction: float = 0.5) -> bool:
    """Whether a camera's view is blocked right in front of it (inside vegetation, against a wall).

    Parameters
    ----------
    depth : (H, W) array_like
        Depth image, metres (optical z); NaN, inf or non-positive = no return (open sky counts as open).
    near_m : float
        A pixel is blocked when its depth is finite, positive and below this (> 0).
    fraction : float, default 0.5
        The view is blind when more than this fraction of all pixels is blocked, in (0, 1].

    Returns
    -------
    bool

    Raises
    ------
    InputError
        ``depth`` not 2-D or empty; ``near_m`` or ``fraction`` out of range.
    """
    d = np.asarray(depth, dtype=np.float64)
    if d.ndim != 2 or d.size == 0:
        raise InputError(f"depth: expected a non-empty (H, W) image, got shape {d.shape}")
    if not np.isfinite(near_m) or near_m <= 0:
        raise InputError(f"near_m: must be a positive finite number, got {near_m!r}")
    if not 0 < fraction <= 1:
        raise InputError(f"fraction: expected a value in (0, 1], got {fraction!r}")
    with np.errstate(invalid="ignore"):
        blocked = np.isfinite(d) & (d > 0) & (d < near_m)
    return bool(np.count_nonzero(blocked) > fraction * d.size)


def _arc_lengths(xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cumulative arc length ``(M,)`` along an ``(M, 2+)`` polyline's (x, y), starting at 0, metres."""
    xy = np.asarray(xy)
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xy[:, 0]), np.diff(xy[:, 1])))])


def _path_length_m(path: NDArray[np.float64]) -> float:
    """Length of a path's (x, y) polyline, metres."""
    return float(_arc_lengths(path)[-1])


def path_heading_error(path: ArrayLike, state: ArrayLike, lookahead_m: float) -> float:
    """Heading error to the path point ``lookahead_m`` along the path past its point nearest the robot.

    Parameters
    ----------
    path : (M, 2+) array_like
        Path in the map frame (x, y first), M >= 1.
    state : (3,) array_like
        Robot pose (x, y, psi) in the map frame.
    lookahead_m : float
        Arc length past the nearest path point (> 0), metres.

    Returns
    -------
    float
        ``atan2`` bearing of that point minus ``psi``, wrapped to [-pi, pi), radians; 0 when the
        point is within 0.2 m of the robot (nothing to face).

    Raises
    ------
    InputError
        Bad path, state or lookahead.
    """
    p = as_float_array(path, "path")
    if p.ndim != 2 or p.shape[0] < 1 or p.shape[1] < 2:
        raise InputError(f"path: expected shape (M, 2+) with M >= 1, got {p.shape}")
    s = as_pose2d(state, "state")
    if not np.isfinite(lookahead_m) or lookahead_m <= 0:
        raise InputError(f"lookahead_m: must be a finite number > 0, got {lookahead_m!r}")
    d = _path_point_ahead(p[:, :2], s, lookahead_m) - s[:2]
    if np.hypot(*d) < 0.2:
        return 0.0
    return float((np.arctan2(d[1], d[0]) - s[2] + np.pi) % (2.0 * np.pi) - np.pi)


def _path_point_ahead(xy: NDArray[np.float64], state: NDArray[np.float64], lookahead_m: float) -> NDArray[np.float64]:
    """The point of the path ``xy`` (M, 2) ``lookahead_m`` along it past its point nearest ``state`` (or its end)."""
    i = int(np.argmin(np.hypot(xy[:, 0] - state[0], xy[:, 1] - state[1])))
    j = min(i + int(np.searchsorted(_arc_lengths(xy[i:]), lookahead_m)), xy.shape[0] - 1)
    return xy[j]


class ZestNavigator:
    """The ZeST navigation loop: oracle → NIG voxel map → grid → RRT* → MPPI.

    Parameters
    ----------
    config : ZestConfig
        The whole configuration (sections ``navigation``, ``mapping``, ``risk``, ``planning``,
        ``control``, ``robot``, ``segmentation`` are read).
    oracle : Oracle, AsyncOracle or None
        A region oracle (``zestnav.oracle``) for the map-based methods; wrapped in an
        ``AsyncOracle`` with the configured clock unless it already is one. Not needed by
        ``geometric`` / ``ground_truth``.
    camera : PinholeCamera or None
        Intrinsics of the images given to :meth:`on_image`.
    T_base_optical : (4, 4) array_like or None
        Camera optical frame in base_link.
    T_base_lidar : (4, 4) array_like or None
        Range sensor frame in base_link (origin of the scans' rays).
    method : str or MethodSpec
        ``zest`` (default), ``geometric``, ``convoi``, ``ground_truth``, ``zest_last_value``,
        ``zest_no_count``, ``zest_no_speed``, ``zest_gt_masks`` (see :mod:`zestnav.navigation.methods`).
    goal_xy : (2,) array_like, optional
        Goal position in the map frame (or call :meth:`set_goal`).
    segmenter : Segmenter, optional
        Default ``make_segmenter(config.segmentation)``.
    ground_truth_grid : GridMap, optional
        The true traversability grid; required by ``ground_truth``.
    path_oracle : PathChoiceOracle, optional
        Required by ``convoi``.
    bounds_xy : (x_min, x_max, y_min, y_max), optional
        Operating area (geofence): grid cells outside it are obstacles for planning and control.
    seed : int
        Seeds the planner and the controller (deterministic given the inputs).

    Raises
    ------
    InputError
        A method's required collaborator is missing, or a transform is not rigid.
    """

    def __init__(
        self,
        config: Any,
        oracle: Any = None,
        camera: Any = None,
        T_base_optical: ArrayLike | None = None,
        T_base_lidar: ArrayLike | None = None,
        *,
        method: str | MethodSpec = "zest",
        goal_xy: ArrayLike | None = None,
        segmenter: Any = None,
        ground_truth_grid: GridMap | None = None,
        path_oracle: PathChoiceOracle | None = None,
        bounds_xy: ArrayLike | None = None,
        seed: int = 0,
    ) -> None:
        from zestnav.control import MPPI
        from zestnav.mapping import VoxelMap

        self.config = config
        self.nav: NavigatorConfig = config.navigation
        self.clock: str = config.oracle.queries.clock
        self.max_in_flight: int = config.oracle.queries.max_in_flight
        self.method = get_method(method)
        self.seed = int(seed)
        self.camera = camera
        self.T_base_optical = None if T_base_optical is None else as_transform(T_base_optical, "T_base_optical")
        self.T_base_lidar = np.eye(4) if T_base_lidar is None else as_transform(T_base_lidar, "T_base_lidar")
        m = self.method
        if m.grid == "ground_truth" and ground_truth_grid is None:
            raise InputError("ground_truth_grid: the 'ground_truth' method needs the true traversability grid")
        if m.grid == "convoi" and path_oracle is None:
            raise InputError("path_oracle: the 'convoi' method needs a path-choice oracle")
        if m.uses_oracle and (camera is None or self.T_base_optical is None):
            raise InputError(f"camera / T_base_optical: method {m.name!r} queries images and needs both")
        if m.fusion != "none" and oracle is None:
            raise InputError(f"oracle: method {m.name!r} fuses oracle answers and needs an oracle")
        self.ground_truth_grid = ground_truth_grid
        self.bounds_xy = None
        if bounds_xy is not None:
            b = np.asarray(bounds_xy, dtype=np.float64).reshape(-1)
            if b.shape != (4,) or not np.isfinite(b).all() or b[1] <= b[0] or b[3] <= b[2]:
                raise InputError(f"bounds_xy: expected finite (x_min, x_max, y_min, y_max), got {bounds_xy!r}")
            self.bounds_xy = b
        self.path_oracle = path_oracle
        mcfg = config.mapping
        if self.nav.veto_min_observations is not None:
            mcfg = mcfg.replace(obstacle_min_observations=self.nav.veto_min_observations)
        self.voxels = VoxelMap(mcfg)
        self.last_values = LastValueLayer(config.mapping.resolution_m) if m.fusion == "last_value" else None
        self._async = None
        if m.fusion != "none":
            self._async = self._wrap_oracle(oracle)
        self.segmenter = segmenter
        if m.fusion != "none" and segmenter is None:
            from zestnav.perception.segmentation import make_segmenter

            self.segmenter = make_segmenter(config.segmentation)
        self.policy = make_query_policy(self.nav.query_policy)
        self.planner_config = self._planner_config()
        self.mppi = MPPI(self._mppi_config(), config.robot, self.planner_config, seed=self.seed)
        self.relaxed_planner_config = self._with_rotation_scale(
            self.planner_config.replace(footprint_scale=self.nav.relaxed_footprint_scale))
        self.tight_planner_config = (None if self.nav.tight_footprint_scale is None else self._with_rotation_scale(
            self.planner_config.replace(footprint_scale=self.nav.tight_footprint_scale)))
        # the squeeze tier sets its own turning disc (rotation_footprint_scale does not apply to it)
        self.squeeze_planner_config = self.planner_config.replace(
            footprint_scale=self.nav.squeeze_footprint_scale,
            node_footprint_scale=min(self.nav.squeeze_node_footprint_scale, self.nav.squeeze_footprint_scale),
            footprint_coverage=self.nav.squeeze_footprint_coverage or self.nav.footprint_coverage)
        # the controller of each fallback tier driven so far (built when first needed; strict uses ``mppi``)
        self.fallback_mppi: dict[str, Any] = {}
        self._no_path_since_s: float | None = None
        # where the robot last made progress (moved stall_progress_m) and when: the squeeze and far-label tiers' trigger
        self._progress_anchor: tuple[float, NDArray[np.float64]] | None = None
        self.goal_xy: NDArray[np.float64] | None = None
        if goal_xy is not None:
            self.set_goal(goal_xy)
        # state of the loop
        self.stats = NavigatorStats()
        self.grid: GridMap | None = None
        self._relaxed_grid: GridMap | None = None
        self._uninferred_grid: GridMap | None = None
        self._far_label_grid: GridMap | None = None
        self._unshadowed_grid: GridMap | None = None
        self._uninferred_base: GridMap | None = None  # the refined grid before the hazard shadow
        self._base_grid: GridMap | None = None  # the grid before margins and own-footprint clearing
        self._raw_occupancy: NDArray[np.float64] | None = None  # the occupancy before _refine_geometry_pair
        self._base_state: NDArray[np.float64] | None = None  # the pose it was built at
        self._inferred: NDArray[np.bool_] | None = None  # the hazard shadow's cells (no margin source), or None
        self.tier: str = "strict"  # or a fallback tier (_FALLBACK_TIERS): the grid and footprint being driven
        self.path: NDArray[np.float64] | None = None
        self.plan_status: str = "none"
        self._dirty = True
        self._next_grid_s = -np.inf
        self._next_replan_s = -np.inf
        self._next_control_s = -np.inf
        self._last_query_s: float | None = None
        self._command = np.zeros(2)
        self._monitor_cache: tuple[GridMap, NDArray[np.bool_]] | None = None
        self._escape_blocked_cache: tuple[GridMap, NDArray[np.bool_]] | None = None
        self._turn_veg_cache: tuple[GridMap, NDArray[np.bool_]] | None = None
        self._filled_cache: tuple[GridMap, NDArray[np.bool_]] | None = None
        self._alt_turn = 0.0  # direction of this control tick's recovery turn (_monitor_alternative), 0 = none
        self._prev_alt_turn = 0.0  # ... and of the previous tick's (recovery_turn_keep_direction)
        self._backoff_until_s = -np.inf  # end of the current or last back-off (veto_backoff_after_s)
        # the escape being driven (escape_after_s): its moves left, when and where the current one began, and
        # when the last escape was searched for or ended
        self._escape_moves: list[Any] = []
        self._escape_move_start: tuple[float, NDArray[np.float64]] | None = None
        self._escape_until_s = -np.inf
        self._unseen_cache: tuple[GridMap, NDArray[np.bool_]] | None = None
        self._speed_count_cache: tuple[GridMap, NDArray[np.float64]] | None = None
        self._unseen_hold_since_s: float | None = None  # when the current look-before-entering hold began
        self._unseen_off_until_s = -np.inf  # the check is off until then (after a release)
        self._scan_sites: list[NDArray[np.float64]] = []  # where the looks along a bank (bank_scan_m) started
        self._scan_targets: list[float] = []  # headings the current look still has to face
        self._scan_side_since_s = 0.0  # when the current side's turn began
        self._scan_reached_s: float | None = None  # when the current side's heading was reached
        self._flat_hazard_cache: tuple[GridMap, NDArray[np.float64]] | None = None
        self._rollout: NDArray[np.float64] | None = None
        self._pending_paths: list[tuple[float, Any, ImageContext, PathChoiceRequest]] = []
        self.last_marked_image: NDArray[np.uint8] | None = None
        self.last_query_rgb: NDArray[np.uint8] | None = None
        self.last_answer_values: NDArray[np.float64] | None = None  # values of the last answer fused ...
        self.last_answer_labels: NDArray[np.int32] | None = None  # ... over the regions of the image it answered
        self.last_labels: NDArray[np.int32] | None = None  # regions of the last image sent (last_marked_image's)

    # ------------------------------------------------------------------ construction helpers
    def _wrap_oracle(self, oracle: Any) -> Any:
        if hasattr(oracle, "submit") and hasattr(oracle, "poll"):
            return oracle
        from zestnav.oracle import AsyncOracle

        return AsyncOracle.from_config(oracle, self.config.oracle)

    def _planner_config(self) -> Any:
        p = self.config.planning
        changes: dict[str, Any] = {
            "max_iterations": self.nav.budget.rrt_max_iterations,
            # in sim-clock mode the budget is iterations only: results must not depend on the machine
            "time_budget_s": None if self.clock == "sim" else self.nav.budget.rrt_time_budget_s,
            "goal_tolerance_m": self.nav.goal_tolerance_m,
            "footprint_scale": self.nav.footprint_scale,
            "footprint_coverage": self.nav.footprint_coverage,
        }
        if self.nav.occupancy_lethal is not None:
            changes["occupancy_lethal"] = self.nav.occupancy_lethal
        if not self.method.count_cost:
            changes["w2"] = 0.0
        return self._with_rotation_scale(p.replace(**changes))

    def _with_rotation_scale(self, pc: Any) -> Any:
        """``pc`` with node validity at ``min(rotation_footprint_scale, pc.footprint_scale)`` (unchanged when off)."""
        rot = self.nav.rotation_footprint_scale
        if rot is None:
            return pc
        return pc.replace(node_footprint_scale=min(float(rot), pc.footprint_scale))

    def _mppi_config(self) -> Any:
        c = self.config.control
        b = self.nav.budget
        changes: dict[str, Any] = {"num_samples": b.mppi_num_samples, "horizon": b.mppi_horizon}
        if b.mppi_dt_s is not None:
            changes["dt_s"] = b.mppi_dt_s
        if not self.method.speed_conditioning:
            # f(n) = clip(1 - exp((n0 - n) W2), 0, 1) == 1 to machine precision: no slow-down
            changes["n0"] = -1.0e6
            changes["condition_reference_speed"] = False
        return c.replace(**changes)

    # ------------------------------------------------------------------ inputs
    def set_goal(self, goal_xy: ArrayLike) -> None:
        """Set the goal position (map frame, metres); the next step replans."""
        g = np.asarray(goal_xy, dtype=np.float64).reshape(-1)
        if g.shape[0] < 2 or not np.isfinite(g[:2]).all():
            raise InputError(f"goal_xy: expected finite (x, y), got {goal_xy!r}")
        self.goal_xy = g[:2].copy()
        self._next_replan_s = -np.inf
        self.path = None

    def on_scan(self, time_s: float, points_map: ArrayLike, T_map_base: ArrayLike,
                T_base_sensor: ArrayLike | None = None) -> None:
        """Insert a range scan (ray casting from the sensor origin at capture).

        Parameters
        ----------
        time_s : float
            Capture time.
        points_map : (N, 3) array_like
            End points in the map frame.
        T_map_base : (4, 4) array_like
            Robot pose at capture.
        T_base_sensor : (4, 4) array_like, optional
            Sensor frame in base_link (default: ``T_base_lidar``); e.g. the camera's for a depth image.
        """
        T_mb = as_transform(T_map_base, "T_map_base")
        T_bs = self.T_base_lidar if T_base_sensor is None else as_transform(T_base_sensor, "T_base_sensor")
        origin = (T_mb @ T_bs)[:3, 3]
        pts = np.asarray(points_map, dtype=np.float64).reshape(-1, 3)
        if pts.shape[0]:
            self.voxels.insert_scan(pts, origin)
        self.stats.n_scans += 1
        self._dirty = True

    def on_image(self, time_s: float, rgb: ArrayLike, T_map_base: ArrayLike, points_map_with_image: ArrayLike,
                 class_image: ArrayLike | None = None, depth: ArrayLike | None = None) -> bool:
        """Offer a camera image; the query policy decides whether it goes to the oracle.

        Parameters
        ----------
        time_s : float
            Capture time.
        rgb : (H, W, 3) uint8
        T_map_base : (4, 4)
            Robot pose at capture (the answer is fused with this pose, not the pose at arrival).
        points_map_with_image : (N, 3)
            Map-frame points captured with the image (LiDAR scan and/or back-projected depth) that
            receive the answer's region values.
        class_image : (H, W) int32, optional
            Ground-truth classes (only the simulated oracles use them, and ``zest_gt_masks``, whose
            regions they are).
        depth : (H, W) float, optional
            Depth image (optical z, metres; NaN/inf = no return) captured with the image. With it,
            a point hidden behind the surface the camera saw (e.g. a LiDAR return behind tall
            grass) gets no value; without it every point in view takes its pixel's region value.
            Required with ``navigation.split_regions_height_m`` (the regions are cut by the height
            each pixel sees).

        Raises
        ------
        InputError
            ``depth`` is not ``(H, W)`` like ``rgb`` (or missing with ``split_regions_height_m``),
            ``class_image`` is missing or not ``(H, W)`` for ``zest_gt_masks``, or a transform is not rigid.

        Returns
        -------
        bool
            Whether a query was sent.
        """
        self.stats.n_images += 1
        m = self.method
        if not m.uses_oracle:
            return False
        image = np.asarray(rgb)
        if depth is not None:
            depth = np.asarray(depth)
            if depth.shape != image.shape[:2]:
                raise InputError(f"depth: expected shape {image.shape[:2]} like rgb, got {depth.shape}")
            if self.nav.skip_blind_images_m > 0 and is_blind_view(depth, self.nav.skip_blind_images_m):
                self.stats.n_blind_images += 1
                return False
        elif self.nav.split_regions_height_m is not None and m.grid != "convoi":
            raise InputError("depth: navigation.split_regions_height_m needs the depth image captured with the "
                             "image (on_image(..., depth=...)); set the key to null to label without it")
        T_mb = as_transform(T_map_base, "T_map_base")
        T_mo = T_mb @ self.T_base_optical
        pts = np.asarray(points_map_with_image, dtype=np.float64).reshape(-1, 3)
        in_flight = self._in_flight()
        decision = self.policy.decide(
            time_s, in_flight=in_flight, max_in_flight=self.max_in_flight,
            last_query_time_s=self._last_query_s, grid=self.grid, ground_points_map=pts,
            camera_xy=T_mo[:2, 3])
        if np.isfinite(decision.uncertain_fraction):
            self.stats.uncertain_fractions.append(decision.uncertain_fraction)
        if not decision.query:
            return False
        # the answer is fused later: keep a copy of the depth image only for an image that is sent
        depth_img = None if depth is None else np.array(depth, dtype=np.float64)
        idx = self.stats.n_images
        if m.grid == "convoi":
            return self._submit_path_choice(time_s, image, T_mb, T_mo, pts, class_image, idx)
        from zestnav.oracle import OracleRequest
        from zestnav.perception.marks import draw_marks

        if m.masks == "ground_truth":
            if class_image is None:
                raise InputError(f"class_image: method {m.name!r} takes its regions from the true class image; "
                                 "on_image(..., class_image=...) is required")
            class_image = np.asarray(class_image)
            if class_image.shape != image.shape[:2]:
                raise InputError(f"class_image: expected shape {image.shape[:2]} like rgb, got {class_image.shape}")
            from zestnav.perception.segmentation import class_image_regions

            labels = class_image_regions(class_image, self.config.segmentation)
        else:
            labels = np.asarray(self.segmenter.segment(image), dtype=np.int32)
        if self.nav.split_regions_height_m is not None:
            labels = self._split_by_height(labels, image, depth, T_mb, T_mo)
        marked = draw_marks(image, labels)
        request = OracleRequest(image=marked, labels=labels, n_regions=int(labels.max()),
                                class_image=None if class_image is None else np.asarray(class_image, np.int32),
                                request_id=f"seed{self.seed}-img{idx}")
        ctx = ImageContext(float(time_s), T_mb, T_mo, pts, labels, None, idx, depth_img)
        sent = bool(self._async.submit(request, capture_time_s=float(time_s), context=ctx))
        if sent:
            self.stats.n_queries += 1
            self._last_query_s = float(time_s)
            self.last_marked_image = marked
            self.last_query_rgb = image
            self.last_labels = labels
        return sent

    @property
    def needs_depth_image(self) -> bool:
        """Whether :meth:`on_image` reads the depth image (``skip_blind_images_m`` or ``split_regions_height_m``)."""
        return self.nav.skip_blind_images_m > 0 or self.nav.split_regions_height_m is not None

    def _split_by_height(self, labels: NDArray[np.int32], image: NDArray[Any], depth: NDArray[Any],
                         T_mb: NDArray[np.float64], T_mo: NDArray[np.float64]) -> NDArray[np.int32]:
        """``split_regions_height_m``: cut every region at that height above the base.

        See zestnav.perception.geometry_split.
        """
        from zestnav.perception.geometry_split import pixel_heights_m, split_regions_by_height

        heights = pixel_heights_m(depth, T_mo, self.camera) - T_mb[2, 3]
        return split_regions_by_height(labels, heights, [self.nav.split_regions_height_m],
                                       min_pixels=self.nav.split_min_pixels, max_regions=self.nav.split_max_regions,
                                       image=image)

    def _in_flight(self) -> int:
        if self.method.grid == "convoi":
            return len(self._pending_paths)
        return int(self._async.in_flight)

    def _submit_path_choice(self, time_s, image, T_mb, T_mo, pts, class_image, idx) -> bool:
        state = np.array([T_mb[0, 3], T_mb[1, 3], np.arctan2(T_mb[1, 0], T_mb[0, 0])])
        if self.goal_xy is None:
            return False
        cfg = self.nav.convoi
        paths = candidate_arcs(state, self.goal_xy, cfg)
        uv = project_paths(paths, T_mo, self.camera)
        drawn, masks = draw_candidates(image, uv, cfg.line_width_px)
        bearing_goal = np.arctan2(self.goal_xy[1] - state[1], self.goal_xy[0] - state[0])
        end_b = np.arctan2(paths[:, -1, 1] - state[1], paths[:, -1, 0] - state[0])
        err = (end_b - bearing_goal + np.pi) % (2 * np.pi) - np.pi
        dist = float(np.hypot(*(self.goal_xy - state[:2])))
        rel = (bearing_goal - state[2] + np.pi) % (2 * np.pi) - np.pi
        side = "left" if rel > 0 else "right"
        goal_text = f"{dist:.1f} m away, {abs(np.degrees(rel)):.0f} degrees to the {side}"
        req = PathChoiceRequest(drawn, masks, err, None if class_image is None else np.asarray(class_image, np.int32),
                                tuple(uv), goal_text, f"seed{self.seed}-img{idx}")
        answer = self.path_oracle.choose(req)
        ctx = ImageContext(float(time_s), T_mb, T_mo, pts, None, paths, idx)
        self._pending_paths.append((float(time_s) + float(answer.latency_s), answer, ctx, req))
        self.stats.n_queries += 1
        self._last_query_s = float(time_s)
        self.last_marked_image = drawn
        self.last_query_rgb = image
        return True

    # ------------------------------------------------------------------ fusion
    def _fuse(self, time_s: float, state: NDArray[np.float64] | None = None) -> None:
        if self.method.grid == "convoi":
            self._poll_paths(time_s, state)
            return
        if self._async is None:
            return
        from zestnav.perception.camera import point_values_from_labels

        for d in self._async.poll(float(time_s)):
            if d.arrival_time_s > time_s + 1e-9:  # the contract of AsyncOracle(clock="sim"); never fuse early
                raise RuntimeError(f"oracle delivered an answer due at {d.arrival_time_s} at time {time_s}")
            ans, ctx = d.answer, d.context
            self.stats.n_answers += 1
            pt = ans.prompt_tokens if ans.prompt_tokens is not None else (
                self.nav.prompt_tokens_per_query if ans.sample_index == 0 else 0)
            ct = ans.completion_tokens if ans.completion_tokens is not None else (
                self.nav.completion_tokens_per_query if ans.sample_index == 0 else 0)
            self.stats.prompt_tokens += int(pt)
            self.stats.completion_tokens += int(ct)
            values = np.asarray(ans.values, dtype=np.float64)
            if ans.n_valid == 0:
                self.stats.n_failed_answers += 1
                self.stats.fusions.append(FusionRecord(d.request.request_id, d.capture_time_s, d.arrival_time_s,
                                                       float(time_s), 0, ans.error or "no values"))
                continue
            pv = point_values_from_labels(ctx.points_map, ctx.T_map_optical, self.camera, ctx.labels, values,
                                          depth=ctx.depth, depth_tol_m=self.nav.label_depth_tolerance_m,
                                          boundary_px=self.nav.label_boundary_px,
                                          keep_thin_regions=self.nav.label_keep_thin_regions)
            ok = np.isfinite(pv)
            n = int(ok.sum())
            if n:
                if self.last_values is not None:
                    self.last_values.insert(ctx.points_map[ok], pv[ok])
                pts_ok = ctx.points_map[ok]
                # each point's distance from the camera that took the image (MapConfig view-range rules)
                ranges_m = np.linalg.norm(pts_ok - ctx.T_map_optical[:3, 3], axis=1)
                self.voxels.insert_values(pts_ok, pv[ok], ranges_m=ranges_m)
                self._dirty = True
            self.last_answer_values, self.last_answer_labels = values, ctx.labels
            self.stats.fusions.append(FusionRecord(d.request.request_id, d.capture_time_s, d.arrival_time_s,
                                                   float(time_s), n, ans.error))

    def _poll_paths(self, time_s: float, state: NDArray[np.float64] | None = None) -> None:
        keep = []
        for item in self._pending_paths:
            arrival, answer, ctx, req = item
            if arrival > time_s + 1e-9:
                keep.append(item)
                continue
            self.stats.n_answers += 1
            self.stats.prompt_tokens += int(answer.prompt_tokens if answer.prompt_tokens is not None
                                            else self.nav.prompt_tokens_per_query)
            self.stats.completion_tokens += int(answer.completion_tokens if answer.completion_tokens is not None
                                                else 8)
            if answer.choice is None:
                self.stats.n_failed_answers += 1
                self.stats.fusions.append(FusionRecord(req.request_id, ctx.capture_time_s, arrival, time_s, 0,
                                                       answer.error or "no choice"))
                continue
            path = np.asarray(ctx.paths_map[answer.choice], dtype=np.float64)
            if state is not None:
                # the robot moved while the answer was on its way: follow the rest of the chosen path
                i0 = int(np.argmin(np.hypot(path[:, 0] - state[0], path[:, 1] - state[1])))
                path = path[min(i0, len(path) - 2):]
            self.path = path
            self.plan_status = "chosen"
            self.stats.fusions.append(FusionRecord(req.request_id, ctx.capture_time_s, arrival, time_s,
                                                   int(ctx.paths_map.shape[1]), None))
        self._pending_paths = keep

    # ------------------------------------------------------------------ grid and plan
    def _rebuild_grids(self, state: NDArray[np.float64]) -> None:
        """The planning grid (with the margins); the relaxed and uninferred ones are derived when first needed."""
        raw = self._build_grid_layers(state)
        # the own-footprint clearing's connectivity reads the obstacles before the vegetation release
        self._raw_occupancy = np.asarray(raw["occupancy"]) if "occupancy" in raw else None
        base, uninferred = self._refine_geometry_pair(raw)
        inferred = None if self.nav.margins_from_inferred else inferred_cells(base, uninferred)
        self.grid = self._finish_grid(self._with_margins(base, inferred=inferred), state)
        self._uninferred_base, self._base_grid, self._base_state = uninferred, base, state
        self._inferred = inferred
        self._relaxed_grid = None
        self._uninferred_grid = None
        self._far_label_grid = None
        self._unshadowed_grid = None

    @property
    def relaxed_grid(self) -> GridMap | None:
        """The current grid without the margins (relaxed fallback), or None when the fallback is off."""
        if self._relaxed_grid is None and self.nav.relaxed_fallback and self._base_grid is not None:
            base, state = self._base_grid, self._base_state
            if self.nav.relaxed_fill_unobserved:
                base = self._with_margins(base, margins=False, soft=self.nav.relaxed_soft_margin,
                                          inferred=self._inferred)
            self._relaxed_grid = self._with_monitor_cells(self._finish_grid(base, state))
        return self._relaxed_grid

    @property
    def uninferred_grid(self) -> GridMap | None:
        """The grid without the margins and without inferred values, or None.

        ``uninferred_after_s``; map-based methods.
        """
        if (self._uninferred_grid is None and self.nav.uninferred_after_s is not None
                and self._uninferred_base is not None and self.method.grid == "zest"):
            self._uninferred_grid = self._with_monitor_cells(self._finish_grid(self._uninferred_base, self._base_state))
        return self._uninferred_grid

    @property
    def unshadowed_grid(self) -> GridMap | None:
        """The planning grid built without the hazard shadow, or None (``unshadowed_shortcut_ratio``; map-based).

        Everything the strict grid has (hole filling, the margins, the own-footprint clearing) on the grid
        before the hazard shadow: a way closed only by the water the shadow guessed behind tall grass is open
        on it, while seen water keeps its margins. The strict grid itself when the shadow lent nothing (then
        neither the shortcut nor the fallback tier plans on it: a second plan on the same grid would only be
        another RRT* draw).
        """
        if (self._unshadowed_grid is None and self.nav.unshadowed_shortcut_ratio > 0
                and self._uninferred_base is not None and self.method.grid == "zest"):
            if self._uninferred_base is self._base_grid:  # the shadow lent nothing (_refine_geometry_pair)
                self._unshadowed_grid = self.grid
            else:
                self._unshadowed_grid = self._finish_grid(self._with_margins(self._uninferred_base), self._base_state)
        return self._unshadowed_grid

    @property
    def far_label_grid(self) -> GridMap | None:
        """The uninferred grid with flat ground labelled lethal only from afar made unobserved, or None.

        ``far_label_after_s``.

        A cell is made unobserved (count 0, the prior's CVaR) when it is flat, not occupied, lethal
        by CVaR, and the voxel that sets its CVaR was never labelled from within
        ``far_label_range_m`` (grid layer ``view_range_m``).
        """
        if (self._far_label_grid is None and self.nav.far_label_after_s is not None
                and self._uninferred_base is not None and self.method.grid == "zest"
                and "view_range_m" in self._uninferred_base):
            from zestnav.mapping.pillar import prior_cvar

            g, pc = self._uninferred_base, self.planner_config
            cv, cn = np.asarray(g["cvar"]), np.asarray(g["count"])
            far = (self._flat_cells(g) & (cn > 0) & (cv < pc.cvar_lethal)
                   & (np.asarray(g["occupancy"]) < pc.occupancy_lethal)
                   & (np.asarray(g["view_range_m"]) > self.nav.far_label_range_m))
            if far.any():
                g = g.with_layers(cvar=np.where(far, prior_cvar(self.voxels.config, self.config.risk), cv),
                                  count=np.where(far, 0.0, cn))
            self._far_label_grid = self._with_monitor_cells(self._finish_grid(g, self._base_state))
        return self._far_label_grid

    def _refine_geometry(self, g: GridMap) -> GridMap:
        """:func:`release_vegetation_veto`, occluded solids, :func:`obstacle_shadow`, then the hazard shadow.

        The first grid of :meth:`_refine_geometry_pair`.
        """
        return self._refine_geometry_pair(g)[0]

    def _refine_geometry_pair(self, g: GridMap) -> tuple[GridMap, GridMap]:
        """The refined grid, and the same grid before the hazard shadow (the uninferred tier's base), in one pass.

        :func:`release_vegetation_veto`, occluded solids, then :func:`obstacle_shadow` (map-based
        methods; see ``NavigatorConfig.release_vegetation_veto``, ``occluded_solid_height_m``,
        ``obstacle_shadow_m``), and last the hazard shadow (``hazard_shadow_m``), which only the
        first grid gets; one grid twice when those lent nothing. Other methods' grids are returned unchanged (twice).
        """
        if self.method.grid != "zest" or not {"occupancy", "cvar", "count", "known"} <= set(g.layers):
            return g, g
        nav = self.nav
        if not nav.release_vegetation_veto and max(nav.obstacle_shadow_m, nav.hazard_shadow_m, nav.hazard_prior_m,
                                                   nav.occluded_solid_height_m, nav.denoise_max_cells) <= 0:
            return g, g
        raised = ~self._flat_cells(g)
        pc = self.planner_config
        occ, cv, cn = np.asarray(g["occupancy"]), np.asarray(g["cvar"]), np.asarray(g["count"])
        known = np.asarray(g["known"]) > 0
        hidden = np.zeros(g.shape, dtype=bool)
        if nav.occluded_solid_height_m > 0 and "above_elevation" in g:
            # returns above the band over a band nothing has seen: the top of a solid whose lower part is
            # hidden (a rock standing in tall grass higher than the sensors); a real overhang has seen free
            # space under it
            top = np.asarray(g["above_elevation"])
            with np.errstate(invalid="ignore"):
                tall = top > nav.occluded_solid_min_top_m
                if nav.occluded_solid_use_labels and "above_mean" in g:
                    # what the oracle said about the returns above the band overrides their height: grass tops
                    # seen from above read passable, a rock's top does not; unlabelled returns go by the height
                    above_mean = np.asarray(g["above_mean"])
                    tall = np.where(np.isnan(above_mean), tall, above_mean < SHADOW_MAX_MEAN)
                hidden = ~known & np.isfinite(top) & tall
        if nav.release_vegetation_veto:
            occ, cv, cn = release_vegetation_veto(occ, cv, cn, raised, pc.cvar_lethal, pc.occupancy_lethal)
        if hidden.any():
            # after the release: a solid's top is evidence of a solid, not an unlabelled hit amid grass
            occ = np.where(hidden, 1.0, occ)
            raised = raised | hidden
        if nav.denoise_max_cells > 0:
            # label speckles on known passable flat ground (before they lend values to the shadows and the fill)
            iso = max(1, int(round(nav.denoise_isolation_m / g.resolution_m)))
            cv = denoise_lethal_islands(cv, cn, ~raised, occ >= pc.occupancy_lethal, pc.cvar_lethal,
                                        nav.denoise_max_cells, iso, nav.denoise_min_observed_fraction)
        mean = np.asarray(g["mean"]) if "mean" in g else cv
        labelled = raised & (cn > 0)

        def flat_hazard(cv: NDArray[np.float64], cn: NDArray[np.float64]) -> NDArray[np.bool_]:
            # observed flat ground with a lethal value (mud, water): the hazard shadow's and the prior's sources
            return ~raised & (cn > 0) & (cv < pc.cvar_lethal)

        veg = labelled & (mean >= SHADOW_MAX_MEAN)
        cv_seen, cn_seen = cv, cn
        if (nav.obstacle_shadow_m > 0 or nav.hazard_shadow_m > 0) and veg.any():
            from scipy import ndimage

            never_seen = ~known & (cn <= 0)
            veg_reach = disc_mask(VEGETATION_REACH_M, g.resolution_m)
            behind_veg = never_seen & ndimage.binary_dilation(veg, structure=veg_reach)
            if nav.obstacle_shadow_m > 0:
                # solids: labelled ones (a rock, a trunk: a low mean, not just a low-count CVaR as on a grass face)
                # and the occluded ones found above; shadows only where labelled vegetation hides the ground (a
                # door seen from afar must stay open)
                obstacle = (labelled & (cv < pc.cvar_lethal) & (mean < SHADOW_MAX_MEAN)) | hidden
                occ = obstacle_shadow(occ, behind_veg, obstacle, nav.obstacle_shadow_m, g.resolution_m)
            if nav.hazard_shadow_m > 0:
                # a stream or a mud patch seen on one side of the grass goes on behind it, where the camera
                # (lower than the grass) never looks
                if nav.hazard_shadow_nearest:
                    cv, cn = nearest_hazard_shadow(cv, cn, ~raised & (cn > 0) & np.isfinite(cv), flat_hazard(cv, cn),
                                                   behind_veg, nav.hazard_shadow_m, g.resolution_m)
                else:
                    cv, cn = fill_unobserved(cv, cn, nav.hazard_shadow_m, g.resolution_m,
                                             sources=flat_hazard(cv, cn), targets=behind_veg)
        if nav.hazard_prior_m > 0:
            # the rest of the never-seen ground near labelled (or lent) hazards: costly, not lethal
            cv = hazard_prior(cv, cn, ~known, flat_hazard(cv, cn), nav.hazard_prior_m, nav.hazard_prior_cvar,
                              g.resolution_m, along_cos=nav.hazard_prior_along_cos)
        refined = g.with_layers(occupancy=occ, cvar=cv, count=cn)
        lent = cv is not cv_seen and not (np.array_equal(cv, cv_seen, equal_nan=True)
                                          and np.array_equal(cn, cn_seen, equal_nan=True))
        if not lent:  # the shadow and the prior lent nothing: one grid (no inferred cells, no unshadowed grid)
            return refined, refined
        return refined, g.with_layers(occupancy=occ, cvar=cv_seen, count=cn_seen)

    def _with_margins(self, g: GridMap, margins: bool = True, inferred: NDArray[np.bool_] | None = None,
                      soft: bool | None = None) -> GridMap:
        """Hole filling, then (``margins``) soft and hard CVaR margins of the map-based methods (see NavigatorConfig).

        ``inferred`` (H, W) bool: cells that are no source of the margins (``margins_from_inferred``).
        With ``margin_source_support``, lethal cells without that support (:func:`supported_lethal`)
        are no source either. ``soft`` overrides whether the soft margin is applied (default: ``margins``);
        the hard margin
        follows ``margins`` alone.
        """
        slope = self.nav.cvar_slope_per_m if (margins if soft is None else soft) else 0.0

        def sources(cells: NDArray[np.bool_]) -> NDArray[np.bool_]:
            return cells if inferred is None else cells & ~inferred

        # the margins' sources: the cells the map holds values for (before hole filling) ...
        observed = sources(np.asarray(g["count"]) > 0 if "count" in g else np.ones(g.shape, bool))
        support = self.nav.margin_source_support if self.method.grid == "zest" and "cvar" in g else 0.0
        if (self.nav.fill_unobserved_m > 0 or slope > 0) and self.method.grid == "zest" \
                and "cvar" in g and "count" in g:
            # label-only extents (flat ground: mud, water) are where a region value's position is uncertain;
            # a solid obstacle's extent is measured by the range sensors
            flat = self._flat_cells(g)
            cv, cn = np.asarray(g["cvar"]), np.asarray(g["count"])
            if self.nav.fill_unobserved_m > 0:
                cv, cn = self._fill_holes(g, flat)
                if self.nav.margins_from_filled:  # ... and the holes filling gave a value
                    observed = sources(cn > 0)
            if support > 0:  # ... but no lethal speck among passable labels (margin_source_support)
                observed = self._supported_sources(cv, observed, g)
            if slope > 0:
                cv = soft_cvar_margin(cv, observed & flat, slope, g.resolution_m)
            g = g.with_layers(cvar=cv, count=cn)
        elif support > 0:
            observed = self._supported_sources(np.asarray(g["cvar"]), observed, g)
        if margins and self.nav.cvar_margin_m > 0 and "cvar" in g and self.method.grid == "zest":
            g = g.with_layers(cvar=cvar_margin(np.asarray(g["cvar"]), observed, self.nav.cvar_margin_m,
                                               g.resolution_m))
        return g

    def _supported_sources(self, cvar: NDArray[np.float64], observed: NDArray[np.bool_],
                           g: GridMap) -> NDArray[np.bool_]:
        """``observed`` without its lethal cells that lack ``margin_source_support`` (:func:`supported_lethal`).

        With ``margin_source_support_flat_only`` only flat lethal cells (:meth:`_flat_cells`) can lose their
        margins: a solid's face keeps them however few of its cells the camera labelled; with
        ``margin_source_flat_clearance_m`` only those at least that far from every raised cell.
        """
        pc = self.planner_config
        with np.errstate(invalid="ignore"):
            lethal = observed & (cvar < pc.cvar_lethal)
        if self.nav.margin_source_support_flat_only:
            flat = self._flat_cells(g)
            clearance = self.nav.margin_source_flat_clearance_m
            if clearance > 0 and not flat.all():
                flat = flat & ~within_m(~flat, clearance, g.resolution_m)
            lethal = lethal & flat
        keep = supported_lethal(cvar, observed, pc.cvar_lethal, self.nav.margin_source_radius_m,
                                g.resolution_m, self.nav.margin_source_support)
        return observed & ~(lethal & ~keep)

    def _fill_holes(self, g: GridMap, flat: NDArray[np.bool_] | None = None, radius_m: float | None = None
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(cvar, count)`` of ``g`` after the planning grid's hole filling: :func:`fill_unobserved` over
        ``radius_m`` (default ``fill_unobserved_m``) from the flat cells (``flat``, default :meth:`_flat_cells`),
        with ``fill_lethal_enclosed_only``."""
        radius_m = self.nav.fill_unobserved_m if radius_m is None else radius_m
        return fill_unobserved(np.asarray(g["cvar"]), np.asarray(g["count"]), radius_m,
                               g.resolution_m, sources=self._flat_cells(g) if flat is None else flat,
                               lethal_below=(self.planner_config.cvar_lethal
                                             if self.nav.fill_lethal_enclosed_only else None))

    def _finish_grid(self, g: GridMap, state: NDArray[np.float64]) -> GridMap:
        """Clear the robot's own footprint (``clear_own_footprint``, ``clear_ring_connected_only``); fence the area."""
        if "occupancy" not in g:
            return g
        occ = np.array(g["occupancy"], dtype=np.float64)
        cvar = np.array(g["cvar"], dtype=np.float64) if "cvar" in g else None
        cvar_changed = False
        h, w = g.shape
        r = g.resolution_m
        xs = g.origin_xy[0] + (np.arange(w) + 0.5) * r
        ys = g.origin_xy[1] + (np.arange(h) + 0.5) * r
        changed = False
        if self.method.grid != "ground_truth" and self.nav.clear_own_footprint:
            # the robot stands there, so nothing geometric blocks those cells (Nav2's footprint clearing):
            # an unlabelled LiDAR hit around the robot (tall grass it drives through) must not trap it
            if self.nav.clear_body_only:
                half_l, half_w = 0.5 * self.config.robot.length_m, 0.5 * self.config.robot.width_m
            else:
                half_l = 0.5 * self.config.robot.length_m * self.nav.footprint_scale + r
                half_w = 0.5 * self.config.robot.width_m * self.nav.footprint_scale + r
            rad = float(np.hypot(half_l, half_w))
            jx = np.nonzero(np.abs(xs - state[0]) <= rad)[0]
            jy = np.nonzero(np.abs(ys - state[1]) <= rad)[0]
            if jx.size and jy.size:
                dx = xs[jx][None, :] - state[0]
                dy = ys[jy][:, None] - state[1]
                own = rect_mask(dx, dy, state[2], half_l, half_w)
                # the CVaR floor only under the robot's physical outline: a labelled wall just ahead stays lethal
                body = rect_mask(dx, dy, state[2], 0.5 * self.config.robot.length_m, 0.5 * self.config.robot.width_m)
                if own.any():
                    sub = occ[jy[0]:jy[-1] + 1, jx[0]:jx[-1] + 1]
                    if self.nav.clear_ring_connected_only and not self.nav.clear_body_only:
                        # beyond the outline only what joins an obstacle under it (grass the robot stands in);
                        # a box face next to a robot on free ground is its own patch and stays. Obstacles
                        # before the vegetation release count too: labelled grass under the robot is released
                        # while the unlabelled grass round it is not
                        thr = self.planner_config.occupancy_lethal
                        obstacle = sub >= thr
                        raw = self._raw_occupancy
                        if raw is not None and raw.shape == occ.shape:
                            obstacle = obstacle | (raw[jy[0]:jy[-1] + 1, jx[0]:jx[-1] + 1] >= thr)
                        clearable = body | connected_to(obstacle, body, own)
                        if "count" in g and not self.nav.keep_unlabelled_obstacles:
                            # and what no answer has labelled yet: the camera never sees the ground right
                            # beside the robot (the baselines' grids claim a saturated count everywhere)
                            clearable |= np.asarray(g["count"])[jy[0]:jy[-1] + 1, jx[0]:jx[-1] + 1] <= 0
                        own = own & clearable
                    sub[own] = 0.0
                    changed = True
                    if cvar is not None:
                        # and the robot is not stuck there, so that ground is not lethal either
                        floor = self.planner_config.cvar_lethal + 0.05
                        csub = cvar[jy[0]:jy[-1] + 1, jx[0]:jx[-1] + 1]
                        csub[body] = np.maximum(csub[body], floor)
                        cvar_changed = True
        if self.bounds_xy is not None:
            x0, x1, y0, y1 = self.bounds_xy
            out = ((xs < x0) | (xs > x1))[None, :] | ((ys < y0) | (ys > y1))[:, None]
            if out.any():
                occ[out] = 1.0
                changed = True
        if cvar_changed:
            return g.with_layers(occupancy=occ, cvar=cvar)
        return g.with_layers(occupancy=occ) if changed else g

    def _with_monitor_cells(self, g: GridMap) -> GridMap:
        """A fallback tier's grid with the collision monitor's lethal cells near the robot made lethal in it too.

        With ``fallback_monitor_cells_m`` > 0 (and the monitor on), the cells the monitor holds lethal (the
        grid before the margins, with the inferred values: :meth:`_monitor_lethal`) within that distance of
        the pose the grid was built at, other than those under the robot's outline there (the monitor lets
        the robot move within what it touches), take a lethal CVaR and at least one observation. The
        fallback tiers drop margins or inferred values to open a way, but the monitor vetoes every command
        onto these cells whatever the tier: a tier that plans through them plans a path its robot cannot
        drive, and stands vetoed until the stall timeout (docs/navigation.md, session 21).
        """
        reach = self.nav.fallback_monitor_cells_m
        if reach <= 0 or g is None or (self.nav.command_check_s <= 0 and self.nav.squeeze_command_check_s <= 0):
            return g
        if "cvar" not in g or "count" not in g:
            return g
        got = self._monitor_lethal()
        if got is None:
            return g
        mg, lethal = got
        if mg.shape != g.shape or not np.allclose(mg.origin_xy, g.origin_xy):
            return g
        state = self._base_state
        # the window a disc of radius ``reach`` round the robot touches (a "body" of half-sizes reach x 0)
        got = body_window(state[None, :2], reach, 0.0, g.origin_xy, g.resolution_m, g.shape)
        if got is None:
            return g
        (iy0, iy1, ix0, ix1), cx, cy = got
        win = np.s_[iy0:iy1, ix0:ix1]
        dx, dy = cx[None, :] - state[0], cy[:, None] - state[1]
        body = rect_mask(dx, dy, state[2], 0.5 * self.config.robot.length_m, 0.5 * self.config.robot.width_m)
        add = lethal[win] & (np.hypot(dx, dy) <= reach) & ~body
        if not add.any():
            return g
        cvar = np.array(g["cvar"], dtype=np.float64)
        count = np.array(g["count"], dtype=np.float64)
        csub, nsub = cvar[win], count[win]
        csub[add] = np.minimum(csub[add], self.planner_config.cvar_lethal - 0.05)
        nsub[add] = np.maximum(nsub[add], 1.0)
        self.stats.n_monitor_cells += int(add.sum())
        return g.with_layers(cvar=cvar, count=count)

    def _flat_cells(self, g: GridMap) -> NDArray[np.bool_]:
        """Cells with no occupied voxel above the climbable step (ground, mud, water, or nothing seen)."""
        if "elevation" not in g:
            return np.ones(g.shape, dtype=bool)
        elev = np.asarray(g["elevation"])
        top = self.config.mapping.resolution_m + self.config.robot.max_step_m + 1e-9
        with np.errstate(invalid="ignore"):
            return ~(elev > top)

    def full_grid(self) -> GridMap | None:
        """The method's grid over everything mapped so far (for figures; not used by the loop)."""
        if self.method.grid == "ground_truth":
            return self.ground_truth_grid
        if self.voxels.n_voxels == 0:
            return None
        return self._build_grid_layers(None)

    def _build_grid_layers(self, state: NDArray[np.float64] | None) -> GridMap:
        size = self.nav.window_size_m
        m = self.method
        if m.grid == "ground_truth":
            return self.ground_truth_grid  # the upper bound plans on the whole true map
        # the occluded-solid cue of the map-based grid reads the returns above the band (same pass)
        above = self.nav.occluded_solid_height_m if m.grid == "zest" and self.nav.occluded_solid_height_m > 0 else None
        # the far-label tier reads the closest view range of each column's label
        view = m.grid == "zest" and self.nav.far_label_after_s is not None
        if state is None:
            g = self.voxels.to_grid(self.config.robot, self.config.risk, above_band_height_m=above, view_range=view)
        else:
            g = self.voxels.to_grid(self.config.robot, self.config.risk, center_xy=state[:2], size_m=size,
                                    above_band_height_m=above, view_range=view)
        if m.grid in ("geometric", "convoi"):
            return g.with_layers(cvar=np.ones(g.shape), count=np.full(g.shape, SATURATED_COUNT),
                                 mean=np.ones(g.shape), variance=np.zeros(g.shape))
        if self.last_values is not None:
            lv = self.last_values.sample(g)
            seen = np.isfinite(lv)
            g = g.with_layers(cvar=np.where(seen, lv, g["cvar"]), mean=np.where(seen, lv, g["mean"]))
        return g

    def _footprint_model(self, grid: GridMap, pc: Any = None) -> Any:
        from zestnav.planning.footprint import FootprintModel

        pc = self.planner_config if pc is None else pc
        # FootprintModel memoizes its masks per (size, resolution, bins, coverage)
        return FootprintModel.from_robot(self.config.robot, pc.footprint_scale, grid.resolution_m,
                                         pc.n_heading_bins, pc.footprint_coverage)

    def path_is_valid(self, grid: GridMap, path: NDArray[np.float64], state: NDArray[np.float64],
                      pc: Any = None) -> bool:
        """Whether the part of ``path`` ahead of ``state`` (up to the look-ahead) is free of lethal cells.

        ``pc`` (default: the loop's planner config) gives the footprint and the lethal thresholds.
        """
        from zestnav.planning.footprint import evaluate_footprints

        if path is None or len(path) == 0:
            return False
        d = np.hypot(path[:, 0] - state[0], path[:, 1] - state[1])
        i0 = int(np.argmin(d))
        seg = path[i0:]
        # densify to the grid resolution
        s = _arc_lengths(seg)
        s_max = min(float(s[-1]), self.nav.path_check_lookahead_m)
        q = np.arange(0.0, s_max + 1e-9, grid.resolution_m)
        if q.size == 0:
            return True
        poses = np.column_stack([np.interp(q, s, seg[:, 0]), np.interp(q, s, seg[:, 1]),
                                 np.interp(q, s, np.unwrap(seg[:, 2]))])
        # the robot's own cell may be marginal; skip the first footprint length
        skip = q > 0.5 * self.config.robot.length_m
        if not skip.any():
            return True
        pc = self.planner_config if pc is None else pc
        fs = evaluate_footprints(grid, poses[skip], self._footprint_model(grid, pc), pc.cvar_lethal,
                                 occupancy_lethal=pc.occupancy_lethal, unknown_cvar_lethal=pc.unknown_cvar_lethal)
        # leaving the window is not a reason to replan; a lethal cell on the way is
        return not bool(np.asarray(fs.lethal).any())

    def _reachable_goal(self, grid: GridMap, goal_xy: NDArray[np.float64], pc: Any = None,
                        field: Any = None) -> NDArray[np.float64]:
        """The goal, or when it lies outside the window or on a lethal cell, the valid point nearest to it.

        Candidates lie on a 0.25 m lattice within 4 m of the goal clamped into the window; a
        candidate is valid when the planner accepts it as a goal: the footprint fits inside the
        window and off lethal cells at every heading (``CostField.node_valid``, the check of
        :func:`zestnav.planning.plan`; False outside the grid). ``field`` is the cost field of
        ``grid`` and ``pc`` if the caller has one.
        """
        from zestnav.planning.cost import CostField

        g = clamp_goal_to_grid(grid, goal_xy, self.nav.goal_in_window_margin_m)
        pc = self.planner_config if pc is None else pc
        if field is None:
            field = CostField.from_grid(grid, pc, self.config.robot)

        def valid(points: NDArray[np.float64]) -> NDArray[np.bool_]:
            return np.array([field.node_valid(p[0], p[1]) for p in points], dtype=bool)  # False outside the grid

        if valid(g[None, :])[0]:
            return g
        r = np.arange(-4.0, 4.0 + 1e-9, 0.25)
        X, Y = np.meshgrid(g[0] + r, g[1] + r)
        cand = np.column_stack([X.ravel(), Y.ravel()])
        x0, x1, y0, y1 = grid.extent_xy
        inside = (cand[:, 0] > x0 + 0.5) & (cand[:, 0] < x1 - 0.5) & (cand[:, 1] > y0 + 0.5) & (cand[:, 1] < y1 - 0.5)
        cand = cand[inside & (np.hypot(cand[:, 0] - g[0], cand[:, 1] - g[1]) <= 4.0)]
        if cand.shape[0] == 0:
            return g
        ok = valid(cand)
        if not ok.any():
            return g
        cand = cand[ok]
        d = np.hypot(cand[:, 0] - goal_xy[0], cand[:, 1] - goal_xy[1]) + 0.25 * np.hypot(cand[:, 0] - g[0],
                                                                                         cand[:, 1] - g[1])
        return cand[int(np.argmin(d))]

    def _escape_pose(self, grid: GridMap, state: NDArray[np.float64], radius_m: float = 1.0,
                     pc: Any = None) -> NDArray[np.float64] | None:
        """The valid pose nearest to ``state`` (0.1 m lattice within ``radius_m``, 16 headings), or None."""
        from zestnav.planning.footprint import evaluate_footprints

        r = np.arange(-radius_m, radius_m + 1e-9, 0.1)
        X, Y = np.meshgrid(state[0] + r, state[1] + r)
        xy = np.column_stack([X.ravel(), Y.ravel()])
        d = np.hypot(xy[:, 0] - state[0], xy[:, 1] - state[1])
        keep = d <= radius_m
        xy, d = xy[keep], d[keep]
        psis = np.linspace(-np.pi, np.pi, 16, endpoint=False)
        poses = np.column_stack([np.repeat(xy, len(psis), axis=0), np.tile(psis, len(xy))])
        dd = np.repeat(d, len(psis)) + 0.05 * np.abs(((poses[:, 2] - state[2] + np.pi) % (2 * np.pi)) - np.pi)
        pc = self.planner_config if pc is None else pc
        fs = evaluate_footprints(grid, poses, self._footprint_model(grid, pc), pc.cvar_lethal,
                                 occupancy_lethal=pc.occupancy_lethal, unknown_cvar_lethal=pc.unknown_cvar_lethal)
        ok = np.asarray(fs.inside) & ~np.asarray(fs.lethal)
        if not ok.any():
            return None
        return poses[ok][int(np.argmin(dd[ok]))]

    def _plan_on(self, grid: GridMap, pc: Any, state: NDArray[np.float64],
                 probe: bool = False) -> tuple[Any, NDArray[np.float64] | None]:
        """RRT* (from the nearest valid pose when the start is invalid), then the grid search fallback.

        Returns the last planner result and the full path (prefixed with ``state`` after an escape)
        or None. RRT* is seeded from the count of plans made (``stats.n_replans``), which each plan
        advances; a ``probe`` (the relaxed or unshadowed shortcut's test plan) draws its own seed from
        ``stats.n_shortcut_probes`` and leaves ``n_replans`` and ``plan_statuses`` alone, so that a probe
        whose path is not taken leaves every later plan as it was.
        """
        from zestnav.planning import grid_search, plan
        from zestnav.planning.cost import CostField

        # one cost field (the loop's robot) for the goal choice and every search on this grid
        field = CostField.from_grid(grid, pc, self.config.robot)
        goal = self._reachable_goal(grid, self.goal_xy, pc, field=field)
        if probe:
            seed = self.seed * 100003 + 50021 * (1 + self.stats.n_shortcut_probes)
            self.stats.n_shortcut_probes += 1
        else:
            seed = self.seed * 100003 + self.stats.n_replans
        res = plan(grid, state, goal, pc, seed=seed, field=field)
        if not probe:
            self.stats.n_replans += 1
            self.stats.plan_statuses[res.status] = self.stats.plan_statuses.get(res.status, 0) + 1
        start = state
        if res.status == "start_invalid":
            # the robot stands too close to something lethal at the planner's footprint: plan from the
            # nearest valid pose and reach it first (MPPI's lethal penalty picks the way out)
            escape = self._escape_pose(grid, state, pc=pc)
            if escape is not None:
                start = escape
                res = plan(grid, escape, goal, pc, seed=seed, field=field)
                self.stats.n_escapes += 1
        if res.status == "unreachable" and self.nav.budget.fallback_grid_search:
            res = grid_search(grid, start, goal, pc, field=field)
            self.stats.n_grid_search_fallbacks += 1
        if res.status != "ok" or res.path is None or len(res.path) < 2:
            return res, None
        path = np.asarray(res.path, dtype=np.float64)
        if start is not state:
            path = np.vstack([state[None, :], path])
        return res, path

    def _shortcut(self, tier: str, ratio: float, path: NDArray[np.float64],
                  state: NDArray[np.float64]) -> tuple[Any, NDArray[np.float64], str] | None:
        """A shorter plan on ``tier``'s grid in place of a long strict ``path`` (the relaxed and unshadowed shortcuts).

        When ``path`` is longer than ``ratio`` times the straight distance to the goal, plan on the tier's grid
        with its planner config (a probe: its own seed) and return ``(res, path, tier)`` when that plan is
        shorter by the factor ``ratio``; None otherwise (also when the tier has no grid).
        """
        length = _path_length_m(path)
        if length <= ratio * float(np.hypot(*(self.goal_xy - state[:2]))):
            return None
        grid, pc = self._tier_setup(tier)
        if grid is None or pc is None or (tier == "unshadowed" and grid is self.grid):
            return None  # no grid, or the strict one again (the shadow lent nothing): no test plan
        res_t, path_t = self._plan_on(grid, pc, state, probe=True)
        if path_t is None or ratio * _path_length_m(path_t) >= length:
            return None
        self.stats.tier_plans[tier] += 1
        return res_t, path_t, tier

    def _replan(self, time_s: float, state: NDArray[np.float64]) -> bool:
        res, path = self._plan_on(self.grid, self.planner_config, state)
        tier = "strict"
        ratio = self.nav.relaxed_shortcut_ratio
        # map-based methods only: the other methods' grids carry no margins, the relaxed one differs only in noise
        if path is not None and ratio > 0 and self.method.grid == "zest":
            # a long detour: is it only the margins that close a short way? (the relaxed grid is built only then)
            got = self._shortcut("relaxed", ratio, path, state)
            if got is not None:
                res, path, tier = got
                self.stats.n_relaxed_shortcuts += 1
        uratio = self.nav.unshadowed_shortcut_ratio
        if path is not None and tier == "strict" and uratio > 0:
            # a long detour: is it only the water the hazard shadow guessed behind the grass that closes a short
            # way? Then drive that way: the camera labels the guessed cells on the approach
            got = self._shortcut("unshadowed", uratio, path, state)
            if got is not None:
                res, path, tier = got
                self.stats.n_unshadowed_shortcuts += 1
        for fallback in _FALLBACK_TIERS_UNSHADOWED_FIRST if uratio > 0 else _FALLBACK_TIERS:
            if path is not None:
                break
            if not self._tier_due(fallback, time_s):
                continue
            grid, pc = self._tier_setup(fallback)
            if grid is None or pc is None:
                continue
            res, path = self._plan_on(grid, pc, state)
            tier = fallback
            if path is not None:
                self.stats.tier_plans[fallback] += 1
        if path is not None:
            if not self.nav.no_path_clock_progress or self._progressed_since(self._no_path_since_s):
                self._no_path_since_s = None
        elif self._no_path_since_s is None:
            self._no_path_since_s = time_s
        self._next_replan_s = time_s + (self.nav.replan_period_s if tier == "strict"
                                        else min(self.nav.replan_period_s, self.nav.relaxed_replan_period_s))
        if (path is not None and tier == self.tier and (tier == "strict" or self.nav.path_switch_fallback_tiers)
                and self._keep_current(state, path, res, tier)):
            self.stats.n_kept_paths += 1
            return False
        if path is not None:
            self.path = path
            self.tier = tier
            self.plan_status = res.status if tier == "strict" else f"{res.status}_{tier}"
            return True
        self.plan_status = res.status
        self.stats.n_plan_failures += 1
        grid, pc = self._tier_setup()
        if self.path is not None and not self.path_is_valid(grid, self.path, state, pc):
            self.path = None
        # retry soon: the map changes as the robot looks around
        self._next_replan_s = time_s + min(self.nav.replan_period_s, 0.5)
        return False

    def _progressed_since(self, time_s: float | None) -> bool:
        """Whether the robot has moved ``stall_progress_m`` since ``time_s`` (True when ``time_s`` is None).

        The progress anchor (:meth:`update`) moves to the robot's position, with the time, whenever the robot is
        more than ``stall_progress_m`` from it; a later anchor time is progress since ``time_s``.
        """
        if time_s is None:
            return True
        anchor = self._progress_anchor
        return anchor is not None and anchor[0] > time_s

    def _keep_current(self, state: NDArray[np.float64], new_path: NDArray[np.float64], res: Any,
                      tier: str) -> bool:
        """Hysteresis: keep the current path when a new plan to the same place is not clearly cheaper.

        RRT*'s anytime answers differ from replan to replan (another side of a tree, another gap);
        switching each time makes the robot dither. The current path is kept while it is valid, ends
        within the goal tolerance of the new plan's end, and the new plan's cost is not below
        ``(1 - path_switch_gain)`` times the cost of the current path's remainder on the new grid.
        ``tier`` is the tier both paths were planned on (the current one is driven on it): its grid and
        footprint judge the current path (``path_switch_fallback_tiers`` lets the fallback tiers keep theirs).
        """
        gain = self.nav.path_switch_gain
        if gain <= 0 or self.path is None or len(self.path) < 2 or res is None or not np.isfinite(res.cost):
            return False
        if np.hypot(*(self.path[-1, :2] - new_path[-1, :2])) > self.nav.goal_tolerance_m:
            return False
        grid, pc = self._tier_setup(tier)
        if grid is None or pc is None or not self.path_is_valid(grid, self.path, state, pc):
            return False
        from zestnav.planning.cost import CostField

        d = np.hypot(self.path[:, 0] - state[0], self.path[:, 1] - state[1])
        i0 = int(np.argmin(d))
        rest = np.vstack([state[None, :], self.path[i0 + 1:]]) if i0 + 1 < len(self.path) else None
        if rest is None or len(rest) < 2:
            return False
        # inf when some part of the remainder is invalid on the new grid: then the new plan is taken
        old_cost = CostField.from_grid(grid, pc, self.config.robot).path_cost(rest[:, :2])
        return bool(np.isfinite(old_cost) and float(res.cost) >= (1.0 - gain) * old_cost)

    def _safe_turn_direction(self, state: NDArray[np.float64], max_turn_rad: float = 0.3,
                             directions: tuple[float, ...] = (1.0, -1.0)) -> float:
        """+1 (counter-clockwise), -1 or 0: a direction in which turning in place adds no lethal cell under the body.

        The body (10 % over the robot's outline) is checked on the grid *before* the own-footprint
        clearing, at headings up to ``max_turn_rad`` away; cells already under the body are ignored
        (the robot stands there). A cell is under the body when its centre is, or with
        ``navigation.overlap_cells`` when the body overlaps any part of it (an obstacle face may lie anywhere
        inside an occupied cell: with the centre rule a corner turning beside a box face on a cell boundary
        can reach it unseen). ``directions`` are tried in order (the first is returned when nothing is
        lethal nearby).
        """
        from zestnav.planning.footprint import lethal_from_layers

        g = self._base_grid if self._base_grid is not None else self.grid
        if g is None or "occupancy" not in g:
            return directions[0]
        r = g.resolution_m
        half_l, half_w = 0.55 * self.config.robot.length_m, 0.55 * self.config.robot.width_m
        state = np.asarray(state, dtype=float)
        got = body_window(state[None, :2], half_l, half_w, g.origin_xy, r, g.shape)
        if got is None:
            return directions[0]
        (iy0, iy1, ix0, ix1), cx, cy = got
        pc = self.planner_config
        win = np.s_[iy0:iy1, ix0:ix1]
        occ = np.asarray(g["occupancy"])[win]
        if "cvar" in g and "count" in g:  # the planner's rule (the geometric grids' CVaR is 1: never lethal)
            lethal = lethal_from_layers(np.asarray(g["cvar"])[win], np.asarray(g["count"])[win], occ, pc.cvar_lethal,
                                        occupancy_lethal=pc.occupancy_lethal,
                                        unknown_cvar_lethal=pc.unknown_cvar_lethal)
        else:
            lethal = occ >= pc.occupancy_lethal
        if self.nav.turn_in_vegetation and self.nav.keep_unlabelled_obstacles:
            veg = self._turn_vegetation()  # masks of the same grid g
            if veg is not None:
                lethal = lethal & ~veg[win]
        if self.nav.turn_check_filled:
            rim = self._filled_lethal()
            if rim is not None:
                lethal = lethal | rim[win]
        if not lethal.any():
            return directions[0]
        cell_m = r if self.nav.overlap_cells else 0.0
        for direction in directions:
            # the start pose, then headings up to max_turn_rad away in six steps
            poses = np.array([[state[0], state[1], float(state[2]) + direction * max_turn_rad * k / 6]
                              for k in range(7)])
            if not swept_onto_lethal(lethal, cx, cy, poses, half_l, half_w, cell_m):
                return direction
        return 0.0

    def _fallback_mppi(self, planner_config: Any, seed_offset: int) -> Any:
        """The MPPI of a fallback tier (its own footprint and noise stream), built when first needed."""
        from zestnav.control import MPPI

        return MPPI(self._mppi_config(), self.config.robot, planner_config, seed=self.seed + seed_offset)

    def _tier_due(self, tier: str, time_s: float) -> bool:
        """Whether the fallback ``tier`` may be tried now (with no strict path).

        relaxed: always (walled in by the margins: plan without them at the robot's own size);
        tight: once there has been no path for ``tight_after_s`` (the robot has looked around; a gap
        narrower than the relaxed footprint) or while it is driven; uninferred: likewise after
        ``uninferred_after_s`` (off when None; walled in by values no answer gave, water inferred
        behind grass or filled holes: plan on what was observed, the camera labels that ground as
        the robot approaches it); squeeze: once the robot has not moved ``stall_progress_m`` for
        ``squeeze_after_s`` (off when None; stuck with no path, or with paths it cannot follow: the
        turning disc of every other tier is too large for the gap) or while it is driven; far_label:
        likewise after ``far_label_after_s`` (walled in by labels seen only from afar); unshadowed: with
        ``unshadowed_shortcut_ratio`` (the strict grid without the hazard shadow's guesses). The tiers are tried
        in :data:`_FALLBACK_TIERS` order, unshadowed first when it is on.
        """
        if tier == "relaxed":
            return True
        if tier == "unshadowed":  # when the shadow lent nothing this is the strict grid again: not tried
            return self.unshadowed_grid is not None and self.unshadowed_grid is not self.grid
        if tier in ("squeeze", "far_label"):
            after = self.nav.squeeze_after_s if tier == "squeeze" else self.nav.far_label_after_s
            if after is None:
                return False
            anchor = self._progress_anchor
            return self.tier == tier or (anchor is not None and time_s - anchor[0] >= after)
        after = self.nav.tight_after_s if tier == "tight" else self.nav.uninferred_after_s
        if after is None:
            return False
        waited = self._no_path_since_s is not None and time_s - self._no_path_since_s >= after
        return self.tier == tier or waited

    def _tier_setup(self, tier: str | None = None) -> tuple[GridMap | None, Any]:
        """The grid and planner config ``tier`` (default: the one being driven) plans and drives on.

        strict: the grid with the margins at the planning footprint; relaxed: the grid without the
        margins (``relaxed_grid``) at ``relaxed_footprint_scale``; tight: the same grid at
        ``tight_footprint_scale`` (config None when that is off); uninferred: without the margins and
        without the inferred values (``uninferred_grid``) at the relaxed footprint; squeeze: the
        relaxed grid at ``squeeze_footprint_scale`` with the turning disc ``squeeze_node_footprint_scale``;
        far_label: ``far_label_grid`` at the relaxed footprint. The grid is None when the tier is off or
        no grid has been built yet.
        """
        tier = self.tier if tier is None else tier
        if tier == "strict":
            return self.grid, self.planner_config
        if tier == "squeeze":
            return self.relaxed_grid, self.squeeze_planner_config
        if tier == "far_label":
            return self.far_label_grid, self.relaxed_planner_config
        if tier == "uninferred":
            return self.uninferred_grid, self.relaxed_planner_config
        if tier == "unshadowed":
            return self.unshadowed_grid, self.planner_config
        if tier == "tight":
            return self.relaxed_grid, self.tight_planner_config
        return self.relaxed_grid, self.relaxed_planner_config

    def _tier_controller(self) -> Any:
        """The MPPI of the tier being driven: ``mppi``, or a fallback tier's own (its footprint, its noise stream)."""
        if self.tier == "strict":
            return self.mppi
        if self.tier not in self.fallback_mppi:
            self.fallback_mppi[self.tier] = self._fallback_mppi(self._tier_setup()[1],
                                                                1 + _FALLBACK_TIERS.index(self.tier))
        return self.fallback_mppi[self.tier]

    def update(self, time_s: float, state: ArrayLike) -> bool:
        """Fuse arrived answers, rebuild the grid and replan as due. Returns whether it replanned."""
        s = as_pose2d(state, "state")
        if (self._progress_anchor is None
                or np.hypot(*(s[:2] - self._progress_anchor[1])) > self.nav.stall_progress_m):
            self._progress_anchor = (float(time_s), s[:2].copy())
        self._fuse(float(time_s), s)
        new_grid = False
        if time_s >= self._next_grid_s and (self._dirty or self.grid is None or self.method.grid == "ground_truth"):
            self._rebuild_grids(s)
            self.stats.n_grids += 1
            self._dirty = False
            self._next_grid_s = time_s + self.nav.map_period_s
            new_grid = True
        if self.method.grid == "convoi" or self.goal_xy is None or self.grid is None:
            return False
        need = self.path is None or time_s >= self._next_replan_s
        if not need and new_grid:
            grid, pc = self._tier_setup()
            if not self.path_is_valid(grid, self.path, s, pc):
                self.stats.n_invalid_path_replans += 1
                need = True
        if need:
            return self._replan(float(time_s), s)
        return False

    def step(self, time_s: float, state: ArrayLike) -> NavStep:
        """One control tick: :meth:`update`, then MPPI at ``control_period_s`` (the command is held between).

        Parameters
        ----------
        time_s : float
        state : (3,) array_like
            Current pose (x, y, psi) in the map frame.

        Returns
        -------
        NavStep
        """
        s = as_pose2d(state, "state")
        replanned = self.update(time_s, s)
        if time_s + 1e-9 < self._next_control_s:
            return NavStep(self._command.copy(), self.path, self._rollout, replanned, "tracking")
        self._next_control_s = time_s + self.nav.control_period_s
        self._prev_alt_turn, self._alt_turn = self._alt_turn, 0.0
        if self.goal_xy is not None and np.hypot(*(self.goal_xy - s[:2])) <= self.nav.goal_tolerance_m:
            self._command = np.zeros(2)
            return NavStep(self._command.copy(), self.path, None, replanned, "goal")
        if time_s < self._backoff_until_s:  # a back-off of veto_backoff_after_s in progress
            back = self._backoff_command()
            if not self._command_enters_lethal(s, back):
                self._command = back
                return NavStep(self._command.copy(), self.path, None, replanned, "backing")
            self._backoff_until_s = -np.inf
        escape = self._escape_command(float(time_s), s)
        if escape is not None:
            self._command = escape
            return NavStep(self._command.copy(), self.path, None, replanned, "escaping")
        scan = self._bank_scan_command(float(time_s), s)
        if scan is not None:
            self.stats.n_scan_ticks += 1
            self._command = scan
            return NavStep(self._command.copy(), self.path, None, replanned, "scanning")
        if self.path is None or self.grid is None:
            if self.method.grid == "convoi":
                self._command = np.zeros(2)
                return NavStep(self._command.copy(), None, None, replanned, "waiting")
            # recovery: turn in place to look around (the camera only sees ahead), in a direction whose
            # swept corners hit nothing; with both blocked, back off (with the collision monitor) or stand still
            self._command = (self._monitor_alternative(s) if self._monitor_s() > 0
                             else np.array([0.0, 0.5 * self._safe_turn_direction(s)]))
            return NavStep(self._command.copy(), None, None, replanned, "no_path")
        if self.method.grid == "convoi" and np.hypot(*(self.path[-1, :2] - s[:2])) < 0.3:
            self._command = np.zeros(2)
            return NavStep(self._command.copy(), self.path, None, replanned, "waiting")
        if self.nav.rotate_to_path_rad > 0:
            # rotation shim (as Nav2's RotationShimController): face the path before driving along it, so the
            # camera has looked at the ground the robot is about to enter (it only sees +/- hfov/2 ahead)
            turn = self._turn_to_path(s, self.nav.rotate_to_path_rad)
            if turn is not None:
                self.stats.n_rotations += 1
                self._command = turn
                return NavStep(self._command.copy(), self.path, None, replanned, "rotating")
        tier_grid = self._tier_setup()[0]
        speed_count = self._speed_count(tier_grid)
        # the keyword only when set: a controller without it (step(state, grid, path)) still drives
        kw = {} if speed_count is None else {"speed_count": speed_count}
        res = self._tier_controller().step(s, tier_grid, self.path, **kw)
        self._command = np.asarray(res.command, dtype=np.float64).reshape(2).copy()
        self._rollout = None if getattr(res, "rollout", None) is None else np.asarray(res.rollout)
        if self._monitor_s() > 0 and self._command_enters_lethal(s, self._command):
            # the collision monitor: not onto a lethal cell the body is not on (turn, back off or stop; replan soon)
            self.stats.n_command_vetoes += 1
            self._next_replan_s = min(self._next_replan_s, time_s + 0.5)
            if self._starts_escape(float(time_s), s):
                self._command = self._escape_command(float(time_s), s)
                return NavStep(self._command.copy(), self.path, None, replanned, "escaping")
            if self._starts_backoff(time_s, s):
                self.stats.n_veto_backoffs += 1
                self._command = self._backoff_command()
                return NavStep(self._command.copy(), self.path, None, replanned, "backing")
            self._command = self._monitor_alternative(s)
            return NavStep(self._command.copy(), self.path, self._rollout, replanned, "vetoed")
        if self._holds_for_unseen(time_s, s, self._command):
            self.stats.n_unseen_holds += 1
            self._command = self._look_command(s)
            return NavStep(self._command.copy(), self.path, self._rollout, replanned, "looking")
        return NavStep(self._command.copy(), self.path, self._rollout, replanned, "tracking")

    def _speed_count(self, g: GridMap | None) -> NDArray[np.float64] | None:
        """The count MPPI's speed factor reads on the driven grid ``g`` (``speed_count_from_answers``), or None.

        ``g``'s count where the grid before hole filling and margins (the base grid) holds a count too, 0
        where it holds none: the lowest count hole filling lent to unobserved cells is not an observation.
        None (the driven grid's own count) when the rule is off, for the other methods' grids, or when
        the base grid does not match ``g``'s geometry. Cached per driven grid.
        """
        b = self._base_grid
        if (not self.nav.speed_count_from_answers or g is None or b is None or self.method.grid != "zest"
                or "count" not in g or "count" not in b or b.shape != g.shape
                or not np.allclose(b.origin_xy, g.origin_xy) or b.resolution_m != g.resolution_m):
            return None
        if self._speed_count_cache is not None and self._speed_count_cache[0] is g:
            return self._speed_count_cache[1]
        count = np.asarray(g["count"], dtype=np.float64)
        out = np.where(np.asarray(b["count"]) > 0, count, 0.0)
        self._speed_count_cache = (g, out)
        return out

    def _unseen_cells(self) -> tuple[GridMap, NDArray[np.bool_]] | None:
        """The planning grid and its flat, unoccupied, range-sensed cells that hold no answer (count 0).

        Count 0 on the planning grid: hole filling (``fill_unobserved_m``) has lent the labels around to
        the small gaps between one image's labelled points (on the grid before it, those gaps would hold
        the robot at every step; session 24). With ``unseen_fill_m``, the count of the grid before hole filling,
        refilled over that radius instead. With ``unseen_rim_m``, also the cells :meth:`_hazard_rim` finds on the
        grid before hole filling. Cached per grid. None when the look-before-entering check
        does not apply to the method (it needs labels and speed conditioning) or there is no grid yet.
        """
        g = self.grid
        if (g is None or self.method.grid != "zest" or not self.method.speed_conditioning
                or "count" not in g or "occupancy" not in g):
            return None
        if self._unseen_cache is not None and self._unseen_cache[0] is g:
            return self._unseen_cache
        # ground the range sensors have seen (a finite elevation, flat) that no answer labels; ground nothing has
        # seen (inside tall grass, occluded) stays the planner's business: waiting would not show it to the camera
        seen = np.isfinite(np.asarray(g["elevation"])) if "elevation" in g else np.ones(g.shape, dtype=bool)
        count = np.asarray(g["count"])
        b, fill_m = self._base_grid, self.nav.unseen_fill_m
        if fill_m is not None and b is not None:
            # unseen_fill_m: the grid before hole filling, refilled over a smaller radius than the planning grid's
            count = self._fill_holes(b, radius_m=fill_m)[1] if fill_m > 0 else np.asarray(b["count"])
        unlabelled = count <= 0
        if self.nav.unseen_rim_m > 0 and b is not None and "cvar" in b:
            # unseen_rim_m: the unlabelled rim beside a labelled hazard counts, whatever hole filling lent it
            unlabelled = unlabelled | self._hazard_rim(b, self.nav.unseen_rim_m)
        unseen = (unlabelled & seen & self._flat_cells(g)
                  & (np.asarray(g["occupancy"]) < self.planner_config.occupancy_lethal))
        self._unseen_cache = (g, unseen)
        return self._unseen_cache

    def _hazard_rim(self, b: GridMap, radius_m: float) -> NDArray[np.bool_]:
        """``(H, W)`` cells of ``b`` (the grid before hole filling) no answer labels (count 0) within ``radius_m``
        of :meth:`_flat_hazard_mask`'s cells."""
        hazard = self._flat_hazard_mask(b)
        if not hazard.any():
            return np.zeros(b.shape, dtype=bool)
        return within_m(hazard, radius_m, b.resolution_m) & (np.asarray(b["count"]) <= 0)

    def _holds_for_unseen(self, time_s: float, state: NDArray[np.float64], command: NDArray[np.float64]) -> bool:
        """Look before entering (``unseen_check_m``): whether ``command`` drives onto unlabelled flat ground.

        Only forward commands are held (a turn in place is how the camera looks; backing off is the collision
        monitor's business). The swept outline is rolled out over ``unseen_check_m`` of travel at the command
        (:func:`command_enters_lethal` on the unseen cells; cells under the outline now are ignored). A hold
        that has lasted ``unseen_wait_s`` is released: the check is then off for ``unseen_pass_s``. A forward
        command that is not held ends the current hold.
        """
        reach = self.nav.unseen_check_m
        v = float(command[0])
        if reach <= 0 or time_s < self._unseen_off_until_s:
            return False
        if v <= 0.02:  # turning in place (or backing off): not a step onto new ground
            return False
        got = self._unseen_cells()
        if got is None:
            return False
        g, unseen = got
        half_l, half_w = 0.5 * self.config.robot.length_m, 0.5 * self.config.robot.width_m
        horizon_s = min(reach / v, 5.0)
        if not command_enters_lethal(unseen, g.origin_xy, g.resolution_m, state, command, horizon_s,
                                     min(self.nav.control_period_s, 0.05), half_l, half_w):
            self._unseen_hold_since_s = None
            return False
        if self._unseen_hold_since_s is None:
            self._unseen_hold_since_s = float(time_s)
        if time_s - self._unseen_hold_since_s >= self.nav.unseen_wait_s:
            self.stats.n_unseen_releases += 1
            self._unseen_hold_since_s = None
            self._unseen_off_until_s = float(time_s) + self.nav.unseen_pass_s
            return False
        return True

    def _flat_hazard_mask(self, g: GridMap) -> NDArray[np.bool_]:
        """``(H, W)`` flat cells of ``g`` that answers label lethal (``count > 0``, CVaR below ``cvar_lethal``, no
        obstacle): water and mud the camera has seen. ``g`` holds ``count`` and ``cvar``."""
        pc = self.planner_config
        occ = np.asarray(g["occupancy"]) if "occupancy" in g else np.zeros(g.shape)
        with np.errstate(invalid="ignore"):
            return ((np.asarray(g["count"]) > 0) & (np.asarray(g["cvar"]) < pc.cvar_lethal)
                    & (occ < pc.occupancy_lethal) & self._flat_cells(g))

    def _flat_hazard_xy(self) -> NDArray[np.float64] | None:
        """``(N, 2)`` centres of the monitor's grid's flat cells that answers label lethal (``count > 0``, CVaR
        below ``cvar_lethal``, no obstacle): water and mud the camera has seen. Cached per grid; None without
        labels."""
        g = self._base_grid
        if g is None or "cvar" not in g or "count" not in g or "occupancy" not in g:
            return None
        if self._flat_hazard_cache is not None and self._flat_hazard_cache[0] is g:
            return self._flat_hazard_cache[1]
        iy, ix = np.nonzero(self._flat_hazard_mask(g))
        r = g.resolution_m
        xy = np.column_stack([g.origin_xy[0] + (ix + 0.5) * r, g.origin_xy[1] + (iy + 0.5) * r])
        self._flat_hazard_cache = (g, xy)
        return xy

    def _bank_scan_due(self, state: NDArray[np.float64]) -> bool:
        """Whether a look along the bank (``bank_scan_m``) starts here: labelled flat hazard cells lie within
        ``bank_scan_m`` of the robot and no earlier look started within ``bank_scan_spacing_m``."""
        reach = self.nav.bank_scan_m
        if reach <= 0 or self.method.grid != "zest" or self.goal_xy is None:
            return False
        if any(np.hypot(*(state[:2] - p)) < self.nav.bank_scan_spacing_m for p in self._scan_sites):
            return False
        xy = self._flat_hazard_xy()
        return xy is not None and bool((np.hypot(xy[:, 0] - state[0], xy[:, 1] - state[1]) <= reach).any())

    def _bank_scan_command(self, time_s: float, state: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The command of the look along the bank (``bank_scan_m``) in progress or starting now, else None.

        A look faces ``bank_scan_angle_rad`` to one side of the heading it started at (the side of the path
        first), then as far to the other, turning in place at ``bank_scan_radps`` while the turn is safe
        (:meth:`_safe_turn_direction`; a side whose turn is not is skipped) and standing still at each side
        until an answer to an image captured there has been fused, at most ``bank_scan_wait_s``. A turn that
        has not reached its side within ``bank_scan_wait_s`` stops where it is and waits there as if it had.
        """
        if not self._scan_targets:
            if not self._bank_scan_due(state):
                return None
            self.stats.n_bank_scans += 1
            self._scan_sites.append(state[:2].copy())
            err = (0.0 if self.path is None
                   else path_heading_error(self.path, state, self.nav.rotate_to_path_lookahead_m))
            first = -1.0 if err < 0 else 1.0
            a = self.nav.bank_scan_angle_rad
            self._scan_targets = [float(state[2] + first * a), float(state[2] - first * a)]
            self._scan_side_since_s, self._scan_reached_s = time_s, None
        while self._scan_targets:
            err = float(np.arctan2(np.sin(self._scan_targets[0] - state[2]), np.cos(self._scan_targets[0] - state[2])))
            if self._scan_reached_s is None:
                if abs(err) > 0.05 and time_s - self._scan_side_since_s < self.nav.bank_scan_wait_s:
                    d = float(np.sign(err))
                    if self._safe_turn_direction(state, directions=(d,)) == d:
                        rate = min(self.nav.bank_scan_radps, abs(err) / self.nav.control_period_s)
                        return np.array([0.0, d * rate])
                    self._next_scan_side(time_s)  # that side cannot be faced from here
                    continue
                self._scan_reached_s = time_s
            waited_s = time_s - self._scan_reached_s
            if self._answered_since(self._scan_reached_s) or waited_s >= self.nav.bank_scan_wait_s:
                self._next_scan_side(time_s)
                continue
            return np.zeros(2)
        return None

    def _answered_since(self, t_s: float) -> bool:
        """Whether an answer to an image captured at or after ``t_s`` has been fused with values (the fusion
        records are in the order they were fused, and an answer is fused after its image's capture)."""
        for f in reversed(self.stats.fusions):
            if f.fused_time_s < t_s - 1e-9:
                return False
            if f.capture_time_s >= t_s - 1e-9 and f.n_points > 0:
                return True
        return False

    def _next_scan_side(self, time_s: float) -> None:
        self._scan_targets.pop(0)
        self._scan_side_since_s, self._scan_reached_s = time_s, None

    def _turn_to_path(self, state: NDArray[np.float64], min_error_rad: float) -> NDArray[np.float64] | None:
        """A turn in place towards the path (``rotate_to_path_radps``) when the path point
        ``rotate_to_path_lookahead_m`` ahead lies more than ``min_error_rad`` off the heading and that turn is
        safe (:meth:`_safe_turn_direction`); else None. The rotation shim's and the look-before-entering hold's."""
        if self.path is None or len(self.path) == 0:
            return None
        err = path_heading_error(self.path, state, self.nav.rotate_to_path_lookahead_m)
        if abs(err) <= min_error_rad:
            return None
        d = float(np.sign(err))
        if self._safe_turn_direction(state, directions=(d,)) != d:
            return None
        return np.array([0.0, d * self.nav.rotate_to_path_radps])

    def _look_command(self, state: NDArray[np.float64]) -> NDArray[np.float64]:
        """While held by the look-before-entering check: turn in place towards the path when it lies more than
        ``rotate_to_path_rad`` (at least 0.3 rad) off the heading and that turn is safe, else stand still."""
        turn = self._turn_to_path(state, max(self.nav.rotate_to_path_rad, 0.3))
        return np.zeros(2) if turn is None else turn

    def _monitor_lethal(self) -> tuple[GridMap, NDArray[np.bool_]] | None:
        """The grid the collision monitor reads (before margins and own-footprint clearing) and its lethal cells.

        Only cells with evidence count: occupied or lethal by CVaR, and observed (``count > 0``; the
        baselines' grids claim a saturated count); with ``keep_unlabelled_obstacles`` also the occupied
        cells no answer labels that are not vegetation the robot stands in (:meth:`_unlabelled_obstacles`).
        Cached per grid (its build pose decides what the robot stands in).
        """
        from zestnav.planning.footprint import lethal_from_layers

        g = self._base_grid if self._base_grid is not None else self.grid
        if g is None or "occupancy" not in g:
            return None
        if self._monitor_cache is not None and self._monitor_cache[0] is g:
            return self._monitor_cache
        pc = self.planner_config
        occ = np.asarray(g["occupancy"])
        if "cvar" in g and "count" in g:
            cn = np.asarray(g["count"])
            lethal = lethal_from_layers(np.asarray(g["cvar"]), cn, occ, pc.cvar_lethal,
                                        occupancy_lethal=pc.occupancy_lethal) & (cn > 0)
            if self.nav.keep_unlabelled_obstacles:
                lethal = lethal | self._unlabelled_obstacles(g, cn)
        else:
            lethal = occ >= pc.occupancy_lethal
        self._monitor_cache = (g, lethal)
        return self._monitor_cache

    def _unlabelled_obstacles(self, g: GridMap, count: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Occupied cells no answer labels that are not vegetation the robot stands in (``keep_unlabelled_obstacles``).

        An occupied cell with count 0 is vegetation the robot stands in when it is 8-connected, through cells
        occupied before the vegetation release, to such a cell under the robot's outline at the pose the grid
        was built at (the own-footprint clearing's rule, ``clear_ring_connected_only``); any other is taken
        for an obstacle: a box face the camera has not labelled, beside a robot on free ground.
        """
        thr = self.planner_config.occupancy_lethal
        occupied = np.asarray(g["occupancy"]) >= thr
        unlabelled = occupied & (count <= 0)
        state = self._base_state
        if not unlabelled.any() or state is None:
            return unlabelled
        obstacle = self._obstacles_before_release(g)
        got = body_window(state[None, :2], 0.5 * self.config.robot.length_m, 0.5 * self.config.robot.width_m,
                          g.origin_xy, g.resolution_m, g.shape)
        if got is None:
            return unlabelled
        (iy0, iy1, ix0, ix1), cx, cy = got
        seeds = np.zeros(g.shape, dtype=bool)
        seeds[iy0:iy1, ix0:ix1] = rect_mask(cx[None, :] - state[0], cy[:, None] - state[1], state[2],
                                            0.5 * self.config.robot.length_m, 0.5 * self.config.robot.width_m)
        stood_in = connected_to(obstacle, seeds, np.ones(g.shape, dtype=bool))
        return unlabelled & ~stood_in

    def _obstacles_before_release(self, g: GridMap) -> NDArray[np.bool_]:
        """Cells of ``g`` occupied now or before the vegetation release (the raw occupancy of the grid it was
        refined from): the cells through which the vegetation rules connect grass to the robot's outline."""
        thr = self.planner_config.occupancy_lethal
        occupied = np.asarray(g["occupancy"]) >= thr
        raw = self._raw_occupancy
        return occupied | (raw >= thr) if raw is not None and raw.shape == occupied.shape else occupied

    def _filled_lethal(self) -> NDArray[np.bool_] | None:
        """Never-observed cells of the monitor's grid that hole filling makes lethal (``turn_check_filled``).

        :func:`fill_unobserved` with the planning grid's settings (``fill_unobserved_m``, flat sources,
        ``fill_lethal_enclosed_only``) on the grid before margins; cached per grid. None for the baselines'
        grids, without hole filling, or without a grid.
        """
        g = self._base_grid if self._base_grid is not None else self.grid
        if (g is None or self.method.grid != "zest" or self.nav.fill_unobserved_m <= 0
                or not {"cvar", "count"} <= set(g.layers)):
            return None
        if self._filled_cache is not None and self._filled_cache[0] is g:
            return self._filled_cache[1]
        cv, cn = self._fill_holes(g)
        out = (np.asarray(g["count"]) <= 0) & (cn > 0) & (cv < self.planner_config.cvar_lethal)
        self._filled_cache = (g, out)
        return out

    def _turn_vegetation(self) -> NDArray[np.bool_] | None:
        """Unlabelled occupied cells the turn-in-place check ignores (``turn_in_vegetation``); cached per grid.

        The cells :meth:`_unlabelled_obstacles` takes for vegetation the robot stands in, restricted to 1 m
        round the pose the grid was built at: an occupied cell with count 0, 8-connected through occupied
        cells (before the vegetation release) to one under the outline, in a group that also holds a labelled
        passable cell (tall grass the vegetation release freed), and not next (3 x 3) to a labelled lethal cell
        (a rock's or a box's unlabelled face beside its labelled top stays an obstacle). None without a grid.
        """
        from scipy import ndimage

        g = self._base_grid if self._base_grid is not None else self.grid
        state = self._base_state
        if g is None or state is None or not {"occupancy", "count", "cvar"} <= set(g.layers):
            return None
        if self._turn_veg_cache is not None and self._turn_veg_cache[0] is g:
            return self._turn_veg_cache[1]
        pc = self.planner_config
        thr = pc.occupancy_lethal
        occ, cn, cv = np.asarray(g["occupancy"]), np.asarray(g["count"]), np.asarray(g["cvar"])
        obstacle = self._obstacles_before_release(g)
        out = np.zeros(g.shape, dtype=bool)
        got = body_window(state[None, :2], 1.0, 1.0, g.origin_xy, g.resolution_m, g.shape)
        if got is not None:
            (iy0, iy1, ix0, ix1), cx, cy = got
            win = np.s_[iy0:iy1, ix0:ix1]
            near = np.hypot(cx[None, :] - state[0], cy[:, None] - state[1]) <= 1.0
            seeds = rect_mask(cx[None, :] - state[0], cy[:, None] - state[1], state[2],
                              0.5 * self.config.robot.length_m, 0.5 * self.config.robot.width_m)
            ob, c, v = obstacle[win] & near, cn[win], cv[win]
            labels, _ = ndimage.label(ob, structure=np.ones((3, 3), dtype=bool))
            stood = np.unique(labels[ob & seeds])
            stood = stood[stood > 0]
            veg_groups = np.unique(labels[ob & (c > 0) & (v >= pc.cvar_lethal)])
            keep = np.intersect1d(stood, veg_groups[veg_groups > 0])
            if keep.size:
                lethal_lab = (c > 0) & (v < pc.cvar_lethal)
                beside = ndimage.maximum_filter(lethal_lab, size=3, mode="constant")
                out[win] = np.isin(labels, keep) & (occ[win] >= thr) & (c <= 0) & ~beside
        self._turn_veg_cache = (g, out)
        return out

    def _monitor_s(self) -> float:
        """The collision monitor's look-ahead now: ``squeeze_command_check_s`` when set on the squeeze tier (and
        with ``squeeze_monitor_sticky`` on every tier once the squeeze tier has planned), else ``command_check_s``."""
        if (self.tier == "squeeze" and self.nav.squeeze_command_check_s > 0) or self._monitor_stuck_on():
            return self.nav.squeeze_command_check_s
        return self.nav.command_check_s

    def _monitor_stuck_on(self) -> bool:
        """Whether ``squeeze_monitor_sticky`` keeps the squeeze tier's monitor (``squeeze_command_check_s``) on
        every tier: the squeeze tier has planned."""
        return (self.nav.squeeze_monitor_sticky and self.nav.squeeze_command_check_s > 0
                and self.stats.tier_plans["squeeze"] > 0)

    def _backoff_command(self) -> NDArray[np.float64]:
        """``(-command_check_reverse_mps, 0)``: straight backwards, slowly (the monitor's and the back-off's)."""
        return np.array([-self.nav.command_check_reverse_mps, 0.0])

    def _starts_backoff(self, time_s: float, state: NDArray[np.float64]) -> bool:
        """Whether a vetoed robot starts a back-off now (``veto_backoff_after_s``): no progress
        (``stall_progress_m``) for that long, none started within that long, and backing off is safe."""
        after = self.nav.veto_backoff_after_s
        if after is None or self.nav.command_check_reverse_mps <= 0 or self._progress_anchor is None:
            return False
        if time_s - max(self._progress_anchor[0], self._backoff_until_s) < after:
            return False
        if self._command_enters_lethal(state, self._backoff_command()):
            return False
        self._backoff_until_s = time_s + self.nav.veto_backoff_s
        return True

    def _monitor_bare(self) -> bool:
        """Whether the monitor checks the bare outline (no margin): on the tight and squeeze tiers, and on every tier
        once the sticky squeeze monitor is on."""
        return self.tier in ("tight", "squeeze") or self._monitor_stuck_on()

    def _monitor_body(self) -> tuple[float, float, str]:
        """Half-length, half-width and cell rule of the body the collision monitor checks on the tier driven."""
        # the tight and squeeze tiers pass gaps barely wider than the robot: there only the outline counts, and
        # so after a squeeze on every tier (squeeze_monitor_sticky: the robot is in the pocket it squeezed into);
        # with a margin of half a cell the centre rule takes every cell the outline overlaps only at axis-aligned
        # headings (at a diagonal one a reached cell's centre can lie 0.07 m off); the bare outline takes them all
        # with the overlap rule when overlap_cells is set
        bare = self._monitor_bare()
        m = 0.0 if bare else self.nav.command_check_margin_m
        scale = self._tier_setup()[1].footprint_scale  # never larger than the footprint the tier plans with
        half_l = min(0.5 * self.config.robot.length_m + m, 0.5 * self.config.robot.length_m * max(scale, 1.0))
        half_w = min(0.5 * self.config.robot.width_m + m, 0.5 * self.config.robot.width_m * max(scale, 1.0))
        return half_l, half_w, ("overlap" if bare and self.nav.overlap_cells else "centre")

    def _starts_escape(self, time_s: float, state: NDArray[np.float64]) -> bool:
        """Whether a vetoed robot starts an escape now (``escape_after_s``), and if so plan it.

        Due when the robot has not moved ``stall_progress_m`` for ``escape_after_s``, counted from the end of its
        last escape too, and a path exists. The escape (:func:`~zestnav.navigation.escape.plan_escape`) is
        searched on the monitor's lethal cells with the monitor's body, towards the path point
        ``rotate_to_path_lookahead_m`` past the point nearest the robot; a failed search waits
        ``escape_after_s`` again.
        """
        from zestnav.navigation.escape import plan_escape

        after = self.nav.escape_after_s
        if after is None or self._progress_anchor is None or self.path is None or len(self.path) == 0:
            return False
        if time_s - max(self._progress_anchor[0], self._escape_until_s) < after:
            return False
        got = self._monitor_lethal()
        if got is None:
            return False
        g, lethal = got
        self._escape_until_s = time_s  # the next search waits escape_after_s whatever this one finds
        self.stats.n_escape_searches += 1
        target = _path_point_ahead(self.path[:, :2], state, self.nav.rotate_to_path_lookahead_m)
        half_l, half_w, cells = self._monitor_body()
        found = plan_escape(lethal, g.origin_xy, g.resolution_m, state, target, half_l, half_w, cells=cells,
                            forward_blocked=self._escape_blocked(g), outline_half_m=self._monitor_outline())
        if not found.found:
            return False
        self._escape_moves = list(found.moves)
        self._escape_move_start = None
        self.stats.n_escape_manoeuvres += 1
        return True

    def _escape_blocked(self, g: GridMap) -> NDArray[np.bool_] | None:
        """``(H, W)`` cells of the monitor's grid ``g`` the escape's forward moves keep off (``escape_avoid_unseen``).

        The hazard shadow's never-seen cells (layer ``known`` 0: no ray and no label has reached them) that no
        answer labels (count 0) on the grid before the hazard shadow: what lies there (a stream's edge inside
        tall grass) is unknown. None when the key is off or that grid is not ``g``'s shape.
        """
        u = self._uninferred_base
        if (not self.nav.escape_avoid_unseen or u is None or u.shape != g.shape
                or not {"count", "known"} <= set(u.layers)):
            return None
        if self._escape_blocked_cache is None or self._escape_blocked_cache[0] is not u:
            # cached per grid: the escape's moves are re-checked at every control tick
            self._escape_blocked_cache = (u, (np.asarray(u["known"]) <= 0) & (np.asarray(u["count"]) <= 0))
        return self._escape_blocked_cache[1]

    def _escape_command(self, time_s: float, state: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """The command of the escape being driven (None when none is), checked by the collision monitor.

        A move ends when the pose has gone its distance or angle since the move began (to within half a
        control tick's worth: on slow terrain it takes longer than planned), so the escape follows the robot's
        motion rather than the clock. A move that would put the body onto a lethal cell in what it has left
        (the monitor's rule on the grid of now), or that has taken three times its planned time plus 0.5 s,
        ends the escape (``stats.n_escape_aborts``); the next search waits ``escape_after_s`` from an escape's end.
        """
        if not self._escape_moves:
            return None
        while self._escape_moves:
            move = self._escape_moves[0]
            if self._escape_move_start is None:
                self._escape_move_start = (time_s, state.copy())
            t0, p0 = self._escape_move_start
            speed, planned = ((abs(move.v_mps), abs(move.v_mps) * move.duration_s) if move.v_mps != 0.0
                              else (abs(move.omega_radps), abs(move.omega_radps) * move.duration_s))
            gone = (float(np.hypot(*(state[:2] - p0[:2]))) if move.v_mps != 0.0
                    else abs(float((state[2] - p0[2] + np.pi) % (2.0 * np.pi) - np.pi)))
            left = planned - gone
            if left > 0.5 * speed * self.nav.control_period_s:
                if time_s - t0 > 3.0 * move.duration_s + 0.5:
                    return self._end_escape(time_s, aborted=True)
                break
            self._escape_moves.pop(0)
            self._escape_move_start = None
        if not self._escape_moves:
            return self._end_escape(time_s, aborted=False)
        command = np.array([move.v_mps, move.omega_radps])
        got = self._monitor_lethal()
        if got is not None:
            g, lethal = got
            half_l, half_w, cells = self._monitor_body()
            left_s = max(left / speed, 0.05)
            blocked = self._escape_blocked(g) if move.v_mps > 0 else None
            if blocked is not None:
                lethal = lethal | blocked
            if self._monitor_enters(lethal, g, state, command, left_s, min(0.05, left_s)):
                return self._end_escape(time_s, aborted=True)
        return command

    def _end_escape(self, time_s: float, aborted: bool) -> None:
        """End the escape being driven (None: the caller drives as without one)."""
        self._escape_until_s = time_s
        self._escape_moves = []
        self._escape_move_start = None
        if aborted:
            self.stats.n_escape_aborts += 1
        return None

    def _monitor_alternative(self, state: NDArray[np.float64]) -> NDArray[np.float64]:
        """What the robot does instead of a vetoed command: turn in place where the swept corners hit
        nothing (with ``recovery_turn_keep_direction`` the previous tick's direction first, else towards the
        path first with ``veto_turn_to_path``, else counter-clockwise first), else back off slowly
        (``command_check_reverse_mps``) if that enters nothing lethal, else stop."""
        directions = (1.0, -1.0)
        if self.nav.recovery_turn_keep_direction and self._prev_alt_turn != 0.0:
            directions = (self._prev_alt_turn, -self._prev_alt_turn)  # the last tick's turn, while it is safe
        elif self.nav.veto_turn_to_path and self.path is not None and len(self.path) > 0:
            if path_heading_error(self.path, state, self.nav.rotate_to_path_lookahead_m) < 0:
                directions = (-1.0, 1.0)
        turn = self._safe_turn_direction(state, directions=directions)
        self._alt_turn = turn
        if turn != 0.0:
            return np.array([0.0, 0.5 * turn])
        back = self._backoff_command()
        if back[0] < 0 and not self._command_enters_lethal(state, back):
            return back
        return np.zeros(2)

    def _command_enters_lethal(self, state: NDArray[np.float64], command: NDArray[np.float64]) -> bool:
        """:func:`command_enters_lethal` on the monitor's grid for the robot's outline plus the margin (capped);
        with ``command_check_outline_overlap`` also for the bare outline with the overlap rule."""
        horizon_s = self._monitor_s()
        got = self._monitor_lethal() if horizon_s > 0 else None
        if got is None:  # monitor off, or no grid yet
            return False
        g, lethal = got
        inside = self._outline_in_margin() if self.nav.command_check_inside_margin else None
        return self._monitor_enters(lethal, g, state, command, horizon_s, min(self.nav.control_period_s, 0.05),
                                    inside_margin=inside)

    def _monitor_enters(self, lethal: NDArray[np.bool_], g: GridMap, state: NDArray[np.float64],
                        command: NDArray[np.float64], horizon_s: float, dt_s: float,
                        inside_margin: tuple[float, float] | None = None) -> bool:
        """:func:`command_enters_lethal` with the monitor's body (``inside_margin``: its ``outline_half_m``), and
        with ``command_check_outline_overlap`` for the bare outline with the overlap rule too (what the margin's
        centre rule misses at oblique headings)."""
        half_l, half_w, cells = self._monitor_body()
        if command_enters_lethal(lethal, g.origin_xy, g.resolution_m, state, command, horizon_s, dt_s, half_l,
                                 half_w, cells=cells, outline_half_m=inside_margin):
            return True
        own = self._monitor_outline()
        return own is not None and command_enters_lethal(lethal, g.origin_xy, g.resolution_m, state, command,
                                                         horizon_s, dt_s, own[0], own[1], cells="overlap")

    def _outline_in_margin(self) -> tuple[float, float] | None:
        """The robot's outline inside the monitor's body, on the tiers with a margin (None on the bare ones)."""
        if self._monitor_bare() or self.nav.command_check_margin_m <= 0:
            return None
        half_l, half_w, _ = self._monitor_body()
        return min(0.5 * self.config.robot.length_m, half_l), min(0.5 * self.config.robot.width_m, half_w)

    def _monitor_outline(self) -> tuple[float, float] | None:
        """The bare outline's half-sizes the monitor checks with the overlap rule besides its body
        (``command_check_outline_overlap``, on the tiers with a margin), or None."""
        return self._outline_in_margin() if self.nav.command_check_outline_overlap else None

    def close(self) -> None:
        """Release the asynchronous oracle's resources."""
        if self._async is not None and hasattr(self._async, "close"):
            self._async.close()
