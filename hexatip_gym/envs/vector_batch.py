"""The vector env's per-robot glue, batched (issue #24): the post-physics numerics of all robots in two
kernel calls (:class:`BatchTick`, kernel/batch.py) and the step's info arrays built key by key
(:class:`InfoBatch`) rather than robot by robot.

Both keep what the robot-by-robot code gave: each robot's draws (in its own Generator, in the same
order), bits, errors and info dicts are the single env's; the vector info has Gymnasium's
``VectorEnv._add_info`` keys, key order, dtypes, values and ``"_key"`` masks.
"""
from __future__ import annotations

import numpy as np

from hexatip_gym.envs import measure
from hexatip_gym.kernel import batch as KB
from hexatip_gym.kernel import sense as K
from hexatip_gym.params import G
from hexatip_gym.sim.sensors import READING_FIELDS, Reading
from hexatip_gym.sim.simulator import SimulationDiverged

_SCALARS = (int, float, bool)
_N_FEET = 6
# the arrays that the kernels read or write in place, robot by robot: four numba typed lists, one per
# element type (a typed list argument costs about a microsecond to pass: four, not one per array), robot
# r's arrays at r * stride + slot (kernel/batch.py's F1_*, F2_*, B1_*)
def _arrays(env) -> dict:
    sim = env.sim
    d = sim.data
    return {"f1": (sim._qpos, sim._qvel, sim._sd, sim.model.body_subtreemass),
            "f2": (d.xmat, d.xpos, d.subtree_com, env.slip.ref),
            "i1": (sim._warn,),
            "b1": (sim.stance, sim.loaded)}


# the robot's own state arrays among them, which are replaced now and then (a stance change, a reset, a
# restored snapshot): their entries follow the arrays, checked every tick
_STATE = (("b1", KB.B1_LEN, KB.B1_STANCE), ("b1", KB.B1_LEN, KB.B1_LOADED), ("f2", KB.F2_LEN, KB.F2_REF))


def _state(env) -> tuple:
    sim = env.sim
    return sim.stance, sim.loaded, env.slip.ref


class BatchTick:
    """The compiled per-tick numerics of all N robots after their physics, one kernel call each for the
    block (kernel/batch.py) instead of one per robot: the check, sensor reading, ground truth and
    estimate (:meth:`run`), then the observations (:meth:`observe`).  (The controls before the physics
    stay robot by robot, HexapodSim.apply: batched, they measured no faster.)"""

    def __init__(self, n: int):
        self.n = n
        self._lists: dict | None = None        # name -> numba typed list (robot r's array at r)
        self._keys: list = [None] * n          # robot r's (sim, MjData, sensors) its entries were made from
        self.ids = np.zeros((n, KB.I_LEN), dtype=np.int64)
        self.thr = np.zeros((n, KB.T_LEN))
        self.use_load = np.zeros(n, dtype=bool)
        self.inv_weight = np.zeros(n)
        self._tick: tuple | None = None        # this tick's blocks that observe() reads (see _sense)
        self.adr: np.ndarray | None = None
        self.geom: np.ndarray | None = None
        self.reset_ids: np.ndarray | None = None
        # this tick's draws and noise state (SensorSuite.draw), robot r's in row r; a row is read only
        # under its flag, which is set in the same tick as the row is written
        self.flags = np.zeros(n, dtype=np.int64)
        self.p_drop = np.zeros(n)
        self.d3 = {f: np.zeros((n, 3)) for f in (K.F_GYRO_BIAS, K.F_ATT_NOISE, K.F_GYRO_NOISE, K.F_ACC_NOISE)}
        self.att_bias = np.zeros((n, 4))
        self.d63 = {f: np.zeros((n, 6, 3)) for f in (K.F_JOINT_NOISE, K.F_FORCE_NOISE, K.F_DROPOUT, K.F_DELAY)}
        self.u = np.zeros((n, 6))

    def __getstate__(self) -> dict:
        # the typed lists hold views of this process' MjData buffers: a copy rebuilds them from its own sims
        state = self.__dict__.copy()
        state["_lists"], state["_keys"] = None, [None] * self.n
        return state

    def _refresh(self, envs: list) -> None:
        """Point robot r's entries at its current simulator (a reset may make a new one; a copy has its own)
        and its current state arrays."""
        first = self._lists is None
        if first:
            s0 = envs[0].sim
            self.reset_ids = s0._RESET_WARNING_ARR
            self.adr = np.zeros((self.n, len(s0.sensor_adr)), dtype=np.int64)
            self.geom = np.zeros((self.n, len(envs[0].sensors.geom)))
            self._lists = {name: KB.new_list(arrays[0]) for name, arrays in _arrays(envs[0]).items()}
        lists = self._lists
        for r, env in enumerate(envs):
            sim = env.sim
            key = self._keys[r]
            if first or key is None or key[0] is not sim or key[1] is not sim._sd or key[2] is not env.sensors:
                self._new_sim(r, env, first)
                key = self._keys[r]
            for j, a in enumerate(_state(env)):
                if key[3 + j] is not a:
                    name, stride, slot = _STATE[j]
                    KB.list_put(lists[name], r * stride + slot, a)
                    key[3 + j] = a

    def _new_sim(self, r: int, env, first: bool) -> None:
        sim = env.sim
        if sim._RESET_WARNING_ARR is not self.reset_ids and not np.array_equal(sim._RESET_WARNING_ARR, self.reset_ids):
            raise RuntimeError("the vector env's robots must share one simulator class")
        for name, arrays in _arrays(env).items():
            lst, stride = self._lists[name], len(arrays)
            for j, a in enumerate(arrays):
                if not (first and r == 0 and j == 0):     # (made with the list)
                    KB.list_put(lst, r * stride + j, a)
        self._keys[r] = [sim, sim._sd, env.sensors, *_state(env)]
        self.ids[r] = (sim.torso_id, sim.platform_id, sim.s_grf.start, sim.s_torso_hit)
        c = env.control.contact_threshold
        self.thr[r] = (sim._load_thr2, c ** 2, c, sim.MAX_QVEL)
        self.use_load[r] = sim.loaded_servo
        self.adr[r] = sim.sensor_adr
        self.geom[r] = env.sensors.geom
        self.inv_weight[r] = 1.0 / env.weight

    def _draw(self, k: int, env) -> None:
        """Robot k's draws (SensorSuite.draw, its own Generator, its fixed order) into row k."""
        fl, gb, ab, dv, ng, na, nq, nf, u, p_drop, held, delayed = env.sensors.draw(env.np_random)
        self.flags[k] = fl
        if not fl:
            return
        for f, a in ((K.F_GYRO_BIAS, gb), (K.F_ATT_NOISE, dv), (K.F_GYRO_NOISE, ng), (K.F_ACC_NOISE, na)):
            if fl & f:
                self.d3[f][k] = a
        for f, a in ((K.F_JOINT_NOISE, nq), (K.F_FORCE_NOISE, nf), (K.F_DROPOUT, held), (K.F_DELAY, delayed)):
            if fl & f:
                self.d63[f][k] = a
        if fl & K.F_ATT_BIAS:
            self.att_bias[k] = ab
        if fl & K.F_DROPOUT:
            self.u[k] = u
            self.p_drop[k] = p_drop

    def run(self, envs: list, live: list) -> list:
        """After the physics of the robots in ``live``: each robot's (truth, estimate) (its reading is then
        ``sensors.last``), None where there is none (no physics, or a diverged check: ``sim_error`` set, no
        draws made), or the ValueError that its measurement raised (to be raised in its turn)."""
        self._refresh(envs)
        n, L = self.n, self._lists
        ran = np.zeros(n, dtype=bool)
        ran[live] = True
        codes = np.zeros(n, dtype=np.int64)
        KB.check_all(ran, L["i1"], L["f1"], L["b1"], self.reset_ids, self.ids, self.thr, self.use_load, codes)
        ok = ran.copy()
        codes_l = codes.tolist()
        for k in live:                           # (each robot's draws are its own Generator's)
            code = codes_l[k]
            if code:
                try:
                    envs[k].sim.after_check(code)
                except SimulationDiverged as e:
                    envs[k].sim_error = str(e)
                    ok[k] = False
                    continue
            self._draw(k, envs[k])
        return self._sense(envs, ok)

    def _sense(self, envs: list, ok: np.ndarray) -> list:
        n, L, nf = self.n, self._lists, _N_FEET
        rbuf, on, fb = np.empty((n, K.R_LEN)), np.empty((n, nf), dtype=bool), np.empty((n, 3 + 2 * nf, 3))
        eb, ib, hit = np.empty((n, nf)), np.empty((n, nf), dtype=np.intp), np.zeros(n, dtype=bool)
        gt_i, gt_f = np.zeros((n, 5), dtype=np.int64), np.zeros((n, 6))
        est_on, est_i, est_f = np.empty((n, nf), dtype=bool), np.zeros((n, 6), dtype=np.int64), np.zeros(n)
        d3, d63 = self.d3, self.d63
        KB.sense_all(ok, L["f1"], L["f2"], self.ids, self.thr, self.adr,
                     self.geom, G, measure.NO_SUPPORT_DEG, self.flags, d3[K.F_GYRO_BIAS], self.att_bias,
                     d3[K.F_ATT_NOISE], d3[K.F_GYRO_NOISE], d3[K.F_ACC_NOISE], d63[K.F_JOINT_NOISE],
                     d63[K.F_FORCE_NOISE], self.u, self.p_drop, d63[K.F_DROPOUT], d63[K.F_DELAY],
                     np.array([e.slip.on for e in envs]), rbuf, on, fb, eb, ib, hit, gt_i, gt_f,
                     est_on, est_i, est_f)
        self._tick = (rbuf, on, fb, gt_f, est_on, est_i, est_f)
        out: list = [None] * n
        gti, gtf, hits, esti, estf = gt_i.tolist(), gt_f.tolist(), hit.tolist(), est_i.tolist(), est_f.tolist()
        # the readings' arrays: views of this tick's block, robot k's of its row k (one index per array and
        # robot instead of a slice and a reshape)
        fields = [rbuf[:, sl].reshape(n, *shape) for sl, shape in READING_FIELDS]
        for k in np.flatnonzero(ok).tolist():
            env = envs[k]
            env.sensors.take(rbuf[k], Reading(*[f[k] for f in fields]))
            st, kk, a0, a1, e0, e1 = esti[k]
            try:
                truth = measure.truth_dict(env.sim, env.control, env.slip, (*gti[k], *gtf[k]), hits[k], on[k],
                                           fb[k], eb[k], ib[k])
                est = measure.estimate_dict((st, kk, estf[k], a0, a1, e0, e1), est_on[k], env.info_level == "full")
            except ValueError as e:
                out[k] = e
            else:
                out[k] = (truth, est)
        return out


    def observe(self, envs: list, going: list, out: np.ndarray) -> None:
        """``out[k]``: the observation of robot k for every k in ``going`` (measured by this tick's run(), its
        bookkeeping done, its episode going on), in one kernel call (HexapodEnv._obs's, robot by robot)."""
        rbuf, on, fb, gt_f, est_on, est_i, est_f = self._tick
        mask = np.zeros(self.n, dtype=bool)
        mask[going] = True
        e0 = envs[0]
        swing_leg = [-1 if sw is None or not sw.in_air else sw.leg for sw in (e.swing for e in envs)]
        KB.obs_all(mask, out, e0._obs_starts, rbuf, self.inv_weight, est_on, np.array([e.stance for e in envs]),
                   np.array([e.driver.swinging() for e in envs]), np.array(swing_leg, dtype=np.int64), est_f,
                   est_i[:, 2:4], e0.privileged, gt_f[:, 0], fb[:, 2], gt_f[:, 3], on)


class InfoBatch:
    """One step's vector info: ``add`` each robot's info dict (in the order Gymnasium's ``_add_info``
    would take them), then ``build`` — the same dict that ``VectorEnv._add_info`` called robot by robot
    gives, made key by key (one array and one mask per key, filled in one assignment where every robot's
    value has the same type) instead of a few numpy calls per key and robot."""

    __slots__ = ("cols", "masks", "n", "order")

    def __init__(self, n: int, masks: dict, order: list | None = None):
        self.n, self.cols, self.masks = n, {}, masks       # masks: key -> "_key", kept by the env
        self.order = list(range(n)) if order is None else order     # (kept by the env too)

    def add(self, info: dict, k: int) -> None:
        cols = self.cols
        for key, value in info.items():
            c = cols.get(key)
            if c is None:
                cols[key] = c = ([], [])
            c[0].append(k)
            c[1].append(value)

    def build(self) -> dict:
        out: dict = {}
        n, masks, order = self.n, self.masks, self.order
        for key, (ks, vals) in self.cols.items():
            mkey = masks.get(key)
            if mkey is None:
                mkey = masks[key] = f"_{key}"
            if key == "final_obs":
                array = np.full(n, fill_value=None, dtype=object)
                for k, v in zip(ks, vals):
                    array[k] = v
            elif isinstance(vals[0], dict):
                sub = InfoBatch(n, masks, order)
                for k, v in zip(ks, vals):
                    if not isinstance(v, dict):
                        raise TypeError(f"info key {key!r} is a dict for one robot and not for another")
                    sub.add(v, k)
                array = sub.build()
            else:
                array = _column(ks, vals, n, ks == order)
            if ks == order:                         # every robot, in order: the common case
                mask = _all_true(n).copy()
            else:
                mask = np.zeros(n, dtype=np.bool_)
                mask[ks] = True
            out[key], out[mkey] = array, mask
        return out


_TRUE: dict = {}


def _all_true(n: int) -> np.ndarray:
    """An all-True (n,) mask to copy (ndarray.copy is C; np.ones is a Python function: 1.5 µs a key)."""
    t = _TRUE.get(n)
    if t is None:
        t = _TRUE[n] = np.ones(n, dtype=np.bool_)
    return t


def _column(ks: list, vals: list, n: int, every: bool) -> np.ndarray:
    """The info array of one key: robot ks[i]'s value vals[i] (``every``: ks is 0 … n-1); as put_info_value
    robot by robot."""
    first = vals[0]
    t = type(first)
    same = len(set(map(type, vals))) == 1
    if same and (t in _SCALARS or issubclass(t, np.number)):
        if every:
            return np.array(vals, dtype=t)
        array = np.zeros(n, dtype=t)
        array[ks] = vals
        return array
    if same and t is np.ndarray and all(v.shape == first.shape and v.dtype == first.dtype for v in vals):
        if every:
            return np.array(vals, dtype=first.dtype)
        array = np.zeros((n, *first.shape), dtype=first.dtype)
        array[ks] = vals
        return array
    # mixed types (None beside numbers, a float after an int …): robot by robot, as one env's _add_info
    if t in _SCALARS or issubclass(t, np.number):
        array = np.zeros(n, dtype=t)
    elif isinstance(first, np.ndarray):
        array = np.zeros((n, *first.shape), dtype=first.dtype)
    else:
        array = np.full(n, fill_value=None, dtype=object)
    for k, v in zip(ks, vals):
        array = put_info_value(array, k, v)
    return array


def put_info_value(array: np.ndarray, i: int, value) -> np.ndarray:
    """``array[i] = value`` for a vector info array, or, where that would fail or change the value — None
    beside numbers (two robots ending on one step, one with a ``chosen_leg`` and one without), a float
    in an int or bool array (numpy would truncate it), another shape — the array made an object array
    of the robots' values first (the ``"_key"`` mask still says which are set).  Returns the array."""
    if array.dtype != object:
        if value is None or (array.dtype.kind in "iub" and isinstance(value, (float, np.floating))):
            array = _as_object(array)
        else:
            try:
                array[i] = value
                return array
            except (TypeError, ValueError):
                array = _as_object(array)
    array[i] = value
    return array


def _as_object(array: np.ndarray) -> np.ndarray:
    if array.ndim == 1:
        return array.astype(object)
    out = np.empty(len(array), dtype=object)
    for k in range(len(array)):
        out[k] = array[k]
    return out


__all__ = ["BatchTick", "InfoBatch", "put_info_value"]
