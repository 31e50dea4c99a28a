"""The counterfactual no-intervention rollout behind the scores ``t_fall``, ``lead_time`` and ``false_alarm``.

Lazy (issue #14): the step that commands an accepted recovery only saves the env's state at the trigger
(:meth:`~hexatip_gym.envs.base.HexapodEnv.save_state`) and a copy of the episode's noise generator
state (nothing is drawn from it).  :func:`resolve` runs the rollout when the episode ends (before the
last step's ``info["scores"]``) or when ``episode_scores()`` is called: from the saved trigger state,
continuing that noise stream, until the scenario's end or a fall; the env then continues exactly where
it was (every MjData field included).  So the rollout is the episode a real no-intervention rerun with
the same seed would have been — sensor noise included — and ``step()`` latency stays flat.
"""
from __future__ import annotations

import numpy as np

from hexatip_gym.envs import measure
from hexatip_gym.sim.simulator import SimulationDiverged


def resolve(env) -> None:
    """Run ``env``'s pending rollout (if any) and hand its (t_onset, t_fall) to the scorer."""
    if env._cf_pending is None:
        return
    trigger, rng_state = env._cf_pending
    now, data_now = env.save_state(), env.sim.copy_data()
    env.load_state(trigger)
    rng = np.random.Generator(type(env.np_random.bit_generator)())
    rng.bit_generator.state = rng_state
    result = rollout(env, rng)
    env.load_state(now)
    env.sim.paste_data(data_now)     # every MjData field as the last tick left it, not re-forwarded
    env._cf_pending = None
    env.scorer.on_counterfactual(*result)


def rollout(env, rng: np.random.Generator) -> tuple[float | None, float | None]:
    """Exact no-intervention rollout from ``env``'s current state: (t_onset, t_fall); the state is not
    restored.  A blown-up rollout counts as a fall (documented)."""
    t_onset = t_fall = None
    try:
        while env.sim.time < env.t_end - 1e-9:
            env._advance(rng, swing_active=False)
            tr = measure.ground_truth(env.sim, env.control, env.slip, static=False)
            if t_onset is None and tr["margin"] < env.control.xi_f_deg:
                t_onset = env.sim.time
            if tr["fallen"]:
                t_fall = env.sim.time
                break
    except SimulationDiverged:
        t_fall = env.sim.time
    return t_onset, t_fall
