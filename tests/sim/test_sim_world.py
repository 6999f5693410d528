"""World: construction checks, lookups, ground-truth grid; generators: determinism and guarantees."""

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.robot import RobotConfig
from zestnav.sim.generators import WORLD_KINDS, make_world, segment_classes, segment_clearance_m
from zestnav.sim.world import World, passable_mask, reachable


def tiny_world(**kw):
    cm = np.full((40, 60), 1, dtype=np.int32)  # pavement, 3 m x 2 m at 0.05 m
    cm[:, 30:32] = 10  # a wall across at x = 1.5..1.6
    args = dict(class_map=cm, resolution_m=0.05, origin_xy=(0.0, 0.0), start=(0.5, 1.0, 0.0), goal=(2.5, 1.0, 0.3))
    args.update(kw)
    return World(**args)


def test_world_lookups_and_cell_convention():
    w = tiny_world(origin_xy=(-1.0, 2.0), start=(-0.5, 3.0, 0.0), goal=(1.5, 3.0, 0.3))
    assert w.shape == (40, 60) and w.size_m == pytest.approx((3.0, 2.0))
    assert w.class_at([0.55, 3.0]) == 10  # cell ix 31 -> x in origin + [1.55, 1.6)
    assert w.class_at([0.49, 3.0]) == 1  # ix 29
    assert w.class_at([10.0, 10.0]) == 0
    iy, ix = w.world_to_cell([[0.55, 3.0], [-1.01, 1.99]])
    assert iy.tolist() == [20, -1] and ix.tolist() == [31, -1]  # may lie outside
    np.testing.assert_allclose(w.cell_center(20, 31), (0.575, 3.025))
    assert w.height_map[0, 30] == pytest.approx(2.0) and w.height_map[0, 0] == 0.0
    assert w.true_traversability(6) == (0.05, 0.03)
    ct = w.class_traversability()
    assert ct[10][0] == 0.0 and set(ct) == set(w.terrains)
    with pytest.raises(ValueError):
        w.class_map[0, 0] = 3  # read-only
    img = w.top_down_rgb()
    assert img.shape == (40, 60, 3) and tuple(img[0, 31]) == w.terrains[10].color


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"goal": (5.0, 1.0, 0.3)}, r"goal: .*outside"),
        ({"start": (0.5, -0.1, 0.0)}, r"start: .*outside"),
        ({"goal": (2.5, 1.0, 0.0)}, r"goal: radius"),
        ({"class_map": np.full((4, 4), 99)}, r"unknown terrain class id\(s\) \[99\]"),
        ({"class_map": np.zeros(5, np.int32)}, r"class_map"),
        ({"resolution_m": 0.0}, r"resolution_m"),
        ({"start": (np.nan, 1.0, 0.0)}, r"start"),
    ],
)
def test_world_rejects_bad_input(kw, match):
    with pytest.raises(InputError, match=match):
        tiny_world(**kw)


def test_world_pickles_for_worker_processes():
    import pickle

    w = make_world("easy", 1)
    w2 = pickle.loads(pickle.dumps(w))
    assert np.array_equal(w2.class_map, w.class_map) and w2.meta == w.meta and w2.terrains == w.terrains
    assert np.array_equal(w2.height_blocks, w.height_blocks)


def test_reachability_blocked_by_wall_and_hazard():
    w = tiny_world()
    assert not reachable(w, 0.3)
    cm = w.class_map.copy()
    cm[25:40, 30:32] = 1  # door of 0.75 m
    w2 = w.replace(class_map=cm)
    assert reachable(w2, 0.3)
    assert not reachable(w2, 0.4)  # too wide for the door
    cm[25:40, 30:32] = 6  # the door is mud
    w3 = w.replace(class_map=cm)
    assert not reachable(w3, 0.3) and reachable(w3, 0.3, mask=passable_mask(w3, hazard_ok=True))


def test_ground_truth_grid_layers():
    w = tiny_world()
    g = w.ground_truth_grid(0.1)
    assert g.shape == (20, 30) and g.resolution_m == 0.1
    assert g["occupancy"][5, 15] == 1.0 and g["occupancy"][5, 5] == 0.0
    assert g["cvar"][5, 15] == 0.0 and g["cvar"][5, 5] == pytest.approx(0.95)
    assert (g["count"] > 100).all() and (g["known"] == 1).all()
    g2 = w.ground_truth_grid(0.1, sigmas=1.0)
    assert g2["cvar"][5, 5] == pytest.approx(0.92)
    g3 = w.ground_truth_grid(0.04)  # finer than the world: still covers it
    assert g3.shape == (50, 75)
    with pytest.raises(InputError, match="resolution_m"):
        w.ground_truth_grid(-1.0)


@pytest.mark.parametrize("kind", WORLD_KINDS)
def test_generators_deterministic_and_solvable(kind):
    a = make_world(kind, seed=3)
    b = make_world(kind, seed=3)
    c = make_world(kind, seed=4)
    assert np.array_equal(a.class_map, b.class_map) and np.array_equal(a.start, b.start)
    assert not np.array_equal(a.class_map, c.class_map)
    r = RobotConfig()
    r_c = 0.5 * np.hypot(r.length_m, r.width_m)
    for w in (a, c):
        assert reachable(w, r_c)
        assert w.meta["kind"] == kind
        edge = np.concatenate([w.class_map[0], w.class_map[-1], w.class_map[:, 0], w.class_map[:, -1]])
        assert w.terrains.lut("solid")[edge].all()  # the sensors see where the world ends


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scenario_guarantees(seed):
    r = RobotConfig()
    r_c = 0.5 * np.hypot(r.length_m, r.width_m)
    indoor = make_world("indoor", seed)
    assert segment_clearance_m(indoor, indoor.start[:2], indoor.goal[:2], passable_mask(indoor)) <= r.width_m / 2
    mud = make_world("mud_trap", seed)
    assert segment_clearance_m(mud, mud.start[:2], mud.goal[:2], passable_mask(mud, hazard_ok=True)) > r.width_m / 2
    assert mud.terrains.lut("hazard")[segment_classes(mud, mud.start[:2], mud.goal[:2])].any()
    grass = make_world("grass_passage", seed)
    assert not reachable(grass, r_c, mask=passable_mask(grass, blocked=("tall_grass",)))
    assert reachable(grass, r_c)
    outdoor = make_world("outdoor", seed)
    names = {outdoor.terrains[i].name for i in np.unique(outdoor.class_map)}
    assert {"tree_trunk", "short_grass", "tall_grass", "water", "mud", "gravel"} <= names


def test_make_world_bad_arguments():
    with pytest.raises(InputError, match="unknown world kind 'moon'"):
        make_world("moon", 0)
    with pytest.raises(InputError, match="seed"):
        make_world("easy", -1)
    with pytest.raises(InputError, match="size_m"):
        make_world("easy", 0, size_m=2.0)
    w = make_world("easy", 0, size_m=(10.0, 5.0))
    assert w.size_m == pytest.approx((10.0, 5.0))
