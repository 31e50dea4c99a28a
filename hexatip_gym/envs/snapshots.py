"""Snapshots of :class:`~hexatip_gym.envs.base.HexapodEnv` (a mixin of the env): :meth:`save_state` /
:meth:`load_state` continue an episode exactly, and :meth:`reset_from_snapshot` starts an episode at a
saved tick without re-running its reset's settle (the decision envs' trigger-state cache)."""
from __future__ import annotations


class SnapshotMixin:
    state_type: type          # the snapshot's type (base.EnvState), set by the env class

    def save_state(self):
        """Everything needed to continue this episode exactly: physics, control and bookkeeping.

        Used for the exact counterfactual rollouts and by planners (e.g. the oracle baseline) that try
        several commands from the same state.  The random generator is not included: callers that
        roll out use their own generator so that the main episode's noise stream is untouched.
        """
        return self.state_type(sim=self.sim.snapshot(), sensors=self.sensors.snapshot(), controller=self.controller.snapshot(),
                        scorer=self.scorer.snapshot(), driver=self.driver.snapshot(), stance=self.stance.copy(),
                        servo=self.servo.copy(), swing=None if self.swing is None else self.swing.copy(),
                        commanded=self.commanded, fallen=self.fallen, sim_error=self.sim_error,
                        slip=self.slip.copy(), last=self._last, cf_pending=self._cf_pending,
                        steps=self._steps, over=self._over, book=self.book.copy())

    def load_state(self, st) -> None:
        self.sim.restore(st.sim)
        self.sensors.restore(st.sensors)
        self.controller.restore(st.controller)
        self.scorer.restore(st.scorer)
        self.driver.restore(st.driver)
        self.stance, self.servo = st.stance.copy(), st.servo.copy()
        self.swing = None if st.swing is None else st.swing.copy()
        self.commanded, self.fallen, self.sim_error = st.commanded, st.fallen, st.sim_error
        self.slip, self._last = st.slip.copy(), st.last
        self._cf_pending = st.cf_pending
        self.book = st.book.copy()
        self._posture_done = False
        self._steps, self._over = st.steps, st.over

    def settled_snapshot(self) -> dict:
        """What :meth:`reset_from_snapshot` needs besides an :class:`EnvState`: the mass the robot weighed
        while settling (the controller's mass)."""
        return {"mass_est": self.mass_est, "weighed": self._mass_weighed}

    def reset_from_snapshot(self, state, extra: dict, rng_state: dict, *, seed: int | None = None,
                            options: dict | None = None) -> None:
        """Continue a saved tick of the episode that ``reset(seed=seed, options=options)`` starts,
        without re-running that reset's settle: exactly what ``reset(...)`` then :meth:`load_state`
        (``state``), the noise generator set to ``rng_state`` and the settle's weighed mass
        (``extra`` = :meth:`settled_snapshot` of that episode) leave — the settle's physics, draws and
        controller history are all overwritten by the snapshot, so skipping them changes nothing
        (the trigger-state cache of the decision envs).  Returns nothing: the observation is the
        snapshot's, which the caller kept."""
        self._reset_begin(seed, options)
        self.mass_est, self._mass_weighed = extra["mass_est"], extra["weighed"]
        if self._mass_weighed:
            self.controller.set_mass(self.mass_est)
        self.load_state(state)
        self.np_random.bit_generator.state = rng_state
