"""train.py --seeds S1,S2 [--backend ray] (issue #14): one run per seed in OUT/sS, each exactly the
single run --seed S --out OUT/sS (same weights), with Ray as well when it is installed."""
import io
import zipfile

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("sb3_contrib")

import train  # noqa: E402

TINY = ["--total-steps", "4", "--n-envs", "1", "--set", "ppo.n_steps=4", "--set", "ppo.batch_size=4",
        "--set", "ppo.n_epochs=1", "--set", "env.pool_size=8", "--no-paper-ref", "--eval-episodes", "1",
        "--no-progress"]


def _weights(path):
    return torch.load(io.BytesIO(zipfile.ZipFile(path).read("policy.pth")), weights_only=True)


def _same(a, b):
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_seeds_are_single_runs(tmp_path):
    assert train.main(["--seeds", "3,4", "--out", str(tmp_path / "multi"), *TINY]) == 0
    assert train.main(["--seed", "4", "--out", str(tmp_path / "single"), *TINY]) == 0
    w3, w4 = _weights(tmp_path / "multi/s3/final_model.zip"), _weights(tmp_path / "multi/s4/final_model.zip")
    assert _same(w4, _weights(tmp_path / "single/final_model.zip"))
    assert not _same(w3, w4)


@pytest.mark.parametrize("bad", [["--seeds", "1,x"], ["--seeds", "1,1"], ["--seeds", "1", "--seed", "2"],
                                 ["--backend", "ray"]])
def test_seeds_argument_errors(bad, tmp_path):
    with pytest.raises(SystemExit):
        train.main([*bad, "--out", str(tmp_path / "x")])


def test_ray_backend_gives_the_same_weights(tmp_path):
    pytest.importorskip("ray")
    assert train.main(["--seeds", "3", "--backend", "ray", "--out", str(tmp_path / "ray"), *TINY]) == 0
    assert train.main(["--seeds", "3", "--out", str(tmp_path / "proc"), *TINY]) == 0
    assert _same(_weights(tmp_path / "ray/s3/final_model.zip"), _weights(tmp_path / "proc/s3/final_model.zip"))
