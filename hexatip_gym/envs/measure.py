"""What the env measures each tick: the ground truth (world frame, from the simulator) and the robot's
own estimate (body frame, from its sensor reading), both around the FASM of §2–3.

Each is one compiled call (:func:`hexatip_gym.kernel.fasm.ground_truth`, :func:`~hexatip_gym.kernel.fasm.estimate`:
the maths of :mod:`hexatip_gym.method.fasm`, numerics v2); what stays here is reading the simulator and
wrapping the kernel's preallocated outputs as the dicts below."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexatip_gym.kernel import fasm as _kf
from hexatip_gym.method import fasm as fasm_mod
from hexatip_gym.params import G as _G, ControlParams
from hexatip_gym.sim.sensors import Reading
from hexatip_gym.sim.simulator import HexapodSim

NO_SUPPORT_DEG = -90.0  # reported margin when fewer than two feet touch


@dataclass
class SlipTracker:
    """Foot slip: the horizontal drift (ground frame) of each contact point since it first touched.

    :func:`ground_truth` updates it every tick (in its kernel): a foot that touches down records its
    point in ``ref``; ``on`` is then that tick's ``contact`` array."""

    ref: np.ndarray     # (6,3) contact point at touch, ground frame
    on: np.ndarray      # (6,) in contact at the last update

    @classmethod
    def new(cls) -> SlipTracker:
        return cls(np.zeros((6, 3)), np.zeros(6, dtype=bool))

    def copy(self) -> SlipTracker:
        return SlipTracker(self.ref.copy(), self.on.copy())


def ground_truth(sim: HexapodSim, control: ControlParams, slip: SlipTracker, static: bool = True,
                 margin: bool = True) -> dict:
    """True FASM, support polygon, CoG, net contact wrench, fall check, tilt and slip (world, SI, deg).

    ``margin=False`` (a tick whose true FASM nobody reads, :meth:`HexapodEnv.step_unobserved`'s
    ``scored``): the FASM (eqs. 4–9) is not computed; ``margin`` is NaN, ``edges`` empty, ``support``
    and ``support_legs`` the contacts in leg order, ``axis`` None, ``net_force``/``net_moment`` None.
    Everything else is the same computation. ``static=False`` (a counterfactual rollout, which reads
    only the margin and the fall) skips the static margin (the weight at the true CoG over the true
    support, :func:`hexatip_gym.method.fasm.static_margin`: < 0 past the static tipping limit, where
    the contact margin cannot go: its resultant passes through its own polygon). The arrays returned
    are views of this call's new buffers (nothing is shared with the simulator or a later call)."""
    found, f, pos = sim.grf()
    n = found.shape[0]
    on = np.empty(n, dtype=bool)
    fb = np.empty((3 + 2 * n, 3))   # f_r, n_r, CoG, the n forces, the support polygon's points
    eb = np.empty(n)                # edge angles
    ib = np.empty(n, dtype=np.intp)  # support legs
    prot = sim.platform_rot()
    res = _kf.ground_truth(found, f, pos, control.contact_threshold ** 2, sim.cog(), sim.torso_rot(), prot,
                           sim.data.xpos[sim.platform_id], sim.total_mass(), _G, margin, static, NO_SUPPORT_DEG,
                           slip.ref, slip.on, on, fb, eb, ib)
    return truth_dict(sim, control, slip, res, bool(sim.body_platform_contact()), on, fb, eb, ib, margin)


def truth_dict(sim: HexapodSim, control: ControlParams, slip: SlipTracker, res: tuple, torso_hit: bool,
               on: np.ndarray, fb: np.ndarray, eb: np.ndarray, ib: np.ndarray, margin: bool = True) -> dict:
    """:func:`ground_truth`'s dict from its kernel's results ``res`` and buffers (also the vector env's,
    whose one kernel call measures all its robots: kernel/batch.py); a failed FASM raises here."""
    st, _k, m, a0, a1, mg, sd, rel, tilt, peak, sl = res
    if st:
        _fail(st, sim, sim.platform_rot())
    slip.on = on
    n = on.shape[0]
    return {"margin": mg, "static": sd, "torso_hit": torso_hit, "edges": eb[:m] if a0 else eb[:0],
            "support": fb[3 + n:3 + n + m], "support_legs": ib[:m], "cog": fb[2],
            "net_force": fb[0] if margin else None, "net_moment": fb[1] if margin else None,
            "axis": (a0, a1) if a0 else None, "fallen": rel > control.fall_tilt_deg or torso_hit,
            "tilt": tilt, "body_rel_tilt": rel, "forces": fb[3:3 + n], "contact": on,
            "peak_force": peak, "slip": sl}


def _fail(st: int, sim: HexapodSim, prot: np.ndarray) -> None:
    """The ValueError of a failed ground truth: the FASM's (status < 10, up = torso z) or the static
    margin's (status 10 + …, up = the plate normal)."""
    if st >= 10:
        fasm_mod._raise_status(st - 10, prot[:, 2], sim.total_mass(), _G)
    fasm_mod._raise_status(st, sim.torso_rot()[:, 2])


def estimate(rd: Reading, control: ControlParams, effective: bool = True) -> dict:
    """The robot's own FASM, tipping axis and effective support legs (§2.2) from one sensor reading.

    ``effective=False`` (a lean info, where nothing reads them): the effective support legs are None."""
    on = np.empty(rd.force.shape[0], dtype=bool)
    res = _kf.estimate(rd.force, rd.feet, rd.cog, control.contact_threshold, NO_SUPPORT_DEG, on)
    return estimate_dict(res, on, effective)


def estimate_dict(res: tuple, on: np.ndarray, effective: bool) -> dict:
    """:func:`estimate`'s dict from its kernel's results ``res`` (status, k, margin, a0, a1, e0, e1) and
    contacts ``on`` (also the vector env's: kernel/batch.py); a failed FASM raises here."""
    st, k, mg, a0, a1, e0, e1 = res
    if st:
        fasm_mod._raise_status(st)
    if k < 2:
        return {"margin": mg, "axis": None, "contact": on, "effective_support_legs": None}
    return {"margin": mg, "axis": (a0, a1), "contact": on,
            "effective_support_legs": (e0, e1) if effective else None}
