"""Headless rendering and the Stewart actuators drawn into the scene.

The OpenGL backend is chosen at package import (``hexatip_gym._gl``): MuJoCo reads ``MUJOCO_GL`` once,
when it is first imported, so it cannot be switched here.
"""
from __future__ import annotations

import atexit
import os
import threading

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
    if stewart is not None:    # fixed terrain: no Stewart actuators to draw
        draw_actuators(renderer.scene, sim, stewart)
    return renderer.render().copy()


class HumanViewer:
    """``render_mode="human"``: MuJoCo's own interactive viewer (``mujoco.viewer.launch_passive``, a GLFW
    window; no pygame), started at the env's camera.  It needs a display (or Xvfb) and MUJOCO_GL unset or
    ``glfw``; otherwise one clear error.

    The viewer draws in a daemon thread; one that is still drawing when the interpreter ends swaps buffers
    on a destroyed window (``GLXBadDrawable``, then a crash at exit), so :meth:`close` waits for it, and
    runs at exit when the env was never closed."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, camera: str | None = None):
        gl = os.environ.get("MUJOCO_GL")
        if gl not in (None, "", "glfw"):
            raise RuntimeError(f"render_mode='human' opens a GLFW window, but MUJOCO_GL={gl!r} was set before mujoco "
                               "was imported; unset it (a display is needed) or use render_mode='rgb_array'")
        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            raise RuntimeError("render_mode='human' needs a display (DISPLAY is not set; on a headless machine run "
                               "under Xvfb, e.g. xvfb-run, or use render_mode='rgb_array')")
        import mujoco.viewer
        before = set(threading.enumerate())
        try:
            self.handle = mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
        except Exception as e:  # noqa: BLE001 — GLFW/GL failures differ by platform: one clear error
            raise RuntimeError(f"render_mode='human': MuJoCo's viewer could not open a window: {type(e).__name__}: {e}") from e
        self._threads = [t for t in threading.enumerate() if t not in before]
        self.data = data
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) if camera else -1
        if cam >= 0:           # the env's camera (what rgb_array shows); the viewer's own looks at the floor
            with self.handle.lock():
                self.handle.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
                self.handle.cam.fixedcamid = cam
        atexit.register(self.close)

    def is_running(self) -> bool:
        return self.handle.is_running()

    def sync(self, sim, stewart) -> None:
        """Show the current state (the Stewart actuators drawn as in rgb_array frames)."""
        with self.handle.lock():
            scn = self.handle.user_scn
            scn.ngeom = 0
            if stewart is not None:
                draw_actuators(scn, sim, stewart)
        self.handle.sync()

    def close(self) -> None:
        atexit.unregister(self.close)
        self.handle.close()
        for t in self._threads:
            t.join(timeout=5.0)


def draw_actuators(scn, sim, stewart) -> None:
    """The six Stewart legs as capsules appended to ``scn`` (they are not bodies of the model)."""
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
