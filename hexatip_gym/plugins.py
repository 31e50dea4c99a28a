"""Plug-in policies and detectors: user code named on the command line or installed as entry points.

A plug-in is named by a *spec*:

* ``pkg.mod:factory`` — ``import pkg.mod`` and take its attribute ``factory`` (dotted attributes such as
  ``mod:Class.make`` work). The working directory is put on ``sys.path`` first (as ``python -m`` does), so
  ``examples.custom_policy:make`` works from the repository root with the installed ``hexatip-evaluate``.
* ``path/to/file.py:factory`` — the file is loaded by its path (relative to the working directory).

``hexatip-evaluate --workers N`` runs episodes in spawned processes and ``--backend ray`` in Ray workers:
each of them resolves the spec again from the name carried by the job, so the module must be importable
there (a spawned process inherits the parent's ``sys.path`` and working directory; a Ray cluster's
workers need the package installed or the file at the same path).

Installed packages can add *names* through the entry-point groups ``hexatip_gym.policies`` and
``hexatip_gym.detectors`` (``[project.entry-points."hexatip_gym.policies"] my-policy = "pkg.mod:make"``).
Built-in names always mean the built-in; an entry point that reuses a built-in name, or one name from
two distributions, is an error when the group is read.

Plug-ins are *trusted code*: naming one runs it with the evaluator's rights, exactly like importing it.
(Model files are different: ``ppo:``/``sb3:`` read weights only and never execute anything from them.)
See ``docs/plugins.md``.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import re
import sys
from importlib.metadata import entry_points
from pathlib import Path

POLICY_GROUP = "hexatip_gym.policies"
DETECTOR_GROUP = "hexatip_gym.detectors"
# the policy-name prefixes with a meaning of their own: "ppo:models/x.zip" is a model, not module ppo
RESERVED_PREFIXES = ("ppo", "sb3", "detect", "guard")

_IDENT = r"[A-Za-z_]\w*"
_MODULE_SPEC = re.compile(rf"^{_IDENT}(\.{_IDENT})*:{_IDENT}(\.{_IDENT})*$")
_FILE_SPEC = re.compile(rf"^(?P<path>.+\.py):(?P<attr>{_IDENT}(\.{_IDENT})*)$")


class PluginError(ValueError):
    """A plug-in spec or entry point that cannot be resolved (the message is one line)."""


def is_spec(name: str) -> bool:
    """True for ``pkg.mod:factory`` or ``path/file.py:factory`` (not ``ppo:``/``sb3:``/``detect:``/``guard:``)."""
    head = name.partition(":")[0]
    if head in RESERVED_PREFIXES:
        return False
    return bool(_MODULE_SPEC.match(name) or _FILE_SPEC.match(name))


def _load_file(path: str):
    p = Path(path).resolve()
    if not p.is_file():
        raise PluginError(f"{path}: no such file")
    # one module per file, named after its absolute path: loading it again (a second policy from the same
    # file, the same spec in every episode of a worker) reuses it instead of re-executing the file
    mod_name = "hexatip_plugin_" + hashlib.sha1(str(p).encode()).hexdigest()[:12]
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    spec = importlib.util.spec_from_file_location(mod_name, p)
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module            # before exec: dataclasses and pickle look the module up
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[mod_name]
        raise
    return module


def _import(module: str):
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        # console scripts do not put the working directory on sys.path (python -m does); a spawned worker
        # inherits this sys.path, so the same spec resolves there too
        sys.path.insert(0, cwd)
    return importlib.import_module(module)


def load_spec(spec: str, what: str = "plug-in"):
    """The callable a spec names; :class:`PluginError` (one line, naming the spec) when it cannot be had."""
    m = _FILE_SPEC.match(spec)
    if m:
        source, attr = m["path"], m["attr"]
    elif _MODULE_SPEC.match(spec):
        source, _, attr = spec.partition(":")
    else:
        raise PluginError(f"{what} {spec!r}: expected MODULE:FACTORY or path/to/file.py:FACTORY")
    try:
        obj = _load_file(source) if m else _import(source)
    except PluginError as e:
        raise PluginError(f"{what} {spec!r}: {e}") from None
    except Exception as e:                     # noqa: BLE001 — user code: any import-time error, one line
        raise PluginError(f"{what} {spec!r}: cannot import {source}: {type(e).__name__}: {e}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PluginError(f"{what} {spec!r}: {source} has no attribute {attr!r}") from None
    if not callable(obj):
        raise PluginError(f"{what} {spec!r}: {attr} is not callable (a factory or class is expected)")
    return obj


def installed(group: str, builtin) -> dict:
    """``{name: EntryPoint}`` of ``group``; :class:`PluginError` when a name is built in or registered twice."""
    found: dict = {}
    for ep in entry_points(group=group):
        dist = getattr(getattr(ep, "dist", None), "name", "?")
        if ep.name in builtin:
            raise PluginError(f"entry point {ep.name!r} in group {group} (from {dist}) clashes with a built-in name")
        if ep.name in found and found[ep.name].value != ep.value:
            other = getattr(getattr(found[ep.name], "dist", None), "name", "?")
            raise PluginError(f"entry point {ep.name!r} in group {group} is registered twice ({other}, {dist})")
        found[ep.name] = ep
    return found


def load_installed(group: str, name: str, builtin):
    """The factory behind the installed name ``name`` of ``group``, or None when it is not installed."""
    ep = installed(group, builtin).get(name)
    if ep is None:
        return None
    try:
        obj = ep.load()
    except Exception as e:                     # noqa: BLE001 — user code, one line
        raise PluginError(f"entry point {name!r} ({ep.value}): cannot load: {type(e).__name__}: {e}") from None
    if not callable(obj):
        raise PluginError(f"entry point {name!r} ({ep.value}) is not callable")
    return obj


def check_interface(obj, methods: tuple[str, ...], spec: str, what: str):
    """``obj`` unchanged when it has every method; otherwise a one-line :class:`PluginError`."""
    missing = [m for m in methods if not callable(getattr(obj, m, None))]
    if missing:
        lacks = ", ".join(m + "()" for m in missing)
        raise PluginError(f"{what} {spec!r} returned {type(obj).__name__}, which lacks {lacks}")
    return obj
