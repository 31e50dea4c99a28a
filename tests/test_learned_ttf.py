"""The learned detector's time-to-fall head (issue #25): labels, scoring, files, ensembles."""
from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym
from hexatip_gym.detectors import make_detector

torch = pytest.importorskip("torch")
from hexatip_gym.detectors import learned, train_learned  # (need torch)


@pytest.fixture(scope="module")
def level():
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario={"stance": "all", "tilt_peak_deg": -1.0,
                                                         "tilt_start_s": 50.0}, counterfactual=False)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(hexatip_gym.commands.NOOP)
    names, robot = env.unwrapped.obs_names, env.unwrapped.robot
    env.close()
    return names, robot, obs.astype(float)


def test_ttf_labels_hand_made_episode():
    """A fall at 8 s, horizon 3 s, scale 5 s: ticks 5.0 … 8.0 s have target (8 − t) / 5 and share weight 1;
    a safe episode and ticks after the fall carry no weight."""
    t = np.round(np.arange(100) * 0.1, 10)
    tt, w = train_learned.ttf_labels({"t": t, "fell": True, "t_fall": 8.0}, horizon_s=3.0, scale_s=5.0)
    on = (t >= 5.0 - 1e-9) & (t <= 8.0 + 1e-9)
    assert np.count_nonzero(w) == 31 and w[on].sum() == pytest.approx(1.0) and (w[~on] == 0).all()
    assert tt[t == 6.0][0] == pytest.approx(0.4) and tt[t == 8.0][0] == pytest.approx(0.0)
    _, w = train_learned.ttf_labels({"t": t, "fell": False, "t_fall": None}, horizon_s=3.0, scale_s=5.0)
    assert not w.any()


def test_ttf_error_at_the_first_fire_known_answer():
    """Fall 1 fires at 2 s (fall at 6 s: lead 4, head says 3.5 → error 0.5); fall 2 fires at 1 s (fall at
    3 s: lead 2, head 2.2 → 0.2); fall 3 never fires; the safe episode is not counted."""
    t = np.arange(8) * 1.0
    eps = [{"t": t, "fell": True, "t_fall": 6.0}, {"t": t, "fell": True, "t_fall": 3.0},
           {"t": t, "fell": True, "t_fall": 5.0}, {"t": t, "fell": False, "t_fall": None}]
    s = [np.where(t >= 2, 1.0, 0.0), np.where(t >= 1, 1.0, 0.0), np.zeros(8), np.ones(8)]
    ttf = [np.full(8, 3.5), np.full(8, 2.2), np.zeros(8), np.zeros(8)]
    r = train_learned.ttf_error_at_fire(s, ttf, eps, 0.5)
    assert r["ttf_falls"] == 2 and r["ttf_error_median_s"] == pytest.approx(0.35)
    assert r["lead_median_s"] == pytest.approx(3.0)


def _cfg(**over):
    cfg = {"window": 25, "channels": 8, "kernel": 5, "dilations": [1, 2], "features": learned.N_FEATURES,
           "members": 3, "mean": [0.0] * learned.N_FEATURES, "std": [1.0] * learned.N_FEATURES,
           "threshold": 0.0, "ttf_scale_s": 5.0}
    cfg.update(over)
    return cfg


@pytest.mark.parametrize("bad", [0.0, -1.0, True, "5"])
def test_a_bad_ttf_scale_is_refused_at_load(tmp_path, bad):
    from hexatip_gym.baselines.ppo import UntrustedModelError
    cfg = _cfg(members=None)
    del cfg["members"]
    torch.manual_seed(0)
    path = tmp_path / "one.pt"
    torch.save(learned.build_net(cfg).state_dict(), path)
    path.with_suffix(".json").write_text(json.dumps(cfg))
    learned.load_model(path)                                  # the good file loads
    path.with_suffix(".json").write_text(json.dumps({**cfg, "ttf_scale_s": bad}))
    with pytest.raises(UntrustedModelError, match="ttf_scale_s"):
        learned.load_model(path)


def test_the_detector_reports_its_head_and_one_without_reports_none(tmp_path, level):
    """The head's prediction (≥ 0 s: output × ttf_scale_s, clipped at 0) through the public detector; a
    model without the head (the v3 file) gives None, which the detection table scores as no prediction."""
    names, robot, obs = level
    for scale in (5.0, None):
        cfg = _cfg(members=None, ttf_scale_s=scale)
        for k in [k for k, v in cfg.items() if v is None]:
            del cfg[k]
        torch.manual_seed(1)
        net = learned.build_net(cfg)
        with torch.no_grad():
            net[-1].bias.fill_(0.3)                         # a head output of 0.3 → 1.5 s at a zero input
            net[-1].weight.zero_()
        path = tmp_path / f"m{scale}.pt"
        torch.save(net.state_dict(), path)
        path.with_suffix(".json").write_text(json.dumps(cfg))
        d = make_detector("learned", names, robot, 0.02, weights=str(path))
        d.reset()
        assert d.time_to_fall() is None
        assert d.update(obs) == pytest.approx(0.3)
        assert d.time_to_fall() == (pytest.approx(1.5) if scale else None)


def test_cross_fitted_training_with_the_head(tmp_path, level):
    """The head trains beside the logit (K = 2 members, t_last labels): the file has two outputs, the
    record the out-of-fold time-to-fall error at the rule's threshold; a head without folds is refused."""
    names, robot, lvl = level
    rng = np.random.default_rng(0)
    eps = []
    for k in range(12):
        fell, n = k % 2 == 0, 120
        obs = np.repeat(lvl[None].astype(np.float32), n, axis=0) + rng.normal(0, 1e-3, (n, len(lvl))).astype(np.float32)
        if fell:
            obs[:, names.index("fasm_est_deg")] = np.linspace(30.0, -5.0, n)
        eps.append({"obs": obs, "t": np.arange(n) * 0.02, "fell": fell, "t_fall": 2.38 if fell else None,
                    "t_last": 1.5 if fell else None, "scenario": f"s{k}"})
    data = tmp_path / "d.npz"
    train_learned.save_data(eps, data, names)
    kw = {"data": data, "minutes": 0.5, "max_epochs": 2, "window": 10, "channels": 4, "dilations": (1,),
          "label_mode": "t_last", "pre_s": 0.5, "min_timely": "fasm", "es_frac": 0.5, "patience": 1,
          "ttf_scale_s": 2.0, "ttf_horizon_s": 2.0}
    rec = train_learned.train_learned_detector(tmp_path / "m.pt", folds=2, **kw)
    assert rec["ttf_scale_s"] == 2.0 and rec["ttf_head"]["horizon_s"] == 2.0
    assert rec["training"]["oof_ttf_falls"] > 0 and np.isfinite(rec["training"]["oof_ttf_error_median_s"])
    d = make_detector("learned", names, robot, 0.02, weights=str(tmp_path / "m.pt"))
    d.update(lvl)
    assert d.time_to_fall() >= 0.0
    with pytest.raises(ValueError, match="folds"):
        train_learned.train_learned_detector(tmp_path / "m1.pt", folds=0, **kw)
