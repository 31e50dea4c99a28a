"""The decision observation of :class:`~hexatip_gym.envs.decision_env.HexapodTipDecisionEnv`, built from
HexapodTip-v0's observation stream — shared by the decision env (training) and by the learned policy
that acts on HexapodTip-v0 in ``evaluate.py --policy ppo:PATH`` (:mod:`hexatip_gym.baselines.ppo`), so that a model
sees exactly the same features in both.

Per tick, :meth:`DecisionFeaturizer.observe` feeds the observation to the paper's judgment
(:class:`hexatip_gym.method.paper_method.PaperMethod`: keeps the margin history of eq. 15, fires at
S_est < ξ_f, §3);
when it fires, :meth:`DecisionFeaturizer.decide` returns a :class:`Decision` — the candidate swing
legs, their action mask, the eq. (15) swing time and the flat feature vector (names in
:attr:`DecisionFeaturizer.obs_names`; see the decision env's docstring) — or the reason why there is
no decision.
"""
from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass

import numpy as np

from hexatip_gym.method import fasm as fasm_mod
from hexatip_gym.params import G
from hexatip_gym.method import adjustment_time, fit_plane, reachable_region_for_leg
from hexatip_gym.method.paper_method import PaperMethod, RecoveryDecision
from hexatip_gym.observation import ObservationReader

N_CAND = 3                              # most swing legs of any stance set (a tripod leaves three)
PAIRS = list(itertools.combinations(range(1, 7), 2))     # the 15 leg pairs (i < j)
_PAIR_IX = {p: k for k, p in enumerate(PAIRS)}


def candidate_mask(inner, candidates: list[int], normal, point) -> np.ndarray:
    """(N_CAND,) bool: the k-th swing leg exists and has reachable ground on the fitted plane."""
    mask = np.zeros(N_CAND, dtype=bool)
    for k, leg in enumerate(candidates[:N_CAND]):
        try:
            mask[k] = reachable_region_for_leg(inner.robot, leg, normal, point, inner.rho) is not None
        except ValueError:
            pass
    return mask


def integer_triple(action, what: str) -> tuple[int, int, int]:
    """Exactly three integers (floats only when integral: SB3 may hand over float arrays), else ValueError."""
    try:
        a = np.asarray(action)
    except Exception:                   # noqa: BLE001 — ragged input
        a = np.asarray(None)
    ok = a.shape == (3,) and (a.dtype.kind in "iu" or (a.dtype.kind == "f" and bool(np.all(np.isfinite(a)))
                                                         and bool(np.all(a == np.round(a)))))
    if not ok:
        raise ValueError(f"action must be 3 integers ({what}), got {action!r}")
    return tuple(int(x) for x in a)


def check_weights(w: dict) -> None:
    """Reward weights: finite numbers (not bools)."""
    for name, v in w.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not np.isfinite(v):
            raise ValueError(f"w_{name} must be a finite number, got {v!r}")


@dataclass
class Decision:
    candidates: list[int]               # swing legs (1..6), ascending; action k picks candidates[k]
    mask: np.ndarray                    # (N_CAND,) bool: the candidate exists and has reachable ground
    adjust_time: float                  # eq. (15) swing time (s)
    features: np.ndarray                # float32 observation of the decision env
    paper_decision: RecoveryDecision | None = None     # the paper method's own choice (None: it found none)

    def command(self, k: int, uv) -> dict:
        """HexapodTip-v0 recovery command for candidate ``k`` and foothold ``uv`` ∈ [-1, 1]²."""
        return {"recover": 1, "leg": self.candidates[k] - 1, "foothold": np.asarray(uv, dtype=np.float32),
                "swing_time": np.array([self.adjust_time], np.float32)}


class DecisionFeaturizer:
    """Judgment + features for one HexapodTipEnv (``inner``: its robot, sensors, rho, dt, obs_names)."""

    def __init__(self, inner, rate_ticks: int = 5, **method_kw):
        if rate_ticks < 1:
            raise ValueError("rate_ticks must be >= 1")
        self.inner = inner
        self.reader = ObservationReader(inner.obs_names, inner.robot)
        self.method = PaperMethod(inner.robot, inner.rho, inner.dt, **method_kw)   # the paper's judgment, §3
        self.dt = inner.dt
        self._margins: deque = deque(maxlen=rate_ticks + 1)
        names = inner.obs_names
        self._i_margin = names.index("fasm_est_deg")
        self._i_sensor = np.arange(names.index("contact1"))           # IMU .. forces
        self._i_flags = np.arange(names.index("contact1"), names.index("swinging1"))   # contact, stance
        self._i_acc = [names.index(f"acc_{a}") for a in "xyz"]
        out = [n if not n.startswith("acc_") else n + "_g" for n in names[:len(self._i_sensor)]]
        out += [names[i] for i in self._i_flags] + ["fasm_est_d45"]
        out += [f"foot_{a}{n}" for n in range(1, 7) for a in "xyz"]
        out += [f"edge_{i}{j}_d45" for i, j in PAIRS] + [f"is_edge_{i}{j}" for i, j in PAIRS]
        out += [f"tip_{i}{j}" for i, j in PAIRS] + [f"eff_support{n}" for n in range(1, 7)]
        out += ["ground_nx", "ground_ny", "ground_nz", "ground_z"]
        out += ["margin_rate_fd_d45", "margin_rate_fit_d45", "margin_acc_fit_d45", "adjust_time_s"]
        out += [f"leg_valid{k}" for k in range(N_CAND)]
        self.obs_names = out

    def reset(self) -> None:
        self.method.reset()
        self._margins.clear()

    def observe(self, obs) -> bool:
        """Feed one HexapodTip-v0 observation; True once the paper's judgment has fired (S_est < ξ_f)."""
        self._margins.append(float(obs[self._i_margin]))
        self.method.observe(self.reader.read(obs))     # appends the eq. (15) margin history
        return self.method.done

    def decide(self, obs) -> Decision | str:
        """The decision at the tick :meth:`observe` fired on, or why there is none."""
        inner, method = self.inner, self.method
        view = self.reader.read(obs)
        candidates = view.swing_legs
        if not candidates:
            return "no swing leg"
        normal, point = fit_plane(view.feet_body[[s - 1 for s in view.stance_legs]])
        mask = candidate_mask(inner, candidates, normal, point)
        if not mask.any():
            return "no reachable ground"
        rate, acc = method.margin_rate()
        d, cfg = method.decision, method.cfg
        if d is not None:       # the swing time as the paper's command carries it (float32)
            t_adj = float(np.float32(d.adjust_time))
        else:                   # the method found no leg: eq. (15) directly
            t_adj = adjustment_time(view.margin_deg, rate, acc, cfg.varkappa, cfg.t_min_s, cfg.t_max_s)
        feats = self._features(obs, view, normal, point, rate, acc, t_adj, mask)
        return Decision(list(candidates), mask, t_adj, feats, d)

    def _features(self, obs, view, normal, point, rate, acc, t_adj, mask) -> np.ndarray:
        obs = np.asarray(obs, dtype=float)
        sensor = obs[self._i_sensor].copy()
        sensor[self._i_acc] /= G
        edges, is_edge, tip = np.zeros(15), np.zeros(15), np.zeros(15)
        contact = np.flatnonzero(obs[self._i_flags[:6]] > 0.5)
        if len(contact) >= 2:
            feet, forces = view.feet_body[contact], view.forces_body[contact]
            cog = self.inner.sensors.cog_body(obs[self.reader.i_q])
            fr, nr = fasm_mod.net_wrench_from_contacts(feet, forces, cog)
            res = fasm_mod.fasm(feet, cog, fr, nr)
            order = [int(contact[o]) + 1 for o in res.order]
            for e, ang in enumerate(res.edges_deg):
                p = tuple(sorted((order[e], order[(e + 1) % len(order)])))
                edges[_PAIR_IX[p]], is_edge[_PAIR_IX[p]] = ang / 45.0, 1.0
            tip[_PAIR_IX[tuple(sorted(int(contact[x]) + 1 for x in res.min_edge))]] = 1.0
        eff = np.zeros(6)
        eff[[leg - 1 for leg in view.effective_support_legs()]] = 1.0
        m = np.asarray(self._margins)
        fd = (m[-1] - m[0]) / ((len(m) - 1) * self.dt) if len(m) > 1 else 0.0
        parts = [sensor, obs[self._i_flags], [view.margin_deg / 45.0], view.feet_body.ravel(), edges, is_edge, tip, eff,
                 normal, [point[2]], [fd / 45.0, rate / 45.0, acc / 45.0, t_adj], mask]
        return np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts]).astype(np.float32)
