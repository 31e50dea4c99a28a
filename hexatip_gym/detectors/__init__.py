"""Pluggable tip-over detectors fed only from HexapodTip-v0's observation (the robot's own sensors).

A detector follows :class:`Detector`: ``reset()`` at an episode's start, ``update(obs) -> score`` every
control tick (higher = tipping more likely), a default ``threshold`` (it *fires* on the first tick with
``score >= threshold``) and optionally ``time_to_fall()`` (its predicted seconds to the fall, or None).

Built in (see :func:`available_detectors`): ``fasm`` (the paper's judgment, §3), ``fasm-ttf`` (eq. 15's
time to zero margin), ``tilt`` (IMU attitude), ``zmp`` (centre of pressure vs the support polygon),
``nesm`` (normalised energy stability margin) and ``learned`` (a small 1D CNN; needs torch, the
``train`` extra).  Default thresholds and their provenance: ``configs/detectors/default.yaml``.
Importing this package never imports torch.
"""
from __future__ import annotations

from pathlib import Path
from typing import Protocol, runtime_checkable

import yaml

from hexatip_gym.params import CONFIG_DIR, RobotParams

DETECTOR_CONFIG = CONFIG_DIR / "detectors" / "default.yaml"


@runtime_checkable
class Detector(Protocol):
    name: str
    threshold: float

    def reset(self) -> None: ...

    def update(self, obs) -> float: ...


def _builtin() -> dict:
    from hexatip_gym.detectors import builtin
    return {"fasm": builtin.FasmDetector, "fasm-ttf": builtin.FasmTtfDetector, "tilt": builtin.TiltDetector,
            "zmp": builtin.CopDetector, "nesm": builtin.NesmDetector}


def available_detectors() -> list[str]:
    return sorted(_builtin()) + ["learned"]


def detector_defaults(name: str, path: Path | str | None = None) -> dict:
    """The YAML's keyword arguments of one detector (``{kw: {value, source}}`` → ``{kw: value}``)."""
    raw = yaml.safe_load(Path(path or DETECTOR_CONFIG).read_text())
    entry = raw.get(name, {})
    for k, v in entry.items():
        if not isinstance(v, dict) or "value" not in v or "source" not in v:
            raise ValueError(f"{path or DETECTOR_CONFIG}: {name}.{k} needs 'value' and 'source'")
    return {k: v["value"] for k, v in entry.items()}


def make_detector(name: str, obs_names: list[str], robot: RobotParams | None = None, dt: float = 0.02, **kw):
    """A detector by name; ``kw`` override the defaults of ``configs/detectors/default.yaml``."""
    if name not in available_detectors():
        raise ValueError(f"unknown detector {name!r}; available: {available_detectors()}")
    args = {**detector_defaults(name), **kw}
    robot = robot or RobotParams()
    if name == "learned":
        try:
            from hexatip_gym.detectors.learned import LearnedDetector
        except ImportError as e:      # torch missing
            raise ImportError(f"the 'learned' detector needs torch: pip install 'hexatip_gym[train]' ({e})") from e
        return LearnedDetector(obs_names, robot, dt, **args)
    return _builtin()[name](obs_names, robot, dt, **args)


__all__ = ["Detector", "available_detectors", "detector_defaults", "make_detector", "DETECTOR_CONFIG"]
