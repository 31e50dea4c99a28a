"""The commands' argument handling a newcomer meets first: hexatip-train --help, hexatip-evaluate --out."""
import re

import pytest

import evaluate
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


def test_evaluate_out_onto_a_file_is_one_argparse_line(tmp_path, capsys):
    f = tmp_path / "results.txt"
    f.write_text("not a directory\n")
    with pytest.raises(SystemExit) as e:
        evaluate.main(["--policy", "none", "--out", str(f)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith(f"error: --out {f}: exists and is not a directory")
    assert f.read_text() == "not a directory\n"                              # untouched
