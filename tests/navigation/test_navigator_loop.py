"""The closed loop on small seeded worlds: goal reached, sim-clock latency respected, semantic traps.

Each episode here is a full simulation (renderer, LiDAR, segmentation, simulated oracle, voxel map,
RRT*, MPPI), on the smallest worlds and seeds that exercise the behaviour.
"""

import numpy as np
import pytest

from zestnav.config import ZestConfig
from zestnav.errors import InputError
from zestnav.navigation.compare import failure_cause
from zestnav.navigation.episode import episode_seeds, make_scenario_world, pose_to_T, run_episode
from zestnav.navigation.navigator import ZestNavigator


def _cfg(**sim):
    cfg = ZestConfig()
    if sim:
        cfg = cfg.replace(sim=cfg.sim.replace(**sim))
    return cfg


def test_zest_reaches_the_goal_in_an_easy_world_deterministically():
    cfg = _cfg(episode_timeout_s=40.0)
    r1, rec = run_episode("easy", "zest", seed=0, episode=0, config=cfg, record=True)
    assert r1.outcome == "success", r1.message
    assert r1.n_queries > 0 and r1.n_answers > 0 and r1.tokens > 0
    assert r1.path_length_m > 0.8 * np.hypot(*(rec.world.goal[:2] - rec.world.start[:2]))
    assert rec.grid is not None and float(np.max(rec.grid["count"])) > 0  # oracle values reached the map
    # the last answer's values pair with the regions of the image it answered (one value per region)
    assert rec.answer_values is not None and rec.answer_labels is not None
    assert len(rec.answer_values) == int(rec.answer_labels.max())
    ticks = []
    r2, _ = run_episode("easy", "zest", seed=0, episode=0, config=cfg,
                        on_step=lambda t, s, out, nav: ticks.append((t, s, out.status, nav.stats.n_replans)))
    assert r1.to_dict() == r2.to_dict()  # same seed, same result (no wall clock in the loop; the hook only reads)
    # the trace hook: one call per control tick, with the pose the robot had then
    ts = np.array([t for t, *_ in ticks])
    np.testing.assert_allclose(np.diff(ts), cfg.navigation.control_period_s, atol=1e-9)
    assert ts[0] == 0.0 and ts[-1] <= r2.time_s
    k = np.round(ts / cfg.sim.dt_s).astype(int)
    np.testing.assert_allclose(np.array([s for _, s, *_ in ticks]), rec.trajectory[k])
    assert {st for _, _, st, _ in ticks} <= {"tracking", "no_path", "vetoed", "looking", "goal"}
    assert ticks[-1][3] == r2.n_replans
    # the time under each status: each control tick's status holds until the next tick (the success ends the
    # loop before a step, so the sums are the episode's time exactly)
    per_tick = cfg.navigation.control_period_s
    expect: dict[str, float] = {}
    for t, _, st, _ in ticks:
        expect[st] = expect.get(st, 0.0) + min(per_tick, r2.time_s - t)
    assert set(r2.status_s) == {st for st, v in expect.items() if v > 0}
    for st, v in expect.items():
        assert r2.status_s.get(st, 0.0) == pytest.approx(v, abs=1e-6)
    assert sum(r2.status_s.values()) == pytest.approx(r2.time_s) == sum(r2.tier_s.values())
    assert "strict" in r2.tier_s and r2.to_dict()["status_s"] == pytest.approx(r2.status_s)


def _fixed_latency_config(latency_s):
    cfg = ZestConfig()
    sim = cfg.oracle.sim.replace(latency_median_s=latency_s, latency_sigma=0.0, latency_outlier_prob=0.0,
                                 malformed_prob=0.0, missing_prob=0.0, latency_min_s=0.0)
    return cfg.replace(oracle=cfg.oracle.replace(sim=sim))


def _standing_robot(cfg, method="zest"):
    """A navigator (``method``) with the simulated oracle at the easy world's start, and the camera frame it sees there.

    Returns ``(nav, state, T_map_base, T_base_optical, frame, points_map)``.
    """
    from zestnav.oracle import SimulatedOracle
    from zestnav.sim.render import CameraRenderer, T_base_optical_from_config, camera_from_config

    world = make_scenario_world("easy", episode_seeds(0, "easy", 0)["world"], cfg)
    cam = camera_from_config(cfg.sim.camera)
    T_bo = T_base_optical_from_config(cfg.sim.camera)
    oracle = SimulatedOracle(world.class_traversability(), cfg.oracle, seed=3)
    nav = ZestNavigator(cfg, oracle, cam, T_bo, None, goal_xy=world.goal[:2], method=method, seed=1)
    state = np.array(world.start)
    T_mb = pose_to_T(state)
    T_mo = T_mb @ T_bo
    frame = CameraRenderer(cam, cfg.sim.camera).render(world, T_mo)
    depth = np.where(frame.depth < 8.0, frame.depth, np.nan)
    pts = cam.depth_to_points(depth, stride=4) @ T_mo[:3, :3].T + T_mo[:3, 3]
    return nav, state, T_mb, T_bo, frame, pts


def test_an_answer_is_not_fused_before_its_arrival_time():
    nav, state, T_mb, T_bo, frame, pts = _standing_robot(_fixed_latency_config(2.0))
    nav.on_scan(0.0, pts, T_mb, T_base_sensor=T_bo)
    t_capture = 0.5
    assert nav.on_image(t_capture, frame.rgb, T_mb, pts, frame.class_ids)
    # a second image while the first is in flight is not sent (the paper's policy)
    assert not nav.on_image(1.0, frame.rgb, T_mb, pts, frame.class_ids)
    for t in np.arange(0.5, 2.45, 0.1):
        nav.step(float(t), state)
        assert nav.voxels.n_observed_voxels == 0, f"fused at t={t:.2f} before arrival {t_capture + 2.0}"
        assert nav.stats.n_answers == 0
    nav.step(2.5, state)
    assert nav.stats.n_answers == 1
    assert nav.voxels.n_observed_voxels > 0
    rec = nav.stats.fusions[0]
    assert rec.capture_time_s == t_capture
    assert rec.arrival_time_s == pytest.approx(t_capture + 2.0)
    assert rec.fused_time_s >= rec.arrival_time_s and rec.n_points > 0
    nav.close()


@pytest.mark.parametrize("kind", ["every_image", "information"])
def test_information_policy_skips_a_view_the_map_already_holds(kind):
    """A robot standing still sees the same image every 0.5 s: the paper's policy sends it whenever no
    query is in flight, the information policy only the first time and when its safety net is due."""
    cfg = _fixed_latency_config(1.0)
    qp = cfg.navigation.query_policy.replace(kind=kind)
    cfg = cfg.replace(navigation=cfg.navigation.replace(query_policy=qp))
    nav, state, T_mb, T_bo, frame, pts = _standing_robot(cfg)
    sent = []
    for k in range(121):  # 12 s at 10 Hz, an image every 0.5 s
        t = round(0.1 * k, 6)
        if k % 5 == 0:
            nav.on_scan(t, pts, T_mb, T_base_sensor=T_bo)
            if nav.on_image(t, frame.rgb, T_mb, pts, frame.class_ids):
                sent.append(t)
        nav.update(t, state)
    if kind == "every_image":
        # one per latency, rounded up to the camera period (1.0 s answered, sent at the next image)
        assert sent == pytest.approx(np.arange(0.0, 12.01, 1.5).tolist())
        assert nav.stats.uncertain_fractions == []
    else:
        assert sent == pytest.approx([0.0, qp.max_interval_s])  # the first view, then the safety net only
        fr = np.array(nav.stats.uncertain_fractions)
        assert fr[0] == 1.0 and np.all(fr[1:] < qp.min_uncertain_fraction)  # nothing new once answered
    nav.close()


def test_split_regions_height_cuts_a_region_at_the_height_the_depth_image_shows():
    """One colour region over the ground and something standing on it becomes two regions, and the
    labels the answer is fused with are the split ones; without a depth image the key is an error."""
    cfg = _fixed_latency_config(1.0)
    cfg = cfg.replace(navigation=cfg.navigation.replace(split_regions_height_m=0.12, split_min_pixels=8))
    nav, state, T_mb, T_bo, frame, pts = _standing_robot(cfg)

    class OneRegion:
        name = "one"

        def segment(self, image):
            return np.ones(np.asarray(image).shape[:2], dtype=np.int32)

    nav.segmenter = OneRegion()
    assert nav.needs_depth_image  # so the episode runner passes the depth image
    plain = _standing_robot(_fixed_latency_config(1.0))[0]
    assert not plain.needs_depth_image
    plain.close()
    T_mo = T_mb @ T_bo
    from zestnav.perception.geometry_split import pixel_heights_m

    z = pixel_heights_m(frame.depth, T_mo, nav.camera) - T_mb[2, 3]
    raised = np.isfinite(z) & (z > 0.12)
    ground = np.isfinite(z) & (z <= 0.12)
    assert raised.sum() > 50 and ground.sum() > 50  # the easy world's start view shows both
    with pytest.raises(InputError, match="split_regions_height_m needs the depth image"):
        nav.on_image(0.0, frame.rgb, T_mb, pts, frame.class_ids)
    assert nav.on_image(0.0, frame.rgb, T_mb, pts, frame.class_ids, depth=frame.depth)
    lab = nav.last_labels
    assert lab.max() >= 2
    # almost every ground pixel shares one region, and no region holds many of both kinds
    ids, n = np.unique(lab[ground], return_counts=True)
    assert n.max() > 0.9 * ground.sum()
    g_id = ids[np.argmax(n)]
    assert (lab[raised] == g_id).mean() < 0.1
    nav.close()


def test_gt_masks_method_sends_the_class_images_regions_and_needs_the_class_image():
    from zestnav.perception.segmentation import class_image_regions

    cfg = _fixed_latency_config(1.0)
    nav, state, T_mb, T_bo, frame, pts = _standing_robot(cfg, method="zest_gt_masks")
    with pytest.raises(InputError, match="class_image: method 'zest_gt_masks'"):
        nav.on_image(0.0, frame.rgb, T_mb, pts)
    with pytest.raises(InputError, match="class_image: expected shape"):
        nav.on_image(0.0, frame.rgb, T_mb, pts, frame.class_ids[:-1])
    assert nav.on_image(0.0, frame.rgb, T_mb, pts, frame.class_ids)
    lab = nav.last_labels
    np.testing.assert_array_equal(lab, class_image_regions(frame.class_ids, cfg.segmentation))
    # the regions follow the classes: nearly every pixel lies in a region of its own class
    majority = sum(np.bincount(frame.class_ids[lab == r] + 1).max() for r in range(1, lab.max() + 1))
    assert majority > 0.99 * lab.size and lab.max() >= 2
    # the configured segmenter is not what labelled it (its regions differ on the same image)
    plain = _standing_robot(cfg)[0]
    assert plain.on_image(0.0, frame.rgb, T_mb, pts, frame.class_ids)
    assert not np.array_equal(plain.last_labels, lab)
    nav.close()
    plain.close()


@pytest.mark.parametrize("scenario, episode", [("mud_trap", 0), ("grass_passage", 6)])
def test_zest_handles_the_semantic_trap_where_geometry_fails(scenario, episode):
    cfg = _cfg(episode_timeout_s=80.0)
    z, _ = run_episode(scenario, "zest", seed=0, episode=episode, config=cfg)
    g, _ = run_episode(scenario, "geometric", seed=0, episode=episode, config=cfg)
    assert z.outcome == "success", z.message
    assert g.outcome != "success"
    if scenario == "mud_trap":
        assert g.outcome == "hazard"  # geometry calls the flat mud/water free and drives in
        # `zest bench failures` reads the terrain from the record's field, and from its message in older records
        assert g.hazard_terrain in ("mud", "water") and g.to_dict()["hazard_terrain"] == g.hazard_terrain
        old = {k: v for k, v in g.to_dict().items() if k != "hazard_terrain"}
        assert failure_cause(g.to_dict()) == failure_cause(old) == f"hazard: {g.hazard_terrain}"
    else:
        assert g.outcome == "timeout"  # geometry calls the tall grass an obstacle: no way through
        assert g.hazard_terrain == "" and g.stalled is g.message.startswith("no progress")
        old = {k: v for k, v in g.to_dict().items() if k != "stalled"}
        assert failure_cause(g.to_dict()) == failure_cause(old) in ("stall", "time limit, far from the goal")
    assert failure_cause(z.to_dict()) is None


def test_navigator_rejects_missing_collaborators():
    cfg = ZestConfig()
    with pytest.raises(InputError, match="ground_truth_grid"):
        ZestNavigator(cfg, method="ground_truth")
    with pytest.raises(InputError, match="path_oracle"):
        ZestNavigator(cfg, method="convoi")
    with pytest.raises(InputError, match="camera"):
        ZestNavigator(cfg, object(), method="zest")
    with pytest.raises(InputError, match="bounds_xy"):
        ZestNavigator(cfg, method="geometric", bounds_xy=(1, 0, 0, 1))


def test_label_depth_stride_labels_more_points_with_each_answer():
    # the first answer's fusion: stride 2 back-projects about 4x the pixels of the default stride 4
    class Stop(Exception):
        pass

    def first_fusion(cfg):
        box = {}

        def hook(t, s, out, nav):
            if nav.stats.fusions:
                box["n"] = nav.stats.fusions[0].n_points
                raise Stop

        with pytest.raises(Stop):
            run_episode("easy", "zest", seed=0, episode=0, config=cfg, on_step=hook)
        return box["n"]

    cfg = _cfg(episode_timeout_s=20.0)
    assert cfg.navigation.label_depth_stride_px is None and cfg.navigation.depth_stride_px == 4
    n4 = first_fusion(cfg)
    n2 = first_fusion(cfg.replace(navigation=cfg.navigation.replace(label_depth_stride_px=2)))
    assert n4 > 0 and 3.0 * n4 < n2 < 5.0 * n4


def test_fused_answers_carry_each_points_distance_from_the_camera():
    # the view-range rules of the map (MapConfig.value_near_range_m) need the labelling camera's range
    nav, state, T_mb, T_bo, frame, pts = _standing_robot(_fixed_latency_config(0.5))
    nav.on_scan(0.0, pts, T_mb, T_base_sensor=T_bo)
    assert nav.on_image(0.0, frame.rgb, T_mb, pts, frame.class_ids)
    nav.step(0.5, state)
    assert nav.stats.n_answers == 1
    q = nav.voxels.query(pts)
    labelled = np.isfinite(q["view_range_m"])
    assert labelled.sum() > 100
    cam_xyz = (T_mb @ T_bo)[:3, 3]
    # a voxel's range is its closest labelled point's distance: within a voxel diagonal (0.17 m) of any of its points
    d = np.linalg.norm(pts[labelled] - cam_xyz, axis=1)
    assert np.abs(q["view_range_m"][labelled] - d).max() <= 0.18
    assert d.max() - d.min() > 2.0  # near and far ground, not one distance
    nav.close()


@pytest.mark.parametrize("skip_m", [0.0, 0.3])
def test_skip_blind_images_keeps_the_query_slot_for_a_view_that_sees_ahead(skip_m):
    cfg = _fixed_latency_config(1.0)
    cfg = cfg.replace(navigation=cfg.navigation.replace(skip_blind_images_m=skip_m))
    nav, state, T_mb, T_bo, frame, pts = _standing_robot(cfg)
    nav.on_scan(0.0, pts, T_mb, T_base_sensor=T_bo)
    grass = np.full(frame.depth.shape, 0.05)  # what the camera sees inside tall grass: stems 5 cm away
    sent = nav.on_image(0.0, frame.rgb, T_mb, pts, frame.class_ids, depth=grass)
    assert sent is (skip_m == 0.0) and nav.stats.n_blind_images == (1 if skip_m else 0)
    assert nav.stats.n_images == 1
    if skip_m:  # the slot is still free: the open view that follows goes out at once
        assert nav.on_image(0.5, frame.rgb, T_mb, pts, frame.class_ids, depth=frame.depth)
        assert nav.stats.n_queries == 1
    nav.close()


def test_is_blind_view_counts_near_returns_over_all_pixels():
    from zestnav.navigation.navigator import is_blind_view

    d = np.full((10, 10), 3.0)
    assert not is_blind_view(d, 0.3)
    d[:6] = 0.1  # 60 % of the pixels blocked
    assert is_blind_view(d, 0.3) and not is_blind_view(d, 0.3, fraction=0.7)
    sky = np.full((10, 10), np.inf)
    sky[:4] = 0.1  # 40 % blocked, the rest open sky (no return): open
    assert not is_blind_view(sky, 0.3)
    nan = np.full((10, 10), np.nan)
    assert not is_blind_view(nan, 0.3)  # no return at all is not blind
    with pytest.raises(InputError, match="depth"):
        is_blind_view(np.zeros(5), 0.3)
    with pytest.raises(InputError, match="near_m"):
        is_blind_view(d, 0.0)
    with pytest.raises(InputError, match="fraction"):
        is_blind_view(d, 0.3, fraction=1.5)


@pytest.mark.parametrize("skip_m", [0.0, 0.3])
def test_episode_runner_hands_the_depth_image_to_the_blind_view_check(skip_m, monkeypatch):
    seen = []
    original = ZestNavigator.on_image

    def spy(self, time_s, rgb, T_map_base, points, class_image=None, depth=None):
        seen.append(depth is not None)
        return original(self, time_s, rgb, T_map_base, points, class_image, depth=depth)

    monkeypatch.setattr(ZestNavigator, "on_image", spy)
    cfg = _cfg(episode_timeout_s=1.0)
    cfg = cfg.replace(navigation=cfg.navigation.replace(skip_blind_images_m=skip_m))
    run_episode("easy", "zest", seed=0, episode=0, config=cfg)
    assert seen and all(s is (skip_m > 0) for s in seen)
