"""Shim: ``python train.py ARGS`` is ``hexatip-train ARGS`` (the code lives in hexatip_gym/cli/train.py)."""
import sys

from hexatip_gym.cli import train as _impl

if __name__ == "__main__":
    _impl.entry()
else:                       # ``import train`` gives the module itself (its functions, for scripts and tests)
    sys.modules[__name__] = _impl
