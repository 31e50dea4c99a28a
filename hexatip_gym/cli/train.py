"""Train PPO to choose the recovery leg and foothold (issue #4) on HexapodTipDecisionEnv.

    python train.py --config configs/ppo.yaml --out runs/ppo-s0
    python train.py --seed 1 --total-steps 20000 --out runs/ppo-s1
    python train.py --resume runs/ppo-s0/checkpoints/ppo_4096_steps.zip --out runs/ppo-s0
    python train.py --task detector [--config configs/detector.yaml]   # the learned tip-over detector (issue #12)
    python train.py --config configs/ppo_v2.yaml --seeds 0,1,2 --out runs/ppo2 [--backend ray [--address ADDR]]

CleanRL-style: everything is in this file, top to bottom — config, envs, baseline reference, model,
callbacks, learn, save.  One env step is one decision (see hexatip_gym/envs/decision_env.py), so all
step counts are decisions.  MaskablePPO (sb3-contrib) is used when installed, else plain PPO (the
tripod stances of the random suite always have three valid candidates, so the mask rarely matters).

Outputs under --out: tb/ (TensorBoard), monitor/ (per-env Monitor CSVs, with "success"), checkpoints/,
best/best_model.zip (EvalCallback on the held-out random suite), eval/evaluations.npz,
eval_indices.json (the suite episodes that reach a decision), paper_eval.json (the paper baseline's
reward and success on the same held-out episodes), final_model.zip, config.yaml (what was run).
"""
from __future__ import annotations

import argparse
import json
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import yaml

from hexatip_gym._yaml import safe_load
from hexatip_gym.params import CONFIG_DIR


class CheckpointError(RuntimeError):
    """--resume points at something that is not a loadable SB3 checkpoint."""


class ConfigError(ValueError):
    """A training config entry is missing or has a bad value (the message names the key)."""


MIN_POOL_SIZE = 8    # scenario seeds per env: ≈ 60 % of random-suite episodes reach a decision, so a pool
                     # of 8 has no decision episode with probability 0.4⁸ < 1e-3 (smaller pools stall)
_TOP_KEYS = {"algo", "seed", "train_seed_base", "total_steps", "max_minutes", "n_envs", "env", "eval",
             "checkpoint_freq", "ppo", "mdp", "action_bias"}
MDPS = ("single", "multi", "job")   # mdp: single = HexapodTipDecisionEnv (v1), multi = HexapodTipMultiDecisionEnv
                                    # (v2, issue #13), job = HexapodJobDecisionEnv (issue #22's "when to act" agent)


def _need(cfg: dict, key: str, kind, check=None, what: str = "", optional: bool = False):
    path = key.split(".")
    node = cfg
    for k in path[:-1]:
        node = node.get(k) if isinstance(node, dict) else None
    if not isinstance(node, dict) or path[-1] not in node:
        if optional:
            return None
        raise ConfigError(f"config key {key!r} is missing")
    v = node[path[-1]]
    if v is None and optional:
        return None
    ok = isinstance(v, kind) and not isinstance(v, bool) and (check is None or check(v))
    if not ok:
        raise ConfigError(f"config key {key!r} must be {what or kind}, got {v!r}")
    return v


def validate_config(cfg) -> None:
    """Every entry train.py reads, checked before anything slow (the held-out scan, SB3 imports)."""
    if not isinstance(cfg, dict):
        raise ConfigError(f"the config must be a mapping, got {type(cfg).__name__}")
    unknown = sorted(set(cfg) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f"unknown config key(s) {unknown}; valid: {sorted(_TOP_KEYS)}")
    _need(cfg, "algo", str, lambda v: v in ("maskable_ppo", "ppo"), "'maskable_ppo' or 'ppo'")
    _need(cfg, "seed", int, lambda v: v >= 0, "an integer >= 0")
    _need(cfg, "train_seed_base", int, lambda v: v >= 0, "an integer >= 0")
    _need(cfg, "total_steps", int, lambda v: v >= 1, "an integer >= 1")
    _need(cfg, "max_minutes", (int, float), lambda v: v > 0 and v == v, "a number > 0 or null", optional=True)
    _need(cfg, "n_envs", int, lambda v: v >= 1, "an integer >= 1")
    _need(cfg, "checkpoint_freq", int, lambda v: v >= 1, "an integer >= 1")
    _need(cfg, "mdp", str, lambda v: v in MDPS, f"one of {MDPS}", optional=True)
    _need(cfg, "action_bias", list, lambda v: all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v),
          "a list of numbers (one per action logit) or null", optional=True)
    multi = cfg.get("mdp") in ("multi", "job")          # the decision-episode learners (no held-out callback)
    _need(cfg, "env", dict, what="a mapping of HexapodTipDecisionEnv kwargs")
    _need(cfg, "env.suite", str, what="a randomized suite name")
    _need(cfg, "env.pool_size", int, lambda v: v >= MIN_POOL_SIZE, f"an integer >= {MIN_POOL_SIZE} or null",
          optional=True)
    has_eval = not (multi and cfg.get("eval") is None)     # v2: eval: null = no held-out eval while training
    if has_eval:
        _need(cfg, "eval", dict, what="a mapping")
        _need(cfg, "eval.scenarios", str, what="a suite name")
        _need(cfg, "eval.episodes", int, lambda v: v >= 1, "an integer >= 1 or null", optional=True)
        _need(cfg, "eval.freq", int, lambda v: v >= 1, "an integer >= 1")
    _need(cfg, "ppo", dict, what="a mapping of SB3 PPO kwargs")
    _need(cfg, "ppo.learning_rate", (int, float), lambda v: v > 0, "a number > 0")
    for k in ("n_steps", "batch_size", "n_epochs"):
        _need(cfg, f"ppo.{k}", int, lambda v: v >= 1, "an integer >= 1")
    from hexatip_gym.scenarios import load_suite_file
    for key in ("env.suite", "eval.scenarios") if has_eval else ("env.suite",):
        node, leaf = key.split(".")
        try:
            spec = load_suite_file(cfg[node][leaf])
        except ValueError as e:
            raise ConfigError(f"config key {key!r}: {e}") from None
        if key == "env.suite" and "distribution" not in spec:
            raise ConfigError(f"config key 'env.suite': {cfg['env']['suite']!r} is not a randomized suite")


def check_env_kwargs(cfg: dict) -> None:
    """Build the config's training env once here, before any worker starts: a bad ``env.*`` key or value
    is then one ConfigError naming it, not a worker's traceback and a ConnectionResetError in the main
    process (the env's own constructor is the check, so it cannot drift from the env's kwargs)."""
    try:
        make_env(cfg["env"], None, cfg.get("mdp") or "single", monitor=False)().close()
    except (TypeError, ValueError, KeyError) as e:
        raise ConfigError(f"config section 'env': {type(e).__name__}: {e}") from None


# ---------------------------------------------------------------------------------------------- config
def load_config(path: str | Path) -> dict:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"config {p} not found")
    return safe_load(p.read_text())


def apply_override(cfg: dict, item: str) -> None:
    """``a.b=value`` → cfg["a"]["b"] = yaml(value); the key must already exist (typos fail loudly)."""
    key, sep, raw = item.partition("=")
    if not sep or not key:
        raise SystemExit(f"--set needs KEY=VALUE, got {item!r}")
    node, parts = cfg, key.split(".")
    for p in parts[:-1]:
        if not isinstance(node.get(p), dict):
            raise SystemExit(f"--set {key}: no config section {p!r}")
        node = node[p]
    if parts[-1] not in node:
        raise SystemExit(f"--set {key}: unknown config key {parts[-1]!r} (have {sorted(node)})")
    node[parts[-1]] = safe_load(raw)


def check_checkpoint(path: str | Path) -> Path:
    """Fail early and clearly (before SB3 is imported) on a missing or corrupt checkpoint."""
    p = Path(path)
    if not p.exists():
        raise CheckpointError(f"--resume: checkpoint {p} does not exist")
    if not p.is_file():
        raise CheckpointError(f"--resume: {p} is not a file (give the .zip written by CheckpointCallback)")
    if not zipfile.is_zipfile(p):
        raise CheckpointError(f"--resume: {p} is not an SB3 checkpoint (not a zip archive; truncated or corrupt?)")
    from hexatip_gym.baselines.ppo import UntrustedModelError, check_archive
    try:
        check_archive(p)                    # the size budget before testzip() unpacks every member
    except UntrustedModelError as e:
        raise CheckpointError(f"--resume: {e}") from None
    with zipfile.ZipFile(p) as z:
        names = set(z.namelist())
        if "data" not in names or "policy.pth" not in names:
            raise CheckpointError(f"--resume: {p} lacks SB3's 'data'/'policy.pth' entries (found {sorted(names)[:6]})")
        bad = z.testzip()
        if bad is not None:
            raise CheckpointError(f"--resume: {p} is corrupt (CRC error in {bad})")
    return p


def load_checkpoint(path: str | Path, model):
    """Continue ``model`` (built fresh from the config) from a checkpoint's weights, optimizer state and
    step count — read as weights and plain JSON only, so a crafted archive cannot run code here."""
    from hexatip_gym.baselines.ppo import UntrustedModelError, read_meta, read_weights
    p = check_checkpoint(path)
    try:
        meta = read_meta(p)
        model.policy.load_state_dict(read_weights(p))
        with zipfile.ZipFile(p) as z:
            has_opt = "policy.optimizer.pth" in z.namelist()
        if has_opt:
            model.policy.optimizer.load_state_dict(read_weights(p, "policy.optimizer.pth"))
    except (UntrustedModelError, RuntimeError, ValueError) as e:
        raise CheckpointError(f"--resume: could not load {p}: {e}") from e
    model.num_timesteps = meta["num_timesteps"]
    return model


def pick_algo(name: str):
    """(class, maskable?) — MaskablePPO when asked for and installed, else PPO."""
    if name == "maskable_ppo":
        try:
            from sb3_contrib import MaskablePPO
            return MaskablePPO, True
        except ImportError:
            print("sb3-contrib not installed: falling back to PPO (no action masks)", file=sys.stderr)
    elif name != "ppo":
        raise ValueError(f"algo must be maskable_ppo or ppo, got {name!r}")
    from stable_baselines3 import PPO
    return PPO, False


# ---------------------------------------------------------------------------------------------- envs
JOB_KEYWORDS = ("score", "success", "job_progress", "n_commands", "n_resumes", "family")
MULTI_KEYWORDS = ("success", "final_margin", "n_decisions", "n_commands", "n_paper", "n_leg", "n_posture", "stopped",
                  "family")


def make_env(env_kwargs: dict, monitor_path: str | None = None, mdp: str = "single", monitor: bool = True):
    def _thunk():
        import multiprocessing as mp
        import signal

        import hexatip_gym  # noqa: F401
        if mp.parent_process() is not None:     # a SubprocVecEnv worker: Ctrl-C is the main process's to handle
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        if mdp == "job":
            from hexatip_gym.envs.job_decision import HexapodJobDecisionEnv
            env, keys = HexapodJobDecisionEnv(**env_kwargs), JOB_KEYWORDS
        elif mdp == "multi":
            from hexatip_gym.envs.multi_decision_env import HexapodTipMultiDecisionEnv
            env, keys = HexapodTipMultiDecisionEnv(**env_kwargs), MULTI_KEYWORDS
        else:
            from hexatip_gym.envs.decision_env import HexapodTipDecisionEnv
            env, keys = HexapodTipDecisionEnv(**env_kwargs), ("success", "leg")
        if not monitor:
            return env
        from stable_baselines3.common.monitor import Monitor
        return Monitor(env, monitor_path, info_keywords=keys)
    return _thunk


def learn_or_save(model, out: Path, **learn_kwargs) -> bool:
    """``model.learn(**learn_kwargs)``; True when it ran to its end.  On Ctrl-C (SIGINT) the model as it is
    is saved where ``--resume`` takes it (checkpoints/ppo_<steps>_steps.zip), the place printed, and False
    returned (the caller exits 130).  A training worker that died is a ConfigError naming the likely cause."""
    try:
        model.learn(**learn_kwargs)
        return True
    except KeyboardInterrupt:
        path = out / "checkpoints" / f"ppo_{model.num_timesteps}_steps.zip"
        path.parent.mkdir(parents=True, exist_ok=True)
        model.save(path)
        print(f"\ninterrupted at {model.num_timesteps} decisions: saved {path}; continue with --resume {path}",
              file=sys.stderr, flush=True)
        return False
    except (EOFError, BrokenPipeError, ConnectionResetError) as e:   # a SubprocVecEnv worker died
        raise ConfigError(f"a training env worker died ({type(e).__name__}); its traceback is above. If it says "
                          f"'no decision in N tries', raise env.pool_size or env.max_tries") from e


def eval_env_kwargs(cfg: dict) -> dict:
    kw = {k: v for k, v in cfg["env"].items() if k not in ("suite", "pool_size")}
    kw.update(scenarios=cfg["eval"]["scenarios"], horizon=cfg["eval"].get("horizon", kw.get("horizon", "episode")))
    return kw


def heldout_env(cfg: dict, out: Path):
    """The held-out decision env (trigger states cached) and the suite episodes that reach a decision.

    The scan runs every held-out episode to its trigger once; with ``cache=True`` those run-ups are kept,
    so the paper reference and every periodic evaluation afterwards cost only the rollouts."""
    from hexatip_gym.envs.decision_env import HexapodTipDecisionEnv, standing_only
    from hexatip_gym.scenarios import suite_scenarios

    n = len(standing_only(suite_scenarios(cfg["eval"]["scenarios"])))
    first = min(cfg["eval"].get("episodes") or n, n)
    env = HexapodTipDecisionEnv(**eval_env_kwargs(cfg), indices=list(range(first)), cache=True)
    idx = env.scan()
    (out / "eval_indices.json").write_text(json.dumps({"scenarios": cfg["eval"]["scenarios"], "episodes": first,
                                                        "indices": idx}))
    if idx:
        env.indices = list(idx)
    return env, idx


def scripted_eval(env, indices: list[int], policy: str = "paper") -> dict:
    """The paper baseline (``paper_action``) on the held-out decision episodes: the bar to beat."""
    rewards, success, legs, margins = [], [], [], []
    for i in indices:
        env.reset(options={"index": i})
        a = env.paper_action() if policy == "paper" else env.action_space.sample()
        _, r, _, _, info = env.step(a)
        rewards.append(r)
        success.append(info["success"])
        legs.append(info["leg"])
        margins.append(info["post_recovery_margin_min"])
    return {"policy": policy, "episodes": len(indices), "mean_reward": float(np.mean(rewards)),
            "success_rate": float(np.mean(success)), "legs": legs, "post_margin_min": margins}


class WallClockLimit:
    """SB3 callback factory: stop learning once ``minutes`` of wall time (since ``t_start``) have passed."""

    def __new__(cls, minutes, t_start):
        from stable_baselines3.common.callbacks import BaseCallback

        class _Limit(BaseCallback):
            stopped = False

            def _on_step(self) -> bool:
                if minutes is not None and time.perf_counter() - t_start > 60.0 * float(minutes):
                    self.stopped = True
                    return False
                return True
        return _Limit()


def training_rewards(run: Path) -> np.ndarray:
    """All training episodes' rewards (monitor/train_*.monitor.csv) in wall-clock order."""
    rows = []
    for f in sorted((run / "monitor").glob("train_*.monitor.csv")):
        lines = f.read_text().splitlines()[2:]          # JSON header, column names
        rows += [(float(t), float(r)) for r, _, t, *_ in (ln.split(",") for ln in lines if ln)]
    rows.sort()
    return np.array([r for _, r in rows])


def plot_learning_curve(run: Path, path: Path, window: int = 256) -> None:
    """Training reward (rolling mean) and the held-out evaluations (mean reward, success rate) vs
    decisions, with the paper baseline's held-out values as dashed lines."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ev = np.load(run / "eval" / "evaluations.npz")
    steps, res = ev["timesteps"], ev["results"]
    if len(steps) == 0:
        raise ValueError("no evaluations")
    succ = ev["successes"].mean(axis=1) if "successes" in ev.files and ev["successes"].size else None
    ref = json.loads((run / "paper_eval.json").read_text()) if (run / "paper_eval.json").exists() else None
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
    tr = training_rewards(run)
    if len(tr) >= window:
        roll = np.convolve(tr, np.ones(window) / window, mode="valid")
        axes[0].plot(np.arange(window, len(tr) + 1), roll)
    axes[0].set_title(f"training reward (rolling mean of {window})", fontsize=10)
    axes[0].set_xlabel("decisions")
    axes[0].set_ylabel("margin / 45° − fall (training horizon)")
    axes[1].plot(steps, res.mean(axis=1), "o-", label="PPO (deterministic)")
    if ref:
        axes[1].axhline(ref["mean_reward"], color="k", ls="--", label="paper baseline")
    axes[1].set_title("held-out mean reward (to the scenario's end)", fontsize=10)
    axes[1].set_xlabel("decisions")
    axes[1].legend(loc="lower right")
    if succ is not None:
        axes[2].plot(steps, succ, "o-")
        if ref:
            axes[2].axhline(ref["success_rate"], color="k", ls="--")
    axes[2].set_title("held-out success rate", fontsize=10)
    axes[2].set_xlabel("decisions")
    axes[2].set_ylim(0, 1.05)
    fig.suptitle(f"{run.name}: HexapodTipDecision-v0, held-out = the random suite's decision episodes")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _learn_multi(cfg, args, out, algo_cls, venv, seed, n_envs, t_start) -> int:
    """Learning v2 (mdp: multi): no held-out callback (evaluate.py on the hard suite is the held-out
    score); the learning curve is the training episodes' success vs wall time (monitor/, train_curve.csv)."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    torch.set_num_threads(1)                # decisions are CPU-bound simulation; the net is tiny
    model = algo_cls("MlpPolicy", venv, seed=seed, verbose=1, tensorboard_log=str(out / "tb"), **cfg["ppo"])
    bias = cfg.get("action_bias")
    if bias is not None:                    # a prior on the initial action logits (see configs/ppo_v2.yaml)
        b = model.policy.action_net.bias
        if len(bias) != b.shape[0]:
            raise ConfigError(f"config key 'action_bias' needs {b.shape[0]} numbers (one per action logit), got {len(bias)}")
        with torch.no_grad():
            b.add_(torch.as_tensor(bias, dtype=b.dtype))
    if args.resume:
        load_checkpoint(args.resume, model)
        model.set_random_seed(seed + model.num_timesteps)
    ckpt_cb = CheckpointCallback(save_freq=max(int(cfg["checkpoint_freq"]) // n_envs, 1),
                                 save_path=str(out / "checkpoints"), name_prefix="ppo")
    wall_cb = WallClockLimit(cfg.get("max_minutes"), t_start)
    t0, n0 = time.perf_counter(), model.num_timesteps
    if not learn_or_save(model, out, total_timesteps=int(cfg["total_steps"]), callback=CallbackList([ckpt_cb, wall_cb]),
                         progress_bar=not args.no_progress, reset_num_timesteps=not args.resume, tb_log_name="ppo"):
        venv.close()
        return 130
    wall = time.perf_counter() - t0
    model.save(out / "final_model.zip")
    venv.close()
    done = model.num_timesteps - n0
    eps = training_episodes(out)
    summary = {"mdp": cfg.get("mdp"), "decisions": int(done), "episodes": len(eps), "learn_wall_s": wall,
               "total_wall_s": time.perf_counter() - t_start, "decisions_per_s": done / wall,
               "episodes_per_s": len(eps) / wall, "stopped_by_wall_clock": wall_cb.stopped, "n_envs": n_envs,
               "num_timesteps": int(model.num_timesteps),
               "train_success_first_quarter": float(np.mean([e["success"] for e in eps[:max(len(eps) // 4, 1)]])) if eps else None,
               "train_success_last_quarter": float(np.mean([e["success"] for e in eps[-max(len(eps) // 4, 1):]])) if eps else None,
               # the reward is the episode's job score for mdp: job (configs/ppo_job.yaml)
               "train_reward_first_quarter": float(np.mean([e["r"] for e in eps[:max(len(eps) // 4, 1)]])) if eps else None,
               "train_reward_last_quarter": float(np.mean([e["r"] for e in eps[-max(len(eps) // 4, 1):]])) if eps else None}
    (out / "train_summary.json").write_text(json.dumps(summary, indent=1))
    print(f"{done} decisions ({len(eps)} episodes) in {wall:.1f} s = {done / wall:.2f} decisions/s; "
          f"saved {out / 'final_model.zip'}")
    return 0


def training_episodes(run: Path) -> list[dict]:
    """Every training episode of a v2 / job run (monitor CSVs) in wall-clock order: t (s), r, success, and
    the run's info keywords (MULTI_KEYWORDS / JOB_KEYWORDS) as written (strings)."""
    import csv
    rows = []
    for f in sorted((run / "monitor").glob("train_*.monitor.csv")):
        lines = f.read_text().splitlines()[1:]             # JSON header
        for row in csv.DictReader(lines):
            rows.append({"t": float(row["t"]), "r": float(row["r"]), "l": int(row["l"]),
                         "success": row.get("success") == "True",
                         **{k: row.get(k) for k in MULTI_KEYWORDS if k != "success"},
                         **{k: v for k, v in row.items() if k in JOB_KEYWORDS and k != "success"}})
    rows.sort(key=lambda x: x["t"])
    return rows


# ---------------------------------------------------------------------------------------------- main
def _train_detector(argv: list[str]) -> int:
    """``python train.py --task detector [--config configs/detector.yaml] [--out PATH] [--data NPZ]``:
    the learned tip-over detector (issue #12; hexatip_gym/detectors/train_learned.py)."""
    from hexatip_gym.detectors.train_learned import run_from_config
    ap = argparse.ArgumentParser(description="train the learned tip-over detector (issue #12)")
    ap.add_argument("--config", default=str(CONFIG_DIR / "detector.yaml"))
    ap.add_argument("--out", default=None, help="the weights (.pt; the .json is written beside it)")
    ap.add_argument("--data", default=None, help="train on these collected episodes (.npz) instead of collecting")
    a = ap.parse_args(argv)
    cfg = safe_load(Path(a.config).read_text()) or {}
    cfg.update({k: v for k, v in (("out_path", a.out), ("data", a.data)) if v is not None})
    run_from_config(cfg)
    return 0


def _seed_runs(argv: list[str], seeds: list[int], out: str) -> list[tuple[int, list[str]]]:
    """One training run per seed: the same arguments, ``--seed S --out OUT/sS``."""
    return [(s, [*argv, "--seed", str(s), "--out", str(Path(out) / f"s{s}")]) for s in seeds]


def _train_one(seed: int, argv: list[str]) -> tuple[int, int]:
    return seed, main(argv)


def train_seeds(argv: list[str], seeds: list[int], out: str, backend: str = "process",
                address: str | None = None, cpus_per_run: int = 1) -> int:
    """``--seeds 0,1,2``: one run per seed (``OUT/sS``); a seed's run is exactly ``--seed S --out OUT/sS``.
    ``process``: one after another in this process.  ``ray``: Ray tasks (a local Ray starts by itself
    without ``--address``), ``cpus_per_run`` CPUs each, reported as they finish; a task whose worker dies
    is re-run by Ray (``max_retries``).  Exit status: the worst run's."""
    runs = _seed_runs(argv, seeds, out)
    if backend == "process":
        return max(main(a) for _, a in runs)
    try:
        import ray
    except ImportError as e:
        raise SystemExit("--backend ray needs the dist extra: pip install -e '.[dist]'") from e
    started = not ray.is_initialized()
    if started:
        kw = {"address": address} if address else {"num_cpus": max(cpus_per_run, 1) * len(runs),
                                                   "include_dashboard": False}
        ray.init(log_to_driver=False, **kw)
    worst = 0
    try:
        task = ray.remote(num_cpus=cpus_per_run, max_retries=2, retry_exceptions=False)(_train_one)
        pending = [task.remote(s, a) for s, a in runs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            seed, rc = ray.get(done[0])
            print(f"seed {seed}: exit status {rc}, outputs in {Path(out) / f's{seed}'}", flush=True)
            worst = max(worst, rc)
    finally:
        if started:
            ray.shutdown()
    return worst


def add_task_options(ap) -> None:
    """The options main() reads before the PPO run's own (one definition for both and for --help)."""
    ap.add_argument("--task", choices=("ppo", "detector"), default="ppo",
                    help="ppo: the recovery-decision agent (these options); detector: the learned tip-over "
                         "detector (its own options: --task detector --help) (default: %(default)s)")
    ap.add_argument("--seeds", default=None, metavar="S0,S1,...",
                    help="comma-separated seeds: one run each, in OUT/sSEED (excludes --seed and --resume)")
    ap.add_argument("--backend", choices=("process", "ray"), default="process",
                    help="with --seeds: process (one after another here) or ray (seeds as Ray tasks, dist extra) "
                         "(default: %(default)s)")
    ap.add_argument("--address", default=None, help="Ray cluster address for --backend ray (e.g. ray://head:10001, auto)")


def config_summary(path: str | Path) -> str:
    """One line per top-level entry of a training config (``hexatip-train --help`` shows the default's)."""
    try:
        cfg = load_config(path)
    except (OSError, yaml.YAMLError) as e:
        return f"  (cannot read it: {e})"
    lines = []
    for k, v in cfg.items():
        if isinstance(v, dict):
            v = ", ".join(f"{kk}={vv}" for kk, vv in v.items())
        lines.append("  " + textwrap.shorten(f"{k}: {v}", width=98, placeholder=" …"))
    return "\n".join(lines)


def ppo_parser() -> argparse.ArgumentParser:
    """The options of a PPO run (``hexatip-train --help``): every option main() accepts, and the default
    config with a summary of what it sets."""
    default = CONFIG_DIR / "ppo.yaml"
    ap = argparse.ArgumentParser(
        prog="hexatip-train", description=__doc__.split("\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=f"default config ({default}):\n{config_summary(default)}\n\nOther configs: "
               + ", ".join(sorted(p.name for p in CONFIG_DIR.glob("ppo*.yaml"))) + f" in {CONFIG_DIR}")
    add_task_options(ap)
    ap.add_argument("--config", default=str(default), help="training config YAML (default: the one below)")
    ap.add_argument("--seed", type=int, default=None, help="override the config's seed")
    ap.add_argument("--total-steps", type=int, default=None, help="override total_steps (decisions; with --resume: decisions MORE, SB3 semantics)")
    ap.add_argument("--n-envs", type=int, default=None, help="override n_envs")
    ap.add_argument("--eval-episodes", type=int, default=None, help="held-out: only the first N suite scenarios")
    ap.add_argument("--out", default="runs/ppo", help="output directory (default: %(default)s)")
    ap.add_argument("--resume", default=None, help="checkpoint .zip to continue from")
    ap.add_argument("--no-paper-ref", action="store_true", help="skip the paper baseline on the held-out set")
    ap.add_argument("--max-minutes", type=float, default=None, help="override max_minutes: stop learning after this wall time")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override any config entry, dotted keys, YAML values: --set env.pool_size=8 --set ppo.n_epochs=5")
    ap.add_argument("--no-progress", action="store_true")
    return ap


def _learn_single(cfg, args, out, model, venv, eval_venv, n_eval, n_envs, t_start, maskable) -> int:
    """Learning v1 (mdp: single): held-out evaluation, checkpoints, learn, save."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    if maskable:
        from sb3_contrib.common.maskable.callbacks import (
            MaskableEvalCallback as EvalCallback,
        )
    else:
        from stable_baselines3.common.callbacks import EvalCallback
    # 5. callbacks: held-out eval (best model), periodic checkpoints
    eval_cb = EvalCallback(eval_venv, n_eval_episodes=n_eval, eval_freq=max(int(cfg["eval"]["freq"]) // n_envs, 1),
                           best_model_save_path=str(out / "best"), log_path=str(out / "eval"), deterministic=True)
    ckpt_cb = CheckpointCallback(save_freq=max(int(cfg["checkpoint_freq"]) // n_envs, 1),
                                 save_path=str(out / "checkpoints"), name_prefix="ppo")
    wall_cb = WallClockLimit(cfg.get("max_minutes"), t_start)

    # 6. learn
    t0, n0 = time.perf_counter(), model.num_timesteps
    if not learn_or_save(model, out, total_timesteps=int(cfg["total_steps"]),
                         callback=CallbackList([eval_cb, ckpt_cb, wall_cb]), progress_bar=not args.no_progress,
                         reset_num_timesteps=not args.resume, tb_log_name="ppo"):
        venv.close()
        eval_venv.close()
        return 130
    wall = time.perf_counter() - t0
    model.save(out / "final_model.zip")
    done = model.num_timesteps - n0
    summary = {"decisions": int(done), "learn_wall_s": wall, "total_wall_s": time.perf_counter() - t_start,
               "decisions_per_s": done / wall, "stopped_by_wall_clock": wall_cb.stopped, "n_envs": n_envs,
               "num_timesteps": int(model.num_timesteps),
               "best_heldout_mean_reward": (float(eval_cb.best_mean_reward)             # None: no evaluation ran
                                            if np.isfinite(eval_cb.best_mean_reward) else None)}
    (out / "train_summary.json").write_text(json.dumps(summary, indent=1))
    print(f"{done} decisions in {wall:.1f} s = {done / wall:.2f} decisions/s (including evaluation); "
          f"best held-out mean reward {eval_cb.best_mean_reward:.3f}; saved {out / 'final_model.zip'}")
    venv.close()
    eval_venv.close()
    try:
        plot_learning_curve(out, out / "learning_curve.png")
        print(f"wrote {out / 'learning_curve.png'}")
    except (OSError, ValueError) as e:      # no evaluation happened yet (a very short run)
        print(f"no learning curve: {e}")
    return 0


def main(argv: list[str] | None = None) -> int:
    task = argparse.ArgumentParser(add_help=False, allow_abbrev=False)   # "--seed" is not "--seeds"
    add_task_options(task)
    task.add_argument("--out", default=None)
    t, rest = task.parse_known_args(sys.argv[1:] if argv is None else argv)
    argv = [*rest, "--out", t.out] if t.out is not None else rest
    if t.task == "detector":
        return _train_detector(argv)
    if t.seeds is not None:
        try:
            seeds = [int(x) for x in t.seeds.split(",") if x.strip()]
        except ValueError:
            raise SystemExit(f"error: --seeds needs comma-separated integers, got {t.seeds!r}") from None
        if not seeds or len(set(seeds)) != len(seeds) or "--seed" in argv or "--resume" in argv:
            raise SystemExit("error: --seeds needs distinct integers and excludes --seed / --resume")
        cfg_path = argv[argv.index("--config") + 1] if "--config" in argv else CONFIG_DIR / "ppo.yaml"
        n_envs = argv[argv.index("--n-envs") + 1] if "--n-envs" in argv else load_config(cfg_path).get("n_envs", 1)
        return train_seeds(rest, seeds, t.out or "runs/ppo", t.backend, t.address, cpus_per_run=max(1, int(n_envs)))
    if t.backend != "process":
        raise SystemExit("error: --backend ray runs several seeds as Ray tasks: give --seeds")
    args = ppo_parser().parse_args(argv)

    cfg = load_config(args.config)
    if args.seed is not None:
        cfg["seed"] = args.seed
    if args.total_steps is not None:
        cfg["total_steps"] = args.total_steps
    if args.n_envs is not None:
        cfg["n_envs"] = args.n_envs
    if args.eval_episodes is not None:
        cfg["eval"]["episodes"] = args.eval_episodes
    if args.max_minutes is not None:
        cfg["max_minutes"] = args.max_minutes
    for item in args.set:
        apply_override(cfg, item)
    validate_config(cfg)
    check_env_kwargs(cfg)                   # in this process, before any training worker starts
    if args.resume is not None:
        check_checkpoint(args.resume)       # before anything slow
    t_start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))

    # 1. algorithm (SB3 imports only from here on)
    algo_cls, maskable = pick_algo(cfg.get("algo", "maskable_ppo"))
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    # 2. training envs: fresh scenarios from the random distribution, seed stream train_seed_base + 1000*seed + rank
    n_envs = int(cfg["n_envs"])
    seed = int(cfg["train_seed_base"]) + 1000 * int(cfg["seed"])
    (out / "monitor").mkdir(exist_ok=True)
    mdp = cfg.get("mdp") or "single"
    fns = [make_env(cfg["env"], str(out / "monitor" / f"train_{r}"), mdp) for r in range(n_envs)]
    if n_envs > 1:
        from hexatip_gym.kernel import warm
        warm.compile_before_workers()       # a cold cache: compiled once here, loaded by each env worker
    venv = SubprocVecEnv(fns) if n_envs > 1 else DummyVecEnv(fns)

    # 3. held-out evaluation env: the random suite's fixed episodes that reach a decision
    if mdp in ("multi", "job"):
        return _learn_multi(cfg, args, out, algo_cls, venv, seed, n_envs, t_start)
    t0 = time.perf_counter()
    held, indices = heldout_env(cfg, out)
    print(f"held-out {cfg['eval']['scenarios']}: {len(indices)} decision episodes {indices} "
          f"(scan {time.perf_counter() - t0:.1f} s)")
    if not indices:
        raise SystemExit("the held-out suite has no decision episodes")
    if not args.no_paper_ref:
        t0 = time.perf_counter()
        ref = scripted_eval(held, indices, "paper")
        (out / "paper_eval.json").write_text(json.dumps(ref, indent=1))
        print(f"paper baseline on held-out: reward {ref['mean_reward']:.3f} success {ref['success_rate']:.3f} "
              f"({time.perf_counter() - t0:.1f} s)")
    from stable_baselines3.common.monitor import Monitor
    eval_venv = DummyVecEnv([lambda: Monitor(held, str(out / "monitor" / "eval"), info_keywords=("success", "leg"))])

    # 4. model (new, or resumed from a checkpoint); one torch thread: the net is tiny, the decisions are
    # CPU-bound simulation, and the weights then do not depend on the backend (Ray workers run 1 thread)
    import torch
    torch.set_num_threads(1)
    model = algo_cls("MlpPolicy", venv, seed=seed, verbose=1, tensorboard_log=str(out / "tb"), **cfg["ppo"])
    if args.resume:
        load_checkpoint(args.resume, model)
        model.set_random_seed(seed + model.num_timesteps)   # fresh scenarios, not a replay of the first run's
        print(f"resumed {args.resume} at {model.num_timesteps} decisions")

    return _learn_single(cfg, args, out, model, venv, eval_venv, len(indices), n_envs, t_start, maskable)


def entry() -> None:
    """The console script ``hexatip-train``: a bad config or checkpoint is one line, exit status 2."""
    try:
        sys.exit(main())
    except (CheckpointError, ConfigError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:           # before learning started (or while saving): nothing to save yet
        print("\ninterrupted before training had a model to save; nothing written but the config", file=sys.stderr)
        sys.exit(130)


if __name__ == "__main__":
    entry()
