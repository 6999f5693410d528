"""The navigator's grid post-processing (hole filling, soft CVaR margin, vegetation veto release,
occluded solids and their shadows, lethal islands), the relaxed and tight fallbacks, and the goal the loop plans to."""

import dataclasses

import numpy as np
import pytest

from zestnav.config import ZestConfig, config_from_dict
from zestnav.errors import ConfigError, InputError
from zestnav.mapping.grid import GridMap
from zestnav.navigation.methods import get_method
from zestnav.navigation.grid_rules import (
    denoise_lethal_islands,
    fill_unobserved,
    hazard_axis,
    hazard_prior,
    inferred_cells,
    nearest_hazard_shadow,
    obstacle_shadow,
    release_vegetation_veto,
    soft_cvar_margin,
)
from zestnav.navigation.navigator import FusionRecord, ZestNavigator, path_heading_error
from zestnav.navigation.outline_checks import command_enters_lethal
from zestnav.planning.cost import CostField
from zestnav.planning.grid_search import grid_search


def test_fill_unobserved_takes_the_worst_observed_neighbour_only_nearby():
    cvar = np.full((9, 9), -0.23)  # the prior everywhere
    count = np.zeros((9, 9))
    cvar[4, 2], count[4, 2] = -0.3, 3.0  # a mud observation
    cvar[4, 6], count[4, 6] = 0.7, 5.0  # a grass observation
    cv_in, cn_in = cvar.copy(), count.copy()
    cv, cn = fill_unobserved(cvar, count, radius_m=0.2, resolution_m=0.1)
    np.testing.assert_array_equal(cvar, cv_in)  # inputs untouched
    np.testing.assert_array_equal(count, cn_in)
    assert cv[4, 3] == pytest.approx(-0.3) and cn[4, 3] == 3.0  # hole next to mud: mud
    assert cv[4, 5] == pytest.approx(0.7) and cn[4, 5] == 5.0  # hole next to grass: grass
    assert cv[4, 4] == pytest.approx(-0.3) and cn[4, 4] == 3.0  # between both: the worst, the fewest
    assert cn[0, 0] == 0 and cv[0, 0] == pytest.approx(-0.23)  # far from everything: still unobserved
    assert cv[4, 6] == pytest.approx(0.7) and cn[4, 6] == 5.0  # observed cells keep their values
    same_cv, same_cn = fill_unobserved(cvar, count, radius_m=0.05, resolution_m=0.1)  # below one cell: no-op
    np.testing.assert_array_equal(same_cv, cvar)


def test_soft_cvar_margin_is_a_lower_envelope_of_cones():
    cvar = np.full((1, 41), 0.8)
    observed = np.ones((1, 41), bool)
    cvar[0, 20] = -0.2
    out = soft_cvar_margin(cvar, observed, slope_per_m=2.0, resolution_m=0.1)
    d = np.abs(np.arange(41) - 20) * 0.1
    exact = np.minimum(cvar[0], -0.2 + 2.0 * d)
    assert (out[0] <= cvar[0] + 1e-12).all()  # never raises a value
    assert (out[0] >= exact - 1e-12).all()  # never below the exact envelope
    assert (out[0] - exact <= 0.1 + 1e-9).all()  # at most one level spacing above it
    assert out[0, 20] == pytest.approx(-0.2)
    assert out[0, 0] == pytest.approx(0.8) and out[0, 40] == pytest.approx(0.8)
    # an unobserved low cell is no source
    obs = observed.copy()
    obs[0, 20] = False
    out2 = soft_cvar_margin(cvar, obs, slope_per_m=2.0, resolution_m=0.1)
    np.testing.assert_allclose(np.delete(out2[0], 20), 0.8)


def test_fill_unobserved_lethal_below_fills_gaps_between_lethal_stripes_not_the_outer_edge():
    """Mud seen as two stripes (rows 4 and 6) with a gap (row 5); unobserved ground around; grass at row 12."""
    cvar = np.full((15, 11), -0.23)  # the prior
    count = np.zeros((15, 11))
    cvar[4, 2:9], count[4, 2:9] = -0.3, 1.0
    cvar[6, 2:9], count[6, 2:9] = -0.3, 1.0
    cvar[12:, :], count[12:, :] = 0.7, 3.0  # grass, observed, 0.6 m from the mud
    cv_in, cn_in = cvar.copy(), count.copy()
    plain_cv, plain_cn = fill_unobserved(cvar, count, radius_m=0.2, resolution_m=0.1)
    cv, cn = fill_unobserved(cvar, count, radius_m=0.2, resolution_m=0.1, lethal_below=0.1)
    np.testing.assert_array_equal(cvar, cv_in)  # inputs untouched
    np.testing.assert_array_equal(count, cn_in)
    # the gap between the stripes is closed by both fills
    assert plain_cv[5, 5] == pytest.approx(-0.3) and cv[5, 5] == pytest.approx(-0.3) and cn[5, 5] == 1.0
    # the plain fill grows the patch outwards by the radius; the enclosed-only fill does not
    assert plain_cv[2, 5] == pytest.approx(-0.3) and plain_cv[8, 5] == pytest.approx(-0.3)
    assert plain_cv[4, 0] == pytest.approx(-0.3)  # beyond a stripe's end, 0.2 m out
    assert cn[2, 5] == 0 and cn[8, 5] == 0 and cn[3, 5] == 0 and cn[7, 5] == 0 and cn[4, 0] == 0
    np.testing.assert_array_equal(cv[cn == 0], cvar[cn == 0])  # left unobserved: the prior
    # a hole by the grass takes the grass either way; one between the mud's edge and the grass (row 10:
    # mud 0.4 m away, beyond the radius) too
    assert cv[10, 5] == pytest.approx(0.7) and plain_cv[10, 5] == pytest.approx(0.7)
    # a hole near both a lethal edge and safe ground takes the safe value with the enclosed-only fill
    cvar2, count2 = cvar.copy(), count.copy()
    cvar2[8, :], count2[8, :] = 0.6, 2.0  # short grass 0.2 m below the lower stripe
    cv2, cn2 = fill_unobserved(cvar2, count2, radius_m=0.2, resolution_m=0.1, lethal_below=0.1)
    assert cv2[7, 5] == pytest.approx(0.6) and cn2[7, 5] == 2.0  # plain would give -0.3
    assert fill_unobserved(cvar2, count2, radius_m=0.2, resolution_m=0.1)[0][7, 5] == pytest.approx(-0.3)


def _corridor_grid():
    """A 6 m x 3 m grid: a corridor 0.9 m wide between two walls of low, observed CVaR."""
    h, w, r = 30, 60, 0.1
    cvar = np.full((h, w), 0.8)
    cvar[:10, :] = -0.2
    cvar[19:, :] = -0.2
    layers = {"cvar": cvar, "count": np.full((h, w), 5.0), "occupancy": np.zeros((h, w)),
              "mean": np.full((h, w), 0.8), "variance": np.full((h, w), 0.01), "elevation": np.full((h, w), np.nan)}
    return GridMap(layers=layers, resolution_m=r, origin_xy=np.zeros(2))


class _GridNavigator(ZestNavigator):
    """Plans on a fixed grid (no sensors): the grid stands in for the voxel map's.

    ``method="geometric"`` makes it the geometric baseline, on whose grid the own-footprint clearing acts.
    """

    def __init__(self, config, grid, method="ground_truth", **kw):
        super().__init__(config, method=method, ground_truth_grid=grid if method == "ground_truth" else None, **kw)
        self._fixed_grid = grid

    def _build_grid_layers(self, state):
        return self._fixed_grid


@pytest.mark.parametrize("fallback", [True, False])
def test_relaxed_fallback_plans_through_a_corridor_the_planning_footprint_does_not_fit(fallback):
    cfg = ZestConfig()
    # 0.9 m corridor: the planning footprint (3 x 0.35 m wide) does not fit, the relaxed one (1.3 x) does
    nav_cfg = cfg.navigation.replace(relaxed_fallback=fallback, footprint_scale=3.0, relaxed_footprint_scale=1.3,
                                     clear_own_footprint=False)
    cfg = cfg.replace(navigation=nav_cfg)
    grid = _corridor_grid()
    nav = _GridNavigator(cfg, grid, goal_xy=[5.5, 1.45], seed=0)
    out = nav.step(0.0, [0.5, 1.45, 0.0])
    if fallback:
        assert nav.tier == "relaxed" and nav.path is not None
        assert nav.plan_status.endswith("_relaxed") and nav.stats.n_relaxed_plans == 1
        assert out.status == "tracking" and "relaxed" in nav.fallback_mppi
        assert nav.path[-1, 0] > 4.5  # through the corridor to the goal (clamped into the window)
        assert np.all((nav.path[:, 1] > 1.0) & (nav.path[:, 1] < 1.9))  # stays in the corridor
    else:
        assert nav.path is None and nav.stats.n_relaxed_plans == 0
        assert out.status == "no_path"


def test_margins_apply_to_flat_label_only_ground_not_to_solid_obstacles():
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(cvar_margin_m=0.0, cvar_slope_per_m=1.5))
    nav = ZestNavigator(cfg, method="geometric", seed=0)  # any navigator: _with_margins is method-gated
    g = _corridor_grid()
    elev = np.full(g.shape, np.nan)
    elev[19:, :] = 1.0  # the upper wall is a solid (tall) obstacle, the lower one flat low ground (mud)
    g = g.with_layers(elevation=elev)
    nav.method = dataclasses.replace(nav.method, grid="zest")  # the margins are gated on the map-based grid
    cv_before = np.asarray(g["cvar"]).copy()
    out = np.asarray(nav._with_margins(g)["cvar"])
    np.testing.assert_array_equal(np.asarray(g["cvar"]), cv_before)  # the input grid is not changed
    col = 30
    # next to the flat low ground the soft margin lowers CVaR (-0.2 + 1.5 / m); next to the solid wall nothing
    np.testing.assert_allclose(out[10:16, col], -0.2 + 1.5 * 0.1 * np.arange(1, 7), atol=1e-9)
    np.testing.assert_allclose(out[16:19, col], 0.8)
    assert nav.method.grid == "zest"


def _flat_grid(cvar, count, occupancy=None):
    """A 0.1 m grid of flat ground (no elevation; no occupancy unless given) with the given CVaR and count layers."""
    h, w = cvar.shape
    occupancy = np.zeros((h, w)) if occupancy is None else occupancy
    layers = {"cvar": cvar, "count": count, "occupancy": occupancy, "mean": np.full((h, w), 0.5),
              "variance": np.full((h, w), 0.01), "elevation": np.full((h, w), np.nan)}
    return GridMap(layers=layers, resolution_m=0.1, origin_xy=np.zeros(2))


def _margins_navigator(**navigation):
    """A navigator whose ``_with_margins`` acts as the map-based methods'.

    Any navigator will do: it is method-gated.
    """
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(**navigation))
    nav = ZestNavigator(cfg, method="geometric", seed=0)
    nav.method = dataclasses.replace(nav.method, grid="zest")
    return nav


@pytest.mark.parametrize("from_filled", [True, False])
def test_margins_from_filled_decides_whether_filled_holes_spread_the_margins(from_filled):
    """Water seen as stripes (rows 0-10 and 12) with an unlabelled row 11 between; unlabelled ground in
    rows 13-16, labelled grass from row 17 on.

    Hole filling (0.3 m) closes the gap and fills rows 13-15 of the unlabelled ground with the water's
    value, row 16 with the grass's. With ``margins_from_filled`` the margins then spread from the filled
    cells too (row 15 is 0.1-0.2 m from rows 16-17); without, only from the water the map holds values
    for (row 12, 0.4-0.5 m away)."""
    nav = _margins_navigator(fill_unobserved_m=0.3, cvar_slope_per_m=1.5, cvar_margin_m=0.15,
                             margins_from_filled=from_filled)
    cfg = nav.config
    h, w = 30, 20
    cvar = np.full((h, w), 0.8)
    count = np.full((h, w), 2.0)
    cvar[:13, :] = -0.45  # water (observed) ...
    cvar[11, :], count[11, :] = -0.23, 0.0  # ... with an unlabelled row between two stripes
    cvar[13:17, :], count[13:17, :] = -0.23, 0.0  # unlabelled ground (prior CVaR, count 0)
    g = _flat_grid(cvar, count)
    out = nav._with_margins(g)
    cv, cn = np.asarray(out["cvar"]), np.asarray(out["count"])
    lethal = (cn > 0) & (cv < cfg.planning.cvar_lethal)
    col = 10
    assert lethal[11, col] and cn[11, col] == 2.0  # the gap between the stripes is closed either way
    assert lethal[13:16, col].all()  # filled from the water 0.1-0.3 m away
    assert cn[16, col] == 2.0  # nearer the grass than the water's fill radius: the grass's value
    np.testing.assert_array_equal(cvar, g["cvar"])  # the input grid is not modified
    if from_filled:
        assert lethal[16:19, col].all()  # the margins grew again from the filled row 15
    else:
        # soft margin from row 12 only (its cone starts at the lowest level, -0.3, + 1.5 per metre: 0.30,
        # 0.45, 0.60, 0.75 at 0.4-0.7 m), then the hard margin's min over the neighbouring held rows
        # (row 16 is filled, not held: not lowered, and it lowers nothing)
        np.testing.assert_allclose(cv[16:20, col], [0.30, 0.45, 0.45, 0.60], atol=1e-9)
        assert not lethal[16:, col].any()


def test_supported_lethal_keeps_a_patch_and_drops_a_speck():
    from zestnav.navigation.grid_rules import supported_lethal

    h, w = 20, 24
    cvar = np.full((h, w), 0.8)
    cvar[9:11, 5:7] = -0.3  # a 2 x 2 speck among passable labels
    cvar[:, 16:] = -0.3  # a stream
    observed = np.ones((h, w), dtype=bool)
    before = cvar.copy()
    kept = supported_lethal(cvar, observed, 0.1, 0.2, 0.1, 0.5)
    np.testing.assert_array_equal(cvar, before)
    assert not kept[9:11, 5:7].any()  # 4 of the 13 cells in its 0.2 m disc
    assert kept[:, 16:].all()  # the stream's edge column: 9 of 13 lethal
    assert not kept[:, :16].any()  # the speck was the only lethal ground west of the stream
    np.testing.assert_array_equal(supported_lethal(cvar, observed, 0.1, 0.2, 0.1, 0.0), cvar < 0.1)
    # unobserved cells round the speck do not count against it
    lonely = observed.copy()
    lonely[7:13, 3:9] = False
    lonely[9:11, 5:7] = True
    assert supported_lethal(cvar, lonely, 0.1, 0.2, 0.1, 0.5)[9:11, 5:7].all()
    # NaN is not observed
    assert not supported_lethal(np.where(cvar < 0.1, np.nan, cvar), observed, 0.1, 0.2, 0.1, 0.5).any()
    with pytest.raises(InputError, match="observed: expected shape"):
        supported_lethal(cvar, observed[:-1], 0.1, 0.2, 0.1, 0.5)
    with pytest.raises(InputError, match="min_share"):
        supported_lethal(cvar, observed, 0.1, 0.2, 0.1, 1.5)


@pytest.mark.parametrize("support", [0.0, 0.5])
def test_margin_source_support_stops_a_speck_from_spreading_the_margins(support):
    """A 2 x 2 speck of lethal labels on a ford of passable labels, a stream beyond: with support the speck
    stays lethal but closes nothing round it, and the stream's margins are as before."""
    nav = _margins_navigator(fill_unobserved_m=0.3, cvar_slope_per_m=1.5, cvar_margin_m=0.15,
                             margin_source_support=support)
    cfg = nav.config
    h, w = 20, 30
    cvar = np.full((h, w), 0.8)
    count = np.full((h, w), 2.0)
    cvar[9:11, 5:7] = -0.3
    cvar[:, 22:] = -0.45
    out = np.asarray(nav._with_margins(_flat_grid(cvar, count))["cvar"])
    lethal = out < cfg.planning.cvar_lethal
    assert lethal[9:11, 5:7].all()  # the speck itself either way
    ring = lethal[9:11, 7:10]  # 0.1-0.3 m east of it
    assert ring.any() == (support == 0.0)
    plain = _margins_navigator(fill_unobserved_m=0.3, cvar_slope_per_m=1.5, cvar_margin_m=0.15)
    ref = np.asarray(plain._with_margins(_flat_grid(cvar, count))["cvar"])
    np.testing.assert_allclose(out[:, 14:], ref[:, 14:])  # the stream's margins do not change


@pytest.mark.parametrize("flat_only", [False, True])
def test_margin_source_support_flat_only_keeps_the_margin_of_a_raised_speck(flat_only):
    """Two 2 x 2 lethal specks among passable labels: one flat (a ford's speck), one raised (the few labelled
    cells of a box face). With flat_only the raised one keeps its hard margin; the flat one loses it either way."""
    nav = _margins_navigator(fill_unobserved_m=0.0, cvar_slope_per_m=0.0, cvar_margin_m=0.15,
                             margin_source_support=0.5, margin_source_support_flat_only=flat_only)
    h, w = 20, 30
    cvar, count = np.full((h, w), 0.8), np.full((h, w), 2.0)
    cvar[9:11, 5:7] = -0.3  # flat speck
    cvar[9:11, 20:22] = -0.3  # raised speck
    g = _flat_grid(cvar, count)
    elev = np.full((h, w), np.nan)
    elev[9:11, 20:22] = 0.6
    g = g.with_layers(elevation=elev)
    lethal = np.asarray(nav._with_margins(g)["cvar"]) < nav.config.planning.cvar_lethal
    assert lethal[9:11, 5:7].all() and lethal[9:11, 20:22].all()  # the specks themselves either way
    assert not lethal[9:11, 7].any()  # the flat speck spreads no margin
    assert lethal[9:11, 22].all() == flat_only  # the raised one does only with flat_only


@pytest.mark.parametrize("clearance_m", [0.0, 0.3])
def test_margin_source_flat_clearance_keeps_the_margin_of_a_flat_speck_beside_a_raised_cell(clearance_m):
    """Two 2 x 2 flat lethal specks among passable labels: one 0.1 m west of a raised rock cell (the partly filled
    face beside a rock), one far from anything raised (a ford's speck). With the clearance the first keeps its
    hard margin; the far one loses it either way."""
    nav = _margins_navigator(fill_unobserved_m=0.0, cvar_slope_per_m=0.0, cvar_margin_m=0.15,
                             margin_source_support=0.5, margin_source_support_flat_only=True,
                             margin_source_flat_clearance_m=clearance_m)
    h, w = 20, 30
    cvar, count = np.full((h, w), 0.8), np.full((h, w), 2.0)
    cvar[9:11, 5:7] = -0.3  # the ford's speck
    cvar[9:11, 20:22] = -0.3  # the rock's face
    elev = np.full((h, w), np.nan)
    elev[9:11, 22] = 0.7  # the rock, 0.1-0.2 m east of the face
    g = _flat_grid(cvar, count).with_layers(elevation=elev)
    lethal = np.asarray(nav._with_margins(g)["cvar"]) < nav.config.planning.cvar_lethal
    assert lethal[9:11, 5:7].all() and lethal[9:11, 20:22].all()  # the specks themselves either way
    assert not lethal[9:11, 4].any() and not lethal[9:11, 7].any()  # the ford's speck spreads no margin
    assert lethal[9:11, 19].all() == (clearance_m > 0)  # the face does only with the clearance
    with pytest.raises(ConfigError, match=r"navigation\.margin_source_flat_clearance_m"):
        config_from_dict({"navigation": {"margin_source_flat_clearance_m": -0.1}})


@pytest.mark.parametrize("from_inferred", [True, False])
def test_margins_from_inferred_decides_whether_the_hazard_shadow_spreads_the_margins(from_inferred):
    """Observed water (rows 0-4), water the hazard shadow lent behind grass (rows 5-9, count 1 there and
    0 before the shadow), observed gravel from row 10 on (a ford beside the grass)."""
    nav = _margins_navigator(fill_unobserved_m=0.0, cvar_slope_per_m=1.5, cvar_margin_m=0.15)
    cfg = nav.config
    h, w = 24, 10
    cvar = np.full((h, w), 0.8)
    count = np.full((h, w), 2.0)
    cvar[:10, :] = -0.45
    layers = {"occupancy": np.zeros((h, w)), "mean": np.full((h, w), 0.5), "variance": np.full((h, w), 0.01),
              "elevation": np.full((h, w), np.nan)}
    seen_count = count.copy()
    seen_count[5:10, :] = 0.0
    refined = GridMap(layers={**layers, "cvar": cvar, "count": count}, resolution_m=0.1, origin_xy=np.zeros(2))
    seen = refined.with_layers(cvar=np.where(seen_count > 0, cvar, -0.23), count=seen_count)
    mask = inferred_cells(refined, seen)
    assert mask[5:10].all() and not mask[:5].any() and not mask[10:].any()
    assert inferred_cells(refined, refined) is None
    with pytest.raises(InputError, match="shapes differ"):
        inferred_cells(refined, GridMap(layers={"count": np.zeros((3, 3))}, resolution_m=0.1))
    out = np.asarray(nav._with_margins(refined, inferred=None if from_inferred else mask)["cvar"])
    col = 5
    np.testing.assert_allclose(out[5:10, col], -0.45)  # the lent cells keep the lent value either way
    if from_inferred:
        assert (out[10:12, col] < cfg.planning.cvar_lethal).all()  # the margins spread from row 9 over the gravel
    else:
        # only from the observed water (row 4): -0.3 (lowest level) + 1.5 per metre, 0.6-0.8 m away, then
        # the hard margin's min over the neighbouring rows
        np.testing.assert_allclose(out[10:13, col], [0.6, 0.6, 0.75], atol=1e-9)
    # the hard margin alone (no fill, no soft margin) honours the mask too
    hard_only = nav.nav.replace(cvar_slope_per_m=0.0)
    nav.nav = hard_only
    out = np.asarray(nav._with_margins(refined, inferred=None if from_inferred else mask)["cvar"])
    np.testing.assert_allclose(out[10, col], -0.45 if from_inferred else 0.8)


def _densified(path_xy):
    """The (M, 2) waypoints with 20 points per segment (to test where a path runs between waypoints)."""
    return np.concatenate([a + np.linspace(0, 1, 20, endpoint=False)[:, None] * (b - a)
                           for a, b in zip(path_xy[:-1], path_xy[1:])])


def _open_grid():
    h, w, r = 30, 60, 0.1
    layers = {"cvar": np.full((h, w), 0.8), "count": np.full((h, w), 5.0), "occupancy": np.zeros((h, w)),
              "mean": np.full((h, w), 0.8), "variance": np.full((h, w), 0.01), "elevation": np.full((h, w), np.nan)}
    return GridMap(layers=layers, resolution_m=r, origin_xy=np.zeros(2))


@pytest.mark.parametrize("tier, gain, fallback_tiers, kept", [
    ("strict", 0.0, False, False),  # no hysteresis: always the new plan
    ("strict", 0.5, False, True),
    ("relaxed", 0.5, False, False),  # path_switch_gain alone applies to the strict tier only ...
    ("relaxed", 0.5, True, True),  # ... and with path_switch_fallback_tiers to the fallback tier being driven
])
def test_path_switch_gain_keeps_a_valid_path_unless_the_new_one_is_clearly_cheaper(tier, gain, fallback_tiers, kept):
    cfg = ZestConfig()
    nav_cfg = cfg.navigation.replace(path_switch_gain=gain, path_switch_fallback_tiers=fallback_tiers,
                                     clear_own_footprint=False)
    if tier == "strict":
        grid, goal, state, period = _open_grid(), [5.5, 1.5], [0.5, 1.5, 0.0], nav_cfg.replan_period_s
    else:  # the corridor only the relaxed footprint fits (as in the relaxed-fallback test): every plan is relaxed
        nav_cfg = nav_cfg.replace(footprint_scale=3.0, relaxed_footprint_scale=1.3)
        grid, goal, state, period = _corridor_grid(), [5.5, 1.45], [0.5, 1.45, 0.0], nav_cfg.relaxed_replan_period_s
    nav = _GridNavigator(cfg.replace(navigation=nav_cfg), grid, goal_xy=goal, seed=0)
    nav.step(0.0, state)
    first = nav.path
    assert first is not None and nav.tier == tier
    nav.step(period + 0.01, state)  # the tier's periodic replan is due, same grid: a new plan of about the same cost
    assert nav.stats.n_replans >= 2 and nav.tier == tier
    assert (nav.path is first) is kept and nav.stats.n_kept_paths == int(kept)


@pytest.mark.parametrize("tight", [1.3, None])
def test_tight_footprint_is_tried_only_after_tight_after_s_without_any_path(tight):
    cfg = ZestConfig()
    # 0.9 m corridor: neither the planning nor the relaxed footprint (3 x 0.35 m wide) fits, the tight one does
    nav_cfg = cfg.navigation.replace(footprint_scale=3.0, relaxed_footprint_scale=3.0, tight_footprint_scale=tight,
                                     tight_after_s=1.0, clear_own_footprint=False)
    cfg = cfg.replace(navigation=nav_cfg)
    nav = _GridNavigator(cfg, _corridor_grid(), goal_xy=[5.5, 1.45], seed=0)
    state = [0.5, 1.45, 0.0]
    assert nav.step(0.0, state).status == "no_path"
    assert nav.step(0.6, state).status == "no_path"  # retried, still within tight_after_s
    assert nav.tier == "strict" and nav.stats.n_tight_plans == 0
    out = nav.step(1.2, state)
    if tight is None:
        assert out.status == "no_path" and nav.path is None and nav.stats.n_tight_plans == 0
    else:
        assert nav.tier == "tight" and nav.plan_status.endswith("_tight") and nav.stats.n_tight_plans == 1
        assert out.status == "tracking" and "tight" in nav.fallback_mppi
        assert np.all((nav.path[:, 1] > 1.0) & (nav.path[:, 1] < 1.9))


@pytest.mark.parametrize(("clock_progress", "moved", "tight_due"),
                         [(False, False, False), (True, False, True), (True, True, False)])
def test_a_path_that_comes_and_goes_stops_the_no_path_clock_only_with_progress(clock_progress, moved, tight_due):
    cfg = ZestConfig()
    # the 0.9 m corridor only the tight footprint fits; at 0.6 s the walls vanish for one grid (a plan appears)
    nav_cfg = cfg.navigation.replace(footprint_scale=3.0, relaxed_footprint_scale=3.0, tight_footprint_scale=1.3,
                                     tight_after_s=1.0, stall_progress_m=0.5, no_path_clock_progress=clock_progress,
                                     clear_own_footprint=False)
    cfg = cfg.replace(navigation=nav_cfg)
    nav = _GridNavigator(cfg, _corridor_grid(), goal_xy=[5.5, 1.45], seed=0)
    assert nav.step(0.0, [1.1, 1.45, 0.0]).status == "no_path"
    assert nav._no_path_since_s == 0.0
    nav._fixed_grid = _open_grid()
    state = [1.7, 1.45, 0.0] if moved else [1.1, 1.45, 0.0]  # pushed 0.6 m on: progress
    nav.step(0.6, state)
    assert nav.path is not None and nav.tier == "strict"
    assert (nav._no_path_since_s is None) is (not clock_progress or moved)
    nav._fixed_grid = _corridor_grid()
    out = nav.step(1.2, state)  # the path is invalid on the new grid: 1.2 s since the clock started at 0 s
    if tight_due:
        assert nav.tier == "tight" and nav.stats.n_tight_plans == 1 and out.status == "tracking"
    else:  # the clock restarted at 1.2 s (or the robot moved): the tight tier waits
        assert out.status == "no_path" and nav.stats.n_tight_plans == 0 and nav._no_path_since_s == 1.2


@pytest.mark.parametrize("after", [None, 1.0])
def test_uninferred_tier_plans_through_a_gap_only_hole_filling_closes(after):
    cfg = ZestConfig()
    # a band of observed water across the whole grid but for a 0.6 m gap nothing has seen; hole filling
    # (0.3 m, on every other tier) extends the water over the gap
    nav_cfg = cfg.navigation.replace(footprint_scale=1.3, relaxed_footprint_scale=1.3, tight_after_s=0.5,
                                     uninferred_after_s=after, clear_own_footprint=False)
    cfg = cfg.replace(navigation=nav_cfg)
    g = _open_grid()
    cvar, count = np.array(g["cvar"]), np.array(g["count"])
    cvar[:, 25:30], count[:, 25:30] = -0.4, 2.0
    cvar[12:18, 25:30], count[12:18, 25:30] = -0.23, 0.0
    g = g.with_layers(cvar=cvar, count=count)
    nav = _GridNavigator(cfg, g, goal_xy=[5.5, 1.5], seed=0)
    nav.method = dataclasses.replace(nav.method, grid="zest")  # hole filling is gated on the map-based grid
    state = [0.5, 1.5, 0.0]
    assert nav.step(0.0, state).status == "no_path"
    assert nav.step(0.6, state).status == "no_path"  # the tight tier (after 0.5 s) is walled in too
    assert nav.uninferred_grid is None or nav.stats.n_uninferred_plans == 0
    out = nav.step(1.2, state)
    if after is None:
        assert out.status == "no_path" and nav.path is None and nav.uninferred_grid is None
    else:
        assert nav.tier == "uninferred" and nav.plan_status.endswith("_uninferred")
        assert nav.stats.n_uninferred_plans == 1 and out.status == "tracking" and "uninferred" in nav.fallback_mppi
        dense = _densified(nav.path[:, :2])
        crossing = dense[(dense[:, 0] > 2.5) & (dense[:, 0] < 3.0)]
        assert len(crossing) > 0 and np.all((crossing[:, 1] > 1.2) & (crossing[:, 1] < 1.8))  # through the gap
        assert nav.path[-1, 0] > 4.5
        np.testing.assert_array_equal(np.asarray(nav.uninferred_grid["count"])[12:18, 25:30], 0.0)  # not filled


@pytest.mark.parametrize(("after", "moved"), [(None, False), (1.0, False), (1.0, True)])
def test_squeeze_tier_turns_with_a_smaller_disc_once_the_robot_has_made_no_progress(after, moved):
    cfg = ZestConfig()
    # walls with a 0.7 m gap corridor between two open rooms: every tier's footprint fits the corridor along
    # its segments, but only the squeeze tier's turning disc (1.0 x, radius 0.32 m) fits a node inside it
    nav_cfg = cfg.navigation.replace(footprint_scale=1.5, relaxed_footprint_scale=1.5, tight_footprint_scale=1.3,
                                     tight_after_s=0.5, uninferred_after_s=None, squeeze_after_s=after,
                                     stall_progress_m=0.5, squeeze_footprint_scale=1.3,
                                     squeeze_node_footprint_scale=1.0, clear_own_footprint=False)
    cfg = cfg.replace(navigation=nav_cfg)
    h, w = 40, 80
    occ = np.zeros((h, w))
    occ[:17, 30:50] = 1.0
    occ[24:, 30:50] = 1.0
    g = _flat_grid(np.full((h, w), 0.8), np.full((h, w), 5.0), occupancy=occ)
    nav = _GridNavigator(cfg, g, goal_xy=[7.0, 2.05], seed=0)
    assert nav.squeeze_planner_config.footprint_scale == 1.3
    assert nav.squeeze_planner_config.node_footprint_scale == 1.0
    assert nav.step(0.0, [1.0, 2.05, 0.0]).status == "no_path"
    # the tight tier (after 0.5 s) cannot turn in the gap either; a robot pushed 0.6 m on has made progress
    state = [1.6, 2.05, 0.0] if moved else [1.0, 2.05, 0.0]
    assert nav.step(0.6, state).status == "no_path"
    assert nav.stats.n_tight_plans == 0 and nav.stats.n_squeeze_plans == 0
    out = nav.step(1.2, state)
    if after is None or moved:
        # off; or only 0.6 s since the robot last moved 0.5 m
        assert out.status == "no_path" and nav.path is None and nav.stats.n_squeeze_plans == 0
        if after is None:
            return
        out = nav.step(1.7, state)  # 1.1 s without progress
    assert nav.tier == "squeeze" and nav.plan_status.endswith("_squeeze") and nav.stats.n_squeeze_plans == 1
    assert out.status == "tracking" and "squeeze" in nav.fallback_mppi
    dense = _densified(nav.path[:, :2])
    inside = dense[(dense[:, 0] > 3.0) & (dense[:, 0] < 5.0)]
    assert len(inside) > 0 and np.all(np.abs(inside[:, 1] - 2.05) < 0.2)  # through the corridor
    assert nav.path[-1, 0] > 6.5


@pytest.mark.parametrize(("after", "seen_from_m"), [(None, 5.0), (1.0, 5.0), (1.0, 2.0)])
def test_far_label_tier_plans_through_flat_ground_labelled_lethal_only_from_afar(after, seen_from_m):
    cfg = ZestConfig()
    # a band of labelled water across the whole grid, its closest view seen_from_m away
    nav_cfg = cfg.navigation.replace(footprint_scale=1.3, relaxed_footprint_scale=1.3, tight_after_s=0.5,
                                     uninferred_after_s=None, far_label_after_s=after, far_label_range_m=3.0,
                                     clear_own_footprint=False)
    cfg = cfg.replace(navigation=nav_cfg)
    g = _open_grid()
    cvar, count = np.array(g["cvar"]), np.array(g["count"])
    cvar[:, 25:30], count[:, 25:30] = -0.4, 2.0
    view = np.full(g.shape, 1.0)
    view[:, 25:30] = seen_from_m
    g = g.with_layers(cvar=cvar, count=count, view_range_m=view)
    nav = _GridNavigator(cfg, g, goal_xy=[5.5, 1.5], seed=0)
    nav.method = dataclasses.replace(nav.method, grid="zest")  # the tier is gated on the map-based grid
    state = [0.5, 1.5, 0.0]
    assert nav.step(0.0, state).status == "no_path"
    assert nav.step(0.6, state).status == "no_path"  # the tight tier (after 0.5 s) is walled in too
    out = nav.step(1.2, state)
    if after is None or seen_from_m < 3.0:
        assert out.status == "no_path" and nav.path is None and nav.stats.n_far_label_plans == 0
        assert (nav.far_label_grid is None) == (after is None)
    else:
        assert nav.tier == "far_label" and nav.plan_status.endswith("_far_label")
        assert nav.stats.n_far_label_plans == 1 and out.status == "tracking" and "far_label" in nav.fallback_mppi
        assert nav.path[-1, 0] > 4.5
        fg = nav.far_label_grid
        np.testing.assert_array_equal(np.asarray(fg["count"])[:, 25:30], 0.0)  # unobserved there ...
        np.testing.assert_array_equal(np.asarray(fg["count"])[:, :25], 5.0)  # ... and only there
    np.testing.assert_array_equal(np.asarray(nav.grid["count"])[:, 25:30], 2.0)  # the planning grid keeps them


def test_goal_substitute_is_one_the_planner_accepts_at_every_heading():
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(clear_own_footprint=False, relaxed_fallback=False))
    g = _open_grid()
    occ = np.array(g["occupancy"])
    # the goal beyond the window is clamped to (5.25, 1.5); an obstacle 0.3 m beside that point: the footprint
    # facing the goal (0.46 m wide) misses it, turned across it (0.70 m long) covers it
    occ[18, 52] = 1.0
    g = g.with_layers(occupancy=occ)
    nav = _GridNavigator(cfg, g, goal_xy=[10.0, 1.5], seed=0)
    clamped = np.array([5.25, 1.5])
    field = CostField.from_grid(g, nav.planner_config, cfg.robot)
    assert not field.node_valid(*clamped)  # the planner rejects the clamped point as a goal
    goal = nav._reachable_goal(g, nav.goal_xy)
    assert field.node_valid(*goal) and np.hypot(*(goal - clamped)) <= 0.5  # a nearby point it accepts
    out = nav.step(0.0, [0.5, 1.5, 0.0])
    assert nav.plan_status == "ok" and out.status == "tracking"
    assert np.hypot(*(nav.path[-1, :2] - goal)) <= nav.planner_config.goal_tolerance_m + 1e-9  # to that goal


def test_planner_and_goal_choice_use_the_loops_robot():
    # the 0.9 m corridor: the default robot (0.35 m wide, x 1.3) fits, a 0.8 m wide one (x 1.3) does not
    base = ZestConfig()
    nav_cfg = base.navigation.replace(relaxed_fallback=False, clear_own_footprint=False)
    for width, fits in ((0.35, True), (0.8, False)):
        cfg = base.replace(navigation=nav_cfg, robot=base.robot.replace(width_m=width))
        nav = _GridNavigator(cfg, _corridor_grid(), goal_xy=[5.5, 1.45], seed=0)
        out = nav.step(0.0, [0.5, 1.45, 0.0])
        assert (nav.path is not None) is fits, (width, nav.plan_status)
        assert out.status == ("tracking" if fits else "no_path")


def test_release_vegetation_veto_only_amid_passable_labelled_columns():
    h, w = 7, 12
    occ = np.zeros((h, w))
    cvar = np.full((h, w), -0.23)
    count = np.zeros((h, w))
    raised = np.zeros((h, w), bool)
    # tall grass: raised, labelled, passable, in columns 0-5; two unlabelled LiDAR hits among it
    raised[:, :6] = True
    cvar[:, :6], count[:, :6] = 0.3, 2.0
    cvar[2, 2], count[2, 2] = 0.2, 1.0
    occ[3, 3], count[3, 3], cvar[3, 3] = 0.9, 0.0, -0.23
    occ[3, 1] = 0.8
    count[3, 1], cvar[3, 1] = 1.0, 0.25  # a column labelled elsewhere in its band
    # a rock: raised, labelled lethal, in columns 8-9, with an unlabelled hit next to it
    raised[:, 8:10] = True
    cvar[:, 8:10], count[:, 8:10] = -0.4, 3.0
    occ[3, 7] = 0.9
    raised[3, 7] = True
    # an isolated hit with no labelled neighbour
    occ[0, 11] = 0.9
    before = [a.copy() for a in (occ, cvar, count)]
    o, c, n = release_vegetation_veto(occ, cvar, count, raised, cvar_lethal=0.1)
    for a, b in zip((occ, cvar, count), before):
        np.testing.assert_array_equal(a, b)  # inputs untouched
    assert o[3, 3] == 0.0 and c[3, 3] == pytest.approx(0.2) and n[3, 3] == 1.0  # worst CVaR, fewest counts around
    assert o[3, 1] == 0.0 and c[3, 1] == pytest.approx(0.2) and n[3, 1] == 1.0
    assert o[3, 7] == 0.9  # next to a labelled obstacle: the veto stays
    assert o[0, 11] == 0.9  # nothing labelled around: the veto stays
    np.testing.assert_array_equal(np.delete(o.ravel(), [3 * w + 3, 3 * w + 1]),
                                  np.delete(occ.ravel(), [3 * w + 3, 3 * w + 1]))


def test_obstacle_shadow_occupies_only_never_seen_cells_near_obstacles():
    occ = np.zeros((9, 9))
    obstacle = np.zeros((9, 9), bool)
    obstacle[4, 4] = True
    never_seen = np.ones((9, 9), bool)
    never_seen[4, 5] = False  # seen free right next to the obstacle
    out = obstacle_shadow(occ, never_seen, obstacle, radius_m=0.2, resolution_m=0.1)
    assert (occ == 0).all()  # input untouched
    assert out[4, 3] == 1.0 and out[4, 2] == 1.0 and out[2, 4] == 1.0  # within 0.2 m and never seen
    assert out[4, 5] == 0.0  # seen: stays free
    assert out[4, 1] == 0.0 and out[1, 1] == 0.0  # beyond the radius
    np.testing.assert_array_equal(obstacle_shadow(occ, never_seen, obstacle, 0.05, 0.1), occ)  # below a cell: off


def _refinement_navigator(**nav_keys):
    """A navigator without camera or oracle whose grid refinement runs as ZeST's (shadows and veto release off)."""
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(obstacle_shadow_m=0.0, release_vegetation_veto=False,
                                                        **nav_keys))
    nav = ZestNavigator(cfg, method="geometric", seed=0)
    nav.method = dataclasses.replace(nav.method, grid="zest")  # the refinement is gated on the map-based grid
    return nav


@pytest.mark.parametrize("height", [2.0, 0.0])
def test_occluded_solid_top_over_an_unseen_band_is_an_obstacle(height):
    nav = _refinement_navigator(occluded_solid_height_m=height)
    # from 1.5 m up, the top of something at 0.65 m whose base nothing sees (a rock behind tall grass) ...
    nav.voxels.insert_scan([[2.05, 0.05, 0.65]], [0.0, 0.05, 1.5])
    # ... and a return at the same height over a band a low ray has passed through (an overhang)
    nav.voxels.insert_scan([[3.05, 0.05, 0.65]], [0.0, 0.05, 1.5])
    nav.voxels.insert_scan([[3.45, 0.05, 0.0]], [2.6, 0.05, 0.3])
    state = np.array([0.0, 0.05, 0.0])
    g = nav._build_grid_layers(state)
    out = nav._refine_geometry(g)
    rock, overhang = g.world_to_cell([2.05, 0.05]), g.world_to_cell([3.05, 0.05])
    assert g["known"][rock] == 0 and g["known"][overhang] == 1
    assert g["occupancy"][rock] == 0.0  # above the band: the plain pillar compression ignores it
    assert out["occupancy"][overhang] < 0.5
    if height > 0:
        assert out["occupancy"][rock] == 1.0
    else:
        assert out["occupancy"][rock] == 0.0


@pytest.mark.parametrize("min_top", [0.0, 0.75])
def test_occluded_solid_min_top_tells_a_grass_top_from_a_rock_top(min_top):
    nav = _refinement_navigator(occluded_solid_min_top_m=min_top)
    # seen from a camera above both, over bands nothing sees: a grass top at 0.6 m and a rock top at 0.75 m
    nav.voxels.insert_scan([[2.05, 0.05, 0.62]], [0.0, 0.05, 1.5])
    nav.voxels.insert_scan([[3.05, 0.05, 0.75]], [0.0, 0.05, 1.5])
    g = nav._build_grid_layers(np.array([0.0, 0.05, 0.0]))
    out = nav._refine_geometry(g)
    grass, rock = g.world_to_cell([2.05, 0.05]), g.world_to_cell([3.05, 0.05])
    assert out["occupancy"][rock] == 1.0  # top face 0.8 m: a solid either way
    assert out["occupancy"][grass] == (1.0 if min_top == 0.0 else 0.0)  # top face 0.7 m: only the default calls it one


@pytest.mark.parametrize(("use_labels", "min_top"), [(False, 0.0), (True, 0.0), (False, 0.75), (True, 0.75)])
def test_occluded_solid_use_labels_overrides_the_height_rule(use_labels, min_top):
    nav = _refinement_navigator(occluded_solid_use_labels=use_labels, occluded_solid_min_top_m=min_top)
    # seen from a camera above all four, over bands nothing sees: a grass top labelled passable, a rock top
    # (upper face 0.7 m) labelled a solid, an unlabelled low return and an unlabelled tall one
    origin = [0.0, 0.05, 1.5]
    nav.voxels.insert_scan([[2.05, 0.05, 0.55]], origin, values=[0.7])
    nav.voxels.insert_scan([[3.05, 0.05, 0.65]], origin, values=[0.05])
    nav.voxels.insert_scan([[4.05, 0.05, 0.55]], origin)
    nav.voxels.insert_scan([[5.05, 0.05, 0.85]], origin)
    g = nav._build_grid_layers(np.array([0.0, 0.05, 0.0]))
    out = nav._refine_geometry(g)
    grass, rock, low, tall = (g.world_to_cell([x, 0.05]) for x in (2.05, 3.05, 4.05, 5.05))
    assert np.asarray(g["above_mean"])[grass] > 0.3 > np.asarray(g["above_mean"])[rock]
    assert np.isnan(np.asarray(g["above_mean"])[low])
    occupied = {name: out["occupancy"][c] == 1.0 for name, c in
                (("grass", grass), ("rock", rock), ("low", low), ("tall", tall))}
    by_height = min_top == 0.0  # every top clears 0, only the tall one clears 0.75
    assert occupied == {"grass": by_height and not use_labels, "rock": by_height or use_labels,
                        "low": by_height, "tall": True}


def test_fill_unobserved_fills_only_the_target_holes():
    cvar = np.full((5, 9), -0.23)
    count = np.zeros((5, 9))
    cvar[2, 4], count[2, 4] = -0.4, 2.0
    targets = np.zeros((5, 9), bool)
    targets[2, 3] = True
    cv, cn = fill_unobserved(cvar, count, radius_m=0.2, resolution_m=0.1, targets=targets)
    assert cv[2, 3] == pytest.approx(-0.4) and cn[2, 3] == 2.0
    assert cn[2, 5] == 0 and cv[2, 5] == pytest.approx(-0.23)  # a hole, but not a target


@pytest.mark.parametrize("nearest", [False, True])
def test_hazard_shadow_extends_observed_water_behind_vegetation_only(nearest):
    # the same cells either way: here the labelled flat ground nearest to each of them is the water
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(
        occluded_solid_height_m=0.0, obstacle_shadow_m=0.0, release_vegetation_veto=False, hazard_shadow_m=1.0,
        hazard_shadow_nearest=nearest, hazard_prior_m=0.0))
    nav = ZestNavigator(cfg, method="geometric", seed=0)
    nav.method = dataclasses.replace(nav.method, grid="zest")
    h, w = 20, 40
    cvar, count = np.full((h, w), -0.23), np.zeros((h, w))
    mean, known = np.full((h, w), 0.5), np.zeros((h, w))
    elev = np.full((h, w), np.nan)
    # water observed in columns 20-24 (flat, lethal); tall grass labelled in rows 0-9, columns 0-12
    cvar[:, 20:25], count[:, 20:25], mean[:, 20:25], known[:, 20:25] = -0.4, 2.0, 0.05, 1.0
    cvar[:10, :13], count[:10, :13], mean[:10, :13], known[:10, :13], elev[:10, :13] = 0.3, 2.0, 0.6, 1.0, 0.6
    g = GridMap(layers={"cvar": cvar, "count": count, "mean": mean, "variance": np.full((h, w), 0.03),
                        "occupancy": np.zeros((h, w)), "elevation": elev, "known": known},
                resolution_m=0.1, origin_xy=np.zeros(2))
    out = nav._refine_geometry(g)
    cv, cn = np.asarray(out["cvar"]), np.asarray(out["count"])
    # never seen, 0.1-0.4 m from the grass and within 1 m of the water: the water goes on there
    assert cn[5, 16] == 2.0 and cv[5, 16] == pytest.approx(-0.4)
    assert cn[5, 13] == 2.0  # just behind the grass face, 0.7 m from the water
    # never seen and within 1 m of the water, but far from any vegetation: left unknown
    assert cn[18, 16] == 0 and cv[18, 16] == pytest.approx(-0.23)
    # never seen behind the grass but farther than 1 m from the water
    assert cn[15, 8] == 0
    np.testing.assert_array_equal(np.asarray(g["count"]), count)  # the input grid is untouched


def _ford_layers():
    """A 0.1 m grid, 3 m x 2 m: labelled water in rows 0-4 and 15-19 (the stream on both sides of a ford), the ford's
    gravel labelled in rows 5-14 but for a never-seen middle (rows 8-11, columns 13-16), and labelled flat grass
    elsewhere but for a never-seen pocket beside the water at rows 0-4, columns 0-2."""
    h, w = 20, 30
    cvar, count = np.full((h, w), 0.8), np.full((h, w), 3.0)
    cvar[:5], cvar[15:] = -0.4, -0.4
    cvar[5:15] = 0.6
    cvar[8:12, 13:17], count[8:12, 13:17] = -0.23, 0.0
    cvar[:5, :3], count[:5, :3] = -0.23, 0.0
    return cvar, count


def test_nearest_hazard_shadow_keeps_the_unseen_middle_of_a_labelled_ford_open():
    cvar, count = _ford_layers()
    before = (cvar.copy(), count.copy())
    labelled = count > 0
    hazard = labelled & (cvar < 0.0)
    targets = count <= 0
    # the default shadow (the worst hazard within 1 m) closes the ford's middle from its two ends ...
    cv_fill, cn_fill = fill_unobserved(cvar, count, 1.0, 0.1, sources=hazard, targets=targets)
    assert (cv_fill[8:12, 13:17] == pytest.approx(-0.4)) and (cn_fill[8:12, 13:17] == 3.0).all()
    # ... the nearest rule leaves it: the gravel round it is nearer than the water
    cv, cn = nearest_hazard_shadow(cvar, count, labelled, hazard, targets, 1.0, 0.1)
    np.testing.assert_array_equal(cv[8:12, 13:17], -0.23)
    np.testing.assert_array_equal(cn[8:12, 13:17], 0.0)
    # the pocket beside the water takes it where the water is the nearest labelled ground (rows 0-1: column 3 is
    # 0.1-0.3 m away, the gravel of row 5 0.4 m or more), not at its corner next to the gravel (row 4, column 0)
    np.testing.assert_allclose(cv[:2, :3], -0.4)
    np.testing.assert_array_equal(cn[:2, :3], 3.0)
    assert cv[4, 0] == pytest.approx(-0.23) and cn[4, 0] == 0.0
    # beyond the reach nothing is lent; the inputs are not modified
    cv_near, _ = nearest_hazard_shadow(cvar, count, labelled, hazard, targets, 0.05, 0.1)
    np.testing.assert_array_equal(cv_near, cvar)
    np.testing.assert_array_equal(cvar, before[0])
    np.testing.assert_array_equal(count, before[1])


def _island_grid():
    """Observed gravel (CVaR 0.3-0.5) with a 2-cell lethal island at rows 5, columns 5-6."""
    h, w = 12, 16
    cvar = np.full((h, w), 0.5)
    cvar[4:7, 4:8] = 0.3  # the island's neighbours: the worst of them is 0.3
    count = np.full((h, w), 2.0)
    cvar[5, 5:7] = -0.2
    return cvar, count, np.ones((h, w), bool), np.zeros((h, w), bool)


def test_denoise_lethal_islands_lifts_a_small_island_in_known_passable_ground():
    cvar, count, cand, blocked = _island_grid()
    out = denoise_lethal_islands(cvar, count, cand, blocked, cvar_lethal=0.1, max_cells=2)
    np.testing.assert_allclose(out[5, 5:7], 0.3)  # the worst neighbour's value
    changed = np.ones(cvar.shape, bool)
    changed[5, 5:7] = False
    np.testing.assert_array_equal(out[changed], cvar[changed])
    assert cvar[5, 5] == -0.2  # the input is not modified
    # one cell over the size limit: kept
    np.testing.assert_array_equal(denoise_lethal_islands(cvar, count, cand, blocked, 0.1, max_cells=1), cvar)
    np.testing.assert_array_equal(denoise_lethal_islands(cvar, count, cand, blocked, 0.1, max_cells=0), cvar)


@pytest.mark.parametrize("neighbour", ["unobserved", "blocked", "lethal", "not_candidate", "grid_edge"])
def test_denoise_lethal_islands_keeps_an_island_that_is_not_enclosed_by_known_passable_ground(neighbour):
    cvar, count, cand, blocked = _island_grid()
    if neighbour == "unobserved":
        count[4, 5] = 0.0  # the visible edge of something larger, or sparse labels at range
    elif neighbour == "blocked":
        blocked[6, 7] = True  # a rock next to it
    elif neighbour == "lethal":
        cvar[6, 4] = -0.1  # 8-connected to the island: one group of 3 cells, over the limit
    elif neighbour == "not_candidate":
        cand[5, 6] = False  # half the island is not a candidate: the other half has a lethal neighbour
    elif neighbour == "grid_edge":
        cvar[5, 5:7] = 0.3
        cvar[0, 3:5] = -0.2  # on the grid's border: its neighbourhood is not known
    out = denoise_lethal_islands(cvar, count, cand, blocked, cvar_lethal=0.1, max_cells=2)
    np.testing.assert_array_equal(out, cvar)


def test_denoise_lethal_islands_isolation_and_observed_fraction():
    """A 2-cell group amid partly unobserved ground, with another lethal cell 0.3 m away."""
    h, w = 16, 16
    cvar, count = np.full((h, w), 0.5), np.full((h, w), 2.0)
    count[::2, ::3] = 0.0  # holes: sparse labels (about 1 cell in 6)
    count[7:9, 7:9] = 2.0
    cvar[7, 7:9] = -0.2
    cand, blocked = np.ones((h, w), bool), np.zeros((h, w), bool)
    # the 8-neighbours hold holes: not an enclosed island, but isolated enough at half the cells observed
    np.testing.assert_array_equal(denoise_lethal_islands(cvar, count, cand, blocked, 0.1, 4), cvar)
    out = denoise_lethal_islands(cvar, count, cand, blocked, 0.1, 4, isolation_cells=3, min_observed_fraction=0.5)
    np.testing.assert_allclose(out[7, 7:9], 0.5)
    # fewer observed cells than asked for (the holes leave about 87 % of the surroundings observed): kept
    np.testing.assert_array_equal(denoise_lethal_islands(cvar, count, cand, blocked, 0.1, 4, 3, 0.95), cvar)
    # another lethal cell within the isolation radius (a stripe of a larger patch): kept
    striped = cvar.copy()
    striped[10, 8] = -0.3
    count2 = count.copy()
    count2[10, 8] = 2.0
    np.testing.assert_array_equal(denoise_lethal_islands(striped, count2, cand, blocked, 0.1, 4, 3, 0.5), striped)
    with pytest.raises(InputError, match="isolation_cells"):
        denoise_lethal_islands(cvar, count, cand, blocked, 0.1, 4, isolation_cells=0)
    with pytest.raises(InputError, match="min_observed_fraction"):
        denoise_lethal_islands(cvar, count, cand, blocked, 0.1, 4, min_observed_fraction=0.0)


def test_denoise_lethal_islands_rejects_layers_of_different_shapes():
    cvar, count, cand, blocked = _island_grid()
    with pytest.raises(InputError, match="shapes differ"):
        denoise_lethal_islands(cvar, count[:-1], cand, blocked, 0.1, 2)


@pytest.mark.parametrize("max_cells", [0, 6])
def test_denoise_max_cells_reopens_a_ford_a_label_speckle_closes(max_cells):
    """Water (rows 0-5 and 16-21) with a gravel ford between (rows 6-15, 1.0 m) and one lethal speckle
    in its middle: at the relaxed footprint (circumscribed radius 0.42 m) no node is valid across the
    ford while the speckle stays; the filter lifts it (before hole filling and margins)."""
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(
        occluded_solid_height_m=0.0, obstacle_shadow_m=0.0, release_vegetation_veto=False, hazard_shadow_m=0.0,
        denoise_max_cells=max_cells))
    nav = ZestNavigator(cfg, method="geometric", seed=0)
    nav.method = dataclasses.replace(nav.method, grid="zest")
    h, w = 22, 40
    cvar = np.full((h, w), 0.45)
    cvar[:6, :], cvar[16:, :] = -0.45, -0.45
    cvar[10:12, 20] = -0.1  # the speckle: a mixed-region answer
    layers = {"cvar": cvar, "count": np.full((h, w), 2.0), "occupancy": np.zeros((h, w)),
              "mean": np.full((h, w), 0.6), "variance": np.full((h, w), 0.01),
              "elevation": np.zeros((h, w)), "known": np.ones((h, w))}
    g = GridMap(layers=layers, resolution_m=0.1, origin_xy=np.zeros(2))
    refined = nav._refine_geometry(g)
    cv = np.asarray(refined["cvar"])
    pc = nav.relaxed_planner_config
    valid = CostField.from_grid(refined, pc, nav.config.robot).node_valid_grid()
    if max_cells:
        assert cv[10, 20] == pytest.approx(0.45) and cv[11, 20] == pytest.approx(0.45)
        assert valid[10:12, 5:35].all()  # nodes valid along the ford's centre line
    else:
        assert cv[10, 20] == pytest.approx(-0.1)
        assert not valid[:, 20].any()  # one speckle closes the ford for every node in its column
    np.testing.assert_array_equal(np.asarray(g["cvar"]), cvar)


@pytest.mark.parametrize("blocked, expected", [((), 1.0), (((1.25, 1.25),), -1.0), (((1.25, 0.75),), 1.0),
                                               (((1.25, 1.25), (1.25, 0.75)), 0.0)])
def test_recovery_turn_goes_the_way_whose_swept_corners_hit_nothing(blocked, expected):
    grid = _open_grid()
    occ = np.zeros(grid.shape)
    for x, y in blocked:
        occ[grid.world_to_cell([x, y])] = 1.0
    grid = grid.with_layers(occupancy=occ)
    nav = _GridNavigator(ZestConfig(), grid, seed=0)
    nav._base_grid = grid
    # heading 0 at (1.02, 1): turning left by 0.3 rad brings the cell centre (1.25, 1.25) under the body
    # (0.297 m x 0.1925 m half-sizes), turning right the mirrored one (1.25, 0.75)
    assert nav._safe_turn_direction(np.array([1.02, 1.0, 0.0])) == expected


@pytest.mark.parametrize("overlap, expected", [(False, 1.0), (True, -1.0)])
def test_recovery_turn_overlap_rule_counts_a_cell_the_body_overlaps_short_of_its_centre(overlap, expected):
    grid = _open_grid()
    occ = np.zeros(grid.shape)
    occ[grid.world_to_cell([1.25, 1.25])] = 1.0  # the cell spanning x, y = 1.2 .. 1.3
    grid = grid.with_layers(occupancy=occ)
    cfg = ZestConfig()
    nav = _GridNavigator(cfg.replace(navigation=cfg.navigation.replace(overlap_cells=overlap)), grid, seed=0)
    nav._base_grid = grid
    # at (1.0, 1.0) a left turn of 0.3 rad swings the front-left corner to (1.227, 1.272): into the cell,
    # though its centre (1.25, 1.25) stays outside the swept body at every checked heading
    assert nav._safe_turn_direction(np.array([1.0, 1.0, 0.0])) == expected


def test_recovery_turn_ignores_cells_already_under_the_body():
    grid = _open_grid()
    occ = np.zeros(grid.shape)
    occ[grid.world_to_cell([1.05, 1.05])] = 1.0  # under the robot (tall grass it stands in)
    grid = grid.with_layers(occupancy=occ)
    nav = _GridNavigator(ZestConfig(), grid, seed=0)
    nav._base_grid = grid
    assert nav._safe_turn_direction(np.array([1.0, 1.0, 0.0])) == 1.0


@pytest.mark.parametrize("squeeze", [None, "conservative"])
def test_squeeze_footprint_coverage_sets_only_the_squeeze_tiers_masks(squeeze):
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(squeeze_footprint_coverage=squeeze))
    nav = _GridNavigator(cfg, _open_grid(), seed=0)
    assert nav.squeeze_planner_config.footprint_coverage == (squeeze or "centre")
    assert nav._tier_setup("squeeze")[1] is nav.squeeze_planner_config
    for pc in (nav.planner_config, nav.relaxed_planner_config, nav.tight_planner_config):
        assert pc.footprint_coverage == "centre"


@pytest.mark.parametrize("coverage", ["centre", "conservative"])
def test_loop_footprint_coverage_reaches_every_tier_and_the_checks(coverage):
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(footprint_coverage=coverage, clear_own_footprint=False))
    g = _open_grid()
    occ = np.array(g["occupancy"])
    occ[15, 24] = 1.0  # 0.4 m ahead of a pose at the centre of cell [15, 20]: outside the 1.3 x length (0.351 m)
    g = g.with_layers(occupancy=occ)
    nav = _GridNavigator(cfg, g, seed=0)
    for pc in (nav.planner_config, nav.relaxed_planner_config, nav.tight_planner_config, nav.squeeze_planner_config):
        assert pc.footprint_coverage == coverage
    assert nav._footprint_model(g).coverage == coverage
    path = np.array([[1.0, 1.55, 0.0], [2.05, 1.55, 0.0]])  # ends at the centre of cell [15, 20]
    # only the conservative masks see that a pose 0.05 m further on (still in the same cell) reaches the obstacle
    assert nav.path_is_valid(g, path, np.array([1.0, 1.55, 0.0])) is (coverage == "centre")


def test_command_enters_lethal_checks_the_swept_body_and_ignores_what_it_stands_on():
    lethal = np.zeros((20, 20), bool)
    lethal[:, 15] = True  # a wall of lethal cells, centres at x = 1.55 m
    args = dict(origin_xy=[0.0, 0.0], resolution_m=0.1, horizon_s=0.5, dt_s=0.05, half_length_m=0.3,
                half_width_m=0.2)
    lethal_in = lethal.copy()
    state = np.array([1.0, 1.0, 0.0])  # body front at x = 1.3
    assert command_enters_lethal(lethal, state=state, command=[0.6, 0.0], **args)      # front reaches 1.6
    np.testing.assert_array_equal(lethal, lethal_in)                                   # input untouched
    assert not command_enters_lethal(lethal, state=state, command=[0.4, 0.0], **args)  # front stops at 1.5
    assert not command_enters_lethal(lethal, state=state, command=[-0.6, 0.0], **args)  # backing away
    assert not command_enters_lethal(lethal, state=state, command=[0.0, 1.5], **args)   # corners sweep 0.36 m
    near = np.array([1.22, 1.0, 0.0])                                                   # front at 1.52
    assert command_enters_lethal(lethal, state=near, command=[0.0, 1.5], **args)        # a turn swings a corner in
    assert not command_enters_lethal(lethal, state=near, command=[-0.3, 0.0], **args)
    inside = np.array([1.3, 1.0, 0.0])  # the body already covers the column x = 1.55: it may move within it
    assert not command_enters_lethal(lethal, state=inside, command=[0.0, 0.0], **args)
    assert command_enters_lethal(lethal, state=inside, command=[0.0, 1.5], **args)  # but not onto new cells
    assert not command_enters_lethal(np.zeros((20, 20), bool), state=state, command=[0.6, 0.0], **args)
    assert not command_enters_lethal(lethal, state=np.array([9.0, 9.0, 0.0]), command=[0.6, 0.0], **args)
    with pytest.raises(InputError, match="lethal"):
        command_enters_lethal(lethal.astype(float), state=state, command=[0.6, 0.0], **args)
    with pytest.raises(InputError, match="command"):
        command_enters_lethal(lethal, state=state, command=[np.nan, 0.0], **args)
    with pytest.raises(InputError, match="horizon_s"):
        command_enters_lethal(lethal, state=state, command=[0.6, 0.0], **{**args, "horizon_s": 0.0})


@pytest.mark.parametrize("cells, enters", [("centre", False), ("overlap", True)])
def test_command_enters_lethal_overlap_rule_sees_a_face_between_cell_centres(cells, enters):
    lethal = np.zeros((20, 20), bool)
    lethal[:, 15] = True  # lethal cells spanning x = 1.5 .. 1.6 (centres at 1.55)
    args = dict(origin_xy=[0.0, 0.0], resolution_m=0.1, horizon_s=0.5, dt_s=0.05, half_length_m=0.3,
                half_width_m=0.2, cells=cells)
    state = np.array([1.0, 1.0, 0.0])  # body front at x = 1.3
    # front reaches 1.525: inside the lethal cells, short of their centres
    assert command_enters_lethal(lethal, state=state, command=[0.45, 0.0], **args) is enters
    assert not command_enters_lethal(lethal, state=state, command=[0.35, 0.0], **args)  # front at 1.475
    # a turn in place beside the column (0.3 rad): the front-right corner swings from x = 1.48 to 1.526,
    # again inside the cells and short of their centres
    beside = np.array([1.18, 1.0, 0.0])
    assert command_enters_lethal(lethal, state=beside, command=[0.0, 0.6], **args) is enters
    with pytest.raises(InputError, match="cells"):
        command_enters_lethal(lethal, state=state, command=[0.45, 0.0], **{**args, "cells": "corners"})


def test_command_enters_lethal_outline_may_not_reach_a_cell_already_inside_the_margin():
    lethal = np.zeros((20, 20), bool)
    lethal[10, 16] = True  # one cell spanning x = 1.6 .. 1.7, y = 1.0 .. 1.1
    args = dict(origin_xy=[0.0, 0.0], resolution_m=0.1, horizon_s=0.5, dt_s=0.05, half_length_m=0.32,
                half_width_m=0.225)  # the outline 0.27 x 0.175 plus a 0.05 m margin
    # heading 45 deg: the cell's centre lies inside the margin body off the front-left corner, yet no part of
    # the cell lies inside the outline, so the body "stands on" it and it is ignored without an outline ...
    state = np.array([1.28, 0.98, np.pi / 4])
    ahead = [0.3, 0.0]
    assert not command_enters_lethal(lethal, state=state, command=ahead, **args)
    # ... while with the outline driving ahead brings the outline's corner onto the cell
    assert command_enters_lethal(lethal, state=state, command=ahead, outline_half_m=[0.27, 0.175], **args)
    # moving away keeps it in the margin at most: allowed either way
    assert not command_enters_lethal(lethal, state=state, command=[-0.3, 0.0], outline_half_m=[0.27, 0.175], **args)
    with pytest.raises(InputError, match="outline_half_m"):
        command_enters_lethal(lethal, state=state, command=ahead, outline_half_m=[0.4, 0.175], **args)
    with pytest.raises(InputError, match="outline_half_m"):
        command_enters_lethal(lethal, state=state, command=ahead, outline_half_m=[0.27, np.nan], **args)


@pytest.mark.parametrize("inside_margin", [False, True])
def test_collision_monitor_inside_margin_keeps_the_outline_off_a_cell_in_the_margin(inside_margin):
    nav = _monitor_navigator([1.65, 1.05], command_check_inside_margin=inside_margin)
    state, ahead = np.array([1.28, 0.98, np.pi / 4]), np.array([0.3, 0.0])
    assert nav.tier == "strict" and nav._command_enters_lethal(state, ahead) is inside_margin
    assert not nav._command_enters_lethal(state, np.array([-0.3, 0.0]))
    nav.tier = "tight"  # the bare outline: no margin, nothing inside it
    assert not nav._command_enters_lethal(state, np.array([-0.3, 0.0]))


@pytest.mark.parametrize("outline_overlap", [False, True])
def test_collision_monitor_outline_overlap_sees_a_corner_the_margins_centre_rule_misses(outline_overlap):
    # one lethal cell (x 1.6-1.7, y 1.0-1.1); heading 45 deg, driving ahead at 0.15 m/s for the 0.5 s look-ahead:
    # the outline's front-left corner comes onto the cell, whose centre stays outside the 0.05 m margin body
    nav = _monitor_navigator([1.65, 1.05], command_check_outline_overlap=outline_overlap)
    state, ahead = np.array([1.24, 0.96, np.pi / 4]), np.array([0.15, 0.0])
    assert nav.tier == "strict" and nav._monitor_body()[2] == "centre"
    assert nav._command_enters_lethal(state, ahead) is outline_overlap
    assert (nav._monitor_outline() is not None) is outline_overlap
    assert not nav._command_enters_lethal(state, np.array([-0.15, 0.0]))  # backing away: allowed either way
    nav.tier = "tight"  # the bare outline with the overlap rule already: no second check
    assert nav._monitor_outline() is None and nav._command_enters_lethal(state, ahead)


def test_plan_escape_outline_half_m_keeps_the_outline_off_cells_the_body_rule_misses():
    from zestnav.navigation.escape import plan_escape

    lethal = np.zeros((30, 30), bool)
    lethal[10, 16] = True  # the cell of the test above
    args = dict(origin_xy=[0.0, 0.0], resolution_m=0.1, state=[1.24, 0.96, np.pi / 4], target_xy=[2.5, 2.2],
                half_length_m=0.32, half_width_m=0.225)
    free = plan_escape(lethal, **args)  # the centre rule lets the robot drive ahead at once
    assert free.found and len(free.moves) == 1 and free.moves[0].v_mps > 0
    kept = plan_escape(lethal, outline_half_m=[0.27, 0.175], **args)  # the outline's corner would clip the cell
    assert kept.found and len(kept.moves) > 1
    with pytest.raises(InputError, match="outline_half_m"):
        plan_escape(lethal, outline_half_m=[0.4, 0.175], **args)


def test_rect_mask_overlap_rule_matches_a_dense_sampling_of_each_cell():
    from zestnav.navigation.outline_checks import rect_mask

    rng = np.random.default_rng(3)
    cell = 0.1
    cx, cy = np.meshgrid(np.arange(-6, 7) * cell, np.arange(-6, 7) * cell)  # cell centres round the body
    u = (np.arange(21) / 20 - 0.5) * cell  # 0.005 m sample spacing across a cell, edges included
    su, sv = np.meshgrid(u, u)
    n_disagree = 0
    for _ in range(25):
        psi = rng.uniform(-np.pi, np.pi)
        hl, hw = rng.uniform(0.1, 0.35), rng.uniform(0.05, 0.25)
        off = rng.uniform(-0.05, 0.05, 2)  # the body centre anywhere inside its cell
        got = rect_mask(cx - off[0], cy - off[1], psi, hl, hw, cell)
        shrunk = rect_mask(cx - off[0], cy - off[1], psi, hl - 0.01, hw - 0.01, cell)
        centre = rect_mask(cx - off[0], cy - off[1], psi, hl, hw)
        assert (got >= centre).all()  # the overlap rule never drops a cell the centre rule takes
        for i, j in np.ndindex(cx.shape):
            pts_dx = cx[i, j] + su - off[0]
            pts_dy = cy[i, j] + sv - off[1]
            sampled = rect_mask(pts_dx, pts_dy, psi, hl, hw).any()
            # a sample of the cell inside the body: the cell overlaps it
            assert not sampled or got[i, j]
            # overlapping even the body shrunk by 0.01 m: some sample lies inside the body
            assert not shrunk[i, j] or sampled
            n_disagree += int(got[i, j] != centre[i, j])
    assert n_disagree > 100  # the two rules do differ along the outline


class _StraightOn:
    """A controller that always drives straight on at 0.6 m/s (what MPPI does with every sample lethal)."""

    def step(self, state, grid, path):
        return type("Res", (), {"command": np.array([0.6, 0.0]), "rollout": None})()


@pytest.mark.parametrize("check_s", [0.0, 0.5])
def test_collision_monitor_vetoes_a_command_onto_an_observed_lethal_cell(check_s):
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(command_check_s=check_s, clear_own_footprint=False))
    g = _open_grid()
    cvar = np.array(g["cvar"])
    iy, ix = g.world_to_cell([1.65, 1.05])
    cvar[iy - 3:iy + 4, ix - 1:ix + 2] = -0.3  # labelled water from x = 1.5 m, 0.08 m ahead of the monitor's body
    g = g.with_layers(cvar=cvar)
    nav = _GridNavigator(cfg, g, goal_xy=[5.0, 1.05], seed=0)
    state = np.array([1.1, 1.05, 0.0])  # the monitor's body (outline + 0.05 m) reaches x = 1.42 m
    nav.update(0.0, state)
    nav.path = np.array([[1.1, 1.05, 0.0], [1.1, 2.0, np.pi / 2], [5.0, 2.0, 0.0], [5.0, 1.05, -np.pi / 2]])
    nav._next_replan_s = 1e9
    nav.mppi = _StraightOn()
    out = nav.step(0.0, state)
    if check_s:
        assert out.status == "vetoed" and nav.stats.n_command_vetoes == 1
        assert out.command[0] == 0.0 and abs(out.command[1]) == pytest.approx(0.5)  # turn in place instead
    else:
        assert out.status == "tracking" and out.command[0] == pytest.approx(0.6)
    assert nav._command_enters_lethal(state, np.array([0.6, 0.0])) is bool(check_s)
    assert not nav._command_enters_lethal(state, np.array([0.1, 0.0]))  # 5 cm on: stays off the water
    # never-labelled cells are not the monitor's business (the planner explores them)
    unobserved = g.with_layers(count=np.where(cvar < 0, 0.0, np.asarray(g["count"])))
    nav2 = _GridNavigator(cfg, unobserved, goal_xy=[5.0, 1.05], seed=0)
    nav2.update(0.0, state)
    assert not nav2._command_enters_lethal(state, np.array([0.6, 0.0]))


@pytest.mark.parametrize("to_path, path_y, turn", [
    (False, 2.0, 0.5), (False, 0.1, 0.5),  # counter-clockwise first, wherever the path goes
    (True, 2.0, 0.5), (True, 0.1, -0.5),  # towards the path: left of the robot / right of it
])
def test_veto_turn_to_path_turns_the_vetoed_robot_towards_its_path(to_path, path_y, turn):
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(command_check_s=0.5, clear_own_footprint=False,
                                                        veto_turn_to_path=to_path))
    g = _open_grid()
    cvar = np.array(g["cvar"])
    iy, ix = g.world_to_cell([1.65, 1.05])
    cvar[iy - 3:iy + 4, ix - 1:ix + 2] = -0.3  # labelled water ahead (as above); turning in place is safe both ways
    g = g.with_layers(cvar=cvar)
    nav = _GridNavigator(cfg, g, goal_xy=[5.0, 1.05], seed=0)
    state = np.array([1.1, 1.05, 0.0])
    nav.update(0.0, state)
    side = np.pi / 2 if path_y > 1.05 else -np.pi / 2
    nav.path = np.array([[1.1, 1.05, 0.0], [1.1, path_y, side], [5.0, path_y, 0.0], [5.0, 1.05, -side]])
    nav._next_replan_s = 1e9
    nav.mppi = _StraightOn()
    out = nav.step(0.0, state)
    assert out.status == "vetoed"
    assert out.command[0] == 0.0 and out.command[1] == pytest.approx(turn)


@pytest.mark.parametrize("reach_m", [0.0, 1.0])
def test_fallback_monitor_cells_makes_the_monitors_lethal_cells_near_the_robot_lethal_in_a_fallback_grid(reach_m):
    from zestnav.planning.footprint import lethal_from_layers

    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(command_check_s=0.5, clear_own_footprint=False,
                                                        fallback_monitor_cells_m=reach_m))
    g = _open_grid()
    cvar = np.array(g["cvar"])
    cells = {"under": [1.1, 1.05], "ahead": [1.65, 1.05], "far": [2.6, 1.05]}
    for xy in cells.values():
        cvar[g.world_to_cell(xy)] = -0.3  # water the monitor's grid holds (e.g. inferred behind grass)
    monitor = g.with_layers(cvar=cvar)
    nav = _GridNavigator(cfg, monitor, goal_xy=[5.0, 1.05], seed=0)
    state = np.array([1.1, 1.05, 0.0])
    nav.update(0.0, state)
    nav._base_grid, nav._base_state = monitor, state
    nav._monitor_cache = None
    before = nav.stats.n_monitor_cells
    out = nav._with_monitor_cells(g)  # a fallback grid that dropped those values
    pc = nav.planner_config
    lethal = lethal_from_layers(np.asarray(out["cvar"]), np.asarray(out["count"]), np.asarray(out["occupancy"]),
                                pc.cvar_lethal, occupancy_lethal=pc.occupancy_lethal)
    got = {k: bool(lethal[g.world_to_cell(xy)]) for k, xy in cells.items()}
    # the cell 0.55 m ahead only with the rule; never the one under the outline (the monitor lets the robot move
    # within what it touches) nor the one 1.5 m away
    assert got == {"under": False, "ahead": reach_m > 0, "far": False}
    assert int(lethal.sum()) == (1 if reach_m > 0 else 0)
    assert (out is g) is (reach_m == 0) and nav.stats.n_monitor_cells - before == (1 if reach_m > 0 else 0)
    assert np.asarray(g["cvar"]).min() == pytest.approx(0.8)  # the input grid is not changed


@pytest.mark.parametrize("ratio, method", [(0.0, "zest"), (1.5, "zest"), (1.5, "ground_truth")])
def test_relaxed_shortcut_takes_the_gap_only_the_margins_close_instead_of_a_long_detour(ratio, method):
    # map-based methods only (the others' grids carry no margins): the ground-truth method keeps its detour
    h, w, r = 80, 80, 0.1  # 8 m x 8 m
    cvar = np.full((h, w), 0.8)
    cvar[:45, 39:42] = -0.3  # labelled water across x = 3.9-4.2 m from y = 0 to 4.5 m ...
    cvar[10:19, 39:42] = 0.8  # ... with a gap 0.9 m wide at y = 1.0-1.9 m; open beyond y = 4.5 m
    layers = {"cvar": cvar, "count": np.full((h, w), 5.0), "occupancy": np.zeros((h, w)),
              "mean": np.full((h, w), 0.8), "variance": np.full((h, w), 0.01), "elevation": np.full((h, w), np.nan)}
    g = GridMap(layers=layers, resolution_m=r, origin_xy=np.zeros(2))
    cfg = ZestConfig()
    # the normal footprint (3 x 0.35 m wide) does not fit the gap, the relaxed one (1.3 x) does
    cfg = cfg.replace(navigation=cfg.navigation.replace(footprint_scale=3.0, relaxed_footprint_scale=1.3,
                                                        clear_own_footprint=False, relaxed_shortcut_ratio=ratio))
    nav = _GridNavigator(cfg, g, method="geometric" if method == "zest" else method, goal_xy=[7.0, 1.45], seed=0)
    if method == "zest":  # the map-based grid (margins, shadows) on the fixed grid, without a camera
        nav.method = dataclasses.replace(nav.method, grid="zest")
    nav.update(0.0, np.array([1.0, 1.45, 0.0]))
    assert nav.path is not None
    if ratio and method == "zest":
        assert nav.tier == "relaxed" and nav.stats.n_relaxed_shortcuts == 1
        assert nav.plan_status.endswith("_relaxed")
        assert np.all((nav.path[:, 1] > 0.9) & (nav.path[:, 1] < 2.0))  # straight through the gap
    else:
        assert nav.tier == "strict" and nav.stats.n_relaxed_shortcuts == 0
        assert np.max(nav.path[:, 1]) > 4.5  # round the open end of the water


def test_relaxed_shortcut_probe_not_taken_leaves_every_later_plan_as_it_was():
    # labelled water across x = 3.9-4.2 m from y = 0 to 4.5 m, no gap: the normal and the relaxed plan both go
    # round its open end, so the shortcut's test plan is made and not taken
    h, w, r = 80, 80, 0.1
    cvar = np.full((h, w), 0.8)
    cvar[:45, 39:42] = -0.3
    layers = {"cvar": cvar, "count": np.full((h, w), 5.0), "occupancy": np.zeros((h, w)),
              "mean": np.full((h, w), 0.8), "variance": np.full((h, w), 0.01), "elevation": np.full((h, w), np.nan)}
    g = GridMap(layers=layers, resolution_m=r, origin_xy=np.zeros(2))
    paths, stats = [], []
    for ratio in (0.0, 1.3):
        cfg = ZestConfig()
        cfg = cfg.replace(navigation=cfg.navigation.replace(clear_own_footprint=False, relaxed_shortcut_ratio=ratio))
        nav = _GridNavigator(cfg, g, method="geometric", goal_xy=[7.0, 1.45], seed=3)
        nav.method = dataclasses.replace(nav.method, grid="zest")
        state = np.array([1.0, 1.45, 0.0])
        nav.update(0.0, state)
        first = nav.path.copy()
        nav._replan(1.0, state)  # the next plan draws the next seed
        paths.append((first, nav.path.copy()))
        stats.append(nav.stats)
    assert stats[1].n_shortcut_probes == 2 and stats[1].n_relaxed_shortcuts == 0 and stats[0].n_shortcut_probes == 0
    assert stats[0].n_replans == stats[1].n_replans
    for a, b in zip(*paths):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("tier, sticky, squeezed, monitored", [
    ("strict", False, True, False),  # the squeeze tier alone
    ("squeeze", False, True, True),
    ("strict", True, False, False),  # sticky: not before the squeeze tier has planned ...
    ("strict", True, True, True),  # ... and from then on on every tier
    ("relaxed", True, True, True),
])
def test_squeeze_command_check_runs_the_collision_monitor_on_the_squeeze_tier_or_after_it(tier, sticky, squeezed,
                                                                                          monitored):
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(command_check_s=0.0, squeeze_command_check_s=0.5,
                                                        squeeze_monitor_sticky=sticky, squeeze_after_s=20.0,
                                                        clear_own_footprint=False))
    g = _open_grid()
    occ = np.array(g["occupancy"])
    occ[g.world_to_cell([1.5, 1.05])] = 1.0  # a post 0.13 m ahead of the robot's bare outline
    g = g.with_layers(occupancy=occ)
    nav = _GridNavigator(cfg, g, goal_xy=[5.0, 1.05], seed=0)
    state = np.array([1.1, 1.05, 0.0])
    nav.update(0.0, state)
    nav.path = np.array([[1.1, 1.05, 0.0], [5.0, 1.05, 0.0]])
    nav._next_replan_s = 1e9
    nav.tier = tier
    nav.stats.tier_plans["squeeze"] = int(squeezed)
    nav.fallback_mppi[tier] = nav.mppi = _StraightOn()
    out = nav.step(0.0, state)
    if monitored:
        assert out.status == "vetoed" and nav.stats.n_command_vetoes == 1 and out.command[0] <= 0.0
    else:  # command_check_s 0: no monitor
        assert out.status == "tracking" and out.command[0] == pytest.approx(0.6) and nav.stats.n_command_vetoes == 0


def _monitor_navigator(post_xy, **navigation):
    """A navigator on the open grid with one lethal post cell at ``post_xy``, its collision monitor on (0.5 s) and
    no own-footprint clearing; ``navigation`` overrides further navigation keys."""
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(command_check_s=0.5, clear_own_footprint=False,
                                                        **navigation))
    g = _open_grid()
    occ = np.array(g["occupancy"])
    occ[g.world_to_cell(post_xy)] = 1.0
    g = g.with_layers(occupancy=occ)
    nav = _GridNavigator(cfg, g, seed=0)
    nav._base_grid = g
    return nav


def test_collision_monitor_body_never_exceeds_the_tiers_footprint():
    cfg = ZestConfig()  # the centre rule throughout (the overlap rule of the bare outline: the test below)
    cfg = cfg.replace(navigation=cfg.navigation.replace(command_check_s=0.5, clear_own_footprint=False,
                                                        overlap_cells=False))
    g = _open_grid()
    occ = np.array(g["occupancy"])
    occ[g.world_to_cell([1.65, 1.05])] = 1.0  # a post whose cell centre passes 0.21 m beside the robot's centreline
    g = g.with_layers(occupancy=occ)
    nav = _GridNavigator(cfg, g, seed=0)
    nav._base_grid = g
    state, ahead = np.array([1.1, 0.84, 0.0]), np.array([0.6, 0.0])
    # half-widths: the outline 0.175 m + 0.05 m = 0.225 m on the normal tier (footprint 1.3 x: 0.2275 m) ...
    assert nav.tier == "strict" and nav._command_enters_lethal(state, ahead)
    nav.tier = "tight"  # ... the bare outline, 0.175 m, on the last-resort tight tier
    assert not nav._command_enters_lethal(state, ahead)
    assert nav._command_enters_lethal(np.array([1.1, 0.9, 0.0]), ahead)  # 0.15 m beside: the outline hits it
    # the sticky squeeze monitor keeps the bare outline on every tier once the squeeze tier has planned
    nav = _GridNavigator(cfg.replace(navigation=cfg.navigation.replace(
        squeeze_command_check_s=0.5, squeeze_monitor_sticky=True)), g, seed=0)
    nav._base_grid = g
    assert nav.tier == "strict" and nav._command_enters_lethal(state, ahead)
    nav.stats.tier_plans["squeeze"] = 1
    assert not nav._command_enters_lethal(state, ahead)
    assert nav._command_enters_lethal(np.array([1.1, 0.9, 0.0]), ahead)


@pytest.mark.parametrize("bare_overlap", [False, True])
def test_collision_monitor_bare_overlap_sees_a_cell_the_bare_outline_overlaps(bare_overlap):
    nav = _monitor_navigator([1.65, 1.05], overlap_cells=bare_overlap)  # the cell spanning y = 1.0 .. 1.1
    nav.tier = "tight"  # the bare outline (half-width 0.175 m)
    ahead = np.array([0.6, 0.0])
    # centreline at y = 0.84: the cell's near edge 0.16 m away (inside the outline), its centre 0.21 m away
    assert nav._command_enters_lethal(np.array([1.1, 0.84, 0.0]), ahead) is bare_overlap
    assert not nav._command_enters_lethal(np.array([1.1, 0.80, 0.0]), ahead)  # the edge 0.20 m away
    nav.tier = "strict"  # the outline + 0.05 m: the centre rule takes the cell either way
    assert nav._command_enters_lethal(np.array([1.1, 0.84, 0.0]), ahead)


def test_path_heading_error_faces_the_point_a_lookahead_along_the_path():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 2.0]])
    assert path_heading_error(path, [0.0, 0.0, 0.0], 1.0) == pytest.approx(0.0)
    assert path_heading_error(path, [2.0, 0.0, 0.0], 1.0) == pytest.approx(np.pi / 2)  # at the corner: turn left
    assert path_heading_error(path, [0.0, 0.0, np.pi / 2], 1.0) == pytest.approx(-np.pi / 2)
    assert path_heading_error(path, [0.0, 0.0, np.pi], 1.0) == pytest.approx(-np.pi)  # wrapped to [-pi, pi)
    assert path_heading_error(path, [2.0, 2.0, 1.0], 1.0) == 0.0  # at the end: nothing to face
    with pytest.raises(InputError, match="lookahead_m"):
        path_heading_error(path, [0.0, 0.0, 0.0], 0.0)
    with pytest.raises(InputError, match="path"):
        path_heading_error(np.zeros((0, 2)), [0.0, 0.0, 0.0], 1.0)


@pytest.mark.parametrize("gate_rad", [0.0, 0.6])
def test_rotation_shim_turns_in_place_to_face_the_path_before_driving(gate_rad):
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(rotate_to_path_rad=gate_rad, clear_own_footprint=False))
    nav = _GridNavigator(cfg, _open_grid(), goal_xy=[5.0, 1.05], seed=0)
    state = np.array([1.1, 1.05, -1.2])  # the path runs east, the robot faces south-east (1.2 rad off)
    nav.update(0.0, state)
    nav.path = np.array([[1.1, 1.05, 0.0], [3.0, 1.05, 0.0], [5.0, 1.05, 0.0]])
    nav._next_replan_s = 1e9
    nav.mppi = _StraightOn()
    out = nav.step(0.0, state)
    if gate_rad:
        assert out.status == "rotating" and nav.stats.n_rotations == 1
        assert out.command[0] == 0.0 and out.command[1] == pytest.approx(0.6)  # counter-clockwise, towards east
        # within the gate the controller drives
        out2 = nav.step(0.2, np.array([1.1, 1.05, -0.3]))
        assert out2.status == "tracking" and out2.command[0] == pytest.approx(0.6)
    else:
        assert out.status == "tracking" and out.command[0] == pytest.approx(0.6)
        assert nav.stats.n_rotations == 0


def test_rotation_shim_does_not_turn_into_an_obstacle():
    cfg = ZestConfig()
    # the shim alone: the collision monitor (on by default) would veto the controller's drive into the ring
    cfg = cfg.replace(navigation=cfg.navigation.replace(rotate_to_path_rad=0.6, clear_own_footprint=False,
                                                        command_check_s=0.0))
    g = _open_grid()
    state = np.array([2.0, 1.5, -1.2])
    yy, xx = np.mgrid[0:g.shape[0], 0:g.shape[1]]
    d = np.hypot((xx + 0.5) * 0.1 - state[0], (yy + 0.5) * 0.1 - state[1])
    occ = np.where((d > 0.2) & (d < 0.5), 1.0, 0.0)  # boxed in: any turn sweeps a corner into an occupied cell
    nav = _GridNavigator(cfg, g.with_layers(occupancy=occ), goal_xy=[5.0, 1.5], seed=0)
    nav.update(0.0, state)
    nav.path = np.array([[2.0, 1.5, 0.0], [5.0, 1.5, 0.0]])
    nav._next_replan_s = 1e9
    nav.mppi = _StraightOn()
    out = nav.step(0.0, state)
    assert out.status == "tracking" and nav.stats.n_rotations == 0  # the controller decides, not the shim


@pytest.mark.parametrize("rot", [None, 1.0, 1.2])
def test_rotation_footprint_scale_reaches_every_tiers_node_validity(rot):
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(rotation_footprint_scale=rot, footprint_scale=1.3,
                                                        relaxed_footprint_scale=1.3, tight_footprint_scale=1.15))
    nav = ZestNavigator(cfg, method="geometric", seed=0)
    tiers = {"strict": nav.planner_config, "relaxed": nav.relaxed_planner_config, "tight": nav.tight_planner_config}
    for name, pc in tiers.items():
        if rot is None:
            assert pc.node_footprint_scale is None, name
        else:
            assert pc.node_footprint_scale == pytest.approx(min(rot, pc.footprint_scale)), name  # never larger
    assert nav.tight_planner_config.footprint_scale == pytest.approx(1.15)  # the driven footprint is unchanged


@pytest.mark.parametrize("soft", [False, True])
def test_relaxed_soft_margin_keeps_the_soft_margin_on_the_relaxed_grid(soft):
    """Observed water (rows 0-9) beside observed grass (rows 10 on). The strict grid gets both margins;
    the relaxed grid none by default, the soft one alone with ``relaxed_soft_margin``."""
    nav = _refinement_navigator(fill_unobserved_m=0.3, cvar_slope_per_m=1.5, cvar_margin_m=0.15,
                                relaxed_soft_margin=soft)
    cfg = nav.config
    h, w = 30, 20
    cvar = np.full((h, w), 0.8)
    count = np.full((h, w), 2.0)
    cvar[:10, :] = -0.45
    g = _flat_grid(cvar, count)
    nav._base_grid, nav._base_state, nav._inferred = g, np.array([1.0, 2.7, 0.0]), None
    rel = np.asarray(nav.relaxed_grid["cvar"])
    strict = np.asarray(nav._with_margins(g)["cvar"])
    col = 10
    soft_only = soft_cvar_margin(cvar, count > 0, 1.5, 0.1)
    assert (strict[10:13, col] <= soft_only[10:13, col]).all() and (strict[10:13, col] < soft_only[10:13, col]).any()
    if soft:
        np.testing.assert_allclose(rel[10:16, col], soft_only[10:16, col])
        assert rel[10, col] < cfg.planning.cvar_lethal  # the edge row stays lethal, as on the strict grid
    else:
        np.testing.assert_allclose(rel[10:16, col], 0.8)
    np.testing.assert_array_equal(cvar, g["cvar"])  # the input grid is not modified


def _occupancy_grid(occupied_xy):
    """A 4 m x 4 m free grid at 0.1 m with the cells round the given points occupied (probability 0.95)."""
    h = w = 40
    occ = np.zeros((h, w))
    for x, y in occupied_xy:
        occ[int(y / 0.1), int(x / 0.1)] = 0.95
    layers = {"occupancy": occ, "cvar": np.ones((h, w)), "count": np.full((h, w), 50.0),
              "mean": np.ones((h, w)), "variance": np.zeros((h, w)), "elevation": np.full((h, w), np.nan)}
    return GridMap(layers=layers, resolution_m=0.1, origin_xy=np.zeros(2))


@pytest.mark.parametrize("connected_only", [True, False])
def test_own_footprint_clearing_keeps_a_box_face_beside_a_robot_on_free_ground(connected_only):
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(clear_ring_connected_only=connected_only))
    # robot at (2, 2) heading +x; body half-length 0.27 m: a box face 0.08 m ahead of the body's front,
    # inside the planning footprint plus one cell that the clearing covers, on free ground
    box = [(x, y) for x in (2.35, 2.45, 2.55) for y in (1.95, 2.05)]
    grid = _occupancy_grid(box)
    nav = _GridNavigator(cfg, grid, method="geometric", goal_xy=[3.5, 2.0], seed=0)
    nav.update(0.0, [2.0, 2.0, 0.0])
    occ = np.asarray(nav.grid["occupancy"])
    np.testing.assert_array_equal(np.asarray(grid["occupancy"]), _occupancy_grid(box)["occupancy"])  # input kept
    ring_cell = (int(1.95 / 0.1), int(2.35 / 0.1))
    if connected_only:
        assert occ[ring_cell] == pytest.approx(0.95)  # the box face stays an obstacle
    else:
        assert occ[ring_cell] == 0.0  # the pre-session-16 clearing: free ground next to the robot
    assert occ[int(1.95 / 0.1), int(2.55 / 0.1)] == pytest.approx(0.95)  # beyond the ring either way


def test_own_footprint_clearing_frees_the_vegetation_the_robot_stands_in_but_not_a_box_beside_it():
    cfg = ZestConfig()
    assert cfg.navigation.clear_ring_connected_only  # the default
    # unlabelled LiDAR hits all round the robot (tall grass it drives through): one connected patch
    # under the body and ahead of it; a separate box 0.1 m beside the body's left side (y = 2.175 m)
    grass = [(x, y) for x in np.arange(1.65, 2.6, 0.1) for y in (1.85, 1.95, 2.05)]
    box = [(2.05, 2.35), (2.15, 2.35)]
    grid = _occupancy_grid(grass + box)
    nav = _GridNavigator(cfg, grid, method="geometric", goal_xy=[3.5, 2.0], seed=0)
    nav.update(0.0, [2.0, 2.0, 0.0])
    occ = np.asarray(nav.grid["occupancy"])
    assert occ[int(1.95 / 0.1), int(2.35 / 0.1)] == 0.0  # grass ahead of the body, inside the ring: cleared
    assert occ[int(1.95 / 0.1), int(2.05 / 0.1)] == 0.0  # under the body
    assert occ[int(2.35 / 0.1), int(2.05 / 0.1)] == pytest.approx(0.95)  # the box beside it: kept
    assert occ[int(1.95 / 0.1), int(2.55 / 0.1)] == pytest.approx(0.95)  # grass beyond the ring: kept
    # without the box, the robot plans straight out of the grass from where it stands; clearing only
    # the body leaves the grass inside its planning footprint, so the planner must escape first
    for body_only, escapes in ((False, 0), (True, 1)):
        c = cfg.replace(navigation=cfg.navigation.replace(clear_body_only=body_only))
        nav = _GridNavigator(c, _occupancy_grid(grass), method="geometric", goal_xy=[3.5, 2.0], seed=0)
        nav.update(0.0, [2.0, 2.0, 0.0])
        assert nav.path is not None and nav.stats.n_escapes == escapes


class _ReleasingNavigator(_GridNavigator):
    """Stands in for the vegetation veto release: the refined grid drops the occupancy of the given cells."""

    def __init__(self, config, grid, released, **kw):
        super().__init__(config, grid, method="geometric", **kw)
        self._released = released

    def _refine_geometry_pair(self, g):
        occ = np.array(g["occupancy"])
        occ[self._released] = 0.0
        out = g.with_layers(occupancy=occ)
        return out, out


@pytest.mark.parametrize("keep", [True, False])
def test_own_footprint_clearing_counts_released_grass_under_the_robot_and_frees_unlabelled_cells(keep):
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(keep_unlabelled_obstacles=keep))
    # labelled grass under the body (released by the refinement) joins the unlabelled grass behind the robot
    grass = [(x, y) for x in np.arange(1.65, 2.3, 0.1) for y in (1.95, 2.05)]
    box = [(2.35, 2.25)]  # a box corner ahead-left, inside the ring (not the body), apart from the grass
    grid = _occupancy_grid(grass + box)
    released = np.zeros(grid.shape, bool)
    released[19:21, 17:23] = True  # the grass cells under the body (x 1.75-2.25) got a passable label
    nav = _ReleasingNavigator(cfg, grid, released, goal_xy=[3.5, 2.0], seed=0)
    nav.update(0.0, [2.0, 2.0, 0.0])
    occ = np.asarray(nav.grid["occupancy"])
    assert occ[19, 16] == 0.0 and occ[20, 16] == 0.0  # unreleased grass behind the body (x 1.65), in the ring
    assert occ[22, 23] == pytest.approx(0.95)  # the box corner stays (labelled: count > 0)
    # the same corner with no answer yet (count 0): an obstacle with keep_unlabelled_obstacles (not joined to what
    # the robot stands in); without it cleared as ground the camera never sees beside the robot
    count = np.array(grid["count"])
    count[22, 23] = 0.0
    nav = _ReleasingNavigator(cfg, grid.with_layers(count=count), released, goal_xy=[3.5, 2.0], seed=0)
    nav.update(0.0, [2.0, 2.0, 0.0])
    occ = np.asarray(nav.grid["occupancy"])
    assert occ[19, 16] == 0.0 and occ[20, 16] == 0.0  # the grass the robot stands in is freed either way
    if keep:
        assert occ[22, 23] == pytest.approx(0.95)
    else:
        assert occ[22, 23] == 0.0


def _unseen_ahead_navigator(method="zest", sensed=True, **navigation):
    """A ZeST-grid navigator at (1.1, 1.05) facing east; flat ground from x = 1.2 m holds no answer.

    With ``sensed`` the range sensors have seen that ground (a finite elevation), else nothing has.
    Hole filling (0.3 m) lends the labels behind to the planning grid's cells up to x = 1.5 m.
    """
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(clear_own_footprint=False, **navigation))
    g = _open_grid()
    xs = (np.arange(g.shape[1]) + 0.5) * g.resolution_m
    count = np.where(xs[None, :] >= 1.2, 0.0, np.asarray(g["count"]))
    elevation = np.zeros(g.shape) if sensed else np.where(xs[None, :] >= 1.2, np.nan, 0.0) + np.zeros(g.shape)
    g = g.with_layers(count=count, elevation=elevation)
    nav = _GridNavigator(cfg, g, method="geometric", goal_xy=[5.0, 1.05], seed=0)
    base = get_method(method)
    nav.method = dataclasses.replace(nav.method, grid="zest", speed_conditioning=base.speed_conditioning)
    state = np.array([1.1, 1.05, 0.0])
    nav.update(0.0, state)
    nav.path = np.array([[1.1, 1.05, 0.0], [3.0, 1.05, 0.0], [5.0, 1.05, 0.0]])
    nav._next_replan_s = 1e9
    nav.mppi = _StraightOn()
    return nav, state


@pytest.mark.parametrize("reach_m", [0.0, 0.3])
def test_look_before_entering_holds_a_forward_command_onto_unlabelled_ground(reach_m):
    nav, state = _unseen_ahead_navigator(unseen_check_m=reach_m)
    out = nav.step(0.0, state)
    if reach_m:
        assert out.status == "looking" and nav.stats.n_unseen_holds == 1
        np.testing.assert_array_equal(out.command, [0.0, 0.0])  # facing the path: stand and wait for an answer
    else:
        assert out.status == "tracking" and out.command[0] == pytest.approx(0.6)
        assert nav.stats.n_unseen_holds == 0
    # the cells hole filling lent labels to count as labelled (outline front at 1.17 m, 0.3 m on reaches 1.47 m;
    # labels lent up to 1.5 m): nothing to hold
    nav3, _ = _unseen_ahead_navigator(unseen_check_m=0.3)
    assert nav3.grid["count"][nav3.grid.world_to_cell([1.45, 1.05])] > 0
    out3 = nav3.step(0.0, np.array([0.9, 1.05, 0.0]))
    assert out3.status == "tracking" and out3.command[0] == pytest.approx(0.6)


@pytest.mark.parametrize("fill_m, held", [(None, False), (0.3, False), (0.15, True), (0.0, True)])
def test_unseen_fill_m_decides_how_far_lent_labels_count_for_the_look(fill_m, held):
    # the robot's outline front at 1.17 m, 0.3 m on reaches 1.47 m; the labels end at 1.2 m. The planning grid's
    # hole filling (0.3 m) lends them up to 1.5 m: nothing to hold; over 0.15 m up to 1.35 m, over 0: none
    nav, _ = _unseen_ahead_navigator(unseen_check_m=0.3, unseen_fill_m=fill_m)
    out = nav.step(0.0, np.array([0.9, 1.05, 0.0]))
    assert out.status == ("looking" if held else "tracking")
    assert nav.stats.n_unseen_holds == int(held)


@pytest.mark.parametrize("rim_m, water, held", [(0.0, True, False), (0.5, True, False), (1.0, True, True),
                                                (1.0, False, False)])
def test_unseen_rim_m_holds_at_the_unlabelled_rim_beside_labelled_water(rim_m, water, held):
    # labels end at 1.2 m; with ``water`` answers label x >= 2.0 m lethal, so 1.2-2.0 m is an unlabelled rim.
    # The planning grid's hole filling lends the grass labels up to 1.5 m, where the look (front 1.17 m, on
    # to 1.47 m) ends: only a rim rule reaching 1.47 m from the water holds the robot there
    nav, _ = _unseen_ahead_navigator(unseen_check_m=0.3, unseen_rim_m=rim_m)
    g = nav._fixed_grid
    if water:
        xs = (np.arange(g.shape[1]) + 0.5) * g.resolution_m
        wet = np.broadcast_to(xs[None, :] >= 2.0, g.shape)
        g = g.with_layers(count=np.where(wet, 2.0, np.asarray(g["count"])),
                          cvar=np.where(wet, -0.4, np.asarray(g["cvar"])))
        nav._fixed_grid = g
    nav._dirty, t_s = True, 1.0  # a new grid (as after a scan)
    nav.update(t_s, np.array([0.9, 1.05, 0.0]))
    nav.path = np.array([[0.9, 1.05, 0.0], [1.6, 1.05, 0.0], [1.6, 2.9, np.pi / 2]])  # turns off before the water
    assert nav.grid["count"][nav.grid.world_to_cell([1.45, 1.05])] > 0  # lent by hole filling either way
    out = nav.step(t_s, np.array([0.9, 1.05, 0.0]))
    assert out.status == ("looking" if held else "tracking")
    assert nav.stats.n_unseen_holds == int(held)


def test_look_before_entering_releases_after_the_wait_and_rearms_after_the_pass():
    nav, state = _unseen_ahead_navigator(unseen_check_m=0.3, unseen_wait_s=1.0, unseen_pass_s=0.5)
    assert nav.step(0.0, state).status == "looking"
    assert nav.step(0.5, state).status == "looking"  # still no answer: still held
    out = nav.step(1.0, state)  # held for unseen_wait_s: drive on
    assert out.status == "tracking" and out.command[0] == pytest.approx(0.6)
    assert nav.stats.n_unseen_releases == 1 and nav.stats.n_unseen_holds == 2
    assert nav.step(1.4, state).status == "tracking"  # within unseen_pass_s the check is off
    assert nav.step(1.6, state).status == "looking"  # then it holds again
    assert nav.stats.n_unseen_holds == 3


def test_look_before_entering_turns_towards_a_path_off_the_heading():
    nav, state = _unseen_ahead_navigator(unseen_check_m=0.3)
    nav.path = np.array([[1.1, 1.05, 0.0], [1.1, 2.5, np.pi / 2], [5.0, 2.5, 0.0]])  # the path turns left
    out = nav.step(0.0, state)
    assert out.status == "looking"
    assert out.command[0] == 0.0 and out.command[1] == pytest.approx(nav.nav.rotate_to_path_radps)


@pytest.mark.parametrize("method, sensed", [("zest_no_speed", True), ("zest", False)])
def test_look_before_entering_needs_speed_conditioning_and_range_sensed_ground(method, sensed):
    # the no-speed ablation drives as the paper without f(n); ground nothing has seen (inside tall grass)
    # would not be shown to the camera by waiting
    nav, state = _unseen_ahead_navigator(method=method, sensed=sensed, unseen_check_m=0.3)
    out = nav.step(0.0, state)
    assert out.status == "tracking" and out.command[0] == pytest.approx(0.6)
    assert nav.stats.n_unseen_holds == 0


def _unlabelled_obstacle_navigator(keep, occupied_x, **navigation):
    """A ZeST-grid navigator at (1.1, 1.05) facing east on labelled floor; cells at ``occupied_x`` (metres, a
    slice along x over the robot's width) are occupied and unlabelled (a box face no answer has reached)."""
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(keep_unlabelled_obstacles=keep, **navigation))
    g = _open_grid()
    xs = (np.arange(g.shape[1]) + 0.5) * g.resolution_m
    ys = (np.arange(g.shape[0]) + 0.5) * g.resolution_m
    box = ((xs[None, :] >= occupied_x[0]) & (xs[None, :] <= occupied_x[1])
           & (np.abs(ys[:, None] - 1.05) <= 0.3))
    g = g.with_layers(occupancy=np.where(box, 1.0, 0.0), count=np.where(box, 0.0, np.asarray(g["count"])),
                      elevation=np.where(box, 0.6, 0.0))
    nav = _GridNavigator(cfg, g, method="geometric", goal_xy=[5.0, 1.05], seed=0)
    nav.method = dataclasses.replace(nav.method, grid="zest")
    state = np.array([1.1, 1.05, 0.0])
    nav.update(0.0, state)
    return nav, state


@pytest.mark.parametrize("keep", [False, True])
def test_keep_unlabelled_obstacles_lets_the_monitor_veto_an_unlabelled_box_face(keep):
    # the face 0.05-0.15 m ahead of the bumper (x = 1.37 m): inside the monitor's 0.5 s at 0.6 m/s
    nav, state = _unlabelled_obstacle_navigator(keep, (1.45, 1.75), clear_own_footprint=False)
    assert nav._command_enters_lethal(state, np.array([0.6, 0.0])) is keep
    assert not nav._command_enters_lethal(state, np.array([-0.15, 0.0]))  # backing away is never vetoed


def test_keep_unlabelled_obstacles_spares_the_vegetation_the_robot_stands_in():
    # unlabelled occupied cells from under the robot to 0.6 m ahead: grass it stands in, not an obstacle
    nav, state = _unlabelled_obstacle_navigator(True, (0.95, 1.75), clear_own_footprint=False)
    assert not nav._command_enters_lethal(state, np.array([0.6, 0.0]))


@pytest.mark.parametrize("keep", [False, True])
def test_keep_unlabelled_obstacles_keeps_an_unlabelled_face_in_the_cleared_ring(keep):
    # the face 0.03-0.13 m beyond the bumper, inside the own-footprint clearing's ring (1.3 x the outline + a cell);
    # without hole filling, which would lend the floor's count to the face cells next to it
    nav, state = _unlabelled_obstacle_navigator(keep, (1.4, 1.5), fill_unobserved_m=0.0)
    cell = nav.grid.world_to_cell([1.45, 1.05])
    assert nav._base_grid["occupancy"][cell] == 1.0
    assert bool(nav.grid["occupancy"][cell] == 1.0) is keep  # cleared (free) without the key


def _inside_grass_navigator(turn, solid_cell=None, labelled_grass=True):
    """A navigator at (1.5, 1.5) facing east inside tall grass: occupied, unlabelled cells within 0.45 m of
    it (the camera never labels the ground beside the robot), and beyond them, up to 1 m, grass the
    vegetation release freed (raw occupancy 1, occupancy 0, labelled passable; with ``labelled_grass``). The
    grid is the monitor's base grid built at that pose. ``solid_cell``: a labelled lethal cell (a rock's top)."""
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(turn_in_vegetation=turn))
    g = _open_grid()
    xs = (np.arange(g.shape[1]) + 0.5) * g.resolution_m
    ys = (np.arange(g.shape[0]) + 0.5) * g.resolution_m
    d = np.hypot(xs[None, :] - 1.5, ys[:, None] - 1.5)
    near, grass = d <= 0.45, d <= 1.0
    occ = np.where(near, 1.0, 0.0)
    count = np.where(near, 0.0, np.where(grass & labelled_grass, 1.0, 5.0))
    cvar = np.where(grass & ~near & labelled_grass, 0.5, 0.8)
    if solid_cell is not None:
        cell = g.world_to_cell(solid_cell)
        occ[cell], count[cell], cvar[cell] = 1.0, 2.0, 0.0
    g = g.with_layers(occupancy=occ, count=count, cvar=cvar)
    nav = _GridNavigator(cfg, g, seed=0)
    state = np.array([1.5, 1.5, 0.0])
    nav._base_grid, nav._base_state = g, state
    nav._raw_occupancy = np.where(near | (grass & labelled_grass), 1.0, 0.0)
    return nav, state


@pytest.mark.parametrize("turn", [False, True])
def test_turn_in_vegetation_lets_the_robot_turn_inside_tall_grass(turn):
    # turning swings the corners over unlabelled grass cells beside the body: without the key no turn is safe
    nav, state = _inside_grass_navigator(turn)
    assert nav._safe_turn_direction(state) == (1.0 if turn else 0.0)


@pytest.mark.parametrize("labelled_grass, solid_cell, expected", [
    (False, None, 0.0),  # no labelled passable cell in the group: a box's unlabelled face, not grass
    (True, (1.85, 1.85), -1.0),  # beside a labelled solid off the front-left corner: the left turn stays blocked
])
def test_turn_in_vegetation_keeps_unlabelled_cells_that_are_not_grass(labelled_grass, solid_cell, expected):
    nav, state = _inside_grass_navigator(True, solid_cell=solid_cell, labelled_grass=labelled_grass)
    assert nav._safe_turn_direction(state) == expected


@pytest.mark.parametrize("keep", [False, True])
def test_recovery_turn_keep_direction_sweeps_the_free_arc_instead_of_rocking(keep):
    # no path (a wall across the grid cuts the goal off) and a rock cell off the front-left: turning left is
    # safe now but not 0.05 rad further on, turning right is free; choosing afresh each tick rocks by one step
    grid = _open_grid()
    occ = np.zeros(grid.shape)
    occ[grid.world_to_cell([1.25, 1.25])] = 1.0
    occ[:, 30:33] = 1.0  # the wall at x = 3.0-3.3 m
    grid = grid.with_layers(occupancy=occ)
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(recovery_turn_keep_direction=keep, clear_own_footprint=False))
    nav = _GridNavigator(cfg, grid, goal_xy=[4.6, 1.6], seed=0)
    state = np.array([1.02, 1.0, -0.35])
    headings = []
    for k in range(12):
        out = nav.step(0.1 * k, state)
        assert out.status == "no_path"
        state = state + np.array([0.0, 0.0, 0.1 * out.command[1]])
        headings.append(state[2])
    spread = max(headings) - min(headings)
    if keep:
        assert headings[-1] < -0.6 and spread > 0.3  # it turned on to the right
    else:
        assert spread < 0.11  # back and forth by one step


@pytest.mark.parametrize("after_s", [None, 1.0])
def test_veto_backoff_backs_a_stalled_vetoed_robot_off_for_veto_backoff_s(after_s, monkeypatch):
    # every forward command is vetoed (a box face the monitor sees just ahead), backing off is safe
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(veto_backoff_after_s=after_s, veto_backoff_s=0.5,
                                                        clear_own_footprint=False))
    nav = _GridNavigator(cfg, _open_grid(), goal_xy=[5.0, 1.5], seed=0)
    monkeypatch.setattr(nav, "_command_enters_lethal", lambda state, command: bool(command[0] > 0))
    state = np.array([1.0, 1.5, 0.0])
    outs = [nav.step(round(0.1 * k, 1), state) for k in range(30)]  # the robot does not move
    statuses = [o.status for o in outs]
    if after_s is None:
        assert "backing" not in statuses
        return
    backing = [k for k, st in enumerate(statuses) if st == "backing"]
    # the first veto at 0 s; no progress for 1 s: back off for 0.5 s (5 ticks), then 1 s of vetoes again
    assert backing[:5] == list(range(backing[0], backing[0] + 5)) and 10 <= backing[0] <= 11
    assert backing[5] - backing[4] >= 10 and nav.stats.n_veto_backoffs == 2
    for k in backing:
        assert outs[k].command[0] == pytest.approx(-cfg.navigation.command_check_reverse_mps)
        assert outs[k].command[1] == 0.0
    assert all(statuses[k] == "vetoed" for k in range(backing[4] + 1, backing[5]))  # MPPI drives again


def test_veto_backoff_never_backs_onto_lethal_ground(monkeypatch):
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(veto_backoff_after_s=0.5, clear_own_footprint=False))
    nav = _GridNavigator(cfg, _open_grid(), goal_xy=[5.0, 1.5], seed=0)
    monkeypatch.setattr(nav, "_command_enters_lethal", lambda state, command: bool(command[0] != 0))  # boxed in
    state = np.array([1.0, 1.5, 0.0])
    statuses = {nav.step(round(0.1 * k, 1), state).status for k in range(20)}
    assert "backing" not in statuses and "vetoed" in statuses and nav.stats.n_veto_backoffs == 0


@pytest.mark.parametrize("filled, expected", [(False, 1.0), (True, -1.0)])
def test_turn_check_filled_counts_the_unlabelled_rim_of_water(filled, expected):
    # water labelled lethal at x = 1.4-1.7 m north of the axis, its rim cells at y = 1.2-1.3 m, x = 1.2-1.4 m
    # unlabelled (the label erosion at the region boundary): hole filling makes the rim lethal on the planning
    # grid; turning left by 0.3 rad swings the front-left corner over the rim, not over the labelled water
    grid = _open_grid()
    cvar, count = np.asarray(grid["cvar"]).copy(), np.asarray(grid["count"]).copy()
    cvar[11:15, 14:17], count[11:15, 14:17] = 0.0, 2.0  # x 1.4-1.7, y 1.1-1.5
    count[12, 12:14] = 0.0
    grid = grid.with_layers(cvar=cvar, count=count)
    cfg = ZestConfig()
    nav = _GridNavigator(cfg.replace(navigation=cfg.navigation.replace(turn_check_filled=filled)), grid,
                         method="geometric", seed=0)
    nav.method = dataclasses.replace(nav.method, grid="zest")
    nav._base_grid = grid
    assert nav._safe_turn_direction(np.array([1.02, 1.0, 0.0])) == expected


def _bank_navigator(method="zest", blocked=(), **navigation):
    """A ZeST-grid navigator at (1.02, 1.0) facing east with its path; labelled water from x = 2.4 m (1.1 m off
    the bumper), and obstacle cells at ``blocked``."""
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(clear_own_footprint=False, **navigation))
    g = _open_grid()
    xs = (np.arange(g.shape[1]) + 0.5) * g.resolution_m
    cvar = np.where(xs[None, :] >= 2.4, -0.3, np.asarray(g["cvar"]))
    occ = np.zeros(g.shape)
    for x, y in blocked:
        occ[g.world_to_cell([x, y])] = 1.0
    g = g.with_layers(cvar=cvar, occupancy=occ)
    nav = _GridNavigator(cfg, g, method="geometric", goal_xy=[5.0, 1.0], seed=0)
    base = get_method(method)
    nav.method = dataclasses.replace(nav.method, grid=base.grid, speed_conditioning=base.speed_conditioning)
    state = np.array([1.02, 1.0, 0.0])
    nav.update(0.0, state)
    nav.path = np.array([[1.02, 1.0, 0.0], [2.0, 1.0, 0.0], [5.0, 1.0, 0.0]])
    nav.tier = "strict"  # (the water walls the goal off: the first plan failed)
    nav._next_replan_s = 1e9
    nav.mppi = _StraightOn()
    return nav, state


@pytest.mark.parametrize("reach_m", [0.0, 1.0, 2.0])
def test_bank_scan_looks_to_both_sides_when_labelled_water_is_near(reach_m):
    nav, state = _bank_navigator(bank_scan_m=reach_m, bank_scan_wait_s=1.0, command_check_s=0.0)
    out = nav.step(0.0, state)
    if reach_m < 1.5:  # off, or the water (1.43 m from the robot's centre) out of reach
        assert out.status == "tracking" and out.command[0] == pytest.approx(0.6) and nav.stats.n_bank_scans == 0
        return
    rate = nav.nav.bank_scan_radps
    assert out.status == "scanning" and nav.stats.n_bank_scans == 1
    np.testing.assert_allclose(out.command, [0.0, rate])  # the path is straight ahead: left first
    left = np.array([1.02, 1.0, 0.8])
    out = nav.step(0.1, left)  # faced the left side: wait for an answer to an image taken from here
    assert out.status == "scanning" and np.all(out.command == 0.0)
    assert nav.step(0.5, left).status == "scanning"
    nav.stats.fusions.append(FusionRecord("q", capture_time_s=0.05, arrival_time_s=0.6, fused_time_s=0.6, n_points=9))
    assert np.all(nav.step(0.6, left).command == 0.0)  # that image was taken before the robot faced the side
    nav.stats.fusions.append(FusionRecord("q", capture_time_s=0.5, arrival_time_s=0.7, fused_time_s=0.7, n_points=9))
    out = nav.step(0.7, left)  # answered: on to the right side
    assert out.status == "scanning"
    np.testing.assert_allclose(out.command, [0.0, -rate])
    right = np.array([1.02, 1.0, -0.8])
    assert np.all(nav.step(0.8, right).command == 0.0)
    assert nav.step(1.7, right).status == "scanning"
    out = nav.step(1.8, right)  # no answer within bank_scan_wait_s: drive on
    assert out.status == "tracking" and out.command[0] == pytest.approx(0.6)
    assert nav.stats.n_scan_ticks == 7
    # no second look from the same place (bank_scan_spacing_m), nor 2.9 m on
    assert nav.step(1.9, state).status == "tracking"
    assert nav.step(2.0, np.array([3.92, 1.0, 0.0])).status == "tracking"
    assert nav.stats.n_bank_scans == 1


def test_bank_scan_skips_a_side_it_cannot_turn_to_and_needs_labels():
    # a cell the front-left corner swings into when turning left (test_recovery_turn_goes_the_way_...)
    nav, state = _bank_navigator(bank_scan_m=2.0, blocked=((1.25, 1.25),), command_check_s=0.0)
    out = nav.step(0.0, state)
    assert out.status == "scanning"
    np.testing.assert_allclose(out.command, [0.0, -nav.nav.bank_scan_radps])
    # the path to the right: right first
    nav, state = _bank_navigator(bank_scan_m=2.0, command_check_s=0.0)
    nav.path = np.array([[1.02, 1.0, 0.0], [1.02, 0.2, -np.pi / 2], [5.0, 0.2, 0.0]])
    assert nav.step(0.0, state).command[1] == pytest.approx(-nav.nav.bank_scan_radps)
    for method in ("geometric", "ground_truth"):  # grids without labels: nothing to look for
        nav, state = _bank_navigator(method=method, bank_scan_m=2.0, command_check_s=0.0)
        assert nav.step(0.0, state).status == "tracking" and nav.stats.n_bank_scans == 0


def _stream_with_seen_ford_and_unseen_gap():
    """A 9 m x 8 m grid of seen, poor ground (CVaR 0.15, count 0.5: 1.04 per metre) crossed by a stream (x 4.0-4.5
    m): a seen ford at y 0.3-1.5 m, and ground no ray or label reached (2.1 per metre) over x 3.5-5.0 m, y 4.0-6.0
    m, where the stream's course is unknown. Returns the grid and the observed water."""
    h, w, r = 80, 90, 0.1
    y, x = (np.mgrid[0:h, 0:w] + 0.5) * r
    cvar, count, known = np.full((h, w), 0.15), np.full((h, w), 0.5), np.ones((h, w))
    stream = (x >= 4.0) & (x <= 4.5)
    cvar[stream], count[stream] = -0.4, 2.0
    ford = stream & (y >= 0.3) & (y <= 1.5)
    cvar[ford], count[ford] = 0.15, 0.5
    gap = (x >= 3.5) & (x <= 5.0) & (y >= 4.0) & (y <= 6.0)
    cvar[gap], count[gap], known[gap] = -0.23, 0.0, 0.0
    layers = {"cvar": cvar, "count": count, "known": known, "occupancy": np.zeros((h, w))}
    return GridMap(layers=layers, resolution_m=r, origin_xy=np.zeros(2)), stream & ~gap & ~ford


def test_hazard_prior_lowers_only_unseen_unobserved_cells_near_a_hazard():
    g, water = _stream_with_seen_ford_and_unseen_gap()
    cvar, count, known = (np.asarray(g[k]) for k in ("cvar", "count", "known"))
    before = cvar.copy()
    out = hazard_prior(cvar, count, known <= 0, water, radius_m=1.0, prior_cvar=-1.0, resolution_m=0.1)
    np.testing.assert_array_equal(cvar, before)  # the input is untouched
    changed = out != cvar
    assert changed.any() and np.all(out[changed] == -1.0)
    assert not changed[count > 0].any()  # observed cells keep their values
    assert changed[41, 42] and changed[45, 36]  # unseen, 0.2 m and 0.7 m from the water's end
    assert not changed[50, 35]  # unseen, but 1.1 m from any water
    assert hazard_prior(cvar, count, known <= 0, water, 0.05, -1.0, 0.1) is cvar  # below one cell: off
    with pytest.raises(InputError, match="shapes differ"):
        hazard_prior(cvar, count[:-1], known <= 0, water, 1.0, -1.0, 0.1)


def test_hazard_axis_follows_a_band_and_finds_none_in_a_disc():
    h, w = 60, 60
    band = np.zeros((h, w), bool)
    band[5:55, 28:33] = True  # 5 cells wide, 50 long, along the rows
    axis, elong = hazard_axis(band, window_m=2.0, resolution_m=0.1)
    assert axis.shape == (h, w, 2) and elong.shape == (h, w)
    assert abs(axis[30, 30, 0]) == pytest.approx(1.0, abs=1e-6) and elong[30, 30] > 0.9
    assert abs(axis[52, 30, 0]) > 0.99  # at the band's end the window still sees its course
    yy, xx = np.mgrid[0:h, 0:w]
    disc = np.hypot(yy - 30, xx - 30) <= 6
    _, e = hazard_axis(disc, window_m=2.0, resolution_m=0.1)
    assert e[30, 30] < 0.05
    a0, e0 = hazard_axis(np.zeros((h, w), bool), 2.0, 0.1)
    assert not a0.any() and not e0.any()
    # not modified: a float64 0/1 mask is the array np.asarray hands back, so writing into it would show
    band_f = band.astype(np.float64)
    a_f, e_f = hazard_axis(band_f, 2.0, 0.1)
    np.testing.assert_array_equal(band_f, band)
    np.testing.assert_allclose(a_f, axis)
    np.testing.assert_allclose(e_f, elong)
    with pytest.raises(InputError, match="2-D"):
        hazard_axis(band[0], 2.0, 0.1)
    with pytest.raises(InputError, match="window_m"):
        hazard_axis(band, 0.0, 0.1)


@pytest.mark.parametrize("along_cos", [None, 0.8])
def test_hazard_prior_along_cos_taxes_the_streams_continuation_not_its_far_bank(along_cos):
    """A stream along the rows (columns 40-47) seen for rows 0-39, unseen beyond; everything else unseen."""
    h, w = 80, 90
    water = np.zeros((h, w), bool)
    water[0:40, 40:48] = True
    count = np.where(water, 2.0, 0.0)
    cvar = np.where(water, -0.4, -0.23)
    out = hazard_prior(cvar, count, count <= 0, water, radius_m=2.0, prior_cvar=-1.0, resolution_m=0.1,
                       along_cos=along_cos)
    assert out[50, 44] == -1.0  # 1.1 m beyond the seen stretch's end, on its course: taxed either way
    assert out[47, 48] == -1.0  # 0.8 m on, slightly to the side (within the cone)
    # 0.7 m and 1.0 m beside the seen stretch (its banks), level with it: taxed only by the all-round rule
    assert out[20, 54] == (-1.0 if along_cos is None else -0.23)
    assert out[20, 30] == (-1.0 if along_cos is None else -0.23)
    np.testing.assert_array_equal(out[water], cvar[water])  # observed cells keep their values
    assert out[20, 70] == -0.23  # beyond the radius
    # a round patch has no course: taxed all round
    yy, xx = np.mgrid[0:h, 0:w]
    blob = np.hypot(yy - 40, xx - 45) <= 5
    cb, nb = np.where(blob, -0.4, -0.23), np.where(blob, 2.0, 0.0)
    ob = hazard_prior(cb, nb, nb <= 0, blob, 1.0, -1.0, 0.1, along_cos=along_cos)
    assert ob[40, 53] == -1.0 and ob[48, 45] == -1.0
    with pytest.raises(InputError, match="along_cos"):
        hazard_prior(cvar, count, count <= 0, water, 2.0, -1.0, 0.1, along_cos=1.5)


@pytest.mark.parametrize("radius_m", [0.0, 1.5])
def test_hazard_prior_makes_the_planner_cross_where_a_crossing_was_seen(radius_m):
    # without the prior the cheapest way crosses the stream through the unseen ground (its course unknown); with it,
    # at the seen ford, a longer way
    g, water = _stream_with_seen_ford_and_unseen_gap()
    cvar = hazard_prior(np.asarray(g["cvar"]), np.asarray(g["count"]), np.asarray(g["known"]) <= 0, water,
                        radius_m, -1.0, g.resolution_m)
    res = grid_search(g.with_layers(cvar=cvar), [1.0, 5.0, 0.0], [8.0, 5.0])
    assert res.status == "ok"
    crossing = res.path[np.argmin(np.abs(res.path[:, 0] - 4.25)), 1]
    if radius_m == 0:
        assert 4.0 <= crossing <= 6.0
    else:
        assert 0.3 <= crossing <= 1.5


def test_hazard_prior_is_left_out_of_the_uninferred_tier():
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(
        occluded_solid_height_m=0.0, obstacle_shadow_m=0.0, release_vegetation_veto=False, hazard_shadow_m=0.0,
        hazard_prior_m=1.0))
    nav = ZestNavigator(cfg, method="geometric", seed=0)
    nav.method = dataclasses.replace(nav.method, grid="zest")
    g, _ = _stream_with_seen_ford_and_unseen_gap()
    g = g.with_layers(mean=np.asarray(g["cvar"]) + 0.1)
    refined, uninferred = nav._refine_geometry_pair(g)
    assert np.asarray(refined["cvar"])[41, 42] == -1.0
    np.testing.assert_array_equal(np.asarray(uninferred["cvar"]), np.asarray(g["cvar"]))
    np.testing.assert_array_equal(np.asarray(refined["count"]), np.asarray(g["count"]))  # a cost, not a label


@pytest.mark.parametrize("after_s, speed_factor", [(None, 1.0), (1.0, 1.0), (1.0, 0.5)])
def test_escape_drives_a_stalled_vetoed_robot_out_of_its_pocket(after_s, speed_factor, monkeypatch):
    # labelled water ahead of the bumper and beside both front corners: forward and both turns in place are
    # vetoed (the controller drives straight on, into the veto); the path leaves north-west, behind the robot.
    # On terrain that halves the robot's motion the escape follows the pose, not the clock: the same moves
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(escape_after_s=after_s, clear_own_footprint=False))
    g = _open_grid()
    cvar = np.array(g["cvar"])
    xs = (np.arange(g.shape[1]) + 0.5) * g.resolution_m
    ys = (np.arange(g.shape[0]) + 0.5) * g.resolution_m
    for x0, x1, y0, y1 in ((2.35, 2.8, 1.0, 3.0), (2.2, 2.35, 1.55, 1.75), (2.2, 2.35, 2.25, 2.45)):
        cvar[np.ix_((ys >= y0) & (ys <= y1), (xs >= x0) & (xs <= x1))] = -0.3
    g = g.with_layers(cvar=cvar)
    nav = _GridNavigator(cfg, g, goal_xy=[0.5, 2.8], seed=0)
    state = np.array([2.0, 2.0, 0.0])
    nav.update(0.0, state)
    nav.path = np.array([[2.0, 2.0, 0.0], [1.5, 2.8, 2.1], [0.5, 2.8, np.pi]])
    monkeypatch.setattr(nav, "_replan", lambda time_s, s: False)  # keep this path
    nav.mppi = _StraightOn()
    _, lethal = nav._monitor_lethal()
    statuses, poses = [], [state]
    for k in range(180):
        out = nav.step(round(0.1 * k, 1), state)
        statuses.append(out.status)
        v, w = out.command
        if out.status == "escaping":  # what the wheels are told passes the monitor's own check
            assert not command_enters_lethal(lethal, g.origin_xy, g.resolution_m, state, out.command, 0.1, 0.05,
                                             0.32, 0.225)
        v, w = v * speed_factor, w * speed_factor
        state = np.array([state[0] + v * 0.1 * np.cos(state[2]), state[1] + v * 0.1 * np.sin(state[2]),
                          state[2] + w * 0.1])  # the kinematic robot, exactly
        poses.append(state)
    if after_s is None:
        assert "escaping" not in statuses and nav.stats.n_escape_searches == 0
        return
    first = statuses.index("escaping")
    assert 10 <= first <= 12  # vetoed from 0 s, no progress for 1 s
    assert nav.stats.n_escape_manoeuvres == 1 and nav.stats.n_escape_aborts == 0
    esc = [k for k, st in enumerate(statuses) if st == "escaping"]
    # one escape, then the controller drives again, no longer vetoed: the robot is out of the pocket
    assert esc == list(range(first, esc[-1] + 1)) and statuses[esc[-1] + 1] == "tracking"
    start, end = poses[first], poses[esc[-1] + 1]
    assert end[2] - start[2] > 2.0  # turned counter-clockwise towards the path's north-west leg ...
    assert np.hypot(*(end[:2] - start[:2])) == pytest.approx(0.4, abs=0.02)  # ... and drove 0.4 m ahead
    d = nav.path[-1, :2] - end[:2]
    assert abs(np.arctan2(d[1], d[0]) - end[2]) < 0.3


def test_escape_ends_when_the_grid_of_now_puts_lethal_ground_in_its_way(monkeypatch):
    # the escape of the pocket above begins; then a new grid holds lethal cells all round the robot: the move
    # left would enter them, so the escape ends (an abort) and the monitor's own alternative takes over
    cfg = ZestConfig()
    cfg = cfg.replace(navigation=cfg.navigation.replace(escape_after_s=1.0, clear_own_footprint=False))
    g = _open_grid()
    nav = _GridNavigator(cfg, g, goal_xy=[5.0, 1.5], seed=0)
    state = np.array([1.0, 1.5, 0.0])
    nav.update(0.0, state)
    nav.path = np.array([[1.0, 1.5, 0.0], [1.0, 2.5, np.pi / 2], [5.0, 2.5, 0.0]])
    monkeypatch.setattr(nav, "_replan", lambda time_s, s: False)
    monkeypatch.setattr(nav, "_command_enters_lethal", lambda state, command: bool(command[0] > 0))  # MPPI's vetoed
    nav.mppi = _StraightOn()
    statuses = [nav.step(round(0.1 * k, 1), state).status for k in range(13)]  # the robot does not move
    assert statuses[:10] == ["vetoed"] * 10 and statuses[11] == "escaping"  # the turn north (nothing lethal)
    walled = np.ones(g.shape, dtype=bool)
    iy, ix = g.world_to_cell(state[:2])
    walled[iy - 3:iy + 4, ix - 3:ix + 4] = False  # only what the body stands on is free now
    monkeypatch.setattr(nav, "_monitor_lethal", lambda: (g, walled))
    out = nav.step(1.3, state)
    assert out.status == "vetoed" and nav.stats.n_escape_aborts == 1 and nav.stats.n_escape_manoeuvres == 1
    assert nav.step(1.4, state).status == "vetoed"  # no new search within escape_after_s of the abort
    assert nav.stats.n_escape_searches == 1


def _shadowed_ford_grid(open_end=True):
    """8 m x 8 m at 0.1 m: a stream of labelled water across x = 3.8-4.5 m from y = 0 to 6.5 m (open beyond; to the
    grid's edge without ``open_end``), its
    ford at y = 2.9-5.1 m never seen, with labelled tall grass on the west bank beside the ford (x = 3.4-3.8 m),
    so that the hazard shadow lends the ford the stream's water; labelled short grass elsewhere."""
    h, w = 80, 80
    cvar, count = np.full((h, w), 0.8), np.full((h, w), 5.0)
    mean, known, elev = np.full((h, w), 0.8), np.ones((h, w)), np.zeros((h, w))
    stream = slice(0, 65 if open_end else h)
    cvar[stream, 38:45], mean[stream, 38:45] = -0.4, 0.05
    cvar[29:51, 38:45], count[29:51, 38:45], known[29:51, 38:45] = -0.23, 0.0, 0.0
    elev[29:51, 38:45] = np.nan
    cvar[25:55, 34:38], mean[25:55, 34:38], elev[25:55, 34:38] = 0.3, 0.6, 0.6
    layers = {"cvar": cvar, "count": count, "mean": mean, "variance": np.full((h, w), 0.01),
              "occupancy": np.zeros((h, w)), "elevation": elev, "known": known}
    return GridMap(layers=layers, resolution_m=0.1, origin_xy=np.zeros(2))


def _ford_navigator(open_end=True, **navigation):
    """A map-based navigator on :func:`_shadowed_ford_grid` (only the hazard shadow among the vegetation rules), goal
    (7, 4)."""
    return _zest_grid_navigator(_shadowed_ford_grid(open_end), **navigation)


def _zest_grid_navigator(grid, **navigation):
    """A map-based navigator on ``grid`` with only the hazard shadow among the vegetation rules (no relaxed
    shortcut, no hazard prior), goal (7, 4)."""
    cfg = ZestConfig()
    keys = dict(occluded_solid_height_m=0.0, obstacle_shadow_m=0.0, release_vegetation_veto=False, hazard_shadow_m=1.0,
                hazard_shadow_nearest=False, unshadowed_shortcut_ratio=0.0, clear_own_footprint=False,
                relaxed_shortcut_ratio=0.0, hazard_prior_m=0.0)
    cfg = cfg.replace(navigation=cfg.navigation.replace(**{**keys, **navigation}))
    nav = _GridNavigator(cfg, grid, method="geometric", goal_xy=[7.0, 4.0], seed=0)
    nav.method = dataclasses.replace(nav.method, grid="zest")
    return nav, cfg


@pytest.mark.parametrize("ratio", [0.0, 1.3])
def test_unshadowed_shortcut_drives_to_a_ford_only_the_hazard_shadow_closes(ratio):
    nav, cfg = _ford_navigator(unshadowed_shortcut_ratio=ratio)
    nav.update(0.0, np.array([1.0, 4.0, 0.0]))
    assert nav.path is not None
    ford = (slice(29, 51), slice(38, 45))
    assert (np.asarray(nav.grid["cvar"])[ford] < cfg.planning.cvar_lethal).mean() > 0.9  # the shadow closes it
    dense = _densified(nav.path[:, :2])
    crossing = dense[(dense[:, 0] > 3.8) & (dense[:, 0] < 4.5)]
    if ratio:
        assert nav.tier == "unshadowed" and nav.stats.n_unshadowed_shortcuts == 1
        assert nav.stats.tier_plans["unshadowed"] == 1 and nav.plan_status.endswith("_unshadowed")
        assert nav.unshadowed_grid is not nav.grid
        assert np.all((crossing[:, 1] > 2.9) & (crossing[:, 1] < 5.1))  # through the ford
        # away from the seen water's margins the ford holds no lethal value on that grid: the shadow lent none
        u = nav.unshadowed_grid
        middle = (slice(36, 44), slice(38, 45))
        assert not ((np.asarray(u["cvar"])[middle] < cfg.planning.cvar_lethal)
                    & (np.asarray(u["count"])[middle] > 0)).any()
    else:
        assert nav.tier == "strict" and nav.stats.n_unshadowed_shortcuts == 0 and nav.unshadowed_grid is None
        assert np.all(crossing[:, 1] > 6.4)  # round the stream's open end


@pytest.mark.parametrize("ratio", [0.0, 1.3])
def test_unshadowed_tier_is_tried_first_when_the_shadow_leaves_no_plan(ratio):
    # the stream runs to the grid's edge: the strict grid (and every fallback tier before uninferred_after_s) has no
    # path; with the shortcut on, the grid without the shadow is tried at once and crosses at the ford
    nav, _ = _ford_navigator(open_end=False, unshadowed_shortcut_ratio=ratio)
    out = nav.step(0.0, np.array([1.0, 4.0, 0.0]))
    if not ratio:
        assert out.status == "no_path" and nav.path is None
        return
    assert out.status == "tracking" and nav.tier == "unshadowed" and nav.plan_status.endswith("_unshadowed")
    assert nav.stats.tier_plans["unshadowed"] == 1 and nav.stats.n_unshadowed_shortcuts == 0
    assert "unshadowed" in nav.fallback_mppi
    dense = _densified(nav.path[:, :2])
    crossing = dense[(dense[:, 0] > 3.8) & (dense[:, 0] < 4.5)]
    assert len(crossing) > 0 and np.all((crossing[:, 1] > 2.9) & (crossing[:, 1] < 5.1))


@pytest.mark.parametrize("open_end", [True, False])
def test_unshadowed_shortcut_plans_nothing_more_when_the_shadow_lent_nothing(open_end):
    # the ford labelled water as well: the stream is seen all along, the grass on the bank hides nothing, so the
    # grid without the shadow is the strict grid and the shortcut on must plan exactly as with it off (no test
    # plan, no second fallback plan on the same grid: session 32's indoor changes were such extra RRT* draws)
    grid = _shadowed_ford_grid(open_end)
    layers = {k: np.array(v) for k, v in grid.layers.items()}
    ford = (slice(29, 51), slice(38, 45))
    layers["cvar"][ford], layers["count"][ford], layers["mean"][ford] = -0.4, 5.0, 0.05
    layers["known"][ford], layers["elevation"][ford] = 1.0, 0.0
    grid = GridMap(layers=layers, resolution_m=grid.resolution_m, origin_xy=grid.origin_xy)
    runs = []
    for ratio in (0.0, 1.3):
        nav, _ = _zest_grid_navigator(grid, unshadowed_shortcut_ratio=ratio)
        out = nav.step(0.0, np.array([1.0, 4.0, 0.0]))
        runs.append((nav, out))
    (off, out_off), (on, out_on) = runs
    assert on.unshadowed_grid is on.grid
    assert out_on.status == out_off.status == ("tracking" if open_end else "no_path")
    assert on.tier == off.tier and on.plan_status == off.plan_status
    assert on.stats.n_replans == off.stats.n_replans and on.stats.n_shortcut_probes == off.stats.n_shortcut_probes == 0
    assert on.stats.tier_plans == off.stats.tier_plans and on.stats.n_unshadowed_shortcuts == 0
    if open_end:
        np.testing.assert_array_equal(on.path, off.path)  # round the stream's open end, the same draw
        length_m = np.linalg.norm(np.diff(on.path[:, :2], axis=0), axis=1).sum()
        assert length_m > 1.3 * 6.0  # long enough for the shortcut's test plan
    else:
        assert on.path is None and off.path is None


@pytest.mark.parametrize("avoid", [False, True])
def test_escape_avoid_unseen_blocks_the_cells_no_ray_and_no_answer_reached(avoid):
    nav, _ = _ford_navigator(escape_after_s=1.0, escape_avoid_unseen=avoid)
    nav.update(0.0, np.array([1.0, 4.0, 0.0]))
    g, lethal = nav._monitor_lethal()
    ford = (slice(29, 51), slice(38, 45))
    assert lethal[ford].mean() > 0.5  # the monitor holds the water the shadow lent the ford
    blocked = nav._escape_blocked(g)
    if not avoid:
        assert blocked is None
        return
    expect = np.zeros(g.shape, dtype=bool)
    expect[ford] = True  # never seen, never labelled: before the shadow lent them its water
    np.testing.assert_array_equal(blocked, expect)


@pytest.mark.parametrize("on", [False, True])
def test_speed_count_from_answers_reads_no_count_where_hole_filling_lent_it(on):
    # answers end at x = 1.2 m; hole filling lends the planning grid their count up to 1.5 m. With
    # speed_count_from_answers, MPPI's speed factor reads 0 there (and on the unlabelled ground beyond),
    # the labelled count elsewhere; the driven grid itself is unchanged
    nav, state = _unseen_ahead_navigator(unseen_check_m=0.0, speed_count_from_answers=on)
    seen = []

    class _Recording(_StraightOn):
        def step(self, state, grid, path, **kw):
            seen.append((grid, kw))
            return super().step(state, grid, path)

    nav.mppi = _Recording()
    nav.step(0.0, state)
    grid, kw = seen[-1]
    assert grid is nav.grid
    lent = nav.grid.world_to_cell([1.35, 1.05])
    assert np.asarray(nav.grid["count"])[lent] > 0  # hole filling lent a count
    if not on:
        assert kw == {}
        return
    n = kw["speed_count"]
    assert n.shape == nav.grid.shape and n[lent] == 0.0
    labelled = nav.grid.world_to_cell([0.8, 1.05])
    assert n[labelled] == np.asarray(nav.grid["count"])[labelled] > 0
    # cached for the same grid
    nav.step(0.1, state)
    assert seen[-1][1]["speed_count"] is n
