"""Query policies: the paper's every-image policy and the information-driven one."""

import numpy as np
import pytest

from zestnav.mapping.grid import GridMap
from zestnav.navigation.config import QueryPolicyConfig
from zestnav.navigation.policy import (
    EveryImagePolicy,
    InformationPolicy,
    make_query_policy,
    uncertain_ground_fraction,
)


def _grid(count: np.ndarray) -> GridMap:
    return GridMap.from_arrays(0.5, (0.0, 0.0), count=count, cvar=np.ones_like(count))


def _points(xs, ys):
    X, Y = np.meshgrid(xs, ys)
    return np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])


def test_every_image_queries_only_when_nothing_in_flight():
    p = EveryImagePolicy()
    kw = dict(last_query_time_s=None, grid=None, ground_points_map=np.zeros((0, 3)), camera_xy=np.zeros(2))
    assert p.decide(0.0, in_flight=0, max_in_flight=1, **kw).query
    assert not p.decide(0.0, in_flight=1, max_in_flight=1, **kw).query
    assert p.decide(0.0, in_flight=1, max_in_flight=2, **kw).query


def test_uncertain_fraction_counts_distinct_cells():
    count = np.zeros((10, 10))
    count[:, :5] = 5.0  # x < 2.5 well observed
    g = _grid(count)
    pts = _points(np.linspace(0.1, 4.9, 40), np.linspace(0.1, 4.9, 40))
    f = uncertain_ground_fraction(g, pts, np.array([0.0, 0.0]), count_threshold=2.0, visible_range_m=100.0,
                                  weighting="cells")
    assert abs(f - 0.5) < 1e-12
    # range limit: only points within 2 m of the origin, all in the observed half
    f2 = uncertain_ground_fraction(g, pts, np.array([0.0, 0.0]), count_threshold=2.0, visible_range_m=2.0,
                                   weighting="cells")
    assert f2 == 0.0
    # nothing visible inside the grid -> fully uncertain
    assert uncertain_ground_fraction(g, pts + 100.0, np.array([100.0, 100.0]), 2.0, 100.0, weighting="cells") == 1.0
    assert uncertain_ground_fraction(g, pts + 100.0, np.array([100.0, 100.0]), 2.0, 100.0) == 1.0


def test_image_weighting_counts_points_not_cells():
    count = np.zeros((10, 10))
    count[0, 0] = 3.0  # one well-observed cell right in front of the camera
    g = _grid(count)
    near = np.tile([0.2, 0.2, 0.0], (90, 1))  # 90 points in the observed cell
    far = np.column_stack([np.linspace(0.75, 4.75, 9), np.full(9, 4.7), np.zeros(9)])  # 9 unobserved cells
    outside = np.array([[7.0, 7.0, 0.0]])  # beyond the grid: unknown
    pts = np.vstack([near, far, outside])
    cam = np.array([0.0, 0.0])
    cells = uncertain_ground_fraction(g, pts, cam, 1.0, 100.0, weighting="cells")
    image = uncertain_ground_fraction(g, pts, cam, 1.0, 100.0, weighting="image")
    assert abs(cells - 9 / 10) < 1e-12  # distinct cells inside the grid: 9 of 10 unobserved
    assert abs(image - 10 / 100) < 1e-12  # points: 9 far + 1 outside of 100
    # the threshold is strict: a count equal to it is certain
    assert uncertain_ground_fraction(g, near, cam, 3.0, 100.0, weighting="image") == 0.0
    assert uncertain_ground_fraction(g, near, cam, 3.5, 100.0, weighting="image") == 1.0
    # non-finite points are ignored, not counted
    assert uncertain_ground_fraction(g, np.vstack([near, [[np.nan, 0, 0]]]), cam, 1.0, 100.0,
                                     weighting="image") == 0.0
    with pytest.raises(ValueError, match="weighting"):
        uncertain_ground_fraction(g, pts, cam, 1.0, 100.0, weighting="pixels")


def test_default_information_policy_weights_the_image():
    cfg = QueryPolicyConfig(kind="information", min_uncertain_fraction=0.2)
    assert cfg.weighting == "image"
    p = make_query_policy(cfg)
    count = np.zeros((10, 10))
    count[0, 0] = 1.0
    near = np.tile([0.2, 0.2, 0.0], (90, 1))
    far = np.column_stack([np.linspace(0.75, 4.75, 9), np.full(9, 3.0), np.zeros(9)])  # within 6 m
    outside = np.array([[-0.5, 0.2, 0.0]])
    pts = np.vstack([near, far, outside])
    kw = dict(in_flight=0, max_in_flight=1, camera_xy=np.zeros(2), last_query_time_s=0.0, grid=_grid(count))
    d = p.decide(1.0, ground_points_map=pts, **kw)
    assert not d.query and abs(d.uncertain_fraction - 0.1) < 1e-12  # 10 % of the image: skip
    cells = make_query_policy(cfg.replace(weighting="cells"))
    assert cells.decide(1.0, ground_points_map=pts, **kw).query  # 9 of the 10 cells inside the grid


def test_information_policy_skips_well_observed_ground_and_has_a_safety_net():
    cfg = QueryPolicyConfig(kind="information", count_threshold=2.0, min_uncertain_fraction=0.3, max_interval_s=5.0,
                            weighting="cells")
    p = make_query_policy(cfg)
    assert isinstance(p, InformationPolicy)
    pts = _points(np.linspace(0.1, 4.9, 20), np.linspace(0.1, 4.9, 20))
    known = _grid(np.full((10, 10), 10.0))
    unknown = _grid(np.zeros((10, 10)))
    kw = dict(in_flight=0, max_in_flight=1, ground_points_map=pts, camera_xy=np.zeros(2))
    assert p.decide(1.0, last_query_time_s=0.0, grid=unknown, **kw).query
    d = p.decide(1.0, last_query_time_s=0.0, grid=known, **kw)
    assert not d.query and d.uncertain_fraction == 0.0
    assert p.decide(6.0, last_query_time_s=0.0, grid=known, **kw).query  # safety net
    assert p.decide(1.0, last_query_time_s=None, grid=None, **kw).query  # no grid yet
    assert not p.decide(1.0, last_query_time_s=0.0, grid=unknown, **{**kw, "in_flight": 1}).query
