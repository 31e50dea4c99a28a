"""The pluggable detectors on hand-made observations (hexatip_gym.detectors)."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym
from hexatip_gym.detectors import available_detectors, make_detector
from hexatip_gym.detectors.builtin import up_in_body

HAND = ["fasm", "tilt", "zmp", "nesm"]


@pytest.fixture(scope="module")
def level():
    """(obs_names, robot, a level six-leg standing observation, a level tripod observation)."""
    out = {}
    for stance in ("all", "135"):
        env = gym.make("hexatip_gym/HexapodTip-v0", scenario={"stance": stance, "tilt_peak_deg": -1.0,
                                                             "tilt_start_s": 50.0}, counterfactual=False)
        obs, _ = env.reset(seed=0)
        for _ in range(10):
            obs, *_ = env.step(hexatip_gym.commands.NOOP)
        out[stance] = obs.astype(float)
        names, robot = env.unwrapped.obs_names, env.unwrapped.robot
        env.close()
    return names, robot, out["all"], out["135"]


def _tilted(names, obs, deg=30.0):
    """The same observation with the IMU tilted ``deg`` nose-down about body y, the forces on the front
    legs (1, 4) and a low estimated margin: what a robot tipping forward would read."""
    o = obs.copy()
    ix = {n: i for i, n in enumerate(names)}
    h = math.radians(deg) / 2
    o[[ix["imu_qw"], ix["imu_qx"], ix["imu_qy"], ix["imu_qz"]]] = [math.cos(h), 0.0, math.sin(h), 0.0]
    fz = [ix[f"force_z{n}"] for n in range(1, 7)]
    tot = o[fz].sum()
    w = np.array([0.45, 0.02, 0.01, 0.45, 0.05, 0.02])
    o[fz] = tot * w / w.sum()
    o[ix["fasm_est_deg"]] = 3.0
    return o


def test_registry():
    assert set(available_detectors()) == {"fasm", "fasm-ttf", "tilt", "zmp", "nesm", "learned"}
    with pytest.raises(ValueError, match="unknown detector"):
        make_detector("nope", [])


@pytest.mark.parametrize("name", HAND)
def test_level_scores_low_tilted_higher(level, name):
    names, robot, lvl, _ = level
    d = make_detector(name, names, robot, 0.02)
    d.reset()
    s_level = d.update(lvl)
    assert s_level < d.threshold, (name, s_level)
    d.reset()
    s_tilt = d.update(_tilted(names, lvl))
    assert s_tilt > s_level, (name, s_level, s_tilt)


def test_hand_values(level):
    names, robot, lvl, tripod = level
    assert make_detector("fasm", names, robot).update(lvl) == pytest.approx(20.0 - lvl[names.index("fasm_est_deg")])
    assert make_detector("tilt", names, robot).update(lvl) < 1.0
    assert make_detector("tilt", names, robot).update(_tilted(names, lvl, 30.0)) == pytest.approx(30.0, abs=1e-6)
    assert abs(make_detector("zmp", names, robot).update(lvl)) < 0.1          # CoP near the centroid
    h6 = -make_detector("nesm", names, robot).update(lvl)
    h3 = -make_detector("nesm", names, robot).update(tripod)
    assert 0.5 < h6 < 1.2 and 0.1 < h3 < h6                                  # a tripod is less stable
    assert np.allclose(up_in_body([1.0, 0.0, 0.0, 0.0]), [0.0, 0.0, 1.0])


def test_fasm_ttf_predicts_the_zero_crossing(level):
    names, robot, lvl, _ = level
    d = make_detector("fasm-ttf", names, robot, 0.02)
    i = names.index("fasm_est_deg")
    o = lvl.copy()
    for k in range(40):                      # margin falls at 20 °/s from 30°
        o[i] = 30.0 - 20.0 * 0.02 * k
        s = d.update(o)
    assert d.time_to_fall() == pytest.approx(o[i] / 20.0, rel=1e-6)
    assert s == -d.time_to_fall()
    d.reset()
    assert d.update(lvl) == -60.0            # no history yet: no prediction


def test_detectors_import_without_torch():
    code = ("import sys; sys.modules['torch'] = None\n"
            "import hexatip_gym.detectors as D\n"
            "assert 'learned' in D.available_detectors()\n"
            "try:\n    D.make_detector('learned', [])\nexcept ImportError as e:\n    print('ERR', e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "ERR" in out and "train" in out


def test_learned_weights_only_round_trip(tmp_path, level):
    torch = pytest.importorskip("torch")
    from hexatip_gym.detectors import learned
    cfg = {"window": 25, "channels": 8, "kernel": 5, "features": learned.N_FEATURES,
           "mean": [0.0] * learned.N_FEATURES, "std": [1.0] * learned.N_FEATURES, "threshold": 0.25}
    torch.manual_seed(0)
    net = learned.build_net(cfg)
    path = tmp_path / "det.pt"
    torch.save(net.state_dict(), path)
    path.with_suffix(".json").write_text(json.dumps(cfg))
    net2, cfg2 = learned.load_model(path)
    x = torch.randn(3, learned.N_FEATURES, 25)
    with torch.no_grad():
        assert torch.equal(net(x), net2(x))
    names, robot, lvl, _ = level
    d = make_detector("learned", names, robot, 0.02, weights=str(path))
    assert d.threshold == 0.25
    s = [d.update(lvl) for _ in range(30)]
    assert all(np.isfinite(s)) and s[-1] == pytest.approx(s[-2])   # a steady window: a steady score


def test_learned_calibration_rule_known_answer():
    """The threshold: the highest one with validation timely rate >= min_timely (here all 4 of 4 → the
    lowest pre-deadline max, 2.0), its FAR over the safe episodes' max scores."""
    pytest.importorskip("torch")
    from hexatip_gym.detectors import train_learned as learned
    t = np.arange(10) * 1.0
    eps, scores = [], []
    for pre_max in (5.0, 3.0, 2.0, 4.0):        # recoverable falls: t_last = 4, fall at 9
        s = np.zeros(10)
        s[4], s[8] = pre_max, 99.0               # the 99 comes after t_last: it does not count
        eps.append({"t": t, "fell": True, "t_fall": 9.0, "t_last": 4.0})
        scores.append(s)
    for safe_max in (1.0, 2.5, 6.0):
        eps.append({"t": t, "fell": False, "t_fall": None, "t_last": None})
        scores.append(np.full(10, safe_max))
    cal = learned.calibrate(scores, eps, min_timely=0.95)
    assert cal["threshold"] == 2.0 and cal["val_timely"] == 1.0 and cal["val_far"] == pytest.approx(2 / 3)
    cal = learned.calibrate(scores, eps, min_timely=0.75)          # 3 of 4 suffice → 3.0, FAR 1/3
    assert cal["threshold"] == 3.0 and cal["val_timely"] == 0.75 and cal["val_far"] == pytest.approx(1 / 3)


def _synthetic_episodes(names, lvl, rng, count, prefix, t_last):
    """``count`` noisy level-ground episodes of 120 ticks; the even ones fall (the estimated margin falls
    steadily from 30° to −5°, t_fall 2.38 s, ``t_last(k)``)."""
    eps = []
    for k in range(count):
        fell = k % 2 == 0
        n = 120
        obs = np.repeat(lvl[None].astype(np.float32), n, axis=0) + rng.normal(0, 1e-3, (n, len(lvl))).astype(np.float32)
        if fell:
            obs[:, names.index("fasm_est_deg")] = np.linspace(30.0, -5.0, n)
        eps.append({"obs": obs, "t": np.arange(n) * 0.02, "fell": fell, "t_fall": 2.38 if fell else None,
                    "t_last": t_last(k) if fell else None, "scenario": f"{prefix}{k}"})
    return eps


def test_learned_training_runs_and_writes_weights_only_files(tmp_path, level):
    """A tiny training on synthetic episodes (a fall: a steadily rising tilt) writes a loadable model."""
    torch = pytest.importorskip("torch")
    from hexatip_gym.detectors import train_learned as learned
    names, robot, lvl, _ = level
    rng = np.random.default_rng(0)
    eps = _synthetic_episodes(names, lvl, rng, 6, "s", lambda k: 1.5)
    data = tmp_path / "d.npz"
    learned.save_data(eps, data, names)
    out = tmp_path / "m.pt"
    rec = learned.train_learned_detector(out, data=data, minutes=0.2, max_epochs=2, window=10, channels=4,
                                         dilations=(1,), val_frac=0.5, horizon_s=1.0)
    assert out.is_file() and out.with_suffix(".json").is_file() and np.isfinite(rec["threshold"])
    assert rec["training"]["val_episodes"] == 3 and "timely" in rec["threshold_rule"]
    state = torch.load(out, weights_only=True)
    assert all(isinstance(v, torch.Tensor) for v in state.values())
    d = make_detector("learned", names, robot, 0.02, weights=str(out))
    assert np.isfinite(d.update(lvl))


def test_learned_t_last_labels_hand_made_episode():
    """v3 labels: a recoverable fall is positive on [t_last − pre_s, t_last] (weight 1 − post_weight) and
    after t_last (post_weight), earlier ticks left out; a fall with no t_last: the last horizon_s, weighted
    unrecoverable_weight; a safe episode: every neg_stride-th tick negative, weights summing to 1."""
    pytest.importorskip("torch")
    from hexatip_gym.detectors import train_learned as learned
    t = np.round(np.arange(100) * 0.1, 10)                   # 0.0 … 9.9 s
    rec = {"t": t, "fell": True, "t_fall": 9.9, "t_last": 6.0}
    y, w = learned.tick_labels(rec, pre_s=2.0, post_weight=0.25)
    assert (y == 1).all()
    pre = (t >= 4.0) & (t <= 6.0)
    assert (w[t < 4.0 - 1e-9] == 0).all() and np.count_nonzero(w[pre]) == 21
    assert w[pre].sum() == pytest.approx(0.75) and w[t > 6.0].sum() == pytest.approx(0.25)
    unrec = {"t": t, "fell": True, "t_fall": 9.9, "t_last": None}
    y, w = learned.tick_labels(unrec, horizon_s=3.0, unrecoverable_weight=0.5)
    assert w.sum() == pytest.approx(0.5) and (w[t < 6.9 - 1e-9] == 0).all() and (w[t >= 6.9] > 0).all()
    safe = {"t": t, "fell": False, "t_fall": None, "t_last": None}
    y, w = learned.tick_labels(safe, neg_stride=4)
    assert (y == 0).all() and np.count_nonzero(w) == 25 and w.sum() == pytest.approx(1.0)
    y, keep = learned.tick_labels(rec, label_mode="fall", horizon_s=3.0)   # v2: the last 3 s, weight 1
    assert set(np.unique(keep)) == {0.0, 1.0} and keep[t >= 6.9].all() and not keep[t < 6.9 - 1e-9].any()
    with pytest.raises(ValueError):
        learned.tick_labels(rec, label_mode="nope")


def test_learned_threshold_rule_matches_fasm_timely():
    """min_timely = fasm's timely rate on the same episodes: fasm (ξ_f − S_est ≥ 0 before t_last) catches
    2 of 2 recoverable falls → the rule keeps every one of them timely (θ = the lowest pre-deadline max)."""
    pytest.importorskip("torch")
    from hexatip_gym.detectors import train_learned as learned
    names = ["a", "fasm_est_deg"]
    t = np.arange(10) * 1.0
    eps, scores = [], []
    for pre_max, margin in ((3.0, 10.0), (1.5, 19.0)):          # fasm fires on both (S_est ≤ 20 before t_last)
        obs = np.full((10, 2), 30.0)
        obs[2:, 1] = margin
        eps.append({"t": t, "obs": obs, "fell": True, "t_fall": 9.0, "t_last": 5.0})
        s = np.zeros(10)
        s[3] = pre_max
        scores.append(s)
    for safe_max in (1.0, 2.0, 4.0):
        eps.append({"t": t, "obs": np.full((10, 2), 25.0), "fell": False, "t_fall": None, "t_last": None})
        scores.append(np.full(10, safe_max))
    fasm = learned.operating_point(learned.fasm_scores(eps, names), eps, 0.0)
    assert fasm["timely"] == 1.0 and fasm["far"] == 0.0
    cal = learned.calibrate(scores, eps, fasm["timely"])
    assert cal["threshold"] == 1.5 and cal["val_timely"] == 1.0 and cal["val_far"] == pytest.approx(2 / 3)
    assert learned.operating_point(scores, eps, 2.5)["timely"] == 0.5


def test_learned_stratified_folds_spread_recoverable_falls():
    pytest.importorskip("torch")
    from hexatip_gym.detectors import train_learned as learned
    eps = ([{"fell": False, "t_last": None}] * 20 + [{"fell": True, "t_last": 1.0}] * 8
           + [{"fell": True, "t_last": None}] * 12)
    f = learned.stratified_folds(eps, 4, np.random.default_rng(0))
    rec = f[20:28]
    assert sorted(np.bincount(rec, minlength=4)) == [2, 2, 2, 2]
    assert sorted(np.bincount(f, minlength=4)) == [10, 10, 10, 10]
    assert (learned.stratified_folds(eps, 4, np.random.default_rng(0)) == f).all()   # seeded


@pytest.mark.parametrize("ttf_scale_s", [None, 5.0])
def test_learned_members_merge_to_the_mean_logit(tmp_path, level, ttf_scale_s):
    """An ensemble file (``members: K``, keys m<i>.…) loads as one network whose outputs are the members'
    mean: the logit, and with ``ttf_scale_s`` (the time-to-fall head) both outputs."""
    torch = pytest.importorskip("torch")
    from hexatip_gym.detectors import learned
    cfg = {"window": 25, "channels": 8, "kernel": 5, "dilations": [1, 2], "features": learned.N_FEATURES,
           "dropout": 0.1, "members": 3, "mean": [0.0] * learned.N_FEATURES, "std": [1.0] * learned.N_FEATURES,
           "threshold": 0.0, **({"ttf_scale_s": ttf_scale_s} if ttf_scale_s else {})}
    torch.manual_seed(0)
    nets = [learned.build_net(cfg).eval() for _ in range(3)]
    assert nets[0](torch.zeros(1, learned.N_FEATURES, 25)).shape == (1, 2 if ttf_scale_s else 1)
    path = tmp_path / "ens.pt"
    torch.save({f"m{i}.{k}": v for i, n in enumerate(nets) for k, v in n.state_dict().items()}, path)
    path.with_suffix(".json").write_text(json.dumps(cfg))
    merged, _ = learned.load_model(path)
    x = torch.randn(4, learned.N_FEATURES, 25)
    with torch.no_grad():
        want = torch.stack([n(x) for n in nets]).mean(0)
        assert torch.allclose(merged(x), want, atol=1e-5)


def test_learned_cross_fitted_training_from_draws(tmp_path, level):
    """v3 path: two draws (one .npz each, ``seeds``), t_last labels, K = 2 cross-fitted members, the
    threshold on the out-of-fold scores at fasm's timely rate; the file loads as one detector; the same
    seed gives the same model."""
    torch = pytest.importorskip("torch")
    from hexatip_gym.detectors import train_learned as learned
    names, robot, lvl, _ = level
    rng = np.random.default_rng(0)
    paths = []
    for d in range(2):
        eps = _synthetic_episodes(names, lvl, rng, 8, f"d{d}s", lambda k: 1.5 if k % 4 == 0 else None)
        paths.append(tmp_path / f"d{d}.npz")
        learned.save_data(eps, paths[-1], names)
    kw = {"seeds": [None, 5], "episodes": [None, 6], "data": [str(p) for p in paths], "minutes": 0.5, "max_epochs": 2,
          "window": 10, "channels": 4, "dilations": (1,), "folds": 2, "label_mode": "t_last", "pre_s": 0.5,
          "min_timely": "fasm", "dropout": 0.1, "aug_noise": 0.05, "es_frac": 0.5, "patience": 1}
    rec = learned.train_learned_detector(tmp_path / "m.pt", **kw)
    t = rec["training"]
    assert rec["members"] == 2 and t["episodes"] == 14 and [d["episodes"] for d in t["draws"]] == [8, 6]
    assert t["fasm_oof_timely"] == 1.0 and t["oof_timely"] == 1.0 and "fasm" in rec["threshold_rule"]
    state = torch.load(tmp_path / "m.pt", weights_only=True)
    assert {k.split(".")[0] for k in state} == {"m0", "m1"}
    d = make_detector("learned", names, robot, 0.02, weights=str(tmp_path / "m.pt"))
    assert d.threshold == rec["threshold"] and np.isfinite(d.update(lvl))
    assert all((tmp_path / f"d{d}.features.npz").is_file() for d in range(2))     # the featurized draws, reused below
    # again as ``train.py --task detector --data A.npz,B.npz`` passes it: one comma-separated string
    rec2 = learned.run_from_config({**kw, "data": ",".join(kw["data"]), "out_path": str(tmp_path / "m2.pt"),
                                   "threads": torch.get_num_threads()})    # the same thread count: the same sums
    assert rec2["training"]["draws"][0]["collect_s"] is None          # loaded, not collected
    assert rec2["threshold"] == rec["threshold"]
    state2 = torch.load(tmp_path / "m2.pt", weights_only=True)
    assert all(torch.equal(state[k], state2[k]) for k in state)


def _ensemble_file(tmp_path, **cfg_over):
    """A 3-member detector file, its JSON changed by ``cfg_over`` (None: the key removed)."""
    torch = pytest.importorskip("torch")
    from hexatip_gym.detectors import learned
    cfg = {"window": 25, "channels": 8, "kernel": 5, "dilations": [1, 2], "features": learned.N_FEATURES,
           "members": 3, "mean": [0.0] * learned.N_FEATURES, "std": [1.0] * learned.N_FEATURES,
           "threshold": 0.0}
    torch.manual_seed(0)
    nets = [learned.build_net(cfg) for _ in range(3)]
    state = {f"m{i}.{k}": v for i, n in enumerate(nets) for k, v in n.state_dict().items()}
    path = tmp_path / "ens.pt"
    if cfg_over.pop("nan_weight", False):
        state["m1.0.weight"][0, 0, 0] = float("nan")
    torch.save(state, path)
    cfg.update(cfg_over)
    for k in [k for k, v in cfg.items() if v is None]:
        del cfg[k]
    path.with_suffix(".json").write_text(json.dumps(cfg))
    return path


@pytest.mark.parametrize("change, match", [
    ({"nan_weight": True}, "non-finite"), ({"threshold": float("nan")}, "threshold"),
    ({"threshold": None}, "threshold"), ({"mean": [float("nan")] + [0.0] * 36}, "mean"),
    ({"std": [0.0] * 37}, "std"), ({"std": [1.0] * 36}, "std"), ({"members": 2}, "members 2 but .* holds 3"),
    ({"members": None}, "holds 3"), ({"members": 0}, "members"), ({"window": 0}, "window"),
    ({"window": 4}, "receptive field"), ({"channels": 10 ** 7}, "channels"), ({"dilations": []}, "dilations"),
])
def test_learned_detector_files_are_validated_at_load(tmp_path, change, match):
    """Issue #26.5: NaN weights / threshold / statistics (a detector that never fires), a members count
    other than the file's (another model), members 0 / window 0 (an IndexError at first use) are refused
    at load with one line."""
    pytest.importorskip("torch")
    from hexatip_gym.baselines.ppo import UntrustedModelError
    from hexatip_gym.detectors import learned
    learned.load_model(_ensemble_file(tmp_path))                # the unchanged file loads
    with pytest.raises(UntrustedModelError, match=match) as e:
        learned.load_model(_ensemble_file(tmp_path, **change))
    assert "\n" not in str(e.value)


def test_learned_detector_threshold_override_must_be_finite(tmp_path, level):
    pytest.importorskip("torch")
    names, robot, _, _ = level
    with pytest.raises(ValueError, match="finite"):
        make_detector("learned", names, robot, 0.02, weights=str(_ensemble_file(tmp_path)), threshold=float("nan"))
