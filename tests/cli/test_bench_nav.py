"""``zest bench nav`` end to end on a tiny run: valid JSON with the documented keys, worker-independent."""

import json

import pytest
from typer.testing import CliRunner

from zestnav.cli.main import app
from zestnav.navigation.bench import RESULT_KEYS, run_benchmark


def test_bench_nav_tiny_run_writes_documented_json(tmp_path, capsys):
    out = tmp_path / "out"
    jp = tmp_path / "nav.json"
    res = CliRunner().invoke(app, ["bench", "nav", "--scenarios", "easy", "--methods", "geometric,ground_truth",
                                   "--episodes", "1", "--seed", "3", "--workers", "2", "--out", str(out),
                                   "--json", str(jp), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "| method | easy |" in res.output
    doc = json.loads(jp.read_text())
    assert set(doc) >= {"results", "config"}
    assert [(r["scenario"], r["method"]) for r in doc["results"]] == [("easy", "geometric"), ("easy", "ground_truth")]
    for r in doc["results"]:
        assert set(RESULT_KEYS) <= set(r)
        assert r["episodes"] == 1
        assert r["successes"] + r["collisions"] + r["hazard_entries"] + r["timeouts"] == 1
        assert isinstance(r["mean_path_length_m"], float) and r["mean_path_length_m"] > 0
    assert doc["config"]["seed"] == 3 and doc["config"]["episodes"] == 1
    for name in ("table.md", "results.csv", "episodes.csv", "results.json"):
        assert (out / name).is_file()
    # the pool gives the same results as one process: nothing depends on scheduling or the machine
    capsys.readouterr()
    local = run_benchmark(["easy"], ["geometric", "ground_truth"], 1, 3, workers=1, progress=True)
    assert [r.to_dict() for r in local] == doc["episodes"]
    # stdout is no terminal here (a log file, CI): progress comes as one plain line per finished episode
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("bench nav ")]
    assert [x.split()[2] for x in lines] == ["1/2", "2/2"]
    assert "easy/geometric#0: " in lines[0] and lines[1].endswith("ok)")


def test_bench_nav_noise_replicate_plays_the_same_world_with_other_noise(tmp_path):
    # the geometric baseline on the easy world: replicate 1 redraws the LiDAR and planner noise (other
    # replans, another path), on the same world; the episodes carry the replicate and compare pairs them
    runs = {}
    for rep in (0, 1):
        jp = tmp_path / f"r{rep}.json"
        args = ["bench", "nav", "--scenarios", "easy", "--methods", "geometric", "--episodes", "1", "--seed", "3",
                "--json", str(jp), "--no-progress"] + (["--noise-replicate", "1"] if rep else [])
        res = CliRunner().invoke(app, args)
        assert res.exit_code == 0, res.output
        runs[rep] = json.loads(jp.read_text())
    e0, e1 = runs[0]["episodes"][0], runs[1]["episodes"][0]
    assert "noise_replicate" not in e0 and "noise_replicate" not in runs[0]["config"]
    assert e1["noise_replicate"] == 1 and runs[1]["config"]["noise_replicate"] == 1
    assert (e0["scenario"], e0["episode"], e0["seed"]) == (e1["scenario"], e1["episode"], e1["seed"])
    assert e0["path_length_m"] != e1["path_length_m"]  # other noise, another drive
    res = CliRunner().invoke(app, ["bench", "compare", "-b", str(tmp_path / "r0.json"),
                                   "-n", str(tmp_path / "r1.json")])
    assert res.exit_code == 0, res.output
    assert "| easy | geometric | 1 |" in res.output
    # both replicates as the base: one world with two episodes, paired with the new run's one (sign-flip test)
    res = CliRunner().invoke(app, ["bench", "compare", "-b", str(tmp_path / "r*.json"), "-n", str(tmp_path / "r1.json"),
                                   "--json", str(tmp_path / "cmp.json")])
    assert res.exit_code == 0, res.output
    assert "| scenario | method | worlds |" in res.output and "| easy | geometric | 1 |" in res.output
    cmp = json.loads((tmp_path / "cmp.json").read_text())
    assert cmp["replicated"] is True and cmp["total"]["base_episodes"] == 2 and cmp["total"]["new_episodes"] == 1
    res = CliRunner().invoke(app, ["bench", "nav", "--scenarios", "easy", "--episodes", "1", "--noise-replicate", "-1",
                                   "--no-progress"])
    assert res.exit_code == 2


def test_bench_nav_rejects_unknown_method(tmp_path):
    res = CliRunner().invoke(app, ["bench", "nav", "--scenarios", "easy", "--methods", "nomad", "--episodes", "1",
                                   "--no-progress"])
    assert res.exit_code == 2
    assert "unknown method" in res.output


def _doc(outcomes, seed=0):
    eps = [{"scenario": "easy", "method": "zest", "episode": i, "seed": seed, "outcome": o, "time_s": 10.0,
            "path_length_m": 5.0, "n_queries": 3, "n_answers": 3, "tokens": 300, "n_replans": 1,
            "n_plan_failures": 0, "min_goal_distance_m": 0.0, "message": ""} for i, o in enumerate(outcomes)]
    return json.dumps({"results": [], "episodes": eps, "config": {"seed": seed}})


def test_bench_table_pools_seeds_and_compare_pairs_episodes(tmp_path):
    a0, a1, b0 = tmp_path / "a0.json", tmp_path / "a1.json", tmp_path / "b0.json"
    a0.write_text(_doc(["success", "timeout", "hazard"], seed=0))
    a1.write_text(_doc(["success", "success", "success"], seed=1))
    b0.write_text(_doc(["success", "success", "collision"], seed=0))
    res = CliRunner().invoke(app, ["bench", "table", str(a0), str(a1), "--out", str(tmp_path / "t.md")])
    assert res.exit_code == 0, res.output
    assert "| zest | 4/6 |" in res.output
    assert "| easy | zest | 4/6 | 30-90 % | 0 | 1 | 1 |" in res.output  # Wilson 95 %: 0.300-0.903
    assert (tmp_path / "t.md").read_text() == res.output
    res = CliRunner().invoke(app, ["bench", "compare", "--base", str(a0), "--base", str(a1), "--new", str(b0),
                                   "--json", str(tmp_path / "c.json")])
    assert res.exit_code == 0, res.output
    assert "| easy | zest | 3 | 1 (" in res.output and "3 only in the base run" in res.output
    assert "easy/zest seed 0 #1: timeout → success" in res.output
    cmp = json.loads((tmp_path / "c.json").read_text())
    assert (cmp["total"]["gained"], cmp["total"]["lost"], cmp["total"]["new_collision"]) == (1, 0, 1)
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    res = CliRunner().invoke(app, ["bench", "compare", "--base", str(bad), "--new", str(b0)])
    assert res.exit_code == 2 and "no 'episodes' list" in res.output
    res = CliRunner().invoke(app, ["bench", "table", str(tmp_path / "none.json")])
    assert res.exit_code == 2 and "cannot read" in res.output
    # a quoted glob pattern takes every file it matches (the base seeds 0 and 1 in one flag)
    res = CliRunner().invoke(app, ["bench", "compare", "--base", str(tmp_path / "a*.json"), "--new", str(b0)])
    assert res.exit_code == 0 and "3 only in the base run" in res.output
    res = CliRunner().invoke(app, ["bench", "table", str(tmp_path / "a*.json")])
    assert res.exit_code == 0 and "| zest | 4/6 |" in res.output  # a0 and a1 pooled
    res = CliRunner().invoke(app, ["bench", "compare", "--base", str(tmp_path / "z*.json"), "--new", str(b0)])
    assert res.exit_code == 2 and "matches no file" in res.output
    # --pair-methods: the new run's method against another of the base run, on the same worlds
    c0 = tmp_path / "c0.json"
    c0.write_text(_doc(["success", "success", "collision"], seed=0).replace('"zest"', '"zest_gt_masks"'))
    res = CliRunner().invoke(app, ["bench", "compare", "--base", str(a0), "--new", str(c0)])
    assert res.exit_code == 2 and "no episode of the base run" in res.output
    res = CliRunner().invoke(app, ["bench", "compare", "--base", str(a0), "--new", str(c0),
                                   "--pair-methods", "zest_gt_masks=zest"])
    assert res.exit_code == 0 and "| easy | zest → zest_gt_masks | 3 |" in res.output, res.output
    res = CliRunner().invoke(app, ["bench", "compare", "--base", str(a0), "--new", str(c0), "--pair-methods", "zest"])
    assert res.exit_code == 2 and "expected NEW=BASE" in res.output


def test_bench_replicates_reports_always_never_and_chance(tmp_path):
    r0, r1 = tmp_path / "r0.json", tmp_path / "r1.json"
    r0.write_text(_doc(["success", "timeout", "hazard"]))
    doc = json.loads(_doc(["success", "success", "timeout"]))
    for e in doc["episodes"]:
        e["noise_replicate"] = 1
    r1.write_text(json.dumps(doc))
    jp = tmp_path / "rep.json"
    res = CliRunner().invoke(app, ["bench", "replicates", str(tmp_path / "r*.json"), "--json", str(jp)])
    assert res.exit_code == 0, res.output
    # #0 always, #1 mixed, #2 never; two runs disagree on 1 of 3 worlds
    assert "| easy | zest | 3 | 2 | 3/6 (19-81 %) | 1 | 1 | 1 | 33.3 % |" in res.output
    assert "- easy/zest seed 0 #1: 0: timeout, 1: success" in res.output
    assert json.loads(jp.read_text())["rows"][0]["mixed"] == 1
    res = CliRunner().invoke(app, ["bench", "replicates", str(r0), str(r0)])
    assert res.exit_code == 2 and "also appears" in res.output


def test_bench_failures_splits_the_failures_by_cause(tmp_path):
    doc = json.loads(_doc(["success", "hazard", "timeout", "timeout"]))
    eps = doc["episodes"]
    eps[1]["message"] = "stuck in mud at (3.00, 1.00), t=9.0s"
    eps[2]["message"], eps[2]["min_goal_distance_m"] = "no progress for 40s at t=60.0s", 4.0
    eps[3]["message"], eps[3]["min_goal_distance_m"] = "goal not reached in 120s", 2.0
    f, jp = tmp_path / "run.json", tmp_path / "failures.json"
    f.write_text(json.dumps(doc))
    res = CliRunner().invoke(app, ["bench", "failures", str(f), "--json", str(jp)])
    assert res.exit_code == 0, res.output
    assert "| easy | zest | 4 | 1 | 1 | 1 | 1 |" in res.output
    assert json.loads(jp.read_text())["total"]["failures"] == {"hazard: mud": 1, "stall": 1,
                                                               "time limit, near the goal": 1}
    # with --near-m 1 the last one ran out of time far from the goal
    res = CliRunner().invoke(app, ["bench", "failures", str(f), "--near-m", "1"])
    assert res.exit_code == 0 and "time limit, far from the goal" in res.output
    res = CliRunner().invoke(app, ["bench", "failures", str(f), "--near-m", "0"])
    assert res.exit_code == 2 and "near_m" in res.output
    res = CliRunner().invoke(app, ["bench", "failures", str(tmp_path / "none.json")])
    assert res.exit_code == 2 and "cannot read" in res.output


def test_bench_time_reads_the_status_times_of_a_real_run(tmp_path):
    jp = tmp_path / "run.json"
    res = CliRunner().invoke(app, ["bench", "nav", "--scenarios", "easy", "--methods", "zest", "--episodes", "1",
                                   "--seed", "0", "--json", str(jp), "--no-progress"])
    assert res.exit_code == 0, res.output
    ep = json.loads(jp.read_text())["episodes"][0]
    assert sum(ep["status_s"].values()) == pytest.approx(ep["time_s"], abs=0.2)
    out = tmp_path / "time.json"
    res = CliRunner().invoke(app, ["bench", "time", str(jp), "--json", str(out)])
    assert res.exit_code == 0, res.output
    summary = json.loads(out.read_text())
    assert summary["rows"][0]["episodes"] == 1 and "tracking" in summary["statuses"]
    assert sum(summary["rows"][0]["status_share"].values()) == pytest.approx(1.0)
    assert "| easy | zest |" in res.output and "tier strict" in res.output
    old = tmp_path / "old.json"
    old.write_text(_doc(["success"]))  # records without the times
    res = CliRunner().invoke(app, ["bench", "time", str(old)])
    assert res.exit_code == 2 and "before session 39" in res.output


def test_bench_budget_reads_shorter_budgets_from_a_long_run(tmp_path):
    # a real run of the easy world with a 60 s limit: the 60 s budget gives its outcome, a shorter one
    # before its success time none, and budgets beyond the limit are refused
    cfg = tmp_path / "long.yaml"
    cfg.write_text("sim:\n  episode_timeout_s: 60.0\n")
    jp = tmp_path / "run.json"
    res = CliRunner().invoke(app, ["bench", "nav", "--scenarios", "easy", "--methods", "ground_truth",
                                   "--episodes", "1", "--seed", "0", "--config", str(cfg), "--json", str(jp),
                                   "--no-progress"])
    assert res.exit_code == 0, res.output
    (ep,) = json.loads(jp.read_text())["episodes"]
    assert ep["outcome"] == "success" and ep["time_s"] < 60.0
    early = max(1.0, round(ep["time_s"] - 2.0))
    res = CliRunner().invoke(app, ["bench", "budget", str(jp), "--budgets", f"{early},60", "--figure",
                                   str(tmp_path / "budget.png"), "--json", str(tmp_path / "budget.json")])
    assert res.exit_code == 0, res.output
    assert "| easy | ground_truth | 0/1 (0 %) | 1/1 (100 %) |" in res.output
    assert (tmp_path / "budget.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((tmp_path / "budget.json").read_text())["timeout_s"] == 60.0
    res = CliRunner().invoke(app, ["bench", "budget", str(jp)])  # default budgets: 30 s steps up to the limit
    assert res.exit_code == 0 and "| 30 s | 60 s |" in res.output
    res = CliRunner().invoke(app, ["bench", "budget", str(jp), "--budgets", "90"])
    assert res.exit_code == 2 and "outside (0, 60] s" in res.output
    res = CliRunner().invoke(app, ["bench", "budget", str(jp), "--budgets", "soon"])
    assert res.exit_code == 2 and "--budgets" in res.output
