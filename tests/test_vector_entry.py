"""gymnasium.make_vec on the ids: a wrongly shaped vector action, and num_workers' __main__-guard rule."""
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.commands import NOOP


@pytest.fixture(scope="module")
def venv():
    envs = gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        scenario="climb-135")
    envs.reset(seed=0)
    yield envs
    envs.close()


@pytest.mark.parametrize("action, says", [
    (NOOP, "'recover' has shape (), expected a leading axis of num_envs=2"),        # the single-env no-op
    ({k: np.stack([v, v, v]) if k != "recover" else np.zeros(3, int) for k, v in NOOP.items()}, "shape (3,"),
    ([NOOP], "got 1 actions for 2 envs"),
    (0, "got int, expected a dict of arrays recover (2,)"),
])
def test_a_wrongly_shaped_vector_action_names_the_layout(venv, action, says):
    with pytest.raises(ValueError, match="foothold \\(2, 2\\)") as e:
        venv.step(action)
    assert says in str(e.value)


def test_the_batched_and_listed_forms_step(venv):
    batched = {k: np.stack([np.asarray(v)] * 2) for k, v in NOOP.items()}
    assert venv.step(batched)[0].shape[0] == 2 and venv.step([NOOP, NOOP])[0].shape[0] == 2
    assert venv.action_space.contains(venv.action_space.sample())
    venv.step(venv.action_space.sample())


def test_num_workers_without_a_main_guard_is_one_clear_line(tmp_path):
    script = tmp_path / "unguarded.py"
    script.write_text(textwrap.dedent("""
        import gymnasium as gym
        import hexatip_gym
        envs = gym.make_vec("hexatip_gym/HexapodTip-v0", num_envs=2, vectorization_mode="vector_entry_point",
                            num_workers=2)
        print("never reached")
    """))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=180, cwd=tmp_path)
    assert r.returncode != 0 and "never reached" not in r.stdout
    lines = r.stderr.strip().splitlines()
    assert "bootstrapping phase" not in r.stderr                      # not multiprocessing's page per worker
    # one line from the one spawned worker (num_workers − 1: the caller steps the first block itself)
    assert sum("create the vector env under `if __name__ == \"__main__\":`" in line for line in lines) == 1
    assert "a script must create it under if __name__ == '__main__'" in lines[-1]
