"""The compiled per-tick numerics (numerics version 2, issue #24).

Every function here is compiled with numba (``@njit(cache=True)``, no fastmath: IEEE operations in
the order written, so the same inputs give the same bits in any process, copy or worker). The
kernels take and return plain float64/int64/bool arrays; the Python objects around them (env, sensors,
controller) own the state and call one kernel per piece of a tick.

Compiled code is cached on first use (numba's cache: ``__pycache__`` beside each module when it is
writable, else the user cache; ``NUMBA_CACHE_DIR`` overrides both).
"""
