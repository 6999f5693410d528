"""Query policies: the paper's every-image policy and the information-driven one."""

import numpy as np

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
    f = uncertain_ground_fraction(g, pts, np.array([0.0, 0.0]), count_threshold=2.0, visible_range_m=100.0)
    assert abs(f - 0.5) < 1e-12
    # range limit: only points within 2 m of the origin, all in the observed half
    f2 = uncertain_ground_fraction(g, pts, np.array([0.0, 0.0]), count_threshold=2.0, visible_range_m=2.0)
    assert f2 == 0.0
    # nothing visible inside the grid -> fully uncertain
    assert uncertain_ground_fraction(g, pts + 100.0, np.array([100.0, 100.0]), 2.0, 100.0) == 1.0


def test_information_policy_skips_well_observed_ground_and_has_a_safety_net():
    cfg = QueryPolicyConfig(kind="information", count_threshold=2.0, min_uncertain_fraction=0.3, max_interval_s=5.0)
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
