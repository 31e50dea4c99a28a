"""The policy registry: ``make_policy(name, env)`` for every baseline (``none``, ``random``,
``threshold``, ``table-nearest``, ``paper``, ``oracle``, and issue #13's ``paper-repeat``, ``paper-posture``,
``oracle-seq``, ``oracle-seq-first``, ``oracle-seq-wide``, ``oracle-seq-early``, ``oracle-seq-ahead``), ``paper-guard``
(paper-posture + a missed-touchdown rule for walking, baselines/guard.py), ``ppo:PATH`` (a model saved by
train.py), ``sb3:PATH`` (a per-tick SB3 PPO/SAC agent on BoxAction, baselines/sb3.py), and plug-ins
(:mod:`hexatip_gym.plugins`): ``pkg.mod:factory``, ``path/to/file.py:factory`` or a name installed in the
entry-point group ``hexatip_gym.policies``; ``factory(env, **kw)`` returns an object with
``reset(seed=None)`` and ``act(obs) -> action``, like every built-in here."""
from __future__ import annotations

from .simple import NonePolicy, RandomPolicy, ThresholdPolicy


def _oracle(env, **kw):
    from .oracle import OraclePolicy
    return OraclePolicy(env.unwrapped.obs_names, env, **kw)


def _paper(env, nearest: bool = False, cls: str = "PaperPolicy", **kw):
    from . import paper
    u = env.unwrapped
    return getattr(paper, cls)(u.obs_names, u.robot, env_rho=u.rho, dt=u.dt, nearest=nearest, **kw)


def _guard(env, **kw):
    """paper-guard: paper-posture with the missed-touchdown rule (baselines/guard.py)."""
    from .guard import PaperGuardPolicy, rule_for
    u = env.unwrapped
    return PaperGuardPolicy(u.obs_names, u.robot, env_rho=u.rho, dt=u.dt, rule=rule_for(env), **kw)


def _oracle_any(env, **kw):
    """oracle-any (issue #22): acts at any time — stop, crouch, resume, the scripted methods — searched
    by exact rollouts under the job score (baselines/oracle_any.py; privileged)."""
    from .oracle_any import OracleAnyPolicy
    return OracleAnyPolicy(env.unwrapped.obs_names, env, make_policy=make_policy, **kw)


def _oracle_seq(env, **kw):
    from .oracle_seq import OracleSeqPolicy
    return OracleSeqPolicy(env.unwrapped.obs_names, env, **kw)


# oracle-seq-first, then (where it found no surviving sequence) the same beam search over a wider set:
# swing times 0.8 (the narrow set's) + 0.5, 0.3, 0.2 (down to SWING_TIME_RANGE's fastest) and 2.0 s, the
# posture ``away`` ramped in 1.0 (the narrow set's) or 0.4 s; 1600 rollouts cover the complete wide stage
# up to 4 swing legs (5 · (4·5·5·3 + 2) = 1510; see oracle_seq's docstring)
ORACLE_SEQ_WIDE = dict(first_success=True, wide_swing_times=(0.5, 0.3, 0.2, 2.0), wide_posture_times=(0.4,),
                       wide_max_rollouts=1600, name="oracle-seq-wide")
# a measurement only (not a policy a robot could run): oracle-seq-wide's search, from the episode's exact
# state 0.5 s before the tick where its trigger fires (the episode is rewound to it through the snapshots)
ORACLE_SEQ_EARLY = {**ORACLE_SEQ_WIDE, "lead_s": 0.5, "name": "oracle-seq-early"}
# an upper-bound estimate for policies that may act at any tick (a per-tick agent, a detector's earlier
# trigger): oracle-seq-wide at the trigger, and where no command from the trigger on survives, the same
# search 0.5 s before it (foresight: every oracle here knows the future through its rollouts)
ORACLE_SEQ_AHEAD = {**ORACLE_SEQ_EARLY, "lead_fallback": True, "name": "oracle-seq-ahead"}

def _trivial(mode: str):
    def make(env, **kw):
        from .trivial import TrivialRule
        return TrivialRule(env.unwrapped.obs_names, mode, dt=env.unwrapped.dt, **kw)
    return make


POLICIES = {
    "none": lambda env, **kw: NonePolicy(env.unwrapped.obs_names, **kw),
    # issue #22's trivial rules (baselines/trivial.py): they act at the first tick, detecting nothing
    "crouch-t0": _trivial("crouch"),
    "legs-down-t0": _trivial("legs"),
    "crouch-legs-t0": _trivial("crouch-legs"),
    "stop-walking": _trivial("stop"),
    "random": lambda env, **kw: RandomPolicy(env.unwrapped.obs_names, **kw),
    "threshold": lambda env, **kw: ThresholdPolicy(env.unwrapped.obs_names, **kw),
    "paper": _paper,
    "table-nearest": lambda env, **kw: _paper(env, nearest=True, **kw),
    "oracle": _oracle,
    "paper-repeat": lambda env, **kw: _paper(env, cls="PaperRepeatPolicy", **kw),
    "paper-posture": lambda env, **kw: _paper(env, cls="PaperPosturePolicy", **kw),
    "paper-guard": _guard,
    "oracle-seq": _oracle_seq,
    "oracle-seq-first": lambda env, **kw: _oracle_seq(env, first_success=True, **kw),
    "oracle-seq-wide": lambda env, **kw: _oracle_seq(env, **{**ORACLE_SEQ_WIDE, **kw}),
    "oracle-seq-early": lambda env, **kw: _oracle_seq(env, **{**ORACLE_SEQ_EARLY, **kw}),
    "oracle-seq-ahead": lambda env, **kw: _oracle_seq(env, **{**ORACLE_SEQ_AHEAD, **kw}),
    "oracle-any": _oracle_any,
}


def _ppo(env, path: str, **kw):
    from .ppo import make_ppo_policy
    return make_ppo_policy(env, path, **kw)


def _sb3(env, path: str, **kw):
    from .sb3 import SB3Policy
    return SB3Policy(env, path, **kw)


def _job_ppo(env, path: str, **kw):
    """issue #22's learned "when to act" agent (baselines/job_ppo.py): a model trained by configs/ppo_job.yaml."""
    from .job_ppo import JobPPOPolicy
    return JobPPOPolicy(env, path, **kw)


PREFIXED = {"ppo:": _ppo, "sb3:": _sb3, "job-ppo:": _job_ppo}      # a model file after the prefix
POLICY_METHODS = ("reset", "act")


def _plugin_factory(name: str):
    """The factory of a plug-in name (spec or installed entry point), or None for a name that is neither."""
    from hexatip_gym import plugins
    if plugins.is_spec(name):
        return plugins.load_spec(name, "policy")
    return plugins.load_installed(plugins.POLICY_GROUP, name, POLICIES)


def check_policy(name: str) -> None:
    """ValueError (one line, naming ``name``) unless ``name`` is a policy :func:`make_policy` can build:
    a built-in name, ``ppo:PATH``/``sb3:PATH``, ``detect:DETECTOR+paper``, ``guard:NAME`` or a plug-in
    (whose module is imported here, so an import error shows before any episode runs)."""
    if name in POLICIES:
        return
    if any(name.startswith(p) for p in PREFIXED):
        if not name.partition(":")[2]:
            raise ValueError(f"{name!r}: a model path must follow the prefix")
        return
    if name.startswith("detect:"):
        from .detect import parse
        parse(name)
        return
    if name.startswith("guard:"):
        check_policy(name[6:])
        return
    if _plugin_factory(name) is None:
        raise ValueError(f"unknown policy {name!r}; available: {available_policies()}, ppo:PATH, sb3:PATH, job-ppo:PATH, "
                         "detect:DETECTOR+paper, guard:NAME or MODULE:FACTORY")


def is_known(name: str) -> bool:
    """True when :func:`check_policy` accepts ``name``."""
    try:
        check_policy(name)
    except ValueError:
        return False
    return True


def available_policies() -> list[str]:
    """The built-in names and those installed through the ``hexatip_gym.policies`` entry points."""
    from hexatip_gym import plugins
    return sorted(POLICIES) + sorted(plugins.installed(plugins.POLICY_GROUP, POLICIES))


def make_policy(name: str, env, **kwargs):
    """A policy for ``env`` (it reads the observation layout; the oracle also the simulator).
    ``ppo:PATH`` loads a decision model saved by train.py, ``sb3:PATH`` a per-tick SB3 agent (both need
    the ``train`` extra); a plug-in name calls its factory ``(env, **kwargs)``."""
    for prefix, make in PREFIXED.items():
        if name.startswith(prefix) and len(name) > len(prefix):
            return make(env, name[len(prefix):], **kwargs)
    if name.startswith("detect:"):
        from .detect import DetectPolicy
        return DetectPolicy(env, name, **kwargs)
    if name.startswith("guard:"):
        from .guard import GuardedPolicy, rule_for
        u = env.unwrapped
        return GuardedPolicy(make_policy(name[6:], env, **kwargs), rule_for(env), u.obs_names, u.robot)
    if name in POLICIES:
        return POLICIES[name](env, **kwargs)
    factory = _plugin_factory(name)
    if factory is None:
        check_policy(name)                   # raises the one-line "unknown policy" error
    from hexatip_gym.plugins import check_interface
    return check_interface(factory(env, **kwargs), POLICY_METHODS, name, "policy")
