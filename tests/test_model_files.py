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


# ---------------------------------------------------------------------------------------------- issue #26.4 / .5
def _bomb(tmp_path: Path, member: str = "policy.pth", unpacked: int = 96 << 20) -> Path:
    """The committed model with ``member`` replaced by ``unpacked`` zero bytes, deflated (a few hundred kB)."""
    out = tmp_path / "bomb.zip"
    with zipfile.ZipFile(MODEL) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for name in src.namelist():
            if name == member:
                with dst.open(name, "w", force_zip64=True) as f:
                    chunk = bytes(1 << 20)
                    for _ in range(unpacked >> 20):
                        f.write(chunk)
            else:
                dst.writestr(name, src.read(name))
    return out


def test_resume_refuses_a_zip_bomb_before_testing_its_members(tmp_path):
    """train.py --resume's CRC check (testzip) unpacked every member (20 s for a 3 GiB one): the budget
    comes first (without it this bomb passes testzip and is not refused here at all)."""
    import train
    with pytest.raises(train.CheckpointError, match="budget"):
        train.check_checkpoint(_bomb(tmp_path, "policy.optimizer.pth"))


@pytest.mark.parametrize("member", ["policy.pth", "data"])
def test_a_zip_bomb_is_refused_before_it_is_unpacked(tmp_path, member):
    """A small archive whose member unpacks past the budget is refused from the central directory alone."""
    import tracemalloc
    path = _bomb(tmp_path, member)
    assert path.stat().st_size < 2 << 20
    tracemalloc.start()
    with pytest.raises(UntrustedModelError, match="budget"):
        load_model(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 16 << 20                      # nothing of the 96 MB was read


def test_too_many_members_are_refused(tmp_path):
    from hexatip_gym.baselines import ppo
    path = tmp_path / "many.zip"
    with zipfile.ZipFile(path, "w") as z:
        for i in range(ppo.MAX_MEMBERS + 1):
            z.writestr(f"m{i}", b"")
    with pytest.raises(UntrustedModelError, match="members"):
        ppo.check_archive(path)


@pytest.mark.parametrize("obs_dim, net_arch", [(10 ** 9, None), (157, [10 ** 6, 10 ** 6]), (157, [4096] * 8),
                                               (0, None)])
def test_metadata_outside_the_shape_budget_is_refused_before_building(tmp_path, obs_dim, net_arch):
    """An observation size of 1e9 used to allocate ~10 GB for the first layer, then fail in torch."""
    data = json.loads(zipfile.ZipFile(MODEL).read("data"))
    data["observation_space"]["_shape"] = [obs_dim]
    if net_arch is not None:
        data["policy_kwargs"] = {"net_arch": net_arch}
    with pytest.raises(UntrustedModelError, match="budget|dimension"):
        load_model(_crafted(tmp_path, data=data))


def test_a_model_for_other_observations_is_refused_before_building(tmp_path):
    """evaluate's ppo:PATH: the metadata's observation size is checked against the env's decision features."""
    import gymnasium as gym

    import hexatip_gym  # noqa: F401
    from hexatip_gym.baselines.ppo import make_ppo_policy
    data = json.loads(zipfile.ZipFile(MODEL).read("data"))
    data["observation_space"]["_shape"] = [158]
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario="climb-135")
    with pytest.raises(ValueError, match=r"\(158,\).*\(157,\)"):
        make_ppo_policy(env, _crafted(tmp_path, data=data))
    env.close()


def _nan_state(raw: bytes, key: str | None = None) -> bytes:
    import io
    state = torch.load(io.BytesIO(raw), weights_only=True)
    k = key or next(k for k, v in state.items() if torch.is_tensor(v) and v.is_floating_point())
    state[k] = state[k].clone()
    state[k].view(-1)[0] = float("nan")
    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def test_nan_weights_are_refused_at_load(tmp_path):
    raw = zipfile.ZipFile(MODEL).read("policy.pth")
    with pytest.raises(UntrustedModelError, match="non-finite"):
        load_model(_crafted(tmp_path, policy_bytes=_nan_state(raw)))


def test_resume_refuses_a_checkpoint_with_nan_weights_or_optimizer_state(tmp_path):
    """Issue #26.8: train.py --resume took NaN weights and failed at the first rollout."""
    pytest.importorskip("sb3_contrib")
    import io

    import train
    from sb3_contrib import MaskablePPO
    from test_decision_env import fast_env

    env = fast_env()
    a = MaskablePPO("MlpPolicy", env, seed=0, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [16]})
    a.save(tmp_path / "ckpt.zip")
    for entry in ("policy.pth", "policy.optimizer.pth"):
        bad = tmp_path / f"nan_{entry}.zip"
        with zipfile.ZipFile(tmp_path / "ckpt.zip") as zs, zipfile.ZipFile(bad, "w") as zd:
            for name in zs.namelist():
                raw = zs.read(name)
                if name == entry == "policy.pth":
                    raw = _nan_state(raw)
                elif name == entry:                  # the optimizer's learning rate
                    opt = torch.load(io.BytesIO(raw), weights_only=True)
                    opt["param_groups"][0]["lr"] = float("nan")
                    buf = io.BytesIO()
                    torch.save(opt, buf)
                    raw = buf.getvalue()
                zd.writestr(name, raw)
        with pytest.raises(train.CheckpointError, match="non-finite"):
            train.load_checkpoint(bad, a)
