"""Headless rendering and the Stewart actuators drawn into the scene.

The OpenGL backend is chosen at package import (``hexatip_gym._gl``): MuJoCo reads ``MUJOCO_GL`` once,
when it is first imported, so it cannot be switched here.
"""
from __future__ import annotations

import os

import mujoco
import numpy as np


def make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as e:  # noqa: BLE001 — any backend failure becomes one clear error
        raise RuntimeError(f"MuJoCo could not create an OpenGL context (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): {e}. "
                           "Headless: MUJOCO_GL=egl (Mesa) or MUJOCO_GL=osmesa (Debian's libosmesa6), set before "
                           "importing mujoco") from e


def render_frame(renderer: mujoco.Renderer, sim, stewart, camera: str) -> np.ndarray:
    renderer.update_scene(sim.data, camera=camera)
    scn = renderer.scene
    if stewart is None:        # fixed terrain: no Stewart actuators to draw
        return renderer.render().copy()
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
