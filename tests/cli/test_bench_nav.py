"""``zest bench nav`` end to end on a tiny run: valid JSON with the documented keys, worker-independent."""

import json

from typer.testing import CliRunner

from zestnav.cli.main import app
from zestnav.navigation.bench import RESULT_KEYS, run_benchmark


def test_bench_nav_tiny_run_writes_documented_json(tmp_path):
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
    local = run_benchmark(["easy"], ["geometric", "ground_truth"], 1, 3, workers=1, progress=False)
    assert [r.to_dict() for r in local] == doc["episodes"]


def test_bench_nav_rejects_unknown_method(tmp_path):
    res = CliRunner().invoke(app, ["bench", "nav", "--scenarios", "easy", "--methods", "nomad", "--episodes", "1",
                                   "--no-progress"])
    assert res.exit_code == 2
    assert "unknown method" in res.output
