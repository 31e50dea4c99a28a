"""The commands' argument handling a newcomer meets first: hexatip-train --help (evaluate's --out onto a file:
tests/test_evaluate.py::test_unwritable_out_fails_before_the_run)."""
import re

import pytest

import train


def test_train_help_lists_every_option_and_the_default_config(capsys):
    with pytest.raises(SystemExit) as e:
        train.main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for opt in ("--task", "--seeds", "--backend", "--address", "--config", "--seed", "--total-steps", "--n-envs",
                "--eval-episodes", "--out", "--resume", "--no-paper-ref", "--max-minutes", "--set", "--no-progress"):
        assert re.search(rf"^\s+{opt}\b", out, re.M), opt                  # its own line with its help
    cfg = train.CONFIG_DIR / "ppo.yaml"
    assert f"default config ({cfg})" in out
    for entry in train.load_config(cfg):                                    # one summary line per entry
        assert re.search(rf"^  {entry}: ", out, re.M), entry


def test_task_options_reach_the_run(tmp_path):
    """--seeds is still read before the PPO options (a bad value is refused at once)."""
    with pytest.raises(SystemExit, match="--seeds needs comma-separated integers"):
        train.main(["--seeds", "a,b", "--out", str(tmp_path)])
