"""Aggregation and output formats of ``zest bench nav`` on hand-made episode results."""

import csv
import io
import json

import pytest

from zestnav.config import ZestConfig
from zestnav.errors import InputError
from zestnav.navigation.bench import RESULT_KEYS, aggregate, run_benchmark, table_markdown, write_outputs
from zestnav.navigation.episode import EpisodeResult, episode_seeds
from zestnav.navigation.methods import get_method, method_names


def _r(scn, m, ep, outcome, t=10.0, length=5.0, q=3):
    return EpisodeResult(scenario=scn, method=m, episode=ep, seed=0, outcome=outcome, time_s=t, path_length_m=length,
                         n_queries=q, n_answers=q, tokens=100 * q, n_replans=2, n_plan_failures=0,
                         min_goal_distance_m=0.0, wall_s=1.0)


RESULTS = [
    _r("outdoor", "zest", 0, "success", t=10, length=8), _r("outdoor", "zest", 1, "success", t=20, length=12),
    _r("outdoor", "geometric", 0, "hazard", t=5, q=0), _r("outdoor", "geometric", 1, "collision", t=3, q=0),
    _r("indoor", "zest", 0, "timeout", t=120),
]


def test_aggregate_counts_outcomes_and_means():
    rows = aggregate(RESULTS)
    by = {(r["scenario"], r["method"]): r for r in rows}
    z = by[("outdoor", "zest")]
    assert (z["episodes"], z["successes"], z["collisions"], z["hazard_entries"], z["timeouts"]) == (2, 2, 0, 0, 0)
    assert z["mean_time_s"] == 15.0 and z["mean_path_length_m"] == 10.0 and z["mean_queries"] == 3.0
    assert z["mean_time_to_goal_s"] == 15.0
    assert z["success_ci95_high"] == 1.0 and z["success_ci95_low"] == pytest.approx(2 / (2 + 1.959964 ** 2), abs=1e-4)
    g = by[("outdoor", "geometric")]
    assert (g["successes"], g["collisions"], g["hazard_entries"]) == (0, 1, 1)
    assert g["mean_time_to_goal_s"] is None
    assert by[("indoor", "zest")]["timeouts"] == 1
    for r in rows:
        assert set(RESULT_KEYS) <= set(r)


def test_table_markdown_is_the_papers_table():
    md = table_markdown(aggregate(RESULTS))
    lines = md.splitlines()
    assert lines[0] == "| method | outdoor | indoor |"
    assert "| zest | 2/2 | 0/1 |" in lines
    assert "| geometric | 0/2 | - |" in lines


def test_write_outputs_json_csv(tmp_path):
    meta = {"seed": 0}
    rows, md = write_outputs(RESULTS, ZestConfig(), meta, tmp_path / "out", tmp_path / "r.json")
    doc = json.loads((tmp_path / "r.json").read_text())
    assert set(doc) >= {"results", "config"}
    assert [r["method"] for r in doc["results"]] == ["zest", "geometric", "zest"]
    for r in doc["results"]:
        assert set(RESULT_KEYS) <= set(r)
    assert doc["config"]["seed"] == 0 and "navigation" in doc["config"]["zest"]
    assert (tmp_path / "out" / "table.md").read_text() == md
    rows_csv = list(csv.DictReader(io.StringIO((tmp_path / "out" / "results.csv").read_text())))
    assert len(rows_csv) == 3 and rows_csv[0]["successes"] == "2"
    eps = list(csv.DictReader(io.StringIO((tmp_path / "out" / "episodes.csv").read_text())))
    assert len(eps) == len(RESULTS) and eps[2]["outcome"] == "hazard"


def test_episodes_csv_takes_every_records_fields_and_flattens_the_status_times():
    import dataclasses

    from zestnav.navigation.bench import episodes_csv

    plain = _r("outdoor", "zest", 0, "success")
    hazard = dataclasses.replace(_r("outdoor", "zest", 1, "hazard"), hazard_terrain="mud",
                                 status_s={"tracking": 4.0, "looking": 1.0}, tier_s={"strict": 5.0})
    stall = dataclasses.replace(_r("outdoor", "zest", 2, "timeout"), stalled=True, status_s={"no_path": 40.0},
                                tier_s={"strict": 40.0})
    rows = list(csv.DictReader(io.StringIO(episodes_csv([plain, hazard, stall]))))
    assert len(rows) == 3
    assert rows[0]["hazard_terrain"] == "" and rows[1]["hazard_terrain"] == "mud" and rows[2]["stalled"] == "True"
    assert rows[1]["status_s.tracking"] == "4.0" and rows[1]["status_s.no_path"] == ""
    assert rows[2]["status_s.no_path"] == "40.0" and rows[2]["tier_s.strict"] == "40.0"


def test_episode_seeds_are_stable_and_distinct():
    a = episode_seeds(0, "outdoor", 0)
    assert a == episode_seeds(0, "outdoor", 0)
    assert a != episode_seeds(0, "outdoor", 1)
    assert a != episode_seeds(0, "indoor", 0)
    assert a != episode_seeds(1, "outdoor", 0)
    assert len(set(a.values())) == len(a)
    # fixed value: the same on any machine (SeedSequence + CRC32, no Python hash)
    assert a["world"] == 2967417547 and a["nav"] == 2450088685


def test_noise_replicate_keeps_the_world_and_redraws_every_other_stream():
    a = episode_seeds(0, "outdoor", 0)
    assert episode_seeds(0, "outdoor", 0, 0) == a  # 0: the seeds of every earlier run
    r1, r2 = episode_seeds(0, "outdoor", 0, 1), episode_seeds(0, "outdoor", 0, 2)
    assert r1["world"] == r2["world"] == a["world"]
    for k in ("lidar", "oracle", "path_oracle", "nav"):
        assert len({a[k], r1[k], r2[k]}) == 3, k
    assert r1 == episode_seeds(0, "outdoor", 0, 1)  # stable
    assert r1["nav"] != episode_seeds(0, "outdoor", 1, 1)["nav"]  # and distinct per episode
    for bad in (-1, 1.5, True):
        with pytest.raises(InputError, match="noise_replicate"):
            episode_seeds(0, "outdoor", 0, bad)
    with pytest.raises(InputError, match="noise_replicate"):
        run_benchmark(["easy"], ["zest"], 1, noise_replicate=-1)


def test_methods_registry():
    assert method_names()[:4] == ["zest", "geometric", "convoi", "ground_truth"]
    assert not get_method("zest_no_count").count_cost
    assert not get_method("zest_no_speed").speed_conditioning
    assert get_method("zest_last_value").fusion == "last_value"
    assert get_method("convoi").uses_oracle and not get_method("geometric").uses_oracle
    with pytest.raises(InputError, match="unknown method"):
        get_method("nomad")


def test_run_benchmark_rejects_bad_arguments():
    with pytest.raises(InputError, match="scenario"):
        run_benchmark(["moon"], ["zest"], 1)
    with pytest.raises(InputError, match="method"):
        run_benchmark(["outdoor"], ["nomad"], 1)
    with pytest.raises(InputError, match="episodes"):
        run_benchmark(["outdoor"], ["zest"], 0)
