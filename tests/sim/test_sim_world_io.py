"""World files (YAML + PNG): round trip, drawn files, and errors that name the problem."""

import numpy as np
import pytest
import yaml
from PIL import Image

from zestnav.sim.generators import make_world
from zestnav.sim.world import reachable
from zestnav.sim.world_io import WorldFileError, example_world, load_world, save_world


def write(tmp_path, doc, png=None, name="w.yaml"):
    if png is not None:
        Image.fromarray(png).save(tmp_path / "w.png")
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc) if isinstance(doc, dict) else doc)
    return p


def drawn_png():
    img = np.zeros((20, 40, 3), np.uint8)
    img[:] = (128, 128, 128)
    img[:, 20:22] = (255, 0, 0)  # a wall
    img[:5, 20:22] = (0, 0, 255)  # a mud gap at the TOP of the image (largest y)
    return img


DOC = {
    "name": "drawn", "resolution_m": 0.1, "origin_xy": [0.0, 0.0],
    "start": [0.5, 1.0, 0.0], "goal": {"x": 3.5, "y": 1.0, "radius_m": 0.3},
    "class_map": "w.png", "legend": {"#808080": "pavement", "#ff0000": "wall", "#0000ff": "mud"},
}


def test_round_trip(tmp_path):
    w = make_world("mud_trap", 1)
    p = save_world(w, tmp_path / "sub" / "m.yaml")
    w2 = load_world(p)
    assert np.array_equal(w.class_map, w2.class_map)
    assert np.allclose(w.start, w2.start) and np.allclose(w.goal, w2.goal)
    assert w2.name == w.name and w2.meta["seed"] == 1


def test_drawn_file_orientation_and_legend(tmp_path):
    w = load_world(write(tmp_path, DOC, drawn_png()))
    assert w.shape == (20, 40)
    assert w.class_at([2.05, 1.0]) == w.terrains.id_of("wall")
    assert w.class_at([2.05, 1.95]) == w.terrains.id_of("mud")  # top rows of the PNG = high y
    assert w.class_at([2.05, 0.05]) == w.terrains.id_of("wall")


def test_index_png_and_overrides(tmp_path):
    idx = np.full((10, 10), 1, np.uint8)
    idx[3, 3] = 4
    doc = {"resolution_m": 0.2, "start": [0.3, 0.3, 0.0], "goal": [1.5, 1.5, 0.3], "class_map": "w.png",
           "legend": {1: "gravel", 4: "tall_grass"}, "terrain_overrides": {"tall_grass": {"speed_factor": 0.25}}}
    w = load_world(write(tmp_path, doc, idx))
    assert w.terrains.by_name("tall_grass").speed_factor == 0.25
    assert w.class_map[6, 3] == w.terrains.id_of("tall_grass")  # row 3 from the top of 10 rows
    doc2 = dict(doc)
    del doc2["legend"]  # no legend: gray values are class ids
    w2 = load_world(write(tmp_path, doc2, idx))
    assert w2.class_map[6, 3] == 4 and w2.class_map[0, 0] == 1


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d.pop("goal"), r"missing key\(s\) \['goal'\]"),
        (lambda d: d.update(resolutoin=1), r"unknown key\(s\) \['resolutoin'\]"),
        (lambda d: d["legend"].update({"#0000ff": "lava"}), r"unknown terrain class 'lava'"),
        (lambda d: d["legend"].pop("#0000ff"), r"match no legend entry.*#0000ff"),
        (lambda d: d.update(class_map="nope.png"), r"nope\.png.*does not exist"),
        (lambda d: d.update(goal=[30.0, 1.0, 0.3]), r"goal: .*outside"),
        (lambda d: d.update(start=[1.0, 2.0]), r"start: expected 3 numbers"),
        (lambda d: d.update(resolution_m=-0.1), r"resolution_m must be a positive"),
        (lambda d: d["legend"].update({"red": "wall"}), r"legend key 'red'"),
        (lambda d: d.update(terrain_overrides={"mud": {"speed_factor": 7}}), r"mud.*speed_factor"),
    ],
)
def test_bad_files_name_the_problem(tmp_path, edit, match):
    doc = yaml.safe_load(yaml.safe_dump(DOC))
    edit(doc)
    with pytest.raises(WorldFileError, match=match):
        load_world(write(tmp_path, doc, drawn_png()))


def test_bad_files_syntax_missing_and_corrupt(tmp_path):
    with pytest.raises(WorldFileError, match="cannot read world file"):
        load_world(tmp_path / "absent.yaml")
    with pytest.raises(WorldFileError, match="not valid YAML"):
        load_world(write(tmp_path, "name: [unclosed\n"))
    (tmp_path / "w.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(WorldFileError, match="cannot read PNG"):
        load_world(write(tmp_path, DOC))
    with pytest.raises(WorldFileError, match="top level"):
        load_world(write(tmp_path, "- 1\n- 2\n"))


def test_shipped_example_world():
    w = example_world("courtyard")
    assert w.name == "courtyard" and w.size_m == pytest.approx((12.0, 8.0))
    assert w.terrains.by_name("tall_grass").speed_factor == 0.45  # the file's override
    assert reachable(w, 0.33)
    with pytest.raises(WorldFileError, match="available"):
        example_world("atlantis")
