"""The one YAML loader of the package: ``yaml.safe_load``'s rules (plain data only, never a Python object
from a file), parsed by libyaml's C parser where PyYAML was built with it.  Why: every process start
(each vector-env or evaluation worker too) parses the suite files once, ≈ 0.3 s with the pure-Python
parser and ≈ 0.03 s with the C one; both build the same objects (tests/test_yaml_loader.py)."""
from __future__ import annotations

import yaml

LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def safe_load(text: str):
    """``yaml.safe_load(text)``, with the C parser when available."""
    return yaml.load(text, Loader=LOADER)
