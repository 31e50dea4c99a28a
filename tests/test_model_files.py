"""Model files are data: loading one never runs code from it (weights only, plain JSON metadata)."""
from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from hexatip_gym.baselines.ppo import UntrustedModelError, load_model  # noqa: E402

MODEL = Path(__file__).resolve().parents[1] / "models" / "ppo_s0.zip"


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):          # what a crafted pickle does: call something on load
        return (open, (self.marker, "w"))


def _crafted(tmp_path: Path, policy_bytes: bytes | None = None, data: dict | None = None) -> Path:
    out = tmp_path / "crafted.zip"
    with zipfile.ZipFile(MODEL) as src, zipfile.ZipFile(out, "w") as dst:
        for name in src.namelist():
            raw = src.read(name)
            if name == "policy.pth" and policy_bytes is not None:
                raw = policy_bytes
            if name == "data" and data is not None:
                raw = json.dumps(data).encode()
            dst.writestr(name, raw)
    return out


def test_the_committed_model_loads_weights_only():
    policy, maskable = load_model(MODEL)
    assert tuple(policy.observation_space.shape) == (157,) and list(policy.action_space.nvec) == [3, 5, 5]


def test_a_pickle_payload_in_the_weights_is_refused_not_run(tmp_path):
    marker = tmp_path / "pwned"
    path = _crafted(tmp_path, policy_bytes=pickle.dumps(_Payload(str(marker))))
    with pytest.raises(UntrustedModelError, match="not a plain weights file"):
        load_model(path)
    assert not marker.exists()


def test_serialized_objects_in_data_are_never_deserialized(tmp_path):
    """SB3 stores cloudpickled objects in 'data' (':serialized:'); a crafted one must not be unpickled."""
    import base64
    marker = tmp_path / "pwned2"
    data = json.loads(zipfile.ZipFile(MODEL).read("data"))
    evil = base64.b64encode(pickle.dumps(_Payload(str(marker)))).decode()
    for key in ("observation_space", "action_space", "lr_schedule", "clip_range"):
        data[key][":serialized:"] = evil
    load_model(_crafted(tmp_path, data=data))
    assert not marker.exists()


def test_malformed_metadata_gives_a_clear_error(tmp_path):
    data = json.loads(zipfile.ZipFile(MODEL).read("data"))
    data["policy_kwargs"] = {"net_arch": "os.system('x')"}
    with pytest.raises(UntrustedModelError, match="net_arch"):
        load_model(_crafted(tmp_path, data=data))


def test_resume_reads_weights_optimizer_and_steps_only(tmp_path):
    """train.py --resume: a fresh model from the config takes the checkpoint's weights, optimizer state and
    step count; a crafted checkpoint is refused without running its payload."""
    pytest.importorskip("sb3_contrib")
    import train
    from sb3_contrib import MaskablePPO
    from test_decision_env import fast_env

    env = fast_env()
    a = MaskablePPO("MlpPolicy", env, seed=0, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [16]})
    a.num_timesteps = 77
    a.save(tmp_path / "ckpt.zip")
    b = MaskablePPO("MlpPolicy", env, seed=1, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [16]})
    train.load_checkpoint(tmp_path / "ckpt.zip", b)
    assert b.num_timesteps == 77
    for (ka, va), (kb, vb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items()):
        assert ka == kb and torch.equal(va, vb)
    marker = tmp_path / "pwned3"
    src = tmp_path / "ckpt.zip"
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(src) as zs, zipfile.ZipFile(bad, "w") as zd:
        for name in zs.namelist():
            raw = pickle.dumps(_Payload(str(marker))) if name == "policy.optimizer.pth" else zs.read(name)
            zd.writestr(name, raw)
    with pytest.raises(train.CheckpointError, match="not a plain weights file"):
        train.load_checkpoint(bad, b)
    assert not marker.exists()
