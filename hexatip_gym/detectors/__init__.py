"""Pluggable tip-over detectors fed only from HexapodTip-v0's observation (the robot's own sensors).

A detector follows :class:`Detector`: ``reset()`` at an episode's start, ``update(obs) -> score`` every
control tick (higher = tipping more likely), a default ``threshold`` (it *fires* on the first tick with
``score >= threshold``) and optionally ``time_to_fall()`` (its predicted seconds to the fall, or None).

Built in (see :func:`available_detectors`): ``fasm`` (the paper's judgment, §3), ``fasm-ttf`` (eq. 15's
time to zero margin), ``tilt`` (IMU attitude), ``zmp`` (centre of pressure vs the support polygon),
``nesm`` (normalised energy stability margin) and ``learned`` (a small 1D CNN; needs torch, the
``train`` extra).  Default thresholds and their provenance: ``configs/detectors/default.yaml``.
Importing this package never imports torch.

Plug-ins (:mod:`hexatip_gym.plugins`, ``docs/plugins.md``): a name ``pkg.mod:factory`` or
``path/to/file.py:factory``, or one installed in the entry-point group ``hexatip_gym.detectors``, is built as
``factory(obs_names, robot, dt, **kw)`` — the call the built-in classes get, so a detector sees only the
robot's own observation layout, parameters and tick — and must follow :class:`Detector`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Protocol, runtime_checkable

from hexatip_gym._yaml import safe_load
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


BUILTIN_NAMES = ("fasm", "fasm-ttf", "tilt", "zmp", "nesm", "learned")
DETECTOR_METHODS = ("reset", "update")


def available_detectors() -> list[str]:
    """The built-in names, then those installed through the ``hexatip_gym.detectors`` entry points."""
    from hexatip_gym import plugins
    return sorted(_builtin()) + ["learned"] + sorted(plugins.installed(plugins.DETECTOR_GROUP, BUILTIN_NAMES))


def _plugin_factory(name: str):
    from hexatip_gym import plugins
    if name in BUILTIN_NAMES:
        return None
    if plugins.is_spec(name):
        return plugins.load_spec(name, "detector")
    return plugins.load_installed(plugins.DETECTOR_GROUP, name, BUILTIN_NAMES)


def check_detector(name: str) -> None:
    """ValueError (one line, naming ``name``) unless :func:`make_detector` can build ``name``; a plug-in's
    module is imported here, so its import error shows before any episode runs."""
    if name not in BUILTIN_NAMES and _plugin_factory(name) is None:
        raise ValueError(f"unknown detector {name!r}; available: {available_detectors()} or MODULE:FACTORY")


def detector_defaults(name: str, path: Path | str | None = None) -> dict:
    """The YAML's keyword arguments of one detector (``{kw: {value, source}}`` → ``{kw: value}``)."""
    raw = safe_load(Path(path or DETECTOR_CONFIG).read_text())
    entry = raw.get(name, {})
    for k, v in entry.items():
        if not isinstance(v, dict) or "value" not in v or "source" not in v:
            raise ValueError(f"{path or DETECTOR_CONFIG}: {name}.{k} needs 'value' and 'source'")
    return {k: v["value"] for k, v in entry.items()}


def make_detector(name: str, obs_names: list[str], robot: RobotParams | None = None, dt: float = 0.02, **kw):
    """A detector by name; ``kw`` override the defaults of ``configs/detectors/default.yaml`` (a plug-in
    gets ``kw`` only)."""
    robot = robot or RobotParams()
    factory = _plugin_factory(name)
    if factory is not None:
        from hexatip_gym.plugins import PluginError, check_interface
        det = check_interface(factory(list(obs_names), robot, dt, **kw), DETECTOR_METHODS, name, "detector")
        if not isinstance(getattr(det, "threshold", None), (int, float)):
            raise PluginError(f"detector {name!r} returned {type(det).__name__} without a numeric threshold")
        return det
    check_detector(name)
    args = {**detector_defaults(name), **kw}
    if name == "learned":
        try:
            from hexatip_gym.detectors.learned import LearnedDetector
        except ImportError as e:      # torch missing
            raise ImportError(f"the 'learned' detector needs torch: pip install 'hexatip_gym[train]' ({e})") from e
        return LearnedDetector(obs_names, robot, dt, **args)
    return _builtin()[name](obs_names, robot, dt, **args)


__all__ = ["Detector", "available_detectors", "check_detector", "detector_defaults", "make_detector", "DETECTOR_CONFIG"]
