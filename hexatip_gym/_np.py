"""numpy calls of the per-tick hot path without their Python wrappers: ``a.all()``, ``a.any()``,
``a.max()``, ``a.min()`` and ``a.sum()`` are these ufunc reductions (numpy/_core/_methods.py passes
``axis=None``: give it for arrays of more than one dimension), and ``np.einsum`` without ``optimize``
is ``c_einsum`` (numpy/_core/einsumfunc.py) — the same C calls, so the same results, ≈ 0.5 µs less each."""
import numpy as np

ALL = np.logical_and.reduce
ANY = np.logical_or.reduce
MAX = np.maximum.reduce
MIN = np.minimum.reduce
SUM = np.add.reduce
try:
    from numpy._core.multiarray import c_einsum as EINSUM
except ImportError:              # numpy < 2 or a moved private module: the public wrapper
    EINSUM = np.einsum
