"""What the env measures each tick: the ground truth (world frame, from the simulator) and the robot's
own estimate (body frame, from its sensor reading), both around the FASM of §2–3."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexatip_gym._np import ANY, EINSUM, MAX
from hexatip_gym.method import fasm as fasm_mod
from hexatip_gym.params import ControlParams
from hexatip_gym.sim.sensors import Reading
from hexatip_gym.sim.simulator import HexapodSim

_Z_UP = np.array([0.0, 0.0, 1.0])
NO_SUPPORT_DEG = -90.0  # reported margin when fewer than two feet touch


@dataclass
class SlipTracker:
    """Foot slip: the horizontal drift (ground frame) of each contact point since it first touched."""

    ref: np.ndarray     # (6,3) contact point at touch, ground frame
    on: np.ndarray      # (6,) in contact at the last update

    @classmethod
    def new(cls) -> SlipTracker:
        return cls(np.zeros((6, 3)), np.zeros(6, dtype=bool))

    def copy(self) -> SlipTracker:
        return SlipTracker(self.ref.copy(), self.on.copy())

    def update(self, local: np.ndarray, on: np.ndarray, idx: np.ndarray) -> float:
        """Largest drift (m) of the feet ``idx`` now in contact; ``local`` their points, ground frame."""
        new = on & ~self.on
        if ANY(new):                    # (a touchdown: rare, so skip the masked copy otherwise)
            self.ref[new] = local[new]
        self.on = on
        if not len(idx):
            return 0.0
        dxy = local[idx, :2] - self.ref[idx, :2]
        return math.sqrt(float(MAX(EINSUM("ij,ij->i", dxy, dxy))))


def _acos_deg(c: float) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def ground_truth(sim: HexapodSim, control: ControlParams, slip: SlipTracker, static: bool = True,
                 margin: bool = True) -> dict:
    """True FASM, support polygon, CoG, net contact wrench, fall check, tilt and slip (world, SI, deg).

    ``margin=False`` (a tick whose true FASM nobody reads, :meth:`HexapodEnv.step_unobserved`'s
    ``scored``): the FASM (eqs. 4–9) is not computed; ``margin`` is NaN, ``edges`` empty, ``support``
    and ``support_legs`` the contacts in leg order, ``axis`` None, ``net_force``/``net_moment`` None.
    Everything else is the same computation."""
    found, f, pos = sim.grf()
    fn2 = EINSUM("ij,ij->i", f, f)
    on = found & (fn2 > control.contact_threshold ** 2)
    idx = on.nonzero()[0]
    cog = sim.cog().copy()
    up = sim.torso_rot()[:, 2].copy()
    pts = pos[idx]          # the contact points, shared by eq. (4), the FASM and the static margin
    if not margin:
        fr = nr = None
        order, margin, edges, axis = idx, math.nan, np.zeros(0), None
    elif len(idx) >= 2:
        fr, nr = fasm_mod.net_wrench_from_contacts(pts, f[idx], cog)
        res = fasm_mod.fasm(pts, cog, fr, nr, up=up)
        order = idx[res.order]
        margin, edges = res.margin_deg, res.edges_deg
        axis = (int(idx[res.min_edge[0]]) + 1, int(idx[res.min_edge[1]]) + 1)
    else:
        fr, nr = fasm_mod.net_wrench_from_contacts(pts, f[idx], cog)
        order, margin, edges, axis = idx, NO_SUPPORT_DEG, np.zeros(0), None
    prot = sim.platform_rot()
    pz = prot[:, 2]
    # the static margin (weight at the true CoG over the true support): < 0 past the static tipping limit,
    # where the contact margin above cannot go (its resultant passes through its own polygon)
    # (``static=False``: a counterfactual rollout, which reads only the margin and the fall, skips it)
    static_deg = (fasm_mod.static_margin(pts, cog, sim.total_mass(), up=pz).margin_deg
                  if static and len(idx) >= 2 else NO_SUPPORT_DEG)
    rel = _acos_deg(float(up @ pz))
    torso_hit = bool(sim.body_platform_contact())
    fallen = rel > control.fall_tilt_deg or torso_hit
    local = (pos - sim.data.xpos[sim.platform_id]) @ prot
    return {"margin": float(margin), "static": float(static_deg), "torso_hit": torso_hit, "edges": edges, "support": pos[order], "support_legs": order + 1,
            "cog": cog, "net_force": fr, "net_moment": nr, "axis": axis, "fallen": bool(fallen),
            "tilt": _acos_deg(float(pz[2])), "body_rel_tilt": rel, "forces": f.copy(), "contact": on,
            "peak_force": math.sqrt(float(MAX(fn2))), "slip": slip.update(local, on, idx)}


def estimate(rd: Reading, control: ControlParams, effective: bool = True) -> dict:
    """The robot's own FASM, tipping axis and effective support legs (§2.2) from one sensor reading.

    ``effective=False`` (a lean info, where nothing reads them): the effective support legs are None."""
    on = rd.force[:, 2] > control.contact_threshold
    idx = on.nonzero()[0]
    if len(idx) >= 2:
        feet, fb = rd.feet[idx], rd.force[idx]
        fr, nr = fasm_mod.net_wrench_from_contacts(feet, fb, rd.cog)
        res = fasm_mod.fasm(feet, rd.cog, fr, nr)
        axis = (int(idx[res.min_edge[0]]) + 1, int(idx[res.min_edge[1]]) + 1)
        margin = res.margin_deg
        eff = (fasm_mod.effective_support_legs(fb, _Z_UP, tuple(int(i) + 1 for i in idx))   # §2.2
               if effective else None)
    else:
        margin, axis, eff = NO_SUPPORT_DEG, None, None
    return {"margin": float(margin), "axis": axis, "contact": on, "effective_support_legs": eff}
