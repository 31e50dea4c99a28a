"""The full ``info`` dict of a HexapodTip-v0 / HexapodWalk-v0 step (``info_level="full"``, the default).

Every key's meaning is documented in :mod:`hexatip_gym.envs.tip_env`; ``info_level="lean"`` keeps only
:data:`hexatip_gym.envs.base.LEAN_INFO_KEYS` (plus rewards, events and scores), with the same values.
"""
from __future__ import annotations

import numpy as np


def full_info(env, truth: dict, est: dict) -> dict:
    """The step's info keys from the ground truth ``truth`` and the estimate ``est`` (measure.py)."""
    c = env.controller
    return {
        "time": env.sim.time,
        "fasm_true_deg": truth["margin"],
        "fasm_est_deg": est["margin"],
        "fasm_static_deg": truth["static"],
        "fasm_true_edges_deg": np.asarray(truth["edges"]).copy(),
        "support_points": np.asarray(truth["support"]).copy(),
        "support_legs": [int(x) for x in truth["support_legs"]],
        "cog": truth["cog"].copy(),
        "net_force": truth["net_force"].copy(),
        "net_moment": truth["net_moment"].copy(),
        "stance_legs": [int(i) + 1 for i in np.flatnonzero(env.stance)],
        "tipping_axis": truth["axis"],
        "tipping_axis_est": est["axis"],
        "effective_support_legs_est": est["effective_support_legs"],
        "platform_tilt_deg": truth["tilt"],
        "body_tilt_rel_platform_deg": truth["body_rel_tilt"],
        "foot_forces": truth["forces"].copy(),
        "fallen": truth["fallen"],
        "qp_status": c.last_qp.status if c.last_qp else "none",
        "cone_status": c.cone_status,
        "scenario_name": env.active.name,
    }
