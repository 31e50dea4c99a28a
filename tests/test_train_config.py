"""train.py refuses a bad config at once, naming the key, before the held-out scan or any SB3 import."""
from __future__ import annotations

import copy

import pytest
import yaml

import train

BASE = yaml.safe_load(open(train.CONFIG_DIR / "ppo.yaml"))


def test_the_shipped_config_is_valid():
    train.validate_config(copy.deepcopy(BASE))


@pytest.mark.parametrize("edit, key", [
    (lambda c: c.pop("env"), "env"),
    (lambda c: c.update(n_envs=0), "n_envs"),
    (lambda c: c.update(seed=None), "seed"),
    (lambda c: c.update(max_minutes="soon"), "max_minutes"),
    (lambda c: c.update(max_minutes=float("nan")), "max_minutes"),
    (lambda c: c["env"].update(pool_size=2), "env.pool_size"),
    (lambda c: c["env"].update(suite="paper6"), "env.suite"),
    (lambda c: c["env"].update(suite="no-such"), "env.suite"),
    (lambda c: c["eval"].update(freq=0), "eval.freq"),
    (lambda c: c["ppo"].update(batch_size=True), "ppo.batch_size"),
    (lambda c: c.update(total_step=5), "total_step"),
])
def test_bad_config_names_its_key(edit, key):
    cfg = copy.deepcopy(BASE)
    edit(cfg)
    with pytest.raises(train.ConfigError, match=key.replace(".", r"\.")):
        train.validate_config(cfg)


def test_main_fails_on_a_bad_override_before_anything_slow(tmp_path):
    with pytest.raises(train.ConfigError, match="n_envs"):
        train.main(["--set", "n_envs=0", "--out", str(tmp_path / "run")])
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("env_edit, match", [({"bogus_key": 1}, "bogus_key"), ({"max_tries": 0}, "max_tries"),
                                             ({"horizon": "forever"}, "horizon")])
def test_a_bad_env_entry_is_refused_before_any_worker_starts(tmp_path, env_edit, match):
    """Issue #26.7: a bad env.* key or value was a worker traceback ending in ConnectionResetError; now the
    env is built once in this process first, and the error names the entry (nothing written, exit 2)."""
    import subprocess
    import sys
    cfg = copy.deepcopy(BASE)
    cfg["env"].update(env_edit)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(cfg))
    with pytest.raises(train.ConfigError, match=match):
        train.main(["--config", str(path), "--n-envs", "2", "--out", str(tmp_path / "run")])
    assert not (tmp_path / "run").exists()
    r = subprocess.run([sys.executable, "-m", "hexatip_gym.cli.train", "--config", str(path), "--n-envs", "2",
                        "--out", str(tmp_path / "run")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "ConnectionResetError" not in r.stderr
    assert r.stderr.strip().count("\n") == 0 and match in r.stderr


def test_sigint_saves_a_checkpoint_and_exits_130(tmp_path):
    """Issue #26.7: Ctrl-C during learning (two SubprocVecEnv workers) writes a checkpoint --resume takes,
    says where, and exits 130 without a traceback (the workers ignore SIGINT; the main process saves)."""
    pytest.importorskip("stable_baselines3")      # the train extra
    pytest.importorskip("sb3_contrib")
    import signal
    import subprocess
    import sys
    import time
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "hexatip_gym.cli.train", "--config", str(train.CONFIG_DIR / "ppo_v2.yaml"),
           "--total-steps", "100000", "--n-envs", "2", "--set", "ppo.n_steps=2", "--set", "ppo.batch_size=4",
           "--set", "ppo.n_epochs=1", "--set", "checkpoint_freq=1000000", "--no-progress", "--out", str(out)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 150
        seen = ""
        while time.time() < deadline and "total_timesteps" not in seen:     # SB3's table: learning has begun
            seen += p.stdout.readline()
        assert "total_timesteps" in seen, p.stderr.read()[-2000:] if p.poll() is not None else seen[-2000:]
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err[-2000:]
    assert "Traceback" not in err, err[-3000:]
    saved = sorted((out / "checkpoints").glob("ppo_*_steps.zip"))
    assert len(saved) == 1 and f"--resume {saved[0]}" in err
    from hexatip_gym.baselines.ppo import read_meta
    assert read_meta(train.check_checkpoint(saved[0]))["num_timesteps"] >= 4
