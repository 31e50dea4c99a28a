"""A trained decision policy (``train.py``: SB3 PPO / MaskablePPO) acting on HexapodTip-v0.

``evaluate.py --policy ppo:PATH`` runs it beside the scripted baselines on the same seeded episodes.
It does what :class:`~hexatip_gym.envs.decision_env.HexapodTipDecisionEnv` does around the model, using
the same :class:`~hexatip_gym.envs.decision_features.DecisionFeaturizer`: the paper's judgment decides
*when* (S_est < ξ_f), the model picks the leg candidate and the (u, v) grid foothold from the decision
features (deterministic: the most likely action under the action mask), the swing time is eq. (15).
"""
from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

import numpy as np

from hexatip_gym.envs.decision_features import DecisionFeaturizer

from hexatip_gym.commands import NOOP
from hexatip_gym.params import resolve_model_path


class UntrustedModelError(ValueError):
    """A model file that does not hold what a weights-only load needs (or holds more than data)."""


# The budget a model file must fit before anything in it is unpacked or built.  The shipped models are
# under 1 MB (the largest member 0.6 MB, at most 38 members); these limits are ~50x that, and keep the
# peak memory of refusing a crafted file (a 3 MB zip of a 3 GiB policy.pth, a 1e9-wide layer) far below
# what loading it would take.
MAX_FILE_BYTES = 32 << 20           # the archive on disk
MAX_MEMBER_BYTES = 32 << 20         # one member, unpacked (the central directory's size; zipfile reads no more)
MAX_TOTAL_BYTES = 64 << 20          # all members, unpacked
MAX_META_BYTES = 4 << 20            # SB3's JSON 'data' entry (the shipped ones: ~20 kB)
MAX_MEMBERS = 1024                  # each costs a ZipInfo before any check could see it
MAX_PARAMETERS = 8_000_000          # the network built from the metadata (float32: 32 MB)
MAX_WIDTH = 8192                    # any one dimension (observation size, layer width, action choices)


def check_archive(path: str | Path) -> list[str]:
    """The member names of the zip archive ``path`` (an SB3 model or a torch ``.pt`` file), after checking
    its size, member count and every member's unpacked size against the budget above — from the end
    record and the central directory, before any member is read.  One-line UntrustedModelError if not."""
    p = Path(path)
    size = p.stat().st_size
    if size > MAX_FILE_BYTES:
        raise UntrustedModelError(f"{p}: {size / 2**20:.0f} MB, over the {MAX_FILE_BYTES >> 20} MB a model file may have")
    if not zipfile.is_zipfile(p):
        raise UntrustedModelError(f"{p}: not a zip archive (an SB3 model or a torch weights file)")
    with open(p, "rb") as f:
        end = zipfile._EndRecData(f)            # the entry count, read before zipfile builds its ZipInfos
    if end is None or end[zipfile._ECD_ENTRIES_TOTAL] > MAX_MEMBERS:
        raise UntrustedModelError(f"{p}: more than {MAX_MEMBERS} members (or no end record)")
    try:
        with zipfile.ZipFile(p) as z:
            infos = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError) as e:
        raise UntrustedModelError(f"{p}: not a readable zip archive: {e}") from None
    big = max(infos, key=lambda i: i.file_size, default=None)
    if big is not None and big.file_size > MAX_MEMBER_BYTES:
        raise UntrustedModelError(f"{p}: member {big.filename!r} unpacks to {big.file_size / 2**20:.0f} MB, over the "
                                  f"{MAX_MEMBER_BYTES >> 20} MB budget (refused before unpacking)")
    total = sum(i.file_size for i in infos)
    if total > MAX_TOTAL_BYTES:
        raise UntrustedModelError(f"{p}: unpacks to {total / 2**20:.0f} MB, over the {MAX_TOTAL_BYTES >> 20} MB budget")
    return [i.filename for i in infos]


def check_finite(obj, what: str, key: str = "") -> None:
    """Refuse (one-line UntrustedModelError) NaN or inf anywhere in a loaded state dict (tensors, and the
    floats of an optimizer's state): a NaN weight would not fail at load but give NaN actions, or a
    detector that never fires."""
    import torch
    if isinstance(obj, torch.Tensor):
        if (obj.is_floating_point() or obj.is_complex()) and not bool(torch.isfinite(obj).all()):
            raise UntrustedModelError(f"{what}: non-finite values (NaN or inf) in {key or 'the weights'}")
    elif isinstance(obj, float):
        if not math.isfinite(obj):
            raise UntrustedModelError(f"{what}: non-finite value {obj} in {key}")
    elif isinstance(obj, dict):
        for k, v in obj.items():
            check_finite(v, what, f"{key}.{k}" if key else str(k))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            check_finite(v, what, f"{key}[{i}]")


def check_budget(meta: dict, path) -> None:
    """The network the metadata describes must fit the budget before it is built (a 1e9-wide observation
    would allocate tens of GB in its first layer)."""
    dims = [meta["obs_dim"], *meta["nvec"]]
    arch = meta["net_arch"] or [64, 64]                    # SB3's default
    layers = [arch] if isinstance(arch, list) else list(arch.values())
    if len(meta["nvec"]) > 16 or any(len(a) > 16 for a in layers):
        raise UntrustedModelError(f"{path}: more than 16 action parts or layers")
    if any(not 0 < d <= MAX_WIDTH for d in dims + [w for a in layers for w in a]):
        raise UntrustedModelError(f"{path}: a dimension outside 1..{MAX_WIDTH} (observation {meta['obs_dim']}, "
                                  f"actions {meta['nvec']}, layers {meta['net_arch']})")
    n = 0
    for a in layers:                                       # each head: obs → layers → output
        sizes = [meta["obs_dim"], *a]
        n += sum((i + 1) * o for i, o in zip(sizes, sizes[1:])) + (sizes[-1] + 1) * (sum(meta["nvec"]) + 1)
    if n > MAX_PARAMETERS:
        raise UntrustedModelError(f"{path}: the network would have ~{n:,} parameters, over the {MAX_PARAMETERS:,} budget")


def read_archive(path: str | Path, prefix: str = "ppo") -> tuple[Path, dict]:
    """(resolved path, SB3's ``data`` entry as plain JSON) — the one place ``ppo:`` and ``sb3:`` archives are
    opened, after the archive's budget (:func:`check_archive`) and before anything is unpacked."""
    p = resolve_model_path(path)
    if not p.is_file() or not zipfile.is_zipfile(p):
        raise FileNotFoundError(f"{prefix}:{p}: not a saved SB3 model (.zip written by train.py or model.save())")
    names = set(check_archive(p))
    with zipfile.ZipFile(p) as z:
        if "data" not in names or "policy.pth" not in names:
            raise UntrustedModelError(f"{p}: lacks SB3's 'data'/'policy.pth' entries (found {sorted(names)[:6]})")
        if z.getinfo("data").file_size > MAX_META_BYTES:       # parsed JSON takes many times its text
            raise UntrustedModelError(f"{p}: its 'data' metadata is over {MAX_META_BYTES >> 20} MB")
        try:
            return p, json.loads(z.read("data"))
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise UntrustedModelError(f"{p}: 'data' is not JSON: {e}") from None


def read_meta(path: str | Path) -> dict:
    """What the policy network needs from an SB3 archive, read as plain JSON (nothing deserialized).

    SB3's ``data`` entry also carries cloudpickled objects (``:serialized:``); loading those would run
    code from the file, so they are never touched: only the JSON fields below are read."""
    p, data = read_archive(path)
    try:
        module = data["policy_class"]["__module__"]
        net_arch = data.get("policy_kwargs", {}).get("net_arch")      # None: SB3's default
        obs_dim = int(data["observation_space"]["_shape"][0])
        act = data["action_space"]
        # MultiDiscrete (ppo:PATH's decision envs) or Discrete (job-ppo:PATH's, issue #22): sizes only
        discrete = "nvec" not in act
        nvec = [int(str(act["n"]))] if discrete else [int(x) for x in str(act["nvec"]).strip("[]").split()]
        num_timesteps = int(data.get("num_timesteps", 0))
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise UntrustedModelError(f"{p}: missing or malformed model metadata ({type(e).__name__}: {e})") from None
    def sizes(v):
        return isinstance(v, list) and all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in v)
    if not (net_arch is None or sizes(net_arch)
            or (isinstance(net_arch, dict) and set(net_arch) <= {"pi", "vf"} and all(map(sizes, net_arch.values())))):
        raise UntrustedModelError(f"{p}: policy_kwargs.net_arch must be layer sizes, got {net_arch!r}")
    meta = {"maskable": "maskable" in module, "net_arch": net_arch, "obs_dim": obs_dim, "nvec": nvec,
            "discrete": discrete, "num_timesteps": num_timesteps}
    check_budget(meta, p)
    return meta


def read_weights(path: str | Path, entry: str = "policy.pth") -> dict:
    """A state dict from the archive with ``torch.load(weights_only=True)``: tensors and plain containers
    only — a pickle that would build any other object is refused, not executed."""
    import io

    import torch
    p = resolve_model_path(path)
    check_archive(p)
    with zipfile.ZipFile(p) as z:
        raw = z.read(entry)
    try:
        state = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as e:                  # noqa: BLE001 — torch raises UnpicklingError and others
        raise UntrustedModelError(f"{path}: {entry} is not a plain weights file: {type(e).__name__}: {e}") from None
    check_finite(state, f"{path}: {entry}")
    return state


def build_policy(obs_dim: int, nvec: list[int], net_arch: list[int], maskable: bool, discrete: bool = False):
    """The actor-critic network train.py trains, built from the known spaces (no code from the file);
    ``discrete``: a ``Discrete(nvec[0])`` action (the job agent's) instead of ``MultiDiscrete(nvec)``."""
    from gymnasium import spaces
    obs_space = spaces.Box(-np.inf, np.inf, (obs_dim,), dtype=np.float32)
    act_space = spaces.Discrete(nvec[0]) if discrete else spaces.MultiDiscrete(nvec)
    if maskable:
        from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy as cls
    else:
        from stable_baselines3.common.policies import ActorCriticPolicy as cls
    return cls(obs_space, act_space, lr_schedule=lambda _: 0.0, net_arch=net_arch)


def load_model(path: str | Path, obs_dims: tuple[int, ...] | None = None):
    """(policy network, maskable?) from an archive saved by train.py, loading the weights only.
    ``obs_dims``: the observation sizes the caller can feed; another is refused before anything is built."""
    try:
        import torch
        torch.set_num_threads(1)            # one decision at a time; evaluate.py parallelises episodes
    except ImportError as e:
        raise ImportError("ppo:PATH needs the train extra: pip install -e '.[train]'") from e
    meta = read_meta(path)
    if obs_dims is not None and meta["obs_dim"] not in obs_dims:
        raise ValueError(f"model {path} expects observations of shape ({meta['obs_dim']},), the decision "
                         f"features have {' or '.join(f'({d},)' for d in obs_dims)}")
    maskable = meta["maskable"]
    if maskable:
        try:
            import sb3_contrib  # noqa: F401
        except ImportError:
            maskable = False                # same network; the action mask is then applied by PPOPolicy
    state = read_weights(path)              # refused (budget, NaN) before a network is built for it
    policy = build_policy(meta["obs_dim"], meta["nvec"], meta["net_arch"], maskable, meta["discrete"])
    try:
        policy.load_state_dict(state)
    except RuntimeError as e:
        raise UntrustedModelError(f"{path}: weights do not fit the network {meta['net_arch']}: {e}") from None
    policy.set_training_mode(False)
    return policy, maskable


class PPOPolicy:
    name = "ppo"

    def __init__(self, env, path: str | Path, n_u: int = 5, n_v: int = 5, rate_ticks: int = 5, model=None):
        u = env.unwrapped
        self.featurizer = DecisionFeaturizer(u, rate_ticks)
        self.model, self.maskable = model if model is not None else load_model(path, (len(self.featurizer.obs_names),))
        want = (len(self.featurizer.obs_names),)
        got = tuple(self.model.observation_space.shape)
        if got != want:
            raise ValueError(f"model {path} expects observations of shape {got}, the decision features have {want}")
        nvec = list(getattr(self.model.action_space, "nvec", []))
        if nvec != [3, n_u, n_v]:
            raise ValueError(f"model {path} has action space {self.model.action_space}, expected MultiDiscrete([3, {n_u}, {n_v}])")
        self.u_grid, self.v_grid = np.linspace(-1, 1, n_u), np.linspace(-1, 1, n_v)
        self.n_u, self.n_v = n_u, n_v
        self.done, self.decision = False, {}
        self.last_features: np.ndarray | None = None

    def reset(self, seed: int | None = None) -> None:
        self.featurizer.reset()
        self.done, self.decision = False, {}

    def act(self, obs) -> dict:
        if self.done:
            return NOOP
        if not self.featurizer.observe(obs):
            return NOOP
        self.done = True
        dec = self.featurizer.decide(obs)
        if isinstance(dec, str):             # no swing leg / nothing reachable: nothing to command
            return NOOP
        mask = np.concatenate([dec.mask, np.ones(self.n_u + self.n_v, dtype=bool)])
        kw = {"action_masks": mask} if self.maskable else {}
        self.last_features = dec.features
        a, _ = self.model.predict(dec.features, deterministic=True, **kw)
        k, i, j = (int(x) for x in np.asarray(a).reshape(-1))
        if not dec.mask[k]:                  # plain PPO ignores the mask: fall back to the first valid leg
            k = int(np.flatnonzero(dec.mask)[0])
        self.decision = {"leg": dec.candidates[k], "uv": (self.u_grid[i], self.v_grid[j]), "adjust_time": dec.adjust_time,
                         "paper_leg": dec.paper_decision.leg if dec.paper_decision else None}
        return dec.command(k, (self.u_grid[i], self.v_grid[j]))


# ---------------------------------------------------------------------------------------------- v2
def is_v2(nvec) -> bool:
    """A learning-v2 model (issue #13, :mod:`hexatip_gym.envs.multi_decision`): MultiDiscrete([5, 5, 3])."""
    from hexatip_gym.envs.multi_decision import NVEC
    return [int(x) for x in nvec] == list(NVEC)


class PPOPolicyV2:
    """A learning-v2 model acting on HexapodTip-v0 exactly like
    :class:`~hexatip_gym.envs.multi_decision_env.HexapodTipMultiDecisionEnv`: the same
    :class:`~hexatip_gym.envs.multi_decision.MultiDecider` says when a decision is due (the paper's trigger,
    then whenever the re-armed judgment fires after a command, up to the env's ``max_recoveries``), builds
    the features and masks and turns the model's deterministic, masked action into the command.
    ``log`` lists the decisions of the current episode (kind paper/leg/posture/stop, leg, posture level).
    A model with one observation more than v2/v3's (learning v4) runs the decider with ``guard_decisions``
    (missed-touchdown decisions on walking episodes; kind ``wait`` there = no command yet)."""

    name = "ppo"

    def __init__(self, env, path: str | Path, rate_ticks: int = 5, model=None):
        from hexatip_gym.envs.multi_decision import MultiDecider
        self.decider = MultiDecider(env.unwrapped, rate_ticks)
        want = (len(self.decider.obs_names),)
        self.model, self.maskable = model if model is not None else load_model(path, (want[0], want[0] + 1))
        got = tuple(self.model.observation_space.shape)
        if got == (want[0] + 1,):            # a learning-v4 model: the guard decisions' feature appended
            self.decider = MultiDecider(env.unwrapped, rate_ticks, guard_decisions=True)
            want = (len(self.decider.obs_names),)
        if got != want:
            raise ValueError(f"model {path} expects observations of shape {got}, the v2 decision features have {want}")
        self.last_features: np.ndarray | None = None

    @property
    def log(self) -> list[dict]:
        return self.decider.log

    def reset(self, seed: int | None = None) -> None:
        self.decider.reset()

    def act(self, obs) -> dict:
        d = self.decider
        if not d.observe(obs):
            return NOOP
        p = d.pending
        mask = p.action_masks()
        kw = {"action_masks": mask} if self.maskable else {}
        self.last_features = p.features
        a, _ = self.model.predict(p.features, deterministic=True, **kw)
        a = tuple(int(x) for x in np.asarray(a).reshape(-1))
        return d.command(p.fallback(a))      # plain PPO ignores the mask: the env's fallback for masked parts


def make_ppo_policy(env, path: str | Path, **kw):
    """``ppo:PATH``: a v1 (one decision) or v2 (multi-step, issue #13) model, told apart by its action space."""
    meta = read_meta(path)
    if meta["discrete"]:
        raise ValueError(f"{path}: a Discrete-action model is a job agent (issue #22): give it as job-ppo:{path}")
    if is_v2(meta["nvec"]):
        return PPOPolicyV2(env, path, **{k: v for k, v in kw.items() if k == "rate_ticks"})
    return PPOPolicy(env, path, **kw)
