"""Success intervals and the paired comparison of two benchmark runs (``zest bench compare``)."""

import itertools
import json
import math
from fractions import Fraction

import pytest

from zestnav.errors import InputError
from zestnav.navigation.compare import (
    compare_runs,
    comparison_markdown,
    load_episodes,
    mcnemar_exact_p,
    pair_episodes,
    replicate_summary,
    replicates_markdown,
    budget_markdown,
    failure_cause,
    failure_summary,
    failures_markdown,
    run_timeout_s,
    sign_flip_exact_p,
    success_by_budget,
    time_markdown,
    time_summary,
    wilson_interval,
)


def _ep(scn, m, seed, ep, outcome):
    return {"scenario": scn, "method": m, "seed": seed, "episode": ep, "outcome": outcome, "time_s": 1.0}


def test_wilson_interval_matches_the_closed_form_and_its_edges():
    lo, hi = wilson_interval(14, 20)
    # p = 0.7, z = 1.96: centre (0.7 + 0.09604) / 1.19208, half 1.96 sqrt(0.0105 + 0.0024010) / 1.19208
    assert lo == pytest.approx(0.48100, abs=1e-4) and hi == pytest.approx(0.85451, abs=1e-4)
    lo, hi = wilson_interval(20, 20)
    assert hi == 1.0 and lo == pytest.approx(20 / (20 + 1.959964 ** 2), abs=1e-9)  # 0.8389: 20/20 is not "95 %"
    assert wilson_interval(0, 20)[0] == 0.0
    assert wilson_interval(0, 0) == (0.0, 1.0)
    a, b = wilson_interval(57, 60)
    assert a < 57 / 60 < b
    for bad in ((5, 4), (-1, 3), (1.5, 3), (True, 3)):
        with pytest.raises(InputError, match="successes"):
            wilson_interval(*bad)
    with pytest.raises(InputError, match="z"):
        wilson_interval(1, 3, z=math.nan)


def test_mcnemar_exact_p_is_the_two_sided_binomial_tail():
    assert mcnemar_exact_p(0, 0) == 1.0
    assert mcnemar_exact_p(5, 0) == pytest.approx(2 / 32)           # 2 * 0.5^5
    assert mcnemar_exact_p(0, 5) == mcnemar_exact_p(5, 0)
    assert mcnemar_exact_p(9, 4) == pytest.approx(2 * sum(math.comb(13, i) for i in range(5)) / 2 ** 13)
    assert mcnemar_exact_p(3, 3) == 1.0                             # capped
    assert mcnemar_exact_p(12, 1) < 0.01
    with pytest.raises(InputError, match="gained"):
        mcnemar_exact_p(-1, 2)


def test_compare_runs_counts_gains_losses_and_outcome_moves_per_row():
    base = [_ep("outdoor", "zest", 0, 0, "success"), _ep("outdoor", "zest", 0, 1, "timeout"),
            _ep("outdoor", "zest", 1, 0, "hazard"), _ep("indoor", "zest", 0, 0, "success"),
            _ep("indoor", "geometric", 0, 0, "collision"), _ep("indoor", "geometric", 0, 1, "success")]
    new = [_ep("outdoor", "zest", 0, 0, "hazard"), _ep("outdoor", "zest", 0, 1, "success"),
           _ep("outdoor", "zest", 1, 0, "success"), _ep("indoor", "zest", 0, 0, "success"),
           _ep("indoor", "geometric", 0, 0, "success"), _ep("indoor", "geometric", 0, 1, "success"),
           _ep("indoor", "geometric", 0, 2, "success")]  # unpaired
    cmp = compare_runs(base, new)
    by = {(r["scenario"], r["method"]): r for r in cmp["rows"]}
    o = by[("outdoor", "zest")]
    assert (o["pairs"], o["base_successes"], o["new_successes"], o["gained"], o["lost"]) == (3, 1, 2, 2, 1)
    assert (o["base_hazard"], o["new_hazard"], o["base_timeout"], o["new_timeout"]) == (1, 1, 1, 0)
    assert o["mcnemar_p"] == pytest.approx(1.0)
    g = by[("indoor", "geometric")]
    assert (g["gained"], g["lost"], g["base_collision"], g["new_collision"]) == (1, 0, 1, 0)
    totals = {r["method"]: r for r in cmp["method_totals"]}
    assert totals["zest"]["pairs"] == 4 and totals["zest"]["gained"] == 2 and totals["zest"]["lost"] == 1
    assert cmp["total"]["pairs"] == 6 and cmp["total"]["gained"] == 3
    assert (cmp["only_base"], cmp["only_new"]) == (0, 1)
    assert [(c["seed"], c["episode"], c["base"], c["new"]) for c in cmp["changed"] if c["scenario"] == "outdoor"] == [
        (0, 0, "success", "hazard"), (0, 1, "timeout", "success"), (1, 0, "hazard", "success")]
    md = comparison_markdown(cmp, max_changed=2)
    assert "| outdoor | zest | 3 | 1 (" in md and "| **all** | **zest** | 4 |" in md
    assert "| **all** | **every method** | 6 |" in md  # the pooled row says that it pools the methods
    assert "1 only in the new run" in md and "... and 2 more" in md


def test_pairing_needs_the_same_seed_and_episode():
    pairs, ob, on = pair_episodes([_ep("easy", "zest", 0, 0, "success")], [_ep("easy", "zest", 1, 0, "success")])
    assert pairs == [] and (ob, on) == (1, 1)
    twice = [_ep("easy", "zest", 0, 0, "success"), _ep("easy", "zest", 0, 0, "timeout")]
    with pytest.raises(InputError, match="new run: easy/zest seed 0 #0 appears more than once"):
        pair_episodes(twice[:1], twice)
    with pytest.raises(InputError, match="base run: easy/zest seed 0 #0 appears more than once"):
        pair_episodes([twice[0], {**twice[1], "noise_replicate": 1}], twice[:1])
    pairs, ob, on = pair_episodes(twice[:1], [twice[1], _ep("easy", "zest", 0, 1, "success")])
    assert pairs == [(twice[0], twice[1])] and (ob, on) == (0, 1)
    with pytest.raises(InputError, match="no episode of the base run"):
        compare_runs([_ep("easy", "zest", 0, 0, "success")], [_ep("easy", "zest", 1, 0, "success")])


def test_load_episodes_names_what_is_wrong(tmp_path):
    good = tmp_path / "a.json"
    good.write_text(json.dumps({"episodes": [_ep("easy", "zest", 0, 0, "success")]}))
    assert load_episodes([good])[0]["outcome"] == "success"
    with pytest.raises(InputError, match="also appears"):
        load_episodes([good, good])
    cases = {"b.json": "{not json", "c.json": json.dumps({"results": []}),
             "d.json": json.dumps({"episodes": [{"scenario": "easy"}]}),
             "e.json": json.dumps({"episodes": [_ep("easy", "zest", 0, 0, "crashed")]}),
             "f.json": json.dumps({"episodes": [_ep("easy", "zest", "0", 0, "success")]})}
    messages = {"b.json": "not a JSON document", "c.json": "no 'episodes' list", "d.json": "lacks method",
                "e.json": "unknown outcome 'crashed'", "f.json": "seed must be an integer"}
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(InputError, match=messages[name]):
            load_episodes([tmp_path / name])
    with pytest.raises(InputError, match="cannot read"):
        load_episodes([tmp_path / "missing.json"])


def test_compare_runs_pairs_two_methods_on_the_same_worlds():
    base = [_ep("outdoor", "zest", 0, 0, "success"), _ep("outdoor", "zest", 0, 1, "timeout"),
            _ep("outdoor", "geometric", 0, 0, "hazard")]
    new = [_ep("outdoor", "zest_gt_masks", 0, 0, "hazard"), _ep("outdoor", "zest_gt_masks", 0, 1, "success")]
    with pytest.raises(InputError, match="no episode of the base run"):
        compare_runs(base, new)  # different methods never pair by themselves
    cmp = compare_runs(base, new, methods={"zest_gt_masks": "zest"})
    (row,) = cmp["rows"]
    assert (row["method"], row["new_method"], row["pairs"], row["gained"], row["lost"]) == (
        "zest", "zest_gt_masks", 2, 1, 1)
    assert cmp["only_base"] == 1  # the geometric episode
    assert [c["new_method"] for c in cmp["changed"]] == ["zest_gt_masks", "zest_gt_masks"]
    md = comparison_markdown(cmp)
    assert "| outdoor | zest → zest_gt_masks | 2 |" in md
    assert "outdoor/zest → zest_gt_masks seed 0 #0: success → hazard" in md
    # without a mapping the rows name one method, as before
    assert "→ zest" not in comparison_markdown(compare_runs(base, base))
    # a mapping onto a method the new run also holds would pair two episodes with one
    with pytest.raises(InputError, match="holds as well"):
        compare_runs(base, [*new, _ep("outdoor", "zest", 0, 0, "success")], methods={"zest_gt_masks": "zest"})
    # methods swapped both ways are fine
    swapped = compare_runs(base, [_ep("outdoor", "geometric", 0, 0, "success"), _ep("outdoor", "zest", 0, 0, "hazard")],
                           methods={"geometric": "zest", "zest": "geometric"})
    assert {(r["method"], r["new_method"]) for r in swapped["rows"]} == {("zest", "geometric"), ("geometric", "zest")}


def _rep(scn, ep, outcome, rep, seed=0):
    d = _ep(scn, "zest", seed, ep, outcome)
    if rep:
        d["noise_replicate"] = rep
    return d


def test_replicate_summary_splits_systematic_failures_from_chance(tmp_path):
    # three replicates of four outdoor worlds: #0 always succeeds, #1 never, #2 two of three, #3 one of three;
    # and one indoor world run once
    outs = {0: ["success"] * 3, 1: ["timeout", "hazard", "timeout"], 2: ["success", "timeout", "success"],
            3: ["hazard", "hazard", "success"]}
    eps = [_rep("outdoor", ep, o[r], r) for ep, o in outs.items() for r in range(3)] + [_rep("indoor", 0, "success", 0)]
    # the replicates load from separate files although they share (scenario, method, seed, episode)
    files = []
    for r in range(3):
        f = tmp_path / f"rep{r}.json"
        f.write_text(json.dumps({"episodes": [d for d in eps if d.get("noise_replicate", 0) == r]}))
        files.append(f)
    loaded = load_episodes(files)
    assert len(loaded) == len(eps)
    out = replicate_summary(loaded)
    row = next(r for r in out["rows"] if r["scenario"] == "outdoor")
    assert (row["worlds"], row["episodes"], row["successes"]) == (4, 12, 6)
    assert (row["always"], row["never"], row["mixed"]) == (1, 1, 2)
    assert row["min_replicates"] == row["max_replicates"] == 3 and row["replicated_worlds"] == 4
    # 2 s (k - s) / (k (k - 1)) per world: 0, 0, 2/3, 2/3 -> mean 1/3
    assert row["chance_discordance"] == pytest.approx(1 / 3, abs=1e-4)
    ind = next(r for r in out["rows"] if r["scenario"] == "indoor")
    assert ind["chance_discordance"] is None and ind["always"] == 1 and ind["replicated_worlds"] == 0
    assert out["total"]["worlds"] == 5 and out["total"]["chance_discordance"] == pytest.approx(1 / 3, abs=1e-4)
    assert [w["episode"] for w in out["worlds"]] == [1, 2, 3]
    assert out["worlds"][0]["outcomes"] == {"0": "timeout", "1": "hazard", "2": "timeout"}
    md = replicates_markdown(out)
    assert "| outdoor | zest | 4 | 3 | 6/12 (25-75 %) | 1 | 1 | 2 | 33.3 % |" in md
    assert "- outdoor/zest seed 0 #1: 0: timeout, 1: hazard, 2: timeout" in md
    # the same world and replicate twice is an error, in one file or across files
    with pytest.raises(InputError, match="noise replicate 1 appears more than once"):
        replicate_summary(eps + [_rep("outdoor", 0, "success", 1)])
    with pytest.raises(InputError, match="also appears"):
        load_episodes([files[1], files[1]])
    with pytest.raises(InputError, match="noise_replicate"):
        f = tmp_path / "bad.json"
        f.write_text(json.dumps({"episodes": [{**_rep("outdoor", 0, "success", 0), "noise_replicate": -2}]}))
        load_episodes([f])
    with pytest.raises(InputError, match="no episodes"):
        replicate_summary([])


def test_sign_flip_exact_p_enumerates_the_sign_vectors_and_is_mcnemar_on_single_episodes():
    # brute force over the 2^n sign vectors of a few rational differences
    diffs = [Fraction(2, 3), Fraction(1, 3), Fraction(-1, 3), Fraction(1), Fraction(1, 2), Fraction(0)]
    t = abs(sum(diffs))
    flips = [abs(sum(e * abs(d) for e, d in zip(signs, diffs))) >= t
             for signs in itertools.product((-1, 1), repeat=len(diffs))]
    assert sign_flip_exact_p(diffs) == pytest.approx(sum(flips) / len(flips))
    # with one episode per world the differences are -1, 0, +1: McNemar's exact test
    for gained, lost in ((5, 0), (9, 4), (3, 3), (12, 1), (0, 7)):
        d = [1] * gained + [-1] * lost + [0] * 4
        assert sign_flip_exact_p(d) == pytest.approx(mcnemar_exact_p(gained, lost))
    assert sign_flip_exact_p([]) == 1.0 and sign_flip_exact_p([0, Fraction(0)]) == 1.0
    assert sign_flip_exact_p([Fraction(1, 3), Fraction(-1, 3)]) == 1.0
    for bad in (0.5, True, "1"):
        with pytest.raises(InputError, match="rational"):
            sign_flip_exact_p([1, bad])


def test_compare_runs_with_replicates_pairs_worlds_and_tests_their_rates(tmp_path):
    # base: three replicates of four outdoor worlds; new: two replicates of the same worlds and one more
    base_out = {0: ["success", "success", "success"], 1: ["timeout", "timeout", "hazard"],
                2: ["success", "timeout", "success"], 3: ["hazard", "success", "hazard"]}
    new_out = {0: ["success", "success"], 1: ["success", "timeout"], 2: ["success", "success"],
               3: ["hazard", "success"], 4: ["success", "success"]}
    base = [_rep("outdoor", ep, o[r], r) for ep, o in base_out.items() for r in range(3)]
    new = [_rep("outdoor", ep, o[r], r) for ep, o in new_out.items() for r in range(2)]
    cmp = compare_runs(base, new)
    assert cmp["replicated"] is True
    (row,) = cmp["rows"]
    assert (row["pairs"], row["base_episodes"], row["new_episodes"]) == (4, 12, 8)
    assert (row["base_successes"], row["new_successes"]) == (6, 6)
    # rate changes per world: 0, +1/2, +1/3, +1/6 -> three worlds gained, none lost
    assert (row["gained"], row["lost"], row["test"]) == (3, 0, "sign-flip")
    assert row["rate_change"] == pytest.approx((0 + 1 / 2 + 1 / 3 + 1 / 6) / 4, abs=1e-4)
    assert row["p"] == pytest.approx(sign_flip_exact_p([Fraction(1, 2), Fraction(1, 3), Fraction(1, 6)]), abs=1e-4)
    assert row["p"] == pytest.approx(0.25, abs=1e-4)  # three positive differences: 2 / 2^3
    assert "mcnemar_p" not in row
    assert (cmp["only_base"], cmp["only_new"]) == (0, 2)  # world #4's two episodes
    assert [c["episode"] for c in cmp["changed"]] == [1, 2, 3]
    assert cmp["changed"][0]["base"] == "0/3 (timeout, timeout, hazard)"
    assert cmp["changed"][0]["new_outcomes"] == ["success", "timeout"]
    md = comparison_markdown(cmp)
    assert "| scenario | method | worlds | base | new | gained | lost | p |" in md
    assert "| outdoor | zest | 4 | 6/12 (" in md and "0.250 (sign-flip)" in md
    assert "sign-flip test on the per-world rate changes" in md
    assert [c["rate_change"] for c in cmp["changed"]] == pytest.approx([1 / 2, 1 / 3, 1 / 6], abs=1e-4)
    # the markdown lists the worlds whose success rate moved, largest change first
    listed = [ln for ln in md.splitlines() if ln.startswith("- outdoor/zest seed 0 #")]
    assert [ln.split("#")[1].split(":")[0] for ln in listed] == ["1", "2", "3"]
    assert "Changed success rates (3 worlds):" in md and "only changed kind" not in md
    # a world whose failures only change kind is counted, not listed
    kind = compare_runs([_rep("outdoor", 0, "timeout", r) for r in range(2)] + [_rep("outdoor", 1, "success", 0)],
                        [_rep("outdoor", 0, o, r) for r, o in enumerate(("hazard", "timeout"))]
                        + [_rep("outdoor", 1, "timeout", 0)])
    assert [(c["episode"], c["rate_change"]) for c in kind["changed"]] == [(0, 0.0), (1, -1.0)]
    kind_md = comparison_markdown(kind)
    assert "Changed success rates (1 world):" in kind_md and "- outdoor/zest seed 0 #1: success → timeout" in kind_md
    assert "- and 1 world whose failures only changed kind, at the same success rate (see --json)" in kind_md
    assert "#0:" not in kind_md
    # the same world and replicate twice in one run is an error naming both
    with pytest.raises(InputError,
                       match=r"new run: outdoor/zest seed 0 #0 \(noise replicate 1\) appears more than once"):
        compare_runs(base, [*new, _rep("outdoor", 0, "timeout", 1)])
    # replicates loaded from files, one run per replicate, pair the same way
    for name, run, reps in (("b", base, 3), ("n", new, 2)):
        for r in range(reps):
            (tmp_path / f"{name}{r}.json").write_text(
                json.dumps({"episodes": [d for d in run if d.get("noise_replicate", 0) == r]}))
    loaded = compare_runs(load_episodes(sorted(tmp_path.glob("b*.json"))),
                          load_episodes(sorted(tmp_path.glob("n*.json"))))
    assert loaded["total"]["p"] == cmp["total"]["p"] and loaded["total"]["gained"] == 3
    # one episode per world in each run (different replicate numbers) is the episode-paired McNemar comparison
    single = compare_runs([_rep("outdoor", 0, "success", 0)], [_rep("outdoor", 0, "timeout", 2)])
    assert single["replicated"] is False and single["total"]["test"] == "mcnemar"
    assert single["total"]["mcnemar_p"] == single["total"]["p"] == 1.0 and single["total"]["lost"] == 1


def _timed(scn, ep, outcome, t):
    return {**_ep(scn, "zest", 0, ep, outcome), "time_s": t}


def test_success_by_budget_counts_successes_reached_within_each_budget(tmp_path):
    eps = [_timed("outdoor", 0, "success", 45.0), _timed("outdoor", 1, "success", 130.0),
           _timed("outdoor", 2, "timeout", 300.0), _timed("outdoor", 3, "hazard", 20.0),
           _timed("outdoor", 4, "success", 90.0), _timed("indoor", 0, "success", 60.0)]
    out = success_by_budget(eps, [120, 60, 300, 90, 120], timeout_s=300.0)
    assert out["budgets_s"] == [60.0, 90.0, 120.0, 300.0]   # sorted, deduplicated
    row = next(r for r in out["rows"] if r["scenario"] == "outdoor")
    # a success counts from its time on (90 s counts at a 90 s budget); hazards and stalls never do
    assert row["episodes"] == 5 and row["successes"] == [1, 2, 2, 3]
    assert row["success_times_s"] == [45.0, 90.0, 130.0]
    assert out["total"]["successes"] == [2, 3, 3, 4]
    md = budget_markdown(out)
    assert "| outdoor | zest | 1/5 (20 %) | 2/5 (40 %) | 2/5 (40 %) | 3/5 (60 %) |" in md
    assert "| **all** | **all** | 2/6 (33 %) |" in md and "300 s episode limit" in md
    # a budget the runs did not reach cannot be read from them
    with pytest.raises(InputError, match="outside"):
        success_by_budget(eps, [400], timeout_s=300.0)
    with pytest.raises(InputError, match="outside"):
        success_by_budget(eps, [0], timeout_s=300.0)
    with pytest.raises(InputError, match="time_s"):
        success_by_budget([{**eps[0], "time_s": math.nan}], [60], timeout_s=300.0)
    with pytest.raises(InputError, match="no episodes"):
        success_by_budget([], [60], timeout_s=300.0)
    # the limit comes from the documents' config; the smallest one bounds the budgets
    for name, t in (("a.json", 300.0), ("b.json", 240.0)):
        doc = {"episodes": [], "config": {"zest": {"sim": {"episode_timeout_s": t}}}}
        (tmp_path / name).write_text(json.dumps(doc))
    assert run_timeout_s([tmp_path / "a.json", tmp_path / "b.json"]) == 240.0
    (tmp_path / "c.json").write_text(json.dumps({"episodes": [], "config": {}}))
    with pytest.raises(InputError, match="episode_timeout_s"):
        run_timeout_s([tmp_path / "c.json"])


def _failed(scn, ep, outcome, message, d_goal=10.0, m="zest"):
    return {**_ep(scn, m, 0, ep, outcome), "message": message, "min_goal_distance_m": d_goal}


def test_failure_cause_names_the_terrain_the_stall_and_how_near_the_goal_time_ran_out():
    assert failure_cause(_failed("outdoor", 0, "success", "", 0.2)) is None
    assert failure_cause(_failed("outdoor", 0, "collision", "collision at (1.00, 2.00), t=3.0s")) == "collision"
    assert failure_cause(_failed("outdoor", 0, "hazard", "stuck in water at (11.06, 7.43), t=39.2s")) == \
        "hazard: water"
    assert failure_cause(_failed("outdoor", 0, "hazard", "stuck in mud/water at (1.00, 2.00), t=3.0s")) == \
        "hazard: mud/water"
    assert failure_cause(_failed("outdoor", 0, "hazard", "")) == "hazard: unknown"
    assert failure_cause(_failed("outdoor", 0, "timeout", "no progress for 40s at t=69.7s", 1.0)) == "stall"
    # the episode limit: near the goal when the robot ever came within near_m of it
    assert failure_cause(_failed("outdoor", 0, "timeout", "goal not reached in 120s", 2.9)) == \
        "time limit, near the goal"
    assert failure_cause(_failed("outdoor", 0, "timeout", "goal not reached in 120s", 3.1)) == \
        "time limit, far from the goal"
    assert failure_cause(_failed("outdoor", 0, "timeout", "goal not reached in 120s", 3.1), near_m=5.0) == \
        "time limit, near the goal"
    no_distance = {k: v for k, v in _failed("outdoor", 0, "timeout", "").items() if k != "min_goal_distance_m"}
    assert failure_cause(no_distance) == "time limit, far from the goal"
    with pytest.raises(InputError, match="near_m"):
        failure_cause(_failed("outdoor", 0, "timeout", ""), near_m=0.0)
    with pytest.raises(InputError, match="near_m"):
        failure_cause(_failed("outdoor", 0, "timeout", ""), near_m=True)
    with pytest.raises(InputError, match="outcome"):
        failure_cause(_failed("outdoor", 0, "lost", ""))


def test_failure_cause_reads_the_structured_fields_before_the_message():
    # records written since session 39 name the terrain and the stall in fields; the message is only the fallback
    rec = {**_failed("outdoor", 0, "hazard", "stuck in water at (1.00, 2.00), t=3.0s"), "hazard_terrain": "mud"}
    assert failure_cause(rec) == "hazard: mud"
    assert failure_cause({**rec, "hazard_terrain": ""}) == "hazard: water"
    stall = {**_failed("outdoor", 0, "timeout", "", 1.0), "stalled": True}
    assert failure_cause(stall) == "stall"
    assert failure_cause({**stall, "stalled": False}) == "time limit, near the goal"


def test_failure_summary_counts_each_cause_per_row_and_in_total():
    eps = [_failed("outdoor", 0, "success", "", 0.1), _failed("outdoor", 1, "hazard", "stuck in water at (1, 2)"),
           _failed("outdoor", 2, "hazard", "stuck in mud at (1, 2)"),
           _failed("outdoor", 3, "timeout", "goal not reached in 120s", 0.9),
           _failed("indoor", 0, "timeout", "no progress for 40s at t=50.0s"),
           _failed("indoor", 1, "hazard", "stuck in water at (1, 2)")]
    out = failure_summary(eps)
    # hazards by terrain after the collision column, then the timeouts; absent causes are not columns
    assert out["causes"] == ["hazard: mud", "hazard: water", "stall", "time limit, near the goal"]
    outdoor, indoor = out["rows"]
    assert (outdoor["episodes"], outdoor["successes"]) == (4, 1)
    assert outdoor["failures"] == {"hazard: mud": 1, "hazard: water": 1, "stall": 0, "time limit, near the goal": 1}
    assert indoor["failures"] == {"hazard: mud": 0, "hazard: water": 1, "stall": 1, "time limit, near the goal": 0}
    assert out["total"]["failures"]["hazard: water"] == 2 and out["total"]["episodes"] == 6
    md = failures_markdown(out)
    assert "| scenario | method | episodes | success | hazard: mud | hazard: water | stall | " \
        "time limit, near the goal |" in md
    assert "| outdoor | zest | 4 | 1 | 1 | 1 | 0 | 1 |" in md and "| **all** | **all** | 6 | 1 | 1 | 2 | 1 | 1 |" in md
    assert "within 3 m of the goal" in md
    with pytest.raises(InputError, match="no episodes"):
        failure_summary([])


def _with_status_times(scn, ep, outcome, time_s, length_m, status_s, tier_s):
    return {**_ep(scn, "zest", 0, ep, outcome), "time_s": time_s, "path_length_m": length_m, "status_s": status_s,
            "tier_s": tier_s}


def test_time_summary_shares_the_time_by_status_and_tier_per_outcome():
    timed = _with_status_times
    eps = [timed("outdoor", 0, "success", 60.0, 24.0, {"tracking": 50.0, "looking": 10.0}, {"strict": 60.0}),
           timed("outdoor", 1, "success", 40.0, 16.0, {"tracking": 40.0}, {"strict": 30.0, "relaxed": 10.0}),
           timed("outdoor", 2, "timeout", 120.0, 12.0, {"tracking": 30.0, "no_path": 60.0, "vetoed": 30.0},
                 {"strict": 100.0, "squeeze": 20.0}),
           {**_ep("outdoor", "zest", 0, 3, "success")}]  # an older record: skipped
    out = time_summary(eps)
    assert out["skipped"] == 1
    assert out["statuses"] == ["tracking", "no_path", "vetoed", "looking"]  # the largest share first
    assert out["tiers"] == ["strict", "squeeze", "relaxed"]
    ok, bad = out["rows"]
    assert (ok["outcome"], ok["episodes"], bad["outcome"], bad["episodes"]) == ("success", 2, "failure", 1)
    assert ok["mean_time_s"] == pytest.approx(50.0) and ok["mean_speed_mps"] == pytest.approx(0.4)
    assert ok["status_share"] == pytest.approx({"tracking": 0.9, "no_path": 0.0, "vetoed": 0.0, "looking": 0.1})
    assert ok["tier_share"] == pytest.approx({"strict": 0.9, "squeeze": 0.0, "relaxed": 0.1})
    assert bad["status_share"]["no_path"] == pytest.approx(0.5) and bad["mean_speed_mps"] == pytest.approx(0.1)
    assert out["total"]["episodes"] == 3 and out["total"]["status_share"]["tracking"] == pytest.approx(120 / 220)
    md = time_markdown(out)
    assert "| outdoor | zest | success | 2 | 50.0 | 0.40 | 90.0 % | 0.0 % | 0.0 % | 10.0 % | 90.0 % |" in md
    assert "| **all** | **all** | **all** | 3 |" in md and "1 episode(s) without status times" in md
    with pytest.raises(InputError, match="before session 39"):
        time_summary(eps[3:])
    with pytest.raises(InputError, match=r"status_s\['tracking'\] must be a finite"):
        time_summary([{**eps[0], "status_s": {"tracking": float("nan")}}])
    with pytest.raises(InputError, match="tier_s' must be a non-empty mapping"):
        time_summary([{**eps[0], "tier_s": {}}])
