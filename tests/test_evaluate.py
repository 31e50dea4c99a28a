"""evaluate.py end to end: table, episodes.jsonl, summary.csv, plots; results independent of --workers."""
import csv
import json

import pytest

import evaluate

SUITE = """
defaults: {tilt_rate_deg_s: 6.0, tilt_ramp_s: 0.3, hold_s: 1.5, tilt_start_s: 1.0}
scenarios:
  - {name: quick-climb, stance: "135", tilt_azimuth_deg: 90.0, tilt_peak_deg: -35.0}
  - {name: quick-safe,  stance: "246", tilt_azimuth_deg: 0.0,  tilt_peak_deg: 6.0}
"""
REQUIRED = ["policy", "suite", "scenario", "seed", "stance_legs", "chosen_leg", "target_foothold_body", "success",
            "t_onset", "t_detect", "detect_latency", "t_fall", "lead_time", "false_alarm", "adjust_time",
            "post_recovery_margin_mean", "post_recovery_margin_min", "peak_foot_force", "qp_failures"]


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    p = tmp_path_factory.mktemp("suite") / "quick.yaml"
    p.write_text(SUITE)
    return str(p)


def _run(suite, out, workers, plots=None):
    args = ["--policy", "none,threshold", "--suite", suite, "--workers", str(workers), "--out", str(out)]
    if plots:
        args += ["--plots", str(plots)]
    assert evaluate.main(args) == 0
    return [json.loads(line) for line in open(out / "episodes.jsonl")]


def test_evaluate_outputs_and_worker_independence(suite, tmp_path, capsys):
    r1 = _run(suite, tmp_path / "w1", 1, plots=tmp_path / "plots")
    table = capsys.readouterr().out
    assert "success_rate" in table and "threshold" in table
    r2 = _run(suite, tmp_path / "w2", 2)
    timing = {"wall_s", "qp_time_mean_us"}                 # wall-clock measurements differ run to run
    strip = lambda rs: [{k: v for k, v in r.items() if k not in timing} for r in rs]  # noqa: E731
    assert strip(r1) == strip(r2)                         # identical whatever the number of workers
    assert len(r1) == 4
    for r in r1:
        assert all(k in r for k in REQUIRED)
    by = {(r["policy"], r["scenario"]): r for r in r1}
    assert by[("none", "quick-climb")]["would_fall"] and not by[("none", "quick-climb")]["success"]
    assert by[("none", "quick-safe")]["success"] and not by[("none", "quick-safe")]["would_fall"]
    assert by[("threshold", "quick-climb")]["triggered"]
    assert by[("threshold", "quick-climb")]["lead_time"] > 0
    rows = list(csv.DictReader(open(tmp_path / "w1" / "summary.csv")))
    assert [r["policy"] for r in rows] == ["none", "threshold"]
    assert len(list((tmp_path / "plots").glob("*.png"))) == 4


def test_unknown_policy_and_suite_are_refused(suite):
    with pytest.raises(SystemExit):
        evaluate.main(["--policy", "nope", "--suite", suite])
    with pytest.raises(ValueError, match="unknown suite"):
        evaluate.main(["--policy", "none", "--suite", "no-such-suite"])


def test_missing_ppo_model_is_refused(suite, tmp_path):
    with pytest.raises(SystemExit):
        evaluate.main(["--policy", f"paper,ppo:{tmp_path / 'none.zip'}", "--suite", suite])


def _rec(policy, scen, leg, success, foot):
    return {"policy": policy, "scenario": scen, "seed": 1, "chosen_leg": leg, "success": success,
            "target_foothold_body": foot}


def test_leg_confusion_counts_pairs_and_foothold_distance():
    recs = [_rec("paper", "a", 6, True, [0, 0, 0]), _rec("ppo:m", "a", 6, True, [0.3, 0.4, 0.0]),
            _rec("paper", "b", 6, True, [0, 0, 0]), _rec("ppo:m", "b", 2, False, [1, 1, 1]),
            _rec("paper", "c", 4, False, None), _rec("ppo:m", "c", None, False, None),   # ppo did not act
            _rec("paper", "d", 2, True, [0, 0, 0]), _rec("ppo:m", "d", 2, True, [0.0, 0.0, 1.0])]
    conf = evaluate.leg_confusion(recs, "ppo:m")
    assert conf["episodes"] == 3
    assert conf["counts"] == {(6, 6): 1, (6, 2): 1, (2, 2): 1}
    assert conf["success"] == {(6, 6): 1, (6, 2): 0, (2, 2): 1}
    assert sorted(conf["same_leg_foothold_dist_m"]) == pytest.approx([0.5, 1.0])
    text = evaluate.format_confusion(conf, "ppo:m")
    assert "same leg in 2/3" in text and "1 (0)" in text
