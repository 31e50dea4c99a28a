"""Choose MuJoCo's headless OpenGL backend before ``mujoco`` is imported (it reads MUJOCO_GL once)."""
from __future__ import annotations

import ctypes.util
import sys


def choose_headless_gl(environ) -> str | None:
    """Set ``MUJOCO_GL`` to a backend whose library exists, unless the user chose or a display exists.

    EGL first (Mesa llvmpipe renders on CPU-only machines), then OSMesa (Debian's libosmesa6).
    Returns the chosen backend, or None when nothing was changed.
    """
    if environ.get("MUJOCO_GL") or environ.get("DISPLAY") or not sys.platform.startswith("linux"):
        return None
    if "mujoco" in sys.modules:      # too late to change it for this process
        return None
    for backend, lib in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(lib):
            environ["MUJOCO_GL"] = backend
            return backend
    return None
