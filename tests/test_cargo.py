"""Issue #13's loose cargo (Scenario.cargo_*): a crate sliding on the deck with Coulomb friction, stopped by
the deck's rim, optionally lashed until it gives way — a CoG disturbance the robot's estimate does not see."""
import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import hexatip_gym  # noqa: F401
from hexatip_gym.commands import NOOP
from hexatip_gym.params import build_params
from hexatip_gym.scenarios import Scenario, suite_scenarios
from hexatip_gym.sim.simulator import HexapodSim
from hexatip_gym.sim.stewart import StewartGeometry

# a six-leg stance (it does not tip at these tilts), azimuth 0 with a negative peak: the +y side drops
LEVEL = dict(name="cargo-level", stance="all", tilt_azimuth_deg=0.0, tilt_peak_deg=-1e-3, tilt_rate_deg_s=5.0,
             tilt_start_s=0.5, hold_s=2.5, cargo_mass=1000.0, cargo_x=0.4, cargo_y=-0.2, cargo_friction=0.3)
ATAN_MU_C = math.degrees(math.atan(0.3))      # 16.7°: the crate's friction angle


def episode(scenario, seed=0, **kw):
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=scenario, **kw)
    obs, info = env.reset(seed=seed)
    infos = [info]
    while True:
        obs, r, term, trunc, info = env.step(NOOP)
        infos.append(info)
        if term or trunc:
            return env.unwrapped, infos


def cargo_sim(mass=1000.0, start=(0.3, -0.2, 0.75)):
    robot, contact, control = build_params({})
    sim = HexapodSim(robot, contact, control, StewartGeometry(), cargo=True)
    sim.set_payload(0.0, (0.0, 0.0, 0.3))
    sim.set_cargo(mass, start, 0.4, 0.5, lashed=False)
    sim.reset(np.zeros((6, 3)), np.array([0.0, 0.0, 1.75]), np.array([1.0, 0.0, 0.0, 0.0]), np.ones(6, bool))
    return sim


def test_cog_moves_by_cargo_mass_times_shift_over_total_mass():
    """Hand-derivable: the crate sliding by Δ (torso frame) moves the system CoG by m_c Δ / M."""
    m_c, delta = 1200.0, np.array([0.8, -0.3, 0.0])
    sim = cargo_sim(m_c)
    nominal = sim.robot.body_mass + 6 * sim.robot.leg_mass
    assert sim.total_mass() == pytest.approx(nominal + m_c, abs=1e-3)     # the payload body weighs 1e-6 kg
    rot = sim.torso_rot().copy()
    c0 = rot.T @ sim.cog()
    assert np.allclose(sim.cargo_offset(), (0.3, -0.2, 0.75))
    sim.data.qpos[sim.cargo_qadr] = delta
    mujoco.mj_forward(sim.model, sim.data)
    assert np.allclose(sim.cargo_offset(), np.array([0.3, -0.2, 0.75]) + delta)
    assert np.allclose(rot.T @ sim.cog() - c0, m_c * delta / sim.total_mass(), atol=1e-9)


def test_cargo_on_a_level_deck_does_not_move():
    env, infos = episode(LEVEL)
    off = np.array([i["cargo_offset_m"] for i in infos])
    assert np.allclose(off[0], (0.4, -0.2, 0.75), atol=2e-3)      # resting on the deck's top face
    assert np.abs(off[:, :2] - off[0, :2]).max() < 1e-3            # < 1 mm over the episode
    assert infos[-1]["scores"]["cargo_shift_m"] < 1e-3
    assert not any(i["cargo_lashed"] for i in infos)


@pytest.mark.parametrize("peak, slides", [(ATAN_MU_C - 4.0, False), (ATAN_MU_C + 5.0, True)])
def test_cargo_slides_downhill_only_past_its_friction_angle(peak, slides):
    env, infos = episode(dict(LEVEL, tilt_peak_deg=-peak))
    off = np.array([i["cargo_offset_m"] for i in infos])
    if slides:     # downhill (+y) to the rim: deck half width 1.25 − the crate's half size 0.5
        assert off[-1, 1] == pytest.approx(0.75, abs=0.01)
        assert abs(off[-1, 0] - 0.4) < 0.05                        # not sideways
        assert infos[-1]["scores"]["cargo_shift_m"] == pytest.approx(0.95, abs=0.01)
    else:
        assert np.abs(off[:, :2] - off[0, :2]).max() < 5e-3
    assert not infos[-1]["fallen"]


def test_true_cog_includes_the_cargo_and_the_estimate_does_not():
    sc = dict(LEVEL, tilt_peak_deg=-(ATAN_MU_C + 5.0))
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc).unwrapped
    _, info = env.reset(seed=0)
    sim, m_c = env.sim, 1000.0
    assert sim.total_mass() == pytest.approx(env.robot.total_mass + m_c, abs=1e-3)

    def torso_frame(info):     # the true CoG (info's, the one the true FASM and static margin use), torso frame
        return sim.torso_rot().T @ (info["cog"] - sim.torso_pos())
    c0, est0, off0 = torso_frame(info), env.reading.cog.copy(), info["cargo_offset_m"]
    term = trunc = False
    while not (term or trunc):
        _, _, term, trunc, info = env.step(NOOP)
    delta = info["cargo_offset_m"] - off0
    assert delta[1] > 0.9
    # the true CoG followed the crate by m_c Δ / M (the legs' own small motion aside) ...
    assert np.allclose(torso_frame(info) - c0, m_c * delta / sim.total_mass(), atol=0.01)
    # ... the robot's own estimate (body frame, its nominal mass model) did not
    assert np.abs(env.reading.cog - est0).max() < 0.01 < m_c * delta[1] / sim.total_mass()


def test_a_lashed_crate_holds_until_its_lashing_gives_way():
    sc = dict(LEVEL, tilt_peak_deg=-(ATAN_MU_C + 8.0), hold_s=5.0, cargo_release_s=4.0)
    env, infos = episode(sc)
    t = np.array([i["time"] for i in infos])
    off = np.array([i["cargo_offset_m"] for i in infos])
    before = t < 4.0
    assert all(i["cargo_lashed"] for i, b in zip(infos, before) if b)
    assert not any(i["cargo_lashed"] for i, b in zip(infos, before) if not b)
    # the deck is past the crate's friction angle from ≈ 4 s on (0.5 s + 24.7° / 5°/s ≈ 3.9 s, the ramp's
    # start smoothed), held until 4 s, then it slides to the rim
    assert np.abs(off[before, :2] - off[0, :2]).max() < 2e-3
    assert off[-1, 1] == pytest.approx(0.75, abs=0.01)


def test_same_seed_same_episode_and_snapshots_continue_exactly():
    sc = dict(LEVEL, tilt_peak_deg=-(ATAN_MU_C + 8.0), cargo_release_s=3.0, noise_force_frac=0.02,
              noise_attitude_deg=0.2)
    _, a = episode(sc, seed=5)
    _, b = episode(sc, seed=5)
    for x, y in zip(a, b):
        assert np.array_equal(x["cargo_offset_m"], y["cargo_offset_m"]) and np.array_equal(x["cog"], y["cog"])
        assert x["fasm_true_deg"] == y["fasm_true_deg"] and x["fasm_est_deg"] == y["fasm_est_deg"]
    # a snapshot taken while lashed, continued past the release, equals the uninterrupted episode
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=sc).unwrapped
    env.reset(seed=5)
    for _ in range(100):                       # t = 2.5 s, still lashed
        env.step(NOOP)
    st, rng = env.save_state(), env.np_random.bit_generator.state
    first = [env.step(NOOP)[4]["cargo_offset_m"] for _ in range(200)]
    env.load_state(st)
    env.np_random.bit_generator.state = rng
    again = [env.step(NOOP)[4]["cargo_offset_m"] for _ in range(200)]
    assert np.array_equal(np.array(first), np.array(again))
    assert first[-1][1] - first[0][1] > 0.1    # it did slide after the release at 3 s


@pytest.mark.parametrize("kw, match", [
    (dict(cargo_mass=-1.0), "cargo_mass"),
    (dict(cargo_mass=1000.0, cargo_friction=0.0), "friction"),
    (dict(cargo_mass=1000.0, cargo_x=2.0), "rim"),
    (dict(cargo_mass=1000.0, cargo_y=-0.9), "rim"),
    (dict(cargo_mass=1000.0, cargo_z=0.3), "cargo_z"),
    (dict(cargo_mass=1000.0, cargo_half_size=1.3), "cargo_half_size"),
    (dict(cargo_mass=1000.0, cargo_half_size=0.0), "cargo_half_size"),
    (dict(cargo_release_s=-1.0), "cargo_release_s"),
    (dict(cargo_mass=float("nan")), "cargo_mass"),
])
def test_bad_cargo_values_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        Scenario(**kw)
    with pytest.raises(ValueError, match=match):
        gym.make("hexatip_gym/HexapodTip-v0", scenario=dict(LEVEL, **kw))


def test_scenarios_without_cargo_keep_the_plain_model():
    """cargo_mass = 0 (the default, every existing suite): the model without the crate — and an env that
    ran a cargo episode runs a plain one exactly as a fresh env does."""
    plain = dict(LEVEL, cargo_mass=0.0, tilt_peak_deg=-10.0)
    env = gym.make("hexatip_gym/HexapodTip-v0", scenario=plain).unwrapped
    env.reset(seed=1)
    assert not env.sim.has_cargo and "cargo" not in env.sim.xml
    assert env.sim.model.nq == mujoco.MjModel.from_xml_string(
        HexapodSim(env.robot, env.contact, env.control, StewartGeometry()).xml).nq
    _, fresh = episode(plain, seed=1)
    env.reset(seed=1, options={"scenario": LEVEL})
    assert env.sim.has_cargo
    obs, info = env.reset(seed=1, options={"scenario": plain})
    assert not env.sim.has_cargo and "cargo_offset_m" not in info
    seq = [info]
    while True:
        obs, r, term, trunc, info = env.step(NOOP)
        seq.append(info)
        if term or trunc:
            break
    assert len(seq) == len(fresh)
    for x, y in zip(seq, fresh):
        assert x["fasm_true_deg"] == y["fasm_true_deg"] and np.array_equal(x["cog"], y["cog"])
    assert "cargo_shift_m" not in seq[-1]["scores"]


def test_the_dev_families_draw_valid_cargo_scenarios():
    scs = suite_scenarios("hard-dev-cargo", seed=7)
    assert [s.name.rsplit("-", 2)[1] for s in scs] == ["cargo"] * 20 + ["cargosea"] * 20 + ["cargoshift"] * 20
    assert all(s.has_cargo and s.stance in ("135", "246") and 500 <= s.cargo_mass <= 1500 for s in scs)
    assert all(0.2 <= s.cargo_friction <= 0.5 for s in scs[:40])
    assert all(s.has_extra_motion for s in scs[20:40]) and not any(s.has_extra_motion for s in scs[:20] + scs[40:])
    lashed = [s for s in scs[:40] if s.cargo_release_s > 0]
    assert 0 < len(lashed) < 40 and all(4.0 <= s.cargo_release_s <= 18.0 for s in lashed)
    assert all(s.cargo_shift_duration_s >= 2.0 and s.cargo_release_s == 0 for s in scs[40:])
    assert not any(s.cargo_shift_duration_s for s in scs[:40])


def test_a_carried_crate_follows_its_prescribed_shift_and_stays_there():
    """A prescribed shift (a crane or arm carrying the crate): held at its start, moved along a quintic to
    its destination (even on a deck past its friction angle), then held there."""
    sc = dict(LEVEL, tilt_peak_deg=-(ATAN_MU_C + 5.0), hold_s=4.0, cargo_shift_to_x=-1.2, cargo_shift_to_y=-0.6,
              cargo_shift_start_s=2.0, cargo_shift_duration_s=2.0)
    env, infos = episode(sc)
    t = np.array([i["time"] for i in infos])
    off = np.array([i["cargo_offset_m"] for i in infos])
    assert np.abs(off[t < 2.0, :2] - (0.4, -0.2)).max() < 2e-3              # held at its start
    mid = np.argmin(np.abs(t - 3.0))          # half way (the quintic's midpoint), the soft lashing lagging
    assert np.allclose(off[mid, :2], (-0.4, -0.4), atol=0.08)              # by < 0.05 s at 1.5 m/s
    assert np.abs(off[t > 4.2, :2] - (-1.2, -0.6)).max() < 5e-3             # held at its destination, uphill
    assert all(i["cargo_lashed"] for i in infos)
    assert infos[-1]["scores"]["cargo_shift_m"] == pytest.approx(math.hypot(1.6, 0.4), abs=0.01)


@pytest.mark.parametrize("kw, match", [
    (dict(cargo_shift_duration_s=2.0, cargo_shift_to_x=2.0), "cargo_shift_to"),
    (dict(cargo_shift_duration_s=2.0, cargo_shift_start_s=3.0, cargo_release_s=4.0), "cargo_release_s"),
    (dict(cargo_shift_duration_s=-1.0), "cargo_shift_duration_s"),
    (dict(cargo_shift_start_s=-1.0), "cargo_shift_start_s"),
])
def test_bad_cargo_shifts_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        Scenario(**dict(LEVEL, **kw))
