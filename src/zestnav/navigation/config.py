"""Configuration of the closed ZeST navigation loop (rates, query policy, window, episode limits).

Every rate is in simulated seconds when the loop is driven by a simulation clock (the
episode runner) and in wall seconds when a live system drives :class:`ZestNavigator`.
The defaults are chosen so that one simulated episode costs a few seconds of CPU (the full
``zest bench nav`` matrix must finish in about 40 minutes on 2 cores); see
``docs/navigation.md`` for the measured per-episode cost.
"""

from __future__ import annotations

from typing import Literal, Optional

from zestnav.config_base import ConfigModel, field

__all__ = ["NavigatorConfig", "QueryPolicyConfig", "ConvoiConfig", "LoopBudgetConfig"]


class QueryPolicyConfig(ConfigModel):
    """When the navigator sends a camera image to the oracle."""

    kind: Literal["every_image", "information"] = field(
        "every_image",
        "'every_image': as the paper, send each image while no query is in flight; "
        "'information': send only when enough of the visible ground is still uncertain",
    )
    weighting: Literal["image", "cells"] = field(
        "image",
        "information policy: what the uncertain fraction is taken over: 'image', the image's depth points "
        "(its visible area); 'cells', the distinct grid cells they hit (far cells dominate)",
    )
    count_threshold: float = field(
        1.0, "information policy: a visible ground cell is uncertain while its count (oracle answers) is below this",
        ge=0,
    )
    min_uncertain_fraction: float = field(
        0.05, "information policy: query when at least this fraction of the visible ground is uncertain",
        ge=0, le=1,
    )
    max_interval_s: float = field(
        8.0, "information policy: query anyway when no query was sent for this long (safety net), seconds",
        gt=0,
    )
    visible_range_m: float = field(
        6.0, "information policy: ground cells farther than this from the camera do not count, metres", gt=0
    )


class ConvoiConfig(ConfigModel):
    """The CoNVOI-style baseline: candidate paths drawn on the image, the oracle picks one."""

    n_candidates: int = field(7, "Candidate paths drawn on each image", ge=2, le=12)
    length_m: float = field(3.5, "Length of each candidate path (a constant-curvature arc), metres", gt=0)
    fan_half_angle_rad: float = field(
        1.2, "Candidate arcs end within +/- this angle of the goal bearing (clipped to +/- 1.4 rad of the "
        "heading so every arc starts in view), radians", gt=0, le=3.1416
    )
    line_width_px: int = field(5, "Width of the drawn candidate paths, pixels", ge=1)
    choice_noise_std: float = field(
        0.1, "Simulated path choice: std of the Gaussian noise on each path's traversability score", ge=0
    )
    goal_weight: float = field(
        0.3, "Simulated path choice: weight of the goal alignment (cos of the end bearing error) in the score",
        ge=0,
    )


class LoopBudgetConfig(ConfigModel):
    """Compute budgets of the planner and controller inside the loop (override the stage defaults)."""

    rrt_max_iterations: int = field(5000, "RRT* iteration budget per replan inside the loop", ge=10)
    rrt_time_budget_s: float = field(0.25, "RRT* wall-time budget per replan inside the loop, seconds", gt=0)
    fallback_grid_search: bool = field(
        True, "When RRT* finds no path within its budget, plan with the optimal grid search on the same cost"
    )
    mppi_num_samples: int = field(512, "MPPI rollouts K inside the loop", ge=8)
    mppi_horizon: int = field(30, "MPPI horizon N inside the loop", ge=2)
    mppi_dt_s: Optional[float] = field(
        None, "MPPI rollout step inside the loop; null = control.dt_s. The loop holds each command for "
        "control_period_s, so setting this to control_period_s makes the prediction match the hold time "
        "(not the benchmarked default)", gt=0,
    )
    lidar_points_per_ring: int = field(
        360, "LiDAR azimuth samples per ring inside the loop (a VLP-16 has 1800)", ge=8
    )


class NavigatorConfig(ConfigModel):
    """Rates of the loop's stages, the query policy, the local window and episode limits."""

    camera_period_s: float = field(0.5, "A camera image is captured every this many seconds", gt=0)
    lidar_period_s: float = field(0.25, "A LiDAR scan is inserted every this many seconds (4 Hz)", gt=0)
    map_period_s: float = field(0.5, "The 2-D grid is rebuilt from the voxel map every this many seconds", gt=0)
    replan_period_s: float = field(2.0, "Replan with RRT* at least this often, seconds", gt=0)
    control_period_s: float = field(0.1, "MPPI computes a new command every this many seconds (10 Hz)", gt=0)
    window_size_m: float = field(
        24.0, "Side of the square grid window around the robot that planning and control see, metres", gt=0
    )
    goal_in_window_margin_m: float = field(
        1.0, "A goal outside the window is replaced by the window point nearest it, this far inside", ge=0
    )
    path_check_lookahead_m: float = field(
        4.0, "The current path is checked for lethal cells this far ahead on every new grid, metres", gt=0
    )
    footprint_scale: float = field(
        1.3, "Footprint scale (x robot length, width) of the planner and controller inside the loop. The paper "
        "plans with half the robot (planning.footprint_scale = 0.5); here the first contact ends an episode, so "
        "the loop plans with the whole robot plus a margin", gt=0
    )
    rotation_footprint_scale: Optional[float] = field(
        None, "Inside the loop, every tier's planner checks turning in place at its nodes "
        "(planning.node_footprint_scale) with the smaller of this and the tier's footprint scale, instead of the "
        "tier's scale (x robot length, width): a turn on the spot needs less tracking margin than driving; "
        "null = the tier's scale", gt=0,
    )
    footprint_coverage: Literal["centre", "conservative"] = field(
        "centre", "Footprint rasterization of the planner and controller inside the loop (overrides "
        "planning.footprint_coverage): 'centre' = the paper's approximation (misses up to about half a cell at "
        "the sides and corners of a pose off its cell's centre); 'conservative' = every cell the rectangle at "
        "the exact pose covers (fewer collisions, more no-progress timeouts in narrow places at the default "
        "scales: docs/navigation.md)"
    )
    cvar_margin_m: float = field(
        0.15, "Safety margin of the map-based methods: each observed cell's CVaR is lowered to the worst CVaR "
        "within this radius (a min filter, the pillar compression's worst case extended sideways), so paths keep "
        "this far from lethal ground", ge=0
    )
    cvar_slope_per_m: float = field(
        1.5, "Map-based methods: soft margin; each cell's CVaR is lowered to the worst observed CVaR nearby plus this "
        "much per metre of distance (an inflation layer: paths keep away from low ground when there is room), "
        "CVaR per metre; 0 = off", ge=0,
    )
    fill_unobserved_m: float = field(
        0.3, "Map-based methods: a never-observed cell with observed cells within this radius takes their worst "
        "CVaR and lowest count (sparse points at range leave holes in mud patches that would otherwise be valid), "
        "metres; 0 = off", ge=0,
    )
    speed_count_from_answers: bool = field(
        False, "Map-based methods: MPPI's speed factor f(n) reads the count of the grid before hole filling (what the "
        "answers observed), not the driven grid's, to whose unobserved cells hole filling (fill_unobserved_m) lent "
        "the lowest count around: the robot slows to f(0) on the unlabelled rim of a mud patch or a stream "
        "instead of crossing it at the speed of labelled ground (the paper's n counts observations); the lethal "
        "cells and the planner's count cost still read the driven grid. false = the driven grid's count",
    )
    fill_lethal_enclosed_only: bool = field(
        False, "Map-based methods: hole filling (fill_unobserved_m) gives a hole a lethal value only where lethal "
        "cells enclose it (inside the morphological closing of the lethal cells by the fill disc: the gaps between "
        "stripes of labels on mud or water); a hole on a lethal patch's outer edge takes the worst non-lethal value "
        "around it instead. false = every hole takes the worst value within fill_unobserved_m, which grows every "
        "lethal patch by that radius"
    )
    margins_from_filled: bool = field(
        True, "Map-based methods: the soft and hard margins (cvar_slope_per_m, cvar_margin_m) also spread from the "
        "cells hole filling (fill_unobserved_m) gave a value; false = only from cells the map itself holds values for "
        "(labelled, or lent by hazard_shadow_m), so the filled cells close the gaps between stripes of labels without "
        "growing the lethal zone by the margins once more"
    )
    margin_source_support: float = field(
        0.5, "Map-based methods: a lethal observed cell spreads the soft and hard margins (cvar_slope_per_m, "
        "cvar_margin_m) only when at least this share of the observed cells within margin_source_radius_m is "
        "lethal too; a lethal speck among passable labels (a mixed region's answer on a ford) stays lethal itself "
        "but closes no more ground round it (docs/navigation.md, session 28; 0.5 with margin_source_support_flat_only "
        "and margin_source_flat_clearance_m the default since session 39); 0 = every lethal cell spreads them",
        ge=0, le=1,
    )
    margin_source_support_flat_only: bool = field(
        True, "Map-based methods: margin_source_support judges only flat lethal cells (mud, water, a ford's "
        "specks); a raised one (a box or rock face, a few of whose cells the camera labelled) always spreads the "
        "margins (docs/navigation.md, session 29; the default since session 39)"
    )
    margin_source_radius_m: float = field(
        0.2, "Map-based methods: radius of the neighbourhood margin_source_support counts, metres", gt=0,
    )
    margin_source_flat_clearance_m: float = field(
        0.3, "With margin_source_support_flat_only: a flat lethal cell within this distance of a raised cell counts as "
        "raised and keeps its margins (a rock's face whose partly filled voxels stay below the occupied test sits "
        "beside the rock's raised cells; a ford's speck, with no tree or rock within 2.2 m of the ford's centre, "
        "does not: docs/navigation.md, session 39), metres; 0 = the elevation test alone", ge=0,
    )
    margins_from_inferred: bool = field(
        False, "Map-based methods: the soft and hard margins also spread from the cells only the hazard shadow "
        "(hazard_shadow_m) gave a value (water or mud guessed behind tall grass); false (default since session 11) "
        "= not from those cells, which keep the lent value themselves (a ford next to a grass patch stays open "
        "beside them)"
    )
    path_switch_gain: float = field(
        0.0, "Hysteresis of periodic replanning: the current (valid) path is kept unless a new plan to the same "
        "place costs less than (1 - this) times the current path's remainder; 0 = always take the new plan",
        ge=0, lt=1,
    )
    path_switch_fallback_tiers: bool = field(
        False, "path_switch_gain on the fallback tiers too: a new plan on the tier being driven replaces that tier's "
        "current path only when clearly cheaper on the tier's own grid and footprint (without it every fallback "
        "replan, each relaxed_replan_period_s, takes the new plan; docs/navigation.md, session 21)"
    )
    relaxed_fallback: bool = field(
        True, "Recovery when no path exists on the planning grid: plan on the grid without the margins "
        "(fill_unobserved_m, cvar_slope_per_m, cvar_margin_m) with the footprint relaxed_footprint_scale, and "
        "drive that path (MPPI on the same grid) until a normal plan exists again"
    )
    relaxed_fill_unobserved: bool = field(
        True, "The relaxed grid keeps the hole filling (fill_unobserved_m): it corrects sparse observations of mud "
        "and water, it is not a margin; false = the relaxed grid is the plain map"
    )
    relaxed_soft_margin: bool = field(
        False, "With relaxed_fill_unobserved: the relaxed grid also keeps the soft CVaR margin (cvar_slope_per_m) "
        "around flat low ground and drops only the hard margin (cvar_margin_m). A filled cell at a water edge can "
        "hold a passable value that only the soft margin makes lethal (docs/navigation.md, session 13)"
    )
    relaxed_footprint_scale: float = field(
        1.3, "Footprint scale (x robot length, width) of the relaxed fallback. The default keeps footprint_scale: "
        "on the 0.1 m grid a smaller footprint lets the robot's true outline overlap an obstacle cell by up to half "
        "a cell (1.0 collided in the measured runs)", gt=0
    )
    unshadowed_shortcut_ratio: float = field(
        1.3, "Map-based methods: when the normal plan is longer than this many times the straight distance to the "
        "goal, plan on the same grid built without the hazard shadow (hazard_shadow_m's water guessed behind tall "
        "grass; hole filling and the margins of what was seen stay) and drive that path if it is shorter by this "
        "factor: a ford the shadow closed is approached and looked at instead of searched for along the whole "
        "bank. With no normal plan at all that grid is tried first. Both only when the shadow lent the grid "
        "something (else that grid is the strict one and nothing more is planned; session 35). The collision "
        "monitor still holds the guessed water lethal. The test plan draws its own seed, as "
        "relaxed_shortcut_ratio's (tier 'unshadowed'; docs/navigation.md, session 32; 1.3, with "
        "hazard_shadow_nearest, the default since session 35); 0 = off", ge=0
    )
    relaxed_shortcut_ratio: float = field(
        1.3, "With relaxed_fallback, map-based methods (the others' grids carry no margins): when the normal plan is "
        "longer than this many times the straight distance to the goal, plan on the relaxed grid too and drive its "
        "path if it is shorter by that factor (a detour round the margins of a narrow ford or gap; 0 = the relaxed "
        "grid only when no normal plan exists). That test plan draws its own seed (NavigatorStats.n_shortcut_probes), "
        "so one whose path is not taken leaves every later plan as it was (docs/navigation.md, session 27; 1.3, with "
        "hazard_prior_m 2.5, the default since session 37)", ge=0
    )
    relaxed_replan_period_s: float = field(
        1.0, "While driving a relaxed path, try a normal plan at least this often, seconds", gt=0
    )
    tight_footprint_scale: Optional[float] = field(
        1.15, "Last resort of the relaxed fallback: after tight_after_s without any path (the robot turns in "
        "place), plan and drive on the grid without the margins with this smaller footprint scale (a door or gap "
        "that the relaxed footprint cannot pass); null = off", gt=0,
    )
    tight_after_s: float = field(
        4.0, "Seconds without a strict or relaxed path before the tight footprint is tried", ge=0
    )
    uninferred_after_s: Optional[float] = field(
        12.0, "Map-based methods, last tier: after this many seconds without any path (strict, relaxed, tight), "
        "plan and drive at the relaxed footprint on the grid without the margins and without the values no answer "
        "gave (hazard_shadow_m, fill_unobserved_m: inferred water behind grass, hole filling), which can wall the "
        "robot in for good; null = off", ge=0,
    )
    no_path_clock_progress: bool = field(
        True, "The clock of tight_after_s and uninferred_after_s (time without any path) is stopped by a new path "
        "only once the robot has moved stall_progress_m since the clock started: paths that come and go while the "
        "robot stands still (a relaxed plan the next grid or the collision monitor rejects) do not keep restarting "
        "it (docs/navigation.md, session 39; the default since then); false = any path stops it",
    )
    squeeze_after_s: Optional[float] = field(
        20.0, "After the uninferred tier: once the robot has not moved stall_progress_m for this many "
        "seconds (no path, or paths it cannot follow), plan and drive on the relaxed grid (without the margins; "
        "the inferred values kept) with squeeze_footprint_scale along the path and squeeze_node_footprint_scale "
        "for turning in place at a node (a door or gap the tight tier's turning disc does not fit); null = off",
        ge=0,
    )
    squeeze_command_check_s: float = field(
        0.5, "While the squeeze tier is driven (and with squeeze_monitor_sticky on every tier after its first "
        "plan): the collision monitor's look-ahead (command_check_s) there, with the bare outline (the squeeze "
        "footprint has no margin to spare); seconds, 0 = command_check_s applies there too", ge=0,
    )
    squeeze_monitor_sticky: bool = field(
        True, "With squeeze_command_check_s: from the squeeze tier's first plan to the end of the episode, the "
        "collision monitor runs with that look-ahead and the bare outline on every tier: the pocket the robot "
        "squeezed into holds boxes right next to it (which the own-footprint clearing removed from the planning "
        "grids before clear_ring_connected_only, session 16)",
    )
    stall_progress_m: float = field(
        0.5, "Distance the robot must move to count as progress for squeeze_after_s and far_label_after_s, metres",
        gt=0,
    )
    squeeze_footprint_scale: float = field(
        1.0, "Footprint scale (x robot length, width) of the squeeze tier (squeeze_after_s) along its path and "
        "for its MPPI", gt=0,
    )
    squeeze_node_footprint_scale: float = field(
        1.0, "Footprint scale (x robot length, width) of the squeeze tier's node validity (planning."
        "node_footprint_scale): the disc checked for turning in place at a tree node or waypoint (capped at "
        "squeeze_footprint_scale)", gt=0,
    )
    squeeze_footprint_coverage: Optional[Literal["centre", "conservative"]] = field(
        None, "Footprint coverage of the squeeze tier's planner and MPPI (see footprint_coverage); null = "
        "footprint_coverage. 'conservative' makes the tier plan with the cells its collision monitor checks with "
        "overlap_cells (every cell the outline overlaps; docs/navigation.md, session 20)"
    )
    far_label_after_s: Optional[float] = field(
        None, "Map-based methods, after the squeeze tier: once the robot has not moved stall_progress_m for this "
        "many seconds, plan and drive at the relaxed footprint on the uninferred tier's grid (no margins, no "
        "inferred values) where flat ground labelled lethal only from farther than far_label_range_m counts as "
        "unobserved: far labels are wrong far more often than near ones (docs/navigation.md, session 13), and "
        "the camera labels that ground again from near as the robot approaches it; null = off", ge=0,
    )
    far_label_range_m: float = field(
        3.0, "Flat lethal labels whose closest view was farther than this are unobserved on the far-label tier "
        "(far_label_after_s), metres", gt=0,
    )
    release_vegetation_veto: bool = field(
        True, "Map-based methods: an occupied cell whose 3x3 neighbourhood holds raised, labelled cells that are "
        "all non-lethal (tall grass) takes their CVaR instead of vetoing (grid_rules.release_vegetation_veto); "
        "a neighbouring labelled obstacle keeps the veto"
    )
    occluded_solid_height_m: float = field(
        2.0, "Map-based methods: a cell whose band (the heights the robot touches) nothing has seen but that holds "
        "occupied voxels above the band, up to this height, is occupied (a rock or trunk standing in tall grass that "
        "hides its base), metres; 0 = off", ge=0,
    )
    occluded_solid_min_top_m: float = field(
        0.0, "Map-based methods: with occluded_solid_height_m, only returns above the band whose top lies higher "
        "than this count (a camera mounted above the vegetation sees its tops over a band it hides: set this to "
        "the vegetation's height so that grass tops are not taken for solids), metres; 0 = every return above "
        "the band", ge=0,
    )
    occluded_solid_use_labels: bool = field(
        False, "Map-based methods: with occluded_solid_height_m, the labels of the voxels above the band override "
        "occluded_solid_min_top_m: a column whose lowest labelled mean there is >= 0.3 (tall grass whose tops a camera "
        "mounted above the vegetation sees) is never an occluded solid, one below 0.3 (a rock's top) always is; "
        "unlabelled returns go by the height"
    )
    obstacle_shadow_m: float = field(
        0.3, "Map-based methods: cells never seen by any ray or label, within 0.6 m of labelled vegetation and within "
        "this distance of a solid (labelled with a low mean, or occluded: occluded_solid_height_m) are occupied: the "
        "unseen continuation of a rock hidden in tall grass (grid_rules.obstacle_shadow), metres; 0 = off", ge=0,
    )
    hazard_shadow_m: float = field(
        1.0, "Map-based methods: never-seen cells within 0.6 m of labelled vegetation take the CVaR and count of "
        "observed flat hazards (mud, water) within this distance: the stream goes on behind the tall grass the "
        "camera cannot see over, metres; 0 = off", ge=0,
    )
    hazard_shadow_nearest: bool = field(
        True, "hazard_shadow_m: a never-seen cell takes a hazard's values only when the labelled flat cell nearest "
        "to it is that hazard (grid_rules.nearest_hazard_shadow), instead of the worst hazard within the distance: "
        "the unseen middle of a ford whose gravel the camera has labelled round it stays open, while the stream "
        "behind a grass patch beside it still takes the water (docs/navigation.md, session 32; the default since "
        "session 35, with unshadowed_shortcut_ratio 1.3); false = the worst hazard within hazard_shadow_m"
    )
    hazard_prior_m: float = field(
        2.5, "Map-based methods: never-seen cells (no ray, no label) within this distance of flat ground labelled "
        "lethal (mud, water; after the hazard shadow) take the CVaR hazard_prior_cvar, keeping count 0: they stay "
        "valid for the planner (no wall), but a path through them costs more than one over ground the sensors have "
        "seen, so that a stream is crossed where a crossing was seen rather than through the unseen ground in tall "
        "grass beside it (docs/navigation.md, session 27; 2.5, with relaxed_shortcut_ratio 1.3, the default since "
        "session 37); metres, 0 = off. The uninferred tier plans without it",
        ge=0,
    )
    hazard_prior_cvar: float = field(
        -1.0, "hazard_prior_m: the CVaR of those cells (below the prior's; the planner's density there is "
        "exp(-w1 CVaR) + w2 exp(kappa_b): 7.9 per metre at -1.0 against 2.1 for the prior's -0.23)",
    )
    hazard_prior_along_cos: float | None = field(
        None, "hazard_prior_m: only the never-seen cells in a hazard's continuation take the prior: those whose "
        "direction from the nearest hazard cell makes an angle with the hazard's local axis (the major axis of its "
        "cells within a 6 m square; grid_rules.hazard_axis) whose cosine is at least this. A stream goes on along its "
        "course, so the unseen ground beyond a seen stretch is taxed and the unseen far bank of a seen ford is not "
        "(docs/navigation.md, session 29). A hazard that is not elongated there (a round mud patch) is taxed all "
        "round; null = every direction (session 27's rule)", ge=0, le=1,
    )
    denoise_max_cells: int = field(
        0, "Map-based methods: a group of at most this many 8-connected observed flat cells with a lethal CVaR, with "
        "no other lethal cell and no obstacle within denoise_isolation_m and at least denoise_min_observed_fraction "
        "of the cells there observed (a mixed-region answer on passable ground, away from any hazard), takes the "
        "worst CVaR observed there, before the hazard shadow, hole filling and margins (as Nav2's denoise layer; "
        "grid_rules.denoise_lethal_islands); 0 = off", ge=0,
    )
    denoise_isolation_m: float = field(
        0.3, "denoise_max_cells: radius round a group that must hold no other lethal cell and no obstacle, metres "
        "(at least one cell)", gt=0,
    )
    denoise_min_observed_fraction: float = field(
        0.5, "denoise_max_cells: fraction of the cells within denoise_isolation_m of a group that must be observed "
        "(1 = an island enclosed by labels)", gt=0, le=1,
    )
    clear_own_footprint: bool = field(
        True, "Under the robot's own footprint, clear geometric obstacles and lift CVaR above the lethal "
        "threshold in each grid (the robot stands there and is not stuck)"
    )
    clear_body_only: bool = field(
        False, "Clear obstacles only under the robot's physical outline instead of its planning footprint "
        "plus one cell (the benchmarked default clears the larger area; see clear_ring_connected_only for what it "
        "frees outside the body)"
    )
    clear_ring_connected_only: bool = field(
        True, "clear_own_footprint: outside the robot's physical outline, clear only the obstacle cells "
        "connected (8-neighbour, within the cleared rectangle, obstacles before the vegetation release included) "
        "to an obstacle cell under the outline, i.e. vegetation the robot stands in, and cells no answer has "
        "labelled (count 0; the camera never sees right beside the robot); a box or rock face next to a robot "
        "on free ground stays an obstacle (false, the default before session 16: clear the whole planning "
        "footprint plus one cell)"
    )
    occupancy_lethal: Optional[float] = field(
        0.4, "Inside the loop, overrides planning.occupancy_lethal: cells whose occupancy reaches this are geometric "
        "obstacles for every method's planner, controller and collision monitor (null: keep the planning value, "
        "0.5). The faces of boxes and trunks seen at grazing angles hold occupancy 0.4-0.5 where the rays' passes "
        "and hits mix (docs/navigation.md, session 11)", gt=0, le=1,
    )
    veto_min_observations: Optional[float] = field(
        None, "Inside the loop, overrides mapping.obstacle_min_observations: an occupied voxel needs this many "
        "oracle observations before its CVaR, not the geometric veto, decides (null: keep the mapping value)",
        ge=0,
    )
    goal_tolerance_m: float = field(0.5, "Plan to within this of the goal, metres", gt=0)
    query_policy: QueryPolicyConfig = QueryPolicyConfig()
    convoi: ConvoiConfig = ConvoiConfig()
    budget: LoopBudgetConfig = LoopBudgetConfig()
    command_check_s: float = field(
        0.5, "Collision monitor: a command that, held this long, would move the robot's body (plus "
        "command_check_margin_m) onto an observed lethal cell of the map that it is not on now is replaced by a "
        "turn in place in a safe direction, else a back-off, else a stop, and a replan follows, on every tier; "
        "seconds, 0 = off",
        ge=0
    )
    command_check_margin_m: float = field(
        0.05, "Collision monitor: added to each side of the robot's outline, metres; the monitored body never "
        "exceeds the footprint of the tier being driven, and on the tight tier (the smallest footprint) it is "
        "the bare outline (with the margin the monitor stopped the robot in the gaps that tier plans through)", ge=0
    )
    overlap_cells: bool = field(
        True, "The collision monitor on the tiers that check the bare outline (tight, squeeze) and the turn-in-place "
        "check (no-path recovery, the monitor's alternative) count a cell when the body overlaps any part of it, not "
        "only when its centre lies inside the body (an obstacle face can lie anywhere inside its cell). The other "
        "tiers' monitor keeps the centre rule with its margin (command_check_margin_m, half a cell), which takes "
        "every cell the outline overlaps only at headings along the grid's axes: at a diagonal heading a cell the "
        "outline's corner reaches can have its centre up to half a cell's diagonal (0.07 m) off the outline "
        "(session 19, the default since session 20: docs/navigation.md)"
    )
    skip_blind_images_m: float = field(
        0.0, "An image in which more than half of the pixels see something nearer than this (the camera inside "
        "tall grass, or against a wall) is not offered to the query policy, so the one query in flight is not "
        "spent on a view that labels nothing ahead (stats.n_blind_images counts them); metres, 0 = off",
        ge=0
    )
    command_check_inside_margin: bool = field(
        False, "Collision monitor, on the tiers with a margin: a lethal cell already inside the margin "
        "(command_check_margin_m) is not ignored like the cells the robot stands on; it may stay in the margin but "
        "the robot's outline may not overlap any part of it (without this, a lethal cell within the margin can be "
        "driven into: docs/navigation.md, session 20)"
    )
    command_check_outline_overlap: bool = field(
        False, "Collision monitor, on the tiers with a margin: besides the margin's centre rule, a command is also "
        "vetoed when it would bring the robot's bare outline onto any part of a lethal cell the outline does not "
        "overlap now (the overlap rule). The centre rule with a margin of half a cell misses cells whose corner "
        "reaches the outline at oblique headings: their centres can lie up to half a cell's diagonal (0.07 m) off "
        "it, so the outline can come 0.02 m into a lethal cell (docs/navigation.md, session 34)"
    )
    keep_unlabelled_obstacles: bool = field(
        True, "Map-based methods: occupied cells no answer has labelled (count 0) are obstacles unless they are "
        "vegetation the robot stands in (8-connected through occupied cells to one under its outline, the rule of "
        "clear_ring_connected_only): the collision monitor counts them as lethal, and the own-footprint clearing "
        "no longer frees them in the ring round the robot. false = the monitor reads only labelled cells and the "
        "clearing frees every unlabelled cell in the ring, so an unlabelled box face beside the robot is driven "
        "into (docs/navigation.md, session 24; the default since session 24)"
    )
    turn_in_vegetation: bool = field(
        False, "With keep_unlabelled_obstacles: the turn-in-place check (the collision monitor's alternative to a "
        "vetoed command, the rotation shim, the no-path turn) ignores the occupied cells no answer has labelled "
        "that are vegetation the robot stands in, as the monitor does (8-connected through occupied cells to one "
        "under its outline), when their group within 1 m holds a labelled passable cell (tall grass the vegetation "
        "release freed) and the cell is not next to a labelled lethal one (a rock's or a box's unlabelled face "
        "beside its labelled top). false = every occupied cell beyond the body counts for turning, so a "
        "robot inside tall grass can stand between two directions it may not turn in until the stall timeout "
        "(docs/navigation.md, session 25)"
    )
    command_check_reverse_mps: float = field(
        0.15, "Collision monitor: when a command is vetoed and neither turn in place is safe, back off at this speed "
        "if that enters no lethal cell (else stop); m/s, 0 = stop", ge=0
    )
    turn_check_filled: bool = field(
        False, "Map-based methods: the turn-in-place check also counts the never-observed cells that hole filling "
        "(fill_unobserved_m) makes lethal, as the planning grid does: the rim of a water or mud patch, where the "
        "label erosion at region boundaries leaves no label, so that a robot turning on the spot at a bank does "
        "not swing a corner into the water it has seen (docs/navigation.md, session 25)"
    )
    veto_backoff_after_s: float | None = field(
        None, "Collision monitor: once the robot has not moved stall_progress_m for this long and its command is "
        "vetoed, it backs off (command_check_reverse_mps, while that enters nothing lethal) for veto_backoff_s "
        "before MPPI drives again, instead of turning back and forth inside the arc the turn check allows (a "
        "robot whose corner is short of a box in a corridor can only free itself backwards; docs/navigation.md, "
        "session 25); seconds, null = off", gt=0
    )
    veto_backoff_s: float = field(
        2.0, "Length of the back-off of veto_backoff_after_s, seconds", gt=0
    )
    escape_after_s: float | None = field(
        None, "Collision monitor: once the robot has not moved stall_progress_m for this long (and not since its last "
        "escape) and its command is vetoed, it searches for the cheapest sequence of small moves (0.1 m forwards or "
        "backwards, 0.25 rad turns in place) on the monitor's lethal cells after which it faces its path "
        "(rotate_to_path_lookahead_m ahead) with 0.4 m of free ground in front, and drives it and those 0.4 m "
        "before MPPI drives again (navigation.escape.plan_escape; status 'escaping'; a pocket that a turn and a "
        "move backwards free; docs/navigation.md, session 31); seconds, null = off", gt=0
    )
    escape_avoid_unseen: bool = field(
        False, "escape_after_s: the escape's forward moves (its steps and its drive ahead) also keep off cells no "
        "ray and no answer has reached (the hazard shadow's never-seen cells, before it lends them values), so "
        "that it does not drive blind into a stream hidden in tall grass (docs/navigation.md, session 32)"
    )
    fallback_monitor_cells_m: float = field(
        0.0, "The fallback tiers' grids (relaxed, tight, uninferred, squeeze, far_label) take the collision monitor's "
        "lethal cells within this distance of the robot as lethal too: the monitor vetoes every command onto them "
        "on every tier, so a fallback plan through them (through water the hazard shadow inferred, which the "
        "uninferred tier drops) is one the robot cannot drive; metres, 0 = off (docs/navigation.md, session 21)",
        ge=0,
    )
    veto_turn_to_path: bool = field(
        True, "Collision monitor: a vetoed robot turns in place towards its path (the point "
        "rotate_to_path_lookahead_m ahead) when that turn is safe, instead of counter-clockwise first; without a "
        "path, or with that turn unsafe, the other way; false = counter-clockwise first (docs/navigation.md, "
        "sessions 21 and 22; the default since session 22)"
    )
    recovery_turn_keep_direction: bool = field(
        False, "The recovery turn in place (the collision monitor's alternative to a vetoed command, and the turn "
        "while no path exists) keeps the previous control tick's direction while that turn stays safe, instead of "
        "choosing afresh each tick (towards the path or counter-clockwise first). The turn check looks 0.3 rad "
        "ahead while a tick turns 0.05 rad, so choosing afresh turns a robot that is short of an obstacle on one "
        "side back and forth on the spot until the stall timeout; kept, it sweeps the whole free arc "
        "(docs/navigation.md, session 25)"
    )
    rotate_to_path_rad: float = field(
        0.0, "Rotation shim (as Nav2's RotationShimController): when the path point rotate_to_path_lookahead_m "
        "ahead lies more than this far from the heading, turn in place towards it (if the swept body hits "
        "nothing) instead of driving and turning at once, so the camera sees the ground before the robot "
        "enters it; radians, 0 = off", ge=0
    )
    rotate_to_path_lookahead_m: float = field(
        1.0, "Rotation shim: arc length along the path, past its point nearest the robot, of the point to face, "
        "metres", gt=0
    )
    rotate_to_path_radps: float = field(0.6, "Rotation shim: yaw rate of the turn in place, rad/s", gt=0)
    unseen_check_m: float = field(
        0.3, "Look before entering (map-based methods with speed conditioning): a forward command whose swept "
        "outline over the next this many metres reaches flat ground the range sensors have seen and no answer has "
        "labelled (count 0 on the planning grid, after hole filling) is held: the robot stops, or turns in place "
        "towards its path, until an answer labels that ground (the paper's speed factor f(n) taken to its limit "
        "ahead of the robot; docs/navigation.md, session 24; the default since session 24); metres, 0 = off", ge=0,
    )
    unseen_wait_s: float = field(
        4.0, "Look before entering: after holding this long without the ground ahead being labelled (the camera "
        "cannot see it: right ahead of the bumper, or outside the view), drive on anyway; seconds", gt=0,
    )
    unseen_pass_s: float = field(
        2.0, "Look before entering: after such a release, the check stays off for this long; seconds", gt=0,
    )
    unseen_fill_m: float | None = field(
        None, "Look before entering: the count the check reads is the grid's before hole filling, refilled over "
        "this radius (the gaps between one image's rows of labelled points close, a band of unlabelled ground "
        "wider than twice this stays unlabelled: the rim of a mud patch or a stream that the label erosion at "
        "region boundaries leaves, to which the planning grid's hole filling lends the labels of the grass "
        "beside it; docs/navigation.md, session 26); metres, 0 = no filling, null = the planning grid's count "
        "(its hole filling, fill_unobserved_m)", ge=0,
    )
    unseen_rim_m: float = field(
        0.0, "Look before entering: flat ground no answer has labelled (count 0 on the grid before hole filling) "
        "within this distance of flat ground answers label lethal (water, mud) is held for as unlabelled ground "
        "even where the planning grid's hole filling lent it the labels beside it: the unlabelled rim that the label "
        "erosion at region boundaries leaves between grass and a stream, whose true edge may lie anywhere across it "
        "(docs/navigation.md, session 28); metres, 0 = off", ge=0,
    )
    bank_scan_m: float = field(
        0.0, "Look along the bank (map-based methods with labels): when the map first holds flat ground labelled "
        "lethal (water, mud) within this distance of the robot, and no scan was made within bank_scan_spacing_m "
        "of where it stands, the robot stops and turns in place bank_scan_angle_rad to each side (the side of its "
        "path first), waiting at each for an answer to an image taken there, before it drives on: the hazard is "
        "learned along its edge from one place instead of one stretch per approach (docs/navigation.md, session "
        "26); metres, 0 = off", ge=0,
    )
    bank_scan_angle_rad: float = field(
        0.8, "Look along the bank: how far to each side of the heading the scan turns, radians", gt=0, le=3.14,
    )
    bank_scan_spacing_m: float = field(
        3.0, "Look along the bank: no new scan starts within this distance of an earlier scan's place, metres", ge=0,
    )
    bank_scan_wait_s: float = field(
        3.0, "Look along the bank: at each side, the longest wait for an answer to an image taken there (and the "
        "longest turn towards it); seconds", gt=0,
    )
    bank_scan_radps: float = field(1.0, "Look along the bank: yaw rate of the scan's turns, rad/s", gt=0)
    stuck_timeout_s: float = field(
        40.0, "Episode runner: a timeout also ends an episode whose robot moved less than 0.5 m in this long "
        "(the episode's overall limit is sim.episode_timeout_s)", gt=0
    )
    depth_stride_px: int = field(
        4, "Episode runner: the depth image is back-projected every this many pixels (points captured with "
        "the image, inserted as a scan from the camera and given the answer's values)", ge=1
    )
    label_depth_stride_px: int | None = field(
        None, "Episode runner: the points given the answer's values are the depth image back-projected every this "
        "many pixels (null = depth_stride_px). A uniform pixel stride puts most points on the ground within 1 m "
        "of the camera and leaves rows 0.3 m apart at 3 m; a finer stride labels the ground ahead densely "
        "(each voxel still gets one observation per answer, the mean of its points)", ge=1
    )
    label_lidar_points: bool = field(
        False, "Episode runner: the LiDAR scan captured with an image is given the answer's values too (points "
        "hidden behind the surface the depth image saw get none), so that LiDAR-only obstacle voxels in view "
        "are labelled instead of vetoed; false = only the back-projected depth points"
    )
    label_depth_tolerance_m: float = field(
        0.2, "A point captured with an image whose optical depth exceeds the depth image at its pixel by more than "
        "this is occluded and gets no value, metres", ge=0
    )
    split_regions_height_m: Optional[float] = field(
        None, "Every image region is cut at this height above the robot's base (from the depth image captured with "
        "the image) before the marks are drawn, so that a region never holds both ground and an obstacle's face: "
        "seen from afar, gravel and a grey rock, or grass and a tree trunk, share one colour region and the rock's "
        "answer lands on the gravel (docs/navigation.md, session 22). Needs the depth image (the episode runner "
        "passes it); metres, null = off", gt=0
    )
    split_min_pixels: int = field(
        32, "split_regions_height_m: pieces smaller than this many pixels are absorbed into a neighbour", ge=1
    )
    split_max_regions: int = field(
        80, "split_regions_height_m: at most this many regions after the split (the smallest are merged into their "
        "neighbour of most similar colour)", ge=1
    )
    label_boundary_px: int = field(
        4, "Points captured with an image that project within this many pixels of a region boundary get no value "
        "(values bleed across boundaries that miss the class edge; other views label those points); 0 = keep all",
        ge=0,
    )
    label_keep_thin_regions: bool = field(
        False, "With label_boundary_px: a region the erosion would remove entirely (a stream or mud patch seen from "
        "afar, a few pixels tall) loses only its outer pixel ring instead"
    )
    depth_max_range_m: float = field(8.0, "Episode runner: depth pixels farther than this are dropped, metres", gt=0)
    prompt_tokens_per_query: int = field(
        1100, "Token estimate per query when a backend reports none (image ~765 + prompt ~300)", ge=0
    )
    completion_tokens_per_query: int = field(
        120, "Completion token estimate per query when a backend reports none", ge=0
    )
