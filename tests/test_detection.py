"""The detection track: ROC/AUC on hand cases, honest labels on a mini suite, determinism, suites."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import yaml

from hexatip_gym.detection import auc_mann_whitney, roc_curve, run_detection, summarize
from hexatip_gym.scenarios import SCENARIO_DIR, suite_scenarios


def test_auc_hand_cases():
    assert auc_mann_whitney([3, 2, 1], [0, 1.5]) == pytest.approx(5 / 6)
    assert auc_mann_whitney([1.0], [1.0]) == 0.5
    assert auc_mann_whitney([-math.inf, 2.0], [1.0]) == 0.5       # a never-timely episode counts as lowest
    assert math.isnan(auc_mann_whitney([], [1.0]))
    th, far, tpr = roc_curve([3, 2, 1], [0, 1.5])
    assert far[0] == tpr[0] == 0.0 and far[-1] == tpr[-1] == 1.0
    assert list(zip(far[1:-1], tpr[1:-1])) == [(0, 1 / 3), (0, 2 / 3), (0.5, 2 / 3), (0.5, 1.0), (1.0, 1.0)]
    assert np.trapezoid(tpr, far) == pytest.approx(5 / 6)


def _rec(wf, t_last, t_fall, t_det, pre, mx, ttf=None):
    return {"would_fall": wf, "recoverable": t_last is not None, "t_last": t_last, "t_fall": t_fall,
            "detectors": {"d": {"threshold": 0.0, "t_detect": t_det, "ttf_at_detect": ttf,
                                "max_score_pre_deadline": pre, "max_score": mx}}}


def test_summary_on_hand_records():
    recs = [_rec(True, 10.0, 11.0, 8.0, 1.0, 2.0, ttf=2.5),     # timely, lead 3 s, ttf error 0.5 s
            _rec(True, 10.0, 11.0, 10.5, -1.0, 2.0, ttf=0.0),   # late, lead 0.5 s
            _rec(True, 10.0, 11.0, None, -1.0, -1.0),           # missed
            _rec(True, None, 11.0, 5.0, None, 3.0),             # would fall, not recoverable
            _rec(False, None, None, 4.0, None, 0.5),            # false alarm
            _rec(False, None, None, None, None, -2.0),          # quiet
            _rec(False, None, None, None, None, -3.0)]
    (row,) = summarize(recs, n_boot=50)
    assert (row["n_would_fall"], row["n_recoverable"]) == (4, 3)
    assert row["far"] == pytest.approx(1 / 3)
    assert (row["timely_rate"], row["late_rate"], row["missed_rate"]) == pytest.approx((1 / 3, 1 / 3, 1 / 3))
    assert row["lead_time_median_s"] == pytest.approx(3.0)      # leads 3, 0.5, 6 (the unrecoverable one)
    assert row["ttf_error_median_s"] == pytest.approx(0.5)      # |2.5 − 3| and |0 − 0.5|
    # AUC: pre-deadline maxima (1, −1, −1) vs safe maxima (0.5, −2, −3): (3 + 2 + 2) / 9
    assert row["auc"] == pytest.approx(7 / 9)
    assert row["auc_lo"] <= row["auc"] <= row["auc_hi"]


MINI = {"defaults": {"tilt_ramp_s": 0.5, "friction": 0.8},
        "scenarios": [{"name": "mini-fall", "stance": "135", "tilt_azimuth_deg": 90.0, "tilt_peak_deg": 35.0,
                       "tilt_rate_deg_s": 3.0, "tilt_start_s": 0.5, "hold_s": 3.0},
                      {"name": "mini-safe", "stance": "all", "tilt_azimuth_deg": 0.0, "tilt_peak_deg": 8.0,
                       "tilt_rate_deg_s": 3.0, "tilt_start_s": 0.5, "hold_s": 1.0, "sine_amplitude_deg": 2.0,
                       "sine_period_s": 4.0, "motion_end_s": 3.0}]}


@pytest.fixture(scope="module")
def mini(tmp_path_factory):
    d = tmp_path_factory.mktemp("mini")
    path = d / "mini.yaml"
    path.write_text(yaml.safe_dump(MINI))
    out = {}
    for w in (1, 2):
        run_detection(str(path), ["fasm", "tilt", "fasm-ttf"], workers=w, out_dir=d / f"w{w}", n_boot=20,
                      progress=False, tuned={"fasm": 5.0, "fasm-ttf": -1.0})
        out[w] = [json.loads(line) for line in (d / f"w{w}" / "detection_episodes.jsonl").read_text().splitlines()]
    return d, out


def test_labels_on_a_mini_suite(mini):
    d, out = mini
    fall, safe = out[1]
    assert fall["would_fall"] and not safe["would_fall"]
    assert fall["t_lo"] <= fall["t_last"] < fall["t_fall"]          # recoverable, up to a moment before the fall
    assert safe["t_fall"] is None and safe["t_last"] is None
    det = fall["detectors"]["fasm"]
    assert det["t_detect"] is not None and det["t_detect"] <= fall["t_last"]   # the paper's trigger is timely
    for f in ("detection.csv", "roc.png", "detection_episodes.jsonl"):
        assert (d / "w1" / f).is_file()
    head = (d / "w1" / "detection.csv").read_text().splitlines()[0].split(",")
    for col in ("detector", "episodes", "auc", "threshold", "far", "timely_rate", "late_rate", "missed_rate",
                "lead_time_median_s", "ttf_error_median_s", "auc_lo", "far_hi"):
        assert col in head


def test_csv_gives_default_and_tuned_rows(mini):
    d, out = mini
    rows = list(csv.DictReader((d / "w1" / "detection.csv").open()))
    got = [(r["detector"], r["threshold_rule"], float(r["threshold"])) for r in rows]
    assert got == [("fasm", "default", 0.0), ("fasm", "tuned", 5.0), ("tilt", "default", 25.0),
                   ("fasm-ttf", "default", -2.5), ("fasm-ttf", "tuned", -1.0)]
    for r in out[1]:                  # the tuned entry: the same scores, fired at the tuned threshold
        base, tuned = r["detectors"]["fasm"], r["detectors"]["fasm|tuned"]
        assert base["max_score"] == tuned["max_score"] and tuned["threshold_rule"] == "tuned"
        assert (base["t_detect"] is None) <= (tuned["t_detect"] is None)       # a higher threshold fires later
        if tuned["t_detect"] is not None:
            assert tuned["t_detect"] >= base["t_detect"]
        assert (tuned["t_detect"] is not None) == (base["max_score"] >= 5.0)


def test_detection_is_deterministic_across_workers(mini):
    _, out = mini
    strip = [[{k: v for k, v in r.items() if k != "wall_s"} for r in out[w]] for w in (1, 2)]
    assert strip[0] == strip[1]


def test_detect_suites_share_one_distribution_and_never_share_draws():
    specs = {n: yaml.safe_load((SCENARIO_DIR / f"{n}.yaml").read_text()) for n in ("detect", "detect-small",
                                                                                   "detect-train")}
    for n in ("detect-small", "detect-train"):
        assert specs[n]["distribution"] == specs["detect"]["distribution"]
        assert specs[n]["seed"] != specs["detect"]["seed"]
    assert specs["detect"]["episodes"] >= 200 and specs["detect-small"]["episodes"] <= 24
    test = {s.seed for s in suite_scenarios("detect")}
    assert not test & {s.seed for s in suite_scenarios("detect-train")}
    assert not test & {s.seed for s in suite_scenarios("detect", seed=1)}
    held = suite_scenarios("detect", seed=1, episodes=3)
    assert held[0].name == "detect@1-000" and len(held) == 3


def test_reference_recovery_of_a_suite_is_checked(tmp_path):
    from hexatip_gym.detection import suite_reference
    for extra, match in (({"reference_recovery": "oracle"}, "reference_recovery must be"),
                         ({"reference_recovery": "paper-posture"}, "posture_action"),
                         ({"reference_recovery": "paper+paper"}, "reference_recovery must be")):
        path = tmp_path / "s.yaml"
        path.write_text(yaml.safe_dump({**MINI, **extra}))
        with pytest.raises(ValueError, match=match):
            suite_reference(str(path))
    path.write_text(yaml.safe_dump(MINI))
    assert suite_reference(str(path)) == ("paper", {})


def test_t_last_with_the_best_scripted_recovery(mini, tmp_path):
    """paper+paper-posture: the same no-intervention rollout (the posture env changes nothing without a
    command), a t_last at least the paper's (either recovery may save the robot)."""
    _, out = mini
    spec = {**MINI, "scenarios": MINI["scenarios"][:1], "env_kwargs": {"max_recoveries": 3, "posture_action": True},
            "reference_recovery": "paper+paper-posture"}
    path = tmp_path / "best.yaml"
    path.write_text(yaml.safe_dump(spec))
    run_detection(str(path), ["fasm"], out_dir=tmp_path / "o", n_boot=5, progress=False)
    (rec,) = [json.loads(x) for x in (tmp_path / "o" / "detection_episodes.jsonl").read_text().splitlines()]
    paper = out[1][0]
    assert rec["reference"] == "paper+paper-posture" and paper["reference"] == "paper"
    assert rec["t_fall"] == paper["t_fall"] and rec["t_lo"] == paper["t_lo"] and rec["ticks"] == paper["ticks"]
    assert rec["detectors"]["fasm"]["max_score"] == paper["detectors"]["fasm"]["max_score"]
    assert paper["t_last"] <= rec["t_last"] < rec["t_fall"]


def test_detect_v2_suites_share_families_and_never_share_draws():
    """detect-v2 (test), detect-v2-train (training twin) and detect-v2-dev (the development draw that fixed
    the family sizes): one distribution and one family set, the best scripted recovery as reference,
    other seeds, no common episode seed."""
    from hexatip_gym.detection import suite_reference
    names = ("detect-v2", "detect-v2-train", "detect-v2-dev")
    specs = {n: yaml.safe_load((SCENARIO_DIR / f"{n}.yaml").read_text()) for n in names}
    base = yaml.safe_load((SCENARIO_DIR / "detect.yaml").read_text())
    for n, s in specs.items():
        assert s["distribution"] == base["distribution"], n
        assert [(f["name"], f["distribution"]) for f in s["families"]] == \
            [(f["name"], f["distribution"]) for f in specs["detect-v2"]["families"]], n
        assert s["beyond_friction"] == "redraw" and s["unreachable"] == "redraw"
        assert suite_reference(n)[0] == "paper+paper-posture"
    assert len({s["seed"] for s in specs.values()} | {base["seed"]}) == 4
    seeds = {n: {s.seed for s in suite_scenarios(n)} for n in names}
    assert not seeds["detect-v2"] & (seeds["detect-v2-train"] | seeds["detect-v2-dev"])
    assert not {s.seed for s in suite_scenarios("detect-v2", seed=1)} & (seeds["detect-v2-train"] | seeds["detect-v2-dev"])


def test_paired_differences_on_hand_records():
    from hexatip_gym.detection import paired_differences

    def rec(wf, t_last, da, db):         # two detectors' first-fire times on one episode
        def d(t):
            return {"threshold": 0.0, "t_detect": t, "ttf_at_detect": None, "max_score": 1.0 if t is not None else -1.0,
                    "max_score_pre_deadline": (1.0 if t is not None and t <= t_last else -1.0) if t_last else None}
        return {"would_fall": wf, "recoverable": t_last is not None, "t_last": t_last, "t_fall": 11.0 if wf else None,
                "detectors": {"a": d(da), "b": d(db)}}
    recs = ([rec(False, None, None, 3.0)] * 4 + [rec(False, None, None, None)] * 4      # b: 4 of 8 false alarms
            + [rec(True, 10.0, 9.0, 5.0)] * 4)                                           # both timely
    d = paired_differences(recs, "a", "b", n_boot=200)
    assert d["far"][0] == pytest.approx(-0.5) and d["far"][1] < 0 < 0.01 - d["far"][2]   # the interval excludes 0
    assert d["timely_rate"] == (0.0, 0.0, 0.0)
    assert d["lead_time_median_s"][0] == pytest.approx(-4.0)                                # a fires 4 s later
    same = paired_differences(recs, "a", "a", n_boot=50)
    assert all(v == (0.0, 0.0, 0.0) for v in same.values())
