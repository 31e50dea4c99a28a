"""Per-tick fingerprint of HexapodTip-v0 and decision-env episodes, for bit-identity checks of speed work.

    python scripts/fingerprint_ticks.py save OUT.pkl         # with the code before the change
    python scripts/fingerprint_ticks.py save NEW.pkl         # with the code after it
    python scripts/fingerprint_ticks.py compare NEW.pkl OUT.pkl

Records every step's observation bytes, reward, flags and every info value (arrays as bytes), for full
and lean info, noisy random-suite scenarios, paper recoveries (stability cone), posture commands
(hard-small), the privileged observation, 8 decisions of the configs/ppo.yaml decision env (a pool of 4)
and 8 episodes of the v2 multi-decision env on hard-small (4 first visits, 4 cached revisits).
Wall-clock fields (``qp_time_mean_us``, ``wall_s``) are left out.  ``compare`` exits 1 on any difference
(exact equality; NaN equals NaN).  Finer than scripts/compare_records.py, which sees episode records only.
"""
from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SKIP = ("qp_time_mean_us", "wall_s")


def _norm(v):
    if isinstance(v, np.ndarray):
        return ("nd", v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, dict):
        return {k: _norm(x) for k, x in v.items() if k not in SKIP}
    if isinstance(v, (list, tuple)):
        return type(v)(_norm(x) for x in v)
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return ("np", type(v).__name__, v.item())
    return v


def _episodes(suite: str, n: int, policy: str, info_level: str, **kw) -> list:
    import gymnasium as gym

    import hexatip_gym  # noqa: F401
    from hexatip_gym.baselines import make_policy
    from hexatip_gym.scenarios import suite_scenarios, suite_seed
    out = []
    for idx, sc in enumerate(suite_scenarios(suite)[:n]):
        env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc, info_level=info_level, **kw)
        obs, info = env.reset(seed=suite_seed(suite, idx))
        pol = make_policy(policy, env)
        pol.reset(suite_seed(suite, idx))
        steps = [(obs.tobytes(), _norm(info))]
        while True:
            obs, r, te, tr, info = env.step(pol.act(obs))
            steps.append((obs.tobytes(), r, te, tr, _norm(info)))
            if te or tr:
                break
        out.append(steps)
    return out


def _decisions(n: int = 8) -> list:
    import yaml

    from hexatip_gym.envs.decision_env import HexapodTipDecisionEnv
    kw = yaml.safe_load((ROOT / "configs" / "ppo.yaml").read_text())["env"]
    kw["pool_size"] = 4
    env = HexapodTipDecisionEnv(**kw)
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=1000)
    out = [(obs.tobytes(), _norm(info))]
    for _ in range(n):
        legs = np.flatnonzero(env.action_masks()[:3])
        o, r, te, tr, inf = env.step(np.array([rng.choice(legs), rng.integers(5), rng.integers(5)]))
        out.append((o.tobytes(), r, te, tr, _norm(inf)))
        obs, info = env.reset()
        out.append((obs.tobytes(), _norm(info)))
    return out


def _multi_decisions(indices=(0, 1, 2, 3, 0, 1, 2, 3)) -> list:
    """HexapodTipMultiDecision-v0 (v2) on hard-small, cached: every episode of ``indices`` (a second visit
    restores the cached first decision) with seeded random valid actions, every step's outputs."""
    from hexatip_gym.envs.multi_decision_env import HexapodTipMultiDecisionEnv
    env = HexapodTipMultiDecisionEnv(scenarios="hard-small", cache=True)
    rng = np.random.default_rng(0)
    out = []
    for idx in indices:
        obs, info = env.reset(options={"index": idx})
        out.append((obs.tobytes(), _norm(info)))
        while True:
            m = env.action_masks()
            n0, n1 = 5, 5
            a = [rng.choice(np.flatnonzero(m[:n0])), rng.choice(np.flatnonzero(m[n0:n0 + n1])),
                 rng.choice(np.flatnonzero(m[n0 + n1:]))]
            obs, r, te, tr, inf = env.step(np.array(a))
            out.append((obs.tobytes(), r, te, tr, _norm(inf)))
            if te or tr:
                break
    return out


def fingerprint() -> dict:
    res = {}
    for lvl in ("full", "lean"):
        res[("paper6", "paper", lvl)] = _episodes("paper6", 3, "paper", lvl)
        res[("random-small", "paper", lvl)] = _episodes("random-small", 3, "paper", lvl)
    res[("hard-small", "paper-posture", "full")] = _episodes("hard-small", 2, "paper-posture", "full",
                                                             max_recoveries=3, posture_action=True)
    res[("random-small", "none", "full", "privileged")] = _episodes("random-small", 2, "none", "full", privileged=True)
    res["decision"] = _decisions()
    res["multi_decision"] = _multi_decisions()
    return res


def compare(a, b, path=(), out=None) -> list:
    """Paths where ``a`` and ``b`` differ (types, keys, lengths or values)."""
    out = [] if out is None else out
    if type(a) is not type(b):
        out.append((path, "type"))
    elif isinstance(a, dict):
        if set(a) != set(b):
            out.append((path, f"keys {sorted(map(str, set(a) ^ set(b)))}"))
        for k in a.keys() & b.keys():
            compare(a[k], b[k], path + (k,), out)
    elif isinstance(a, (list, tuple)):
        if len(a) != len(b):
            out.append((path, f"length {len(a)} vs {len(b)}"))
        for i, (x, y) in enumerate(zip(a, b)):
            compare(x, y, path + (i,), out)
    elif a != b and not (a != a and b != b):
        out.append((path, f"{a!r:.80} vs {b!r:.80}"))
    return out


def main() -> int:
    if len(sys.argv) == 3 and sys.argv[1] == "save":
        res = fingerprint()
        Path(sys.argv[2]).write_bytes(pickle.dumps(res))
        print(f"{sum(len(v) if 'decision' in k else sum(map(len, v)) for k, v in res.items())} entries -> {sys.argv[2]}")
        return 0
    if len(sys.argv) == 4 and sys.argv[1] == "compare":
        a, b = (pickle.loads(Path(p).read_bytes()) for p in sys.argv[2:4])
        diffs = compare(a, b)
        for p, why in diffs[:20]:
            print("DIFF", p, why)
        print(f"{len(diffs)} differences")
        return 1 if diffs else 0
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main())
