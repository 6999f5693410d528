"""Configuration: defaults, YAML loading, field-named errors, the shipped default file."""

from pathlib import Path

import pytest

from zestnav.config import ZestConfig, dump_config_yaml, load_config
from zestnav.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]


def test_defaults_load_without_file():
    cfg = load_config()
    assert isinstance(cfg, ZestConfig)
    assert cfg.mapping.resolution_m == pytest.approx(0.1)
    assert cfg.mapping.max_range_m == pytest.approx(10.0)


def test_shipped_default_yaml_matches_models():
    shipped = (REPO / "configs" / "default.yaml").read_text(encoding="utf-8")
    assert shipped == dump_config_yaml(), "regenerate with: zest config dump -o configs/default.yaml"


def test_shipped_profiles_load_and_change_only_their_keys():
    cfg = load_config(REPO / "configs" / "mast-camera.yaml")
    assert cfg.sim.camera.mount_xyz_m == pytest.approx((0.2, 0.0, 0.75))
    assert cfg.navigation.occluded_solid_use_labels and cfg.navigation.occluded_solid_min_top_m == 0.65
    assert cfg.navigation.uninferred_after_s is None  # measured without the last tier
    assert cfg.navigation.occupancy_lethal is None  # and with the planning value of the occupancy veto
    assert cfg.navigation.margins_from_inferred  # and margins from the hazard shadow's cells
    default = ZestConfig()
    assert cfg.replace(sim=default.sim, navigation=default.navigation) == default
    high = load_config(REPO / "configs" / "high-mast-camera.yaml")  # a camera twice the grass's height
    assert high.sim.camera.mount_xyz_m == pytest.approx((0.2, 0.0, 1.2))
    assert high.sim.camera.mount_rpy_rad == pytest.approx((0.0, 0.5, 0.0))
    assert high.navigation.occluded_solid_use_labels and high.navigation.occluded_solid_min_top_m == 0.65
    assert high.replace(sim=default.sim, navigation=default.navigation) == default
    assert high.sim.replace(camera=default.sim.camera) == default.sim
    cam, nav = default.sim.camera, default.navigation
    assert high.sim.camera.replace(mount_xyz_m=cam.mount_xyz_m, mount_rpy_rad=cam.mount_rpy_rad) == cam
    assert high.navigation.replace(occluded_solid_use_labels=nav.occluded_solid_use_labels,
                                   occluded_solid_min_top_m=nav.occluded_solid_min_top_m) == nav
    fast = load_config(REPO / "configs" / "high-mast-fast.yaml")  # the high mast, a faster speed factor, escapes
    assert fast.navigation.escape_after_s == 8.0
    assert fast.navigation.hazard_shadow_nearest and fast.navigation.unshadowed_shortcut_ratio == 1.3
    # the profile keeps session 37's and session 39's new defaults off, as it was measured
    assert fast.navigation.relaxed_shortcut_ratio == 0.0 and fast.navigation.hazard_prior_m == 0.0
    assert not fast.navigation.no_path_clock_progress and fast.navigation.margin_source_support == 0.0
    assert nav.no_path_clock_progress and nav.margin_source_support == 0.5 and nav.margin_source_support_flat_only
    fast_nav = fast.navigation.replace(escape_after_s=None, relaxed_shortcut_ratio=nav.relaxed_shortcut_ratio,
                                       hazard_prior_m=nav.hazard_prior_m,
                                       no_path_clock_progress=nav.no_path_clock_progress,
                                       margin_source_support=nav.margin_source_support)
    assert fast.replace(control=default.control, navigation=fast_nav) == high
    assert default.navigation.hazard_shadow_nearest and default.navigation.unshadowed_shortcut_ratio == 1.3
    assert fast.control.w2 == 1.0 and fast.control.n0 == -0.5
    assert fast.control.replace(w2=default.control.w2, n0=default.control.n0) == default.control
    slic = load_config(REPO / "configs" / "slic-segmentation.yaml")  # the paper's segmenter
    assert slic.segmentation.method == "slic" != default.segmentation.method
    assert slic.replace(segmentation=default.segmentation) == default


def test_dumped_yaml_round_trips(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(dump_config_yaml())
    assert load_config(path) == ZestConfig()


def test_invalid_value_names_field(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("mapping:\n  resolution_m: -0.5\n")
    with pytest.raises(ConfigError, match=r"mapping\.resolution_m"):
        load_config(path)


def test_unknown_key_is_rejected(tmp_path):
    path = tmp_path / "typo.yaml"
    path.write_text("mapping:\n  resolutoin_m: 0.2\n")
    with pytest.raises(ConfigError, match=r"mapping\.resolutoin_m.*unknown key"):
        load_config(path)


def test_malformed_yaml_and_missing_file(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("mapping: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(path)
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.yaml")


def test_partial_file_keeps_other_defaults(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("mapping:\n  resolution_m: 0.2\n")
    cfg = load_config(path)
    assert cfg.mapping.resolution_m == pytest.approx(0.2)
    assert cfg.mapping.max_range_m == pytest.approx(10.0)


def test_config_is_frozen():
    cfg = load_config()
    with pytest.raises(Exception):
        cfg.mapping.resolution_m = 0.3  # type: ignore[misc]
