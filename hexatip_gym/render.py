"""Headless rendering: pick a working OpenGL backend and draw the Stewart actuators.

``MUJOCO_GL`` must be chosen before MuJoCo creates a context.  If the user has not set it and there is
no display, we try EGL first (works on CPU machines through Mesa llvmpipe), then OSMesa.
"""
from __future__ import annotations

import os

import mujoco
import numpy as np

_BACKENDS = ("egl", "osmesa")


def make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    errors = []
    if os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY"):
        return mujoco.Renderer(model, height, width)
    for backend in _BACKENDS:
        os.environ["MUJOCO_GL"] = backend
        try:
            return mujoco.Renderer(model, height, width)
        except Exception as e:  # noqa: BLE001 — report every backend's failure together
            errors.append(f"{backend}: {e}")
    os.environ.pop("MUJOCO_GL", None)
    raise RuntimeError("no headless OpenGL backend works; tried " + "; ".join(errors)
                       + " (install Mesa EGL, or Debian's libosmesa6 for MUJOCO_GL=osmesa)")


def render_frame(renderer: mujoco.Renderer, sim, stewart, camera: str) -> np.ndarray:
    renderer.update_scene(sim.data, camera=camera)
    scn = renderer.scene
    base = stewart.base_points()
    plat = sim.platform_rot() @ stewart.platform_points().T
    plat = plat.T + sim.data.xpos[sim.platform_id]
    for b, a in zip(base, plat):
        if scn.ngeom >= scn.maxgeom:
            break
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.zeros(9),
                            np.array([0.55, 0.6, 0.7, 1.0], dtype=np.float32))
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.15, b, a)
        scn.ngeom += 1
    return renderer.render().copy()
