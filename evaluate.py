"""Shim: ``python evaluate.py ARGS`` is ``hexatip-evaluate ARGS`` (the code lives in hexatip_gym/cli/evaluate.py)."""
import sys

from hexatip_gym.cli import evaluate as _impl

if __name__ == "__main__":
    _impl.entry()
else:                       # ``import evaluate`` gives the module itself (its functions, for scripts and tests)
    sys.modules[__name__] = _impl
