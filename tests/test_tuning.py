"""Issue #25: one threshold rule for every detector (hexatip_gym.tuning) and the tuned-thresholds file."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from hexatip_gym.detection import validate_tuned
from hexatip_gym.tuning import load_tuned, main, rates_at, timely_threshold, tune_records, write_tuned


def test_the_rule_on_hand_made_scores():
    pre = [0.5, 2.0, 0.1, 0.9]                       # the pre-deadline maxima of four recoverable falls
    assert timely_threshold(pre, 1.0) == 0.1         # every fall timely: the weakest one's max
    assert timely_threshold(pre, 0.75) == 0.5        # 3 of 4
    assert timely_threshold(pre, 0.7) == 0.5         # ⌈0.7·4⌉ = 3 of 4
    assert timely_threshold(pre, 0.5) == 0.9
    assert timely_threshold(pre, 0.25) == 2.0
    assert timely_threshold(pre, 0.0) == 2.0         # no requirement: the highest score still fires once
    assert timely_threshold([1.0, 1.0, 1.0], 1.0) == 1.0
    assert timely_threshold([-math.inf, 1.0, 2.0], 1.0) == -math.inf      # a fall never scored before t_last
    assert timely_threshold([-math.inf, 1.0, 2.0], 2 / 3) == 1.0
    assert timely_threshold([], 1.0) == -math.inf
    with pytest.raises(ValueError, match="target"):
        timely_threshold(pre, 1.5)
    for target in (1.0, 0.75, 0.5, 0.25):            # the rule's threshold meets the target, one step up does not
        th = timely_threshold(pre, target)
        assert rates_at(pre, [], th)["timely"] >= target
        higher = [p for p in pre if p > th]
        if higher:
            assert rates_at(pre, [], min(higher))["timely"] < target


def test_the_learned_detector_calibrates_by_the_same_rule():
    pytest.importorskip("torch")
    from hexatip_gym.detectors.train_learned import calibrate
    rng = np.random.default_rng(3)
    eps, scores = [], []
    for i in range(40):
        fell, t = i % 3 != 0, np.arange(100) * 0.02
        eps.append({"fell": fell, "t": t, "t_fall": 1.9 if fell else None,
                    "t_last": (1.0 if i % 2 else None) if fell else None})
        scores.append(rng.normal(size=100).cumsum())
    pre = [s[e["t"] <= e["t_last"]].max() for s, e in zip(scores, eps) if e["fell"] and e["t_last"] is not None]
    for target in (1.0, 0.9, 0.5):
        assert calibrate(scores, eps, target)["threshold"] == timely_threshold(pre, target)


def _rec(suite, wf, t_last, fasm, tilt):
    """A detection record: (max up to t_last, max) per detector; default thresholds 0 and 25."""
    def d(th, v):
        return {"threshold": th, "max_score_pre_deadline": v[0], "max_score": v[1], "t_detect": None,
                "ttf_at_detect": None}
    return {"suite": suite, "would_fall": wf, "recoverable": t_last is not None, "t_last": t_last,
            "detectors": {"fasm": d(0.0, fasm), "tilt": d(25.0, tilt)}}


RECS = [_rec("detect-train", True, 5.0, (3.0, 9.0), (30.0, 40.0)),
        _rec("detect-train", True, 5.0, (6.0, 9.0), (26.0, 40.0)),
        _rec("detect-train", True, None, (None, 9.0), (None, 40.0)),      # a fall no recovery saves: not used
        _rec("detect-train", False, None, (None, 4.0), (None, 20.0)),
        _rec("detect-train", False, None, (None, 2.0), (None, 27.0)),
        _rec("detect-train", False, None, (None, -1.0), (None, 10.0)),
        _rec("detect-train", False, None, (None, 3.0), (None, 12.0))]


def test_tune_records_known_answer():
    t = tune_records(RECS, ("fasm", "tilt"), target="fasm")
    # fasm at its default 0: both recoverable falls timely -> target 1.0 -> the weakest pre-deadline max
    assert t["fasm"]["target"] == 1.0 and t["fasm"]["threshold"] == 3.0
    assert t["fasm"]["far"] == pytest.approx(2 / 4)          # safe maxima 4 and 3 reach 3.0
    assert (t["fasm"]["default_far"], t["fasm"]["default_timely"]) == (pytest.approx(3 / 4), 1.0)
    assert t["tilt"]["threshold"] == 26.0 and t["tilt"]["far"] == pytest.approx(1 / 4)
    assert (t["tilt"]["recoverable"], t["tilt"]["safe"], t["tilt"]["episodes"]) == (2, 4, 7)
    t2 = tune_records(RECS, ("fasm",), target=0.5)
    assert t2["fasm"]["threshold"] == 6.0 and t2["fasm"]["far"] == 0.0


def test_tuned_file_round_trip_and_refusals(tmp_path):
    path = tmp_path / "tuned.yaml"
    write_tuned(tune_records(RECS, ("fasm", "tilt")), path, ["detect-train (7 episodes)"], "fasm", "test")
    raw = yaml.safe_load(path.read_text())
    assert raw["fasm"]["threshold"]["source"].startswith("tuned:") and "detect-train" in raw["fasm"]["threshold"]["source"]
    assert load_tuned(path) == {"fasm": 3.0, "tilt": 26.0}

    def refused(edit, match):
        bad = yaml.safe_load(path.read_text())
        edit(bad)
        p = tmp_path / "bad.yaml"
        p.write_text(yaml.safe_dump(bad))
        with pytest.raises(ValueError, match=match):
            load_tuned(p)

    refused(lambda r: r.update(fasmm=r["fasm"]), "unknown detector 'fasmm'")
    refused(lambda r: r.update(learned=r["fasm"]), "unknown detector 'learned'")
    refused(lambda r: r["fasm"].update(thresold=r["fasm"]["threshold"]), "unknown")
    refused(lambda r: r["fasm"]["threshold"].update(value=float("nan")), "finite")
    refused(lambda r: r["tilt"]["threshold"].update(value=float("inf")), "finite")
    refused(lambda r: r["tilt"]["threshold"].update(value="3.0"), "finite")
    refused(lambda r: r["tilt"]["threshold"].update(value=True), "finite")
    refused(lambda r: r["tilt"]["threshold"].pop("source"), "'value' and 'source'")
    refused(lambda r: r["tilt"]["threshold"].update(source="assumed: 3"), "tuned:")
    refused(lambda r: r["tilt"]["training"].update(test_far=0.1), "unknown keys")
    with pytest.raises(ValueError, match="mapping"):
        validate_tuned([1, 2], "x.yaml")


def test_tuning_command_on_training_records_only(tmp_path, capsys):
    rec_path = tmp_path / "detection_episodes.jsonl"
    five = {d: RECS[0]["detectors"]["fasm"] for d in ("fasm-ttf", "zmp", "nesm")}
    recs = [{**r, "detectors": {**r["detectors"], **{d: r["detectors"]["fasm"] for d in five}}} for r in RECS]
    rec_path.write_text("".join(json.dumps(r) + "\n" for r in recs))
    out = tmp_path / "tuned.yaml"
    main(["--records", str(rec_path), "--out", str(out)])
    assert load_tuned(out)["fasm"] == 3.0 and set(load_tuned(out)) == {"fasm", "fasm-ttf", "tilt", "zmp", "nesm"}
    assert "training FAR" in capsys.readouterr().out
    test_path = tmp_path / "test_records.jsonl"                 # records of a test draw: refused
    test_path.write_text("".join(json.dumps({**r, "suite": "detect@1"}) + "\n" for r in recs))
    with pytest.raises(ValueError, match="training draws"):
        main(["--records", str(test_path), "--out", str(tmp_path / "t2.yaml")])
    with pytest.raises(SystemExit):
        main(["--suite", "detect", "--out", str(tmp_path / "t3.yaml")])


def test_evaluate_refuses_a_bad_tuned_file_before_any_episode(tmp_path, capsys):
    from hexatip_gym.cli.evaluate import main as evaluate
    bad = tmp_path / "tuned.yaml"
    bad.write_text("fasm:\n  threshold: {value: .nan, source: 'tuned: x'}\n")
    with pytest.raises(SystemExit, match="finite"):
        evaluate(["--detectors", "fasm", "--suite", "detect-small", "--episodes", "1", "--tuned", str(bad),
                  "--out", str(tmp_path / "run")])
    assert not (tmp_path / "run" / "detection_episodes.jsonl").exists()


def test_the_shipped_tuned_file_loads_and_says_where_it_came_from():
    from hexatip_gym.tuning import TUNED_CONFIG
    tuned = load_tuned()
    assert set(tuned) == {"fasm", "fasm-ttf", "tilt", "zmp", "nesm"}
    raw = yaml.safe_load(TUNED_CONFIG.read_text())
    for entry in raw.values():
        src = entry["threshold"]["source"]
        draws = src.split(" on ", 1)[1].split(":")[0]           # "detect-v2-train (300 episodes), …"
        assert all(d.strip().split(" ")[0].split("@")[0].endswith("-train") for d in draws.split("),") if d.strip())
        assert entry["training"]["timely"] >= entry["training"]["target"]
        assert entry["training"]["far"] <= 1.0 and entry["training"]["recoverable"] > 0


def test_evaluate_scores_every_builtin_at_default_and_shipped_tuned_thresholds(tmp_path):
    import csv

    from hexatip_gym.cli.evaluate import main as evaluate
    assert evaluate(["--detectors", "fasm,zmp", "--suite", "detect-small", "--episodes", "1", "--workers", "1",
                     "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader(open(tmp_path / "detection.csv")))
    tuned = load_tuned()
    assert [(r["detector"], r["threshold_rule"]) for r in rows] == [("fasm", "default"), ("fasm", "tuned"),
                                                                    ("zmp", "default"), ("zmp", "tuned")]
    assert float(rows[1]["threshold"]) == pytest.approx(tuned["fasm"], rel=1e-3)
    assert float(rows[3]["threshold"]) == pytest.approx(tuned["zmp"], rel=1e-3)
