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
