"""evaluate.py end to end: table, episodes.jsonl, summary.csv, plots; results independent of --workers."""
import csv
import json
import os

import pytest

import evaluate

SUITE = """
defaults: {tilt_rate_deg_s: 6.0, tilt_ramp_s: 0.3, hold_s: 1.5, tilt_start_s: 1.0}
scenarios:
  - {name: quick-climb, stance: "135", tilt_azimuth_deg: 90.0, tilt_peak_deg: -40.0}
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
    assert "success [95% CI]" in table and "threshold" in table
    lines = table.splitlines()
    head = next(i for i, line in enumerate(lines) if "success [95% CI]" in line)
    assert max(len(line) for line in lines[head:head + 4]) <= 120        # header, rule, two policies
    r2 = _run(suite, tmp_path / "w2", 2)
    timing = set(evaluate.TIMING_FIELDS)                 # wall-clock measurements differ run to run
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


@pytest.mark.parametrize("argv", [
    ["--policy", "nope"], ["--suite", "no-such-suite"], ["--policy", ""], ["--policy", ","], ["--suite", ""],
    ["--workers", "0"], ["--workers", "-1"], ["--episodes", "0"], ["--episodes", "-1"], ["--format", "html"],
    ["--resume"], ["--overwrite"], ["--resume", "--overwrite", "--out", "x"], ["--seed", "abc"],
])
def test_bad_cli_values_exit_2_at_once(suite, argv, capsys):
    args = argv if "--suite" in argv else argv + ["--suite", suite]
    with pytest.raises(SystemExit) as e:
        evaluate.main(args)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and ": error: " in err[-1]          # one line saying what is wrong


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


# ------------------------------------------------------------------------------------------- hardening
BAD = """
defaults: {tilt_rate_deg_s: 6.0, tilt_ramp_s: 0.3, hold_s: 1.0, tilt_start_s: 1.0}
scenarios:
  - {name: ok,        stance: "135", tilt_azimuth_deg: 0.0, tilt_peak_deg: 5.0}
  - {name: too-steep, stance: "135", tilt_azimuth_deg: 90.0, tilt_peak_deg: -85.0}
"""


@pytest.fixture(scope="module")
def bad_suite(tmp_path_factory):
    p = tmp_path_factory.mktemp("bad") / "bad.yaml"
    p.write_text(BAD)
    return str(p)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_raising_episode_is_recorded_and_the_run_finishes(bad_suite, tmp_path, workers):
    """A tilt peak the Stewart platform cannot reach raises PlatformPoseError in the env: with a pool of
    workers this used to hang (the exception did not unpickle); now it is a record with its error."""
    code = evaluate.main(["--policy", "none", "--suite", bad_suite, "--workers", str(workers), "--out", str(tmp_path)])
    assert code == 1
    recs = {r["scenario"]: r for r in map(json.loads, open(tmp_path / "episodes.jsonl"))}
    assert recs["ok"]["error"] is None and recs["ok"]["success"]
    assert recs["too-steep"]["error"].startswith("PlatformPoseError")
    rows = list(csv.DictReader(open(tmp_path / "summary.csv")))
    assert rows[0]["errors"] == "1"


def test_existing_out_is_refused_and_resume_continues(suite, tmp_path, capsys):
    out = tmp_path / "run"
    assert evaluate.main(["--policy", "none", "--suite", suite, "--workers", "1", "--out", str(out)]) == 0
    with pytest.raises(SystemExit, match="exists"):
        evaluate.main(["--policy", "none", "--suite", suite, "--workers", "1", "--out", str(out)])
    capsys.readouterr()
    path = out / "episodes.jsonl"
    path.write_text(path.read_text().splitlines()[0] + "\n")      # as if killed after the first episode
    # --resume runs only the missing episode and ends with both, in suite order
    assert evaluate.main(["--policy", "none", "--suite", suite, "--workers", "1", "--out", str(out), "--resume"]) == 0
    assert "(1 run now)" in capsys.readouterr().out
    recs = [json.loads(line) for line in open(out / "episodes.jsonl")]
    assert [r["scenario"] for r in recs] == ["quick-climb", "quick-safe"]
    # --overwrite starts again and removes stale outputs
    (out / "confusion.csv").write_text("stale")
    assert evaluate.main(["--policy", "none", "--suite", suite, "--workers", "1", "--episodes", "1", "--out", str(out),
                          "--overwrite"]) == 0
    assert not (out / "confusion.csv").exists()
    assert json.loads((out / evaluate.SETTINGS_FILE).read_text())["episodes"] == 1      # the new run's settings
    assert len(open(out / "episodes.jsonl").readlines()) == 1


@pytest.mark.parametrize("sub", ["", "sub"])
def test_unwritable_out_fails_before_the_run(suite, tmp_path, capsys, sub):
    """--out onto a file (or below one): one line, exit 2, not a traceback after the run."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(SystemExit) as e:
        evaluate.main(["--policy", "none", "--suite", suite, "--workers", "1", "--out", str(blocker / sub)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and "Traceback" not in err[0]
    assert blocker.read_text() == ""


def test_a_second_run_into_a_locked_out_is_refused(suite, tmp_path, capsys):
    """Issue #26.2: while one run holds --out, another (even --resume) exits 2 at once, changing nothing."""
    out = tmp_path / "run"
    with evaluate.hold_out(out):                # what the first run holds for its whole life
        (out / "episodes.jsonl").write_text('{"first": 1}\n')
        for extra in ([], ["--resume"], ["--overwrite"]):
            with pytest.raises(SystemExit) as e:
                evaluate.main(["--policy", "random", "--suite", suite, "--workers", "1", "--out", str(out), *extra])
            assert e.value.code == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and "in use by another evaluate run" in err[0] and str(os.getpid()) in err[0]
        assert (out / "episodes.jsonl").read_text() == '{"first": 1}\n'
    assert evaluate.main(["--policy", "none", "--suite", suite, "--workers", "1", "--episodes", "1",
                          "--out", str(out), "--overwrite"]) == 0                 # released when the run ends


def test_a_second_process_is_refused_while_the_first_runs(suite, tmp_path):
    """The lock is the kernel's (flock): a second evaluate process is refused, and the first one's records
    are all there when it ends."""
    import subprocess
    import sys
    out = tmp_path / "run"
    with evaluate.hold_out(out):
        r = subprocess.run([sys.executable, "-m", "hexatip_gym.cli.evaluate", "--policy", "random", "--suite", suite,
                            "--out", str(out), "--resume"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "in use" in r.stderr


def test_resume_with_other_settings_is_refused(suite, tmp_path, capsys):
    """Issue #26.3: --resume with other policies / episodes / counterfactual / seed is refused (exit 2) and
    the finished records stay as they were."""
    out = tmp_path / "run"
    assert evaluate.main(["--policy", "none,threshold", "--suite", suite, "--workers", "1", "--out", str(out)]) == 0
    before = (out / "episodes.jsonl").read_text()
    assert before.count("\n") == 4
    for changed in (["--policy", "none"], ["--policy", "none,threshold", "--episodes", "1"],
                    ["--policy", "none,threshold", "--no-counterfactual"], ["--policy", "none,threshold", "--seed", "3"]):
        capsys.readouterr()
        with pytest.raises(SystemExit) as e:
            evaluate.main(["--suite", suite, "--workers", "1", "--out", str(out), "--resume", *changed])
        assert e.value.code == 2, changed
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "other settings" in err[0], (changed, err)
        assert (out / "episodes.jsonl").read_text() == before
    # the suite file edited in between: the same job keys would name other episodes
    capsys.readouterr()
    original = open(suite).read()
    try:
        open(suite, "w").write(original.replace("tilt_peak_deg: 6.0", "tilt_peak_deg: 7.0"))
        with pytest.raises(SystemExit) as e:
            evaluate.main(["--policy", "none,threshold", "--suite", suite, "--workers", "1", "--out", str(out), "--resume"])
        assert e.value.code == 2 and "scenarios" in capsys.readouterr().err
    finally:
        open(suite, "w").write(original)
    assert (out / "episodes.jsonl").read_text() == before
    # the same settings: nothing to run, every record kept
    assert evaluate.main(["--policy", "none,threshold", "--suite", suite, "--workers", "1", "--out", str(out),
                          "--resume"]) == 0
    assert (out / "episodes.jsonl").read_text() == before


def test_resume_of_a_run_without_recorded_settings_checks_its_records(suite, tmp_path, capsys):
    """A run from before run_settings.json: --resume refuses records that are not episodes of this run."""
    out = tmp_path / "run"
    assert evaluate.main(["--policy", "none,threshold", "--suite", suite, "--workers", "1", "--out", str(out)]) == 0
    (out / evaluate.SETTINGS_FILE).unlink()
    before = (out / "episodes.jsonl").read_text()
    with pytest.raises(SystemExit) as e:
        evaluate.main(["--policy", "none", "--suite", suite, "--workers", "1", "--out", str(out), "--resume"])
    assert e.value.code == 2 and "not episodes of this run" in capsys.readouterr().err
    assert (out / "episodes.jsonl").read_text() == before
    assert evaluate.main(["--policy", "none,threshold", "--suite", suite, "--workers", "1", "--out", str(out),
                          "--resume"]) == 0
    assert (out / "episodes.jsonl").read_text() == before
    assert json.loads((out / evaluate.SETTINGS_FILE).read_text())["policies"] == ["none", "threshold"]


def test_plots_for_a_ppo_policy_name_are_plain_file_names():
    assert evaluate.plot_file_name({"policy": "ppo:models/ppo_s0.zip", "scenario": "climb-135"}) == \
        "ppo_models_ppo_s0.zip_climb-135.png"


def test_no_counterfactual_is_marked_in_the_table(suite, tmp_path, capsys):
    assert evaluate.main(["--policy", "threshold", "--suite", suite, "--workers", "1", "--episodes", "1",
                          "--no-counterfactual"]) == 0
    assert "--no-counterfactual" in capsys.readouterr().out


def test_seed_redraws_a_randomized_suite():
    from hexatip_gym.scenarios import suite_scenarios
    a, b, c = suite_scenarios("random-small"), suite_scenarios("random-small", seed=7), suite_scenarios("random-small", seed=7)
    assert a != b and b == c and b[0].name.startswith("random-small@7")


@pytest.mark.parametrize("backend", ["process", "ray"])
def test_a_killed_worker_is_replaced_and_its_episode_rerun(suite, tmp_path, monkeypatch, backend):
    """SIGKILL of the worker running an episode: the process pool is replaced and what was in flight re-run;
    Ray re-runs that task (max_retries). Every episode is recorded once, without an error."""
    if backend == "ray":
        ray = pytest.importorskip("ray")
        import sys
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])   # the killing wrapper travels by value
    jobs = evaluate.make_jobs(evaluate.parse_args(["--policy", "none", "--suite", suite, "--workers", "2"]))
    jobs[0] = dict(jobs[0], _kill_marker=str(tmp_path / "killed"))
    got = []
    monkeypatch.setattr(evaluate, "run_episode", _killing_run_episode)
    run = evaluate.run_jobs if backend == "process" else evaluate.run_jobs_ray
    run(jobs, 2, lambda rec, tr: got.append(rec))
    assert sorted(r["scenario"] for r in got) == ["quick-climb", "quick-safe"]
    assert all(r["error"] is None for r in got)
    assert (tmp_path / "killed").exists()           # the first attempt really died


def _killing_run_episode(job):
    import os
    import signal
    marker = job.get("_kill_marker")
    if marker and not os.path.exists(marker):
        open(marker, "w").close()
        os.kill(os.getpid(), signal.SIGKILL)
    return evaluate._episode(job)


def test_sigint_keeps_the_finished_episodes(suite, tmp_path):
    """Records are appended as episodes finish: an interrupted run keeps them and --resume completes it."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path
    out = tmp_path / "run"
    root = Path(evaluate.__file__).resolve().parent
    cmd = [sys.executable, str(root / "evaluate.py"), "--policy", "none,threshold", "--suite", suite, "--workers", "1",
           "--out", str(out)]
    p = subprocess.Popen(cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    path = out / "episodes.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and not (path.exists() and path.read_text().count("\n") >= 1):
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    kept = [json.loads(line) for line in path.read_text().splitlines()]
    assert p.returncode in (0, 130), err.decode()[-500:]
    assert len(kept) >= 1
    if p.returncode == 130:
        assert b"--resume" in err
        assert evaluate.main(["--policy", "none,threshold", "--suite", suite, "--workers", "1", "--out", str(out),
                              "--resume"]) == 0
        assert len(path.read_text().splitlines()) == 4


def test_ray_backend_gives_the_records_of_one_worker(suite, tmp_path):
    """--backend ray (a local Ray started by itself) writes the same records as --workers 1."""
    pytest.importorskip("ray")
    r1 = _run(suite, tmp_path / "w1", 1)
    assert evaluate.main(["--policy", "none,threshold", "--suite", suite, "--backend", "ray", "--workers", "2",
                          "--out", str(tmp_path / "ray")]) == 0
    r2 = [json.loads(line) for line in open(tmp_path / "ray" / "episodes.jsonl")]
    strip = lambda rs: [{k: v for k, v in r.items() if k not in evaluate.TIMING_FIELDS} for r in rs]  # noqa: E731
    assert strip(r1) == strip(r2)


def test_detect_fasm_plus_paper_is_the_paper(suite, tmp_path):
    """detect:fasm+paper (the paper's own trigger through the detector interface) makes the paper's records."""
    assert evaluate.main(["--policy", "paper,detect:fasm+paper", "--suite", suite, "--workers", "1",
                          "--out", str(tmp_path)]) == 0
    recs = [json.loads(line) for line in open(tmp_path / "episodes.jsonl")]
    skip = set(evaluate.TIMING_FIELDS) | {"policy"}
    by = {}
    for r in recs:
        by.setdefault(r["scenario"], []).append({k: v for k, v in r.items() if k not in skip})
    for pair in by.values():
        assert pair[0] == pair[1]


def test_unknown_detect_policy_is_refused(suite):
    with pytest.raises(SystemExit):
        evaluate.main(["--policy", "detect:nope+paper", "--suite", suite])


def test_detection_track_from_the_cli(tmp_path, capsys):
    assert evaluate.main(["--detectors", "fasm,tilt", "--suite", "detect-small", "--episodes", "2", "--workers", "1",
                          "--out", str(tmp_path), "--tuned", "none"]) == 0
    assert "timely_rate" in capsys.readouterr().out
    rows = list(csv.DictReader(open(tmp_path / "detection.csv")))
    assert [r["detector"] for r in rows] == ["fasm", "tilt"] and (tmp_path / "roc.png").exists()
    assert {r["threshold_rule"] for r in rows} == {"default"}
    with pytest.raises(SystemExit):
        evaluate.main(["--detectors", "nope", "--suite", "detect-small"])


MIXED = """
seed: 11
env_kwargs: {max_recoveries: 2, posture_action: true}
defaults: {tilt_rate_deg_s: 6.0, tilt_ramp_s: 0.3, hold_s: 1.0, tilt_start_s: 1.0}
distribution: {stance: ["135"], tilt_azimuth_deg: [80.0, 100.0]}
families:
  - {name: plate, episodes: 1, distribution: {tilt_peak_deg: [-8.0, -6.0]}}
  - name: walk
    episodes: 1
    env: walk
    defaults: {terrain: flat, walk_cycles: 0.3, stand_s: 0.5}
    distribution: {direction_deg: [-5.0, 5.0]}
"""


def test_a_suite_with_a_walking_family_runs_each_episode_in_its_env(tmp_path):
    """Issue #13 (hard v3's walking `cliff` family): one suite, plate and walking episodes, the suite's
    env_kwargs passed to both envs; records as for any suite."""
    p = tmp_path / "mixed.yaml"
    p.write_text(MIXED)
    out = tmp_path / "out"
    assert evaluate.main(["--policy", "none,paper-repeat", "--suite", str(p), "--workers", "1", "--out", str(out)]) == 0
    recs = [json.loads(line) for line in open(out / "episodes.jsonl")]
    assert sorted((r["policy"], r["scenario"]) for r in recs) == [
        ("none", "mixed-plate-000"), ("none", "mixed-walk-000"),
        ("paper-repeat", "mixed-plate-000"), ("paper-repeat", "mixed-walk-000")]
    assert all(r["error"] is None and r["success"] for r in recs)
    walk = [r for r in recs if r["scenario"] == "mixed-walk-000"]
    assert all("distance_m" in r and "t_void_step" in r for r in walk)          # the walking env's scores
    assert all("distance_m" not in r for r in recs if r["scenario"] == "mixed-plate-000")


def test_detect_fasm_plus_paper_posture_is_paper_posture(tmp_path):
    """detect:fasm+paper-posture (paper-posture's rule with the paper's own trigger through the detector
    interface) makes paper-posture's records, on hard-small episodes where it re-fires and moves the body."""
    assert evaluate.main(["--policy", "paper-posture,detect:fasm+paper-posture", "--suite", "hard-small",
                          "--episodes", "2", "--workers", "1", "--no-counterfactual", "--out", str(tmp_path)]) == 0
    recs = [json.loads(line) for line in open(tmp_path / "episodes.jsonl")]
    skip = set(evaluate.TIMING_FIELDS) | {"policy"}
    by = {}
    for r in recs:
        by.setdefault(r["scenario"], []).append({k: v for k, v in r.items() if k not in skip})
    assert len(by) == 2 and all(len(p) == 2 for p in by.values())
    for pair in by.values():
        assert pair[0] == pair[1]
    assert max(r["n_commands"] for r in recs) >= 2            # a re-fire after the first touchdown is in the check


def test_detect_plus_paper_posture_needs_the_posture_action():
    import gymnasium as gym

    from baselines.detect import DetectPolicy
    env = gym.make("hexatip_gym/HexapodTip-v0", counterfactual=False)
    with pytest.raises(ValueError, match="posture_action"):
        DetectPolicy(env, "detect:fasm+paper-posture")
    env.close()
