"""Robot profile loading, prompt layout, image encoding, label_image and the overlay."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from zestnav.errors import ConfigError, InputError
from zestnav.oracle import OracleConfig, SimulatedOracle, build_prompt, default_profile, encode_image, load_profile
from zestnav.oracle.config import ImageEncodingConfig
from zestnav.oracle.labeling import combine_samples, label_image, traversability_colors, traversability_overlay
from zestnav.oracle.types import OracleAnswer

from .conftest import CLASS_TABLE


def test_default_profile_is_a_small_skid_steer():
    p = default_profile()
    assert p.mobility.drive == "skid-steer" and p.size.length_m < 1.0
    values = {t.name: t.value for t in p.reference_terrains}
    assert values["flat pavement"] == 1.0 and values["obstacle"] == 0.0 and values["water"] == 0.0
    assert {"short grass", "tall grass", "gravel", "mud"} <= set(values)
    assert all(0.0 <= v <= 1.0 for v in values.values())


def test_prompt_layout():
    text = build_prompt(default_profile(), 1)
    assert "1 numbered region," in text and "exactly 1 numbers" in text
    assert "flat pavement (asphalt, concrete, indoor floor): 1.0" in text
    assert "obstacle" in text and ": 0.0" in text
    with pytest.raises(InputError):
        build_prompt(default_profile(), 0)


def test_profile_errors_name_the_field(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_profile(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: R\nsize: {length_m: 1, width_m: 1, height_m: 1}\nground_clearance_m: 0.1\n"
                   "mobility: {max_step_m: 0.1, max_slope_deg: 10}\nreference_terrains:\n"
                   "  - {name: lava, value: 1.5}\n")
    with pytest.raises(ConfigError, match=r"reference_terrains\.0\.value"):
        load_profile(bad)
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_profile(bad)
    bad.write_text("- a list\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_profile(bad)


def test_custom_profile_in_prompt(tmp_path):
    path = tmp_path / "rover.yaml"
    path.write_text("name: MarsRover\nsize: {length_m: 3, width_m: 2.7, height_m: 2.2}\nground_clearance_m: 0.6\n"
                    "mobility: {drive: rocker-bogie, max_step_m: 0.4, max_slope_deg: 30}\n"
                    "reference_terrains:\n  - {name: regolith, value: 0.9}\n  - {name: boulder, value: 0.0}\n")
    text = build_prompt(load_profile(path), 5)
    assert "MarsRover" in text and "rocker-bogie" in text and "0.6 m" in text and "regolith" in text


@pytest.mark.parametrize("shape", [(30, 40, 3), (30, 40, 4), (30, 40), (7, 3000, 3)])
def test_encode_image_formats_and_sizes(shape):
    img = np.random.default_rng(0).integers(0, 255, shape, dtype=np.uint8)
    data = encode_image(img, ImageEncodingConfig(format="png", longest_side_px=1024))
    dec = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert dec.ndim == 3 and dec.shape[2] == 3
    assert max(dec.shape[:2]) == min(1024, max(shape[:2]))
    if max(shape[:2]) <= 1024:  # lossless and not resized: identical pixels (RGB order kept)
        rgb = img if img.ndim == 2 else img[:, :, :3]
        rgb = np.repeat(rgb[:, :, None], 3, 2) if rgb.ndim == 2 else rgb
        np.testing.assert_array_equal(cv2.cvtColor(dec, cv2.COLOR_BGR2RGB), rgb)
    with pytest.raises(InputError):
        encode_image(img.astype(np.float32))


class StripeSegmenter:
    name = "stripes"

    def __init__(self, labels):
        self.labels = labels

    def segment(self, image):
        return self.labels


def test_label_image_and_overlay(scene):
    image, labels, classes = scene
    oracle = SimulatedOracle({0: (1.0, 0.0), 1: (0.5, 0.0), 2: (0.0, 0.0)},
                             OracleConfig(samples_per_query=2).replace(
                                 sim={"noise_std": 0.0, "missing_prob": 0.0, "malformed_prob": 0.0}))
    res = label_image(image, StripeSegmenter(labels), oracle, class_image=classes)
    assert res.n_regions == 4 and res.marked.shape == image.shape and len(res.answers) == 2
    np.testing.assert_allclose(res.values[:3], [1.0, 0.5, 0.0])
    assert not np.array_equal(res.marked, image)  # numbers were drawn
    over = traversability_overlay(image, labels, np.array([1.0, 0.5, 0.0, np.nan]), legend=False)
    assert over.shape == image.shape
    # pavement region tinted green-ish, obstacle red-ish, missing grey-ish
    inner = (slice(5, 25),)
    g = over[inner[0], 3:7].reshape(-1, 3).mean(0)
    r = over[inner[0], 23:27].reshape(-1, 3).mean(0)
    base_g = image[inner[0], 3:7].reshape(-1, 3).mean(0)
    assert g[1] - base_g[1] > r[1] - image[inner[0], 23:27].reshape(-1, 3).mean(0)[1]
    with_legend = traversability_overlay(image, labels, np.array([1.0, 0.5, 0.0, np.nan]))
    assert with_legend.shape[0] > image.shape[0]
    with pytest.raises(InputError):
        traversability_overlay(image, labels, np.array([1.0, 0.5]))
    with pytest.raises(InputError):
        label_image(image, StripeSegmenter(labels), oracle, class_image=classes[:, :-1])


def test_colors_and_combine():
    c = traversability_colors(np.array([0.0, 0.5, 1.0, np.nan]))
    assert c[0, 0] > c[0, 1] and c[2, 1] > c[2, 0] and tuple(c[3]) == (128, 128, 128)
    a = OracleAnswer(values=np.array([0.2, np.nan, np.nan]), raw_text="", model="m", latency_s=1.0)
    b = OracleAnswer(values=np.array([0.4, 0.6, np.nan]), raw_text="", model="m", latency_s=1.0)
    np.testing.assert_allclose(combine_samples([a, b], 3), [0.3, 0.6, np.nan], equal_nan=True)
    assert np.isnan(combine_samples([], 2)).all()


def test_class_table_fixture_is_valid():
    oracle = SimulatedOracle(CLASS_TABLE)
    assert oracle.name == "sim" and oracle.class_traversability == CLASS_TABLE
