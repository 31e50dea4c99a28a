"""The one compiler setting every kernel uses."""
from __future__ import annotations

import numba

# cache: compiled once per install (first call), loaded after; nogil: the vector env may run kernels of
# different robots in threads; fastmath off: no reassociation or fused contractions, so bits are the
# order of operations written in the source.
njit = numba.njit(cache=True, nogil=True, fastmath=False)
