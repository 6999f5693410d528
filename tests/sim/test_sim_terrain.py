"""Terrain classes: the built-in file, validation errors that name the field."""

import pytest
import yaml

from zestnav.errors import ConfigError
from zestnav.sim.terrain import default_terrains, load_terrains, parse_terrains, terrain_from_dict

GOOD = {"id": 3, "name": "sand", "color": [200, 190, 150], "height_m": 0.0,
        "traversability": {"mean": 0.7, "std": 0.1}}


def test_builtin_classes_have_the_issue_semantics():
    T = default_terrains()
    for name in ("pavement", "floor", "short_grass", "tall_grass", "gravel", "mud", "water", "rock",
                 "tree_trunk", "wall", "boxes"):
        assert name in T.names
    tall = T.by_name("tall_grass")
    assert tall.height_m == pytest.approx(0.6) and not tall.solid and not tall.hazard
    assert 0 < tall.speed_factor < 1
    for flat_hazard in ("mud", "water"):
        t = T.by_name(flat_hazard)
        assert t.hazard and t.height_m == 0 and not t.solid
    for solid in ("rock", "tree_trunk", "wall", "boxes"):
        assert T.by_name(solid).solid and T.by_name(solid).height_m > 0.3
    assert 0 not in T  # 0 is reserved for sky / nothing
    assert T.by_name("pavement").trav_mean > T.by_name("tall_grass").trav_mean > T.by_name("mud").trav_mean


def test_minimal_entry_defaults():
    t = terrain_from_dict(GOOD)
    assert t.speed_factor == 1.0 and not t.hazard and not t.solid and t.texture == (0.0, 1.0)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"id": 0}, r"\.id"),
        ({"color": [1, 2]}, r"\(sand\)\.color"),
        ({"traversability": {"mean": 1.5, "std": 0.1}}, r"traversability\.mean"),
        ({"height_m": -1}, r"height_m"),
        ({"speed_factor": 0.0}, r"speed_factor"),
        ({"hazard": "yes"}, r"hazard"),
        ({"colour": [1, 2, 3]}, r"unknown key"),
    ],
)
def test_bad_entry_names_the_field(change, match):
    with pytest.raises(ConfigError, match=match):
        terrain_from_dict({**GOOD, **change}, "f.yaml: classes[0]")


def test_missing_key_and_duplicates(tmp_path):
    bad = dict(GOOD)
    del bad["traversability"]
    with pytest.raises(ConfigError, match=r"missing key.*traversability"):
        parse_terrains({"classes": [bad]})
    with pytest.raises(ConfigError, match="duplicate id 3"):
        parse_terrains({"classes": [GOOD, {**GOOD, "name": "other"}]})
    p = tmp_path / "t.yaml"
    p.write_text("classes: [{id: 1, name: a\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_terrains(p)
    with pytest.raises(ConfigError, match="cannot read"):
        load_terrains(tmp_path / "missing.yaml")


def test_file_round_trip_and_overrides(tmp_path):
    T = default_terrains()
    p = tmp_path / "t.yaml"
    p.write_text(yaml.safe_dump({"version": 1, "classes": T.to_dicts()}))
    assert load_terrains(p) == T
    T2 = T.with_overrides({"tall_grass": {"speed_factor": 0.3}})
    assert T2.by_name("tall_grass").speed_factor == 0.3 and T.by_name("tall_grass").speed_factor != 0.3
    with pytest.raises(ConfigError, match="unknown terrain class 'lava'"):
        T.with_overrides({"lava": {"speed_factor": 0.3}})
    with pytest.raises(ConfigError, match="cannot be overridden"):
        T.with_overrides({"mud": {"id": 40}})
