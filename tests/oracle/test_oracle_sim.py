"""SimulatedOracle: ground truth from majority classes, error model, determinism, latency model."""

from __future__ import annotations

import numpy as np
import pytest

from zestnav.errors import InputError
from zestnav.oracle import (
    OracleConfig,
    OracleRequest,
    SimulatedOracle,
    latency_stats,
    parse_traversability,
    region_class_stats,
    region_truth,
    sample_latencies,
)
from zestnav.oracle.config import SimOracleConfig

from .conftest import CLASS_TABLE


def _exact_cfg(**sim):
    base = dict(noise_std=0.0, missing_prob=0.0, malformed_prob=0.0)
    base.update(sim)
    return OracleConfig(sim=SimOracleConfig(**base))


def test_region_class_stats_majority(scene):
    _, labels, classes = scene
    maj, share, cls, shares = region_class_stats(labels, classes, 4)
    assert list(maj) == [0, 1, 2, 1] or list(maj) == [0, 1, 2, 2]
    np.testing.assert_allclose(share[:3], 1.0)
    np.testing.assert_allclose(shares.sum(axis=1), 1.0)
    assert list(cls) == [0, 1, 2]


def test_region_truth_pure_and_mixed(scene):
    _, labels, classes = scene
    mean, std, bias = region_truth(labels, classes, 4, CLASS_TABLE, min_region_fraction=0.6)
    np.testing.assert_allclose(mean[:3], [1.0, 0.5, 0.0])
    # region 4 is half grass (0.5) half obstacle (0.0) -> mixture mean 0.25
    assert mean[3] == pytest.approx(0.25)
    assert std[3] > 0.2  # mixture spread
    mean_maj, _, _ = region_truth(labels, classes, 4, CLASS_TABLE, min_region_fraction=0.5)
    assert mean_maj[3] in (0.5, 0.0)


def test_unknown_class_gives_nan(scene):
    _, labels, classes = scene
    mean, _, _ = region_truth(labels, classes, 4, {0: (1.0, 0.0)})
    assert mean[0] == 1.0 and np.isnan(mean[1:]).all()


def test_noise_free_answers_equal_truth(request_factory):
    oracle = SimulatedOracle({0: (1.0, 0.0), 1: (0.5, 0.0), 2: (0.0, 0.0)}, _exact_cfg(min_region_fraction=0.0))
    (ans,) = oracle.query(request_factory())
    np.testing.assert_allclose(ans.values[:3], [1.0, 0.5, 0.0])
    assert ans.error is None and ans.model == "sim" and ans.prompt_tokens is None
    # the text is what a model would write, and it parses to the same values
    np.testing.assert_allclose(parse_traversability(ans.raw_text, 4), ans.values)


def test_bias_and_class_bias(request_factory):
    oracle = SimulatedOracle(
        {0: (0.8, 0.0), 1: (0.5, 0.0), 2: (0.2, 0.0)},
        _exact_cfg(bias=0.1, class_bias={1: -0.3}, min_region_fraction=0.0),
    )
    (ans,) = oracle.query(request_factory())
    np.testing.assert_allclose(ans.values[:3], [0.9, 0.3, 0.3])


def test_deterministic_by_request_id(request_factory):
    cfg = OracleConfig(samples_per_query=3)
    a = SimulatedOracle(CLASS_TABLE, cfg, seed=7).query(request_factory("img-1"))
    b = SimulatedOracle(CLASS_TABLE, cfg, seed=7).query(request_factory("img-1"))
    c = SimulatedOracle(CLASS_TABLE, cfg, seed=8).query(request_factory("img-1"))
    d = SimulatedOracle(CLASS_TABLE, cfg, seed=7).query(request_factory("img-2"))
    assert len(a) == 3 and [x.sample_index for x in a] == [0, 1, 2]
    for x, y in zip(a, b):
        assert x.raw_text == y.raw_text and x.latency_s == y.latency_s
    assert [x.raw_text for x in a] != [x.raw_text for x in c]
    assert [x.raw_text for x in a] != [x.raw_text for x in d]
    assert len({x.raw_text for x in a}) > 1  # samples differ


def test_noise_statistics(request_factory):
    cfg = _exact_cfg(noise_std=0.1)
    oracle = SimulatedOracle({0: (0.5, 0.0), 1: (0.5, 0.0), 2: (0.5, 0.0)}, cfg, seed=1)
    vals = np.array([oracle.query(request_factory(f"r{i}"))[0].values for i in range(300)])
    assert abs(np.nanmean(vals) - 0.5) < 0.02
    assert 0.08 < np.nanstd(vals) < 0.12


def test_missing_and_malformed_rates(request_factory):
    cfg = OracleConfig(sim=SimOracleConfig(missing_prob=0.2, malformed_prob=0.3))
    oracle = SimulatedOracle(CLASS_TABLE, cfg, seed=3)
    answers = [oracle.query(request_factory(f"r{i}"))[0] for i in range(400)]
    flawed = sum(a.error is not None for a in answers) / len(answers)
    assert 0.3 < flawed < 0.85  # malformed (~30 %) plus answers with a None (~59 % have >= 1 of 4)
    all_nan = sum(np.isnan(a.values).all() for a in answers) / len(answers)
    assert 0.05 < all_nan < 0.3  # refusals / prose-only / words among the malformed
    for a in answers:
        finite = a.values[np.isfinite(a.values)]
        assert ((finite >= 0) & (finite <= 1)).all()


def test_strict_policy_fails_whole_answer(request_factory):
    cfg = OracleConfig(parse_policy="strict", sim=SimOracleConfig(missing_prob=0.5, malformed_prob=0.0))
    answers = [SimulatedOracle(CLASS_TABLE, cfg, seed=2).query(request_factory(f"r{i}"))[0] for i in range(40)]
    failed = [a for a in answers if a.error is not None]
    assert failed and all(np.isnan(a.values).all() and a.error.startswith("strict") for a in failed)


def test_requires_class_image(scene):
    image, labels, _ = scene
    req = OracleRequest(image=image, labels=labels, n_regions=4)
    with pytest.raises(InputError, match="class_image"):
        SimulatedOracle(CLASS_TABLE).query(req)


def test_bad_class_table():
    with pytest.raises(InputError):
        SimulatedOracle({0: (1.5, 0.0)})
    with pytest.raises(InputError):
        SimulatedOracle({"grass": (0.5, 0.0)})  # type: ignore[dict-item]
    with pytest.raises(InputError):
        SimulatedOracle({0: 0.5})  # type: ignore[dict-item]


def test_latency_model_matches_paper_description():
    lat = sample_latencies(20000, np.random.default_rng(0))
    stats = latency_stats(lat)
    assert stats["max_s"] <= 5.0 and stats["min_s"] >= 0.3
    assert stats["share_1_to_2p5_s"] > 0.75  # "majority of the queries take about 1-2.5 s"
    assert (lat > 3.0).mean() > 0.01  # occasional outliers
    assert 1.3 < stats["p50_s"] < 2.0


def test_request_validation(scene):
    image, labels, classes = scene
    with pytest.raises(InputError, match="labels"):
        OracleRequest(image=image, labels=labels[:-1], n_regions=4)
    with pytest.raises(InputError, match="0..n_regions"):
        OracleRequest(image=image, labels=labels, n_regions=3)
    with pytest.raises(InputError, match="uint8"):
        OracleRequest(image=image.astype(float), labels=labels, n_regions=4)
    with pytest.raises(InputError, match="class_image"):
        OracleRequest(image=image, labels=labels, n_regions=4, class_image=classes[:, :-1])
    rgba = np.dstack([image, np.full(image.shape[:2], 255, np.uint8)])
    assert OracleRequest(image=rgba, labels=labels, n_regions=4).image.shape == image.shape
    gray = image[:, :, 0]
    assert OracleRequest(image=gray, labels=labels, n_regions=4).image.shape == image.shape


def test_region_class_stats_general_ids_path(scene):
    """Negative / large class ids take the sorting path and give the same shares."""
    _, labels, classes = scene
    a = region_class_stats(labels, classes, 4)
    b = region_class_stats(labels, classes * 10_000 - 5, 4)
    np.testing.assert_array_equal(a[0] * 10_000 - 5, b[0])
    np.testing.assert_allclose(a[3], b[3])
