"""``render()`` / ``close()`` of the tick envs: ``rgb_array`` frames (headless OpenGL) and ``human``
(MuJoCo's own passive viewer, :class:`hexatip_gym.sim.render.HumanViewer`, drawn on every reset and step)."""
from __future__ import annotations


class RenderMixin:
    """Needs ``render_mode``, ``sim``, ``driver``, ``camera``, ``width``, ``height`` and the attributes
    ``_renderer`` / ``_viewer`` (None until the first render)."""

    def render(self):
        if self.render_mode == "human":
            from hexatip_gym.sim.render import HumanViewer
            if self._viewer is not None and (not self._viewer.is_running() or self._viewer.data is not self.sim.data):
                self._viewer.close()         # closed by the user, or the sim was rebuilt (a walking terrain)
                self._viewer = None
            if self._viewer is None:
                self._viewer = HumanViewer(self.sim.model, self.sim.data, self.camera)
            self._viewer.sync(self.sim, getattr(self.driver, "stewart", None))
            return None
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from hexatip_gym.sim.render import make_renderer
            self._renderer = make_renderer(self.sim.model, self.height, self.width)
        return self.driver.render(self._renderer, self.sim, self.camera)

    def close(self):
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
