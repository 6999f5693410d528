"""`zest demo --kind map`: the synthetic-scene map demo runs end to end and writes its outputs."""

import numpy as np
from typer.testing import CliRunner

from zestnav.cli.demo_map import camera_values, lidar_scan, make_scene, vlp16_directions
from zestnav.cli.main import app
from zestnav.mapping import VoxelMap


def test_scene_scan_hits_ground_and_objects():
    scene = make_scene()
    rng = np.random.default_rng(0)
    origin = np.array([0.0, 0.0, 0.5])
    pts, what = lidar_scan(scene, origin, rng, directions=vlp16_directions(16, 90), noise_m=0.0)
    ground = what == -1
    np.testing.assert_allclose(pts[ground, 2], 0.0, atol=1e-9)
    assert (what >= 0).any()  # the wall / box are seen
    vals = camera_values(scene, pts, what, origin, 0.0, rng)
    ang = np.abs(np.arctan2(pts[:, 1], pts[:, 0]))
    near = np.hypot(pts[:, 0], pts[:, 1]) < 7
    assert np.isnan(vals[ang > np.deg2rad(46)]).all()                 # outside the 90 degree view
    assert np.isfinite(vals[(ang < np.deg2rad(44)) & near]).all()
    assert ((vals >= 0) | np.isnan(vals)).all() and (np.nan_to_num(vals) <= 1).all()


def test_zest_demo_map_writes_png_and_map(tmp_path):
    res = CliRunner().invoke(app, ["demo", "--out", str(tmp_path), "--kind", "map", "--poses", "2"])
    assert res.exit_code == 0, res.output
    png = tmp_path / "map_layers.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 50_000
    vm = VoxelMap.load(tmp_path / "voxel_map.npz")
    assert vm.n_voxels > 10_000 and vm.n_observed_voxels > 1_000
    assert "poses" in res.output and "2" in res.output
    assert "Traversability per patch" in res.output


def test_zest_demo_rejects_unknown_kind(tmp_path):
    res = CliRunner().invoke(app, ["demo", "--out", str(tmp_path), "--kind", "nope"])
    assert res.exit_code != 0 and "nope" in res.output
