"""MJCF of the 5 t hexapod (§2.1) standing on the moving plate of the 6-UPS Stewart platform (§5.2).

The pantograph leg is modelled by an equivalent serial chain that reproduces eq. (1) exactly for every
joint value (see :mod:`hexatip_gym.method.kinematics`): coxa → hinge about x (J_θ) → slide along x
(q_x = K_x J_x) → offset (0, L1, −L2) → slide along the rotated −z (q_z = K_z J_z).  The foot tip (the
point P of eq. 1) is the origin of the shank body; the contact sphere sits one radius above it.

The moving plate is a body on a ball joint about its top-centre A_s with a very large isotropic inertia
and gravity compensation, so that the robot's reaction barely disturbs it; :mod:`hexatip_gym.sim` sets
its attitude and angular velocity from the tilt profile every control tick.  Its motion between ticks
is then free rotation at constant ω — exact for an isotropic body — and the contacts see the plate's
true surface velocity (a teleported mocap body would not).  The six actuators are drawn at render time.
"""
from __future__ import annotations

import numpy as np

from hexatip_gym.params import ContactParams, RobotParams
from hexatip_gym.sim.stewart import StewartGeometry



def _v(x) -> str:
    return " ".join(f"{float(a):.6g}" for a in np.atleast_1d(x))


def box_inertia(m: float, size) -> np.ndarray:
    a, b, c = size
    return m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def _terrain_xml(terrain) -> str:
    """Static box geoms of a fixed terrain (:mod:`hexatip_gym.sim.terrain`), one body ``terrain``."""
    geoms = []
    for k, (c, h) in enumerate(terrain.boxes()):
        geoms.append(f'<geom name="ground{k}" type="box" pos="{_v(c)}" size="{_v(h)}" contype="0" conaffinity="6" '
                     f'condim="3" friction="0.8 0.005 0.0001" material="ground" mass="0"/>')
    return '<body name="terrain">\n      ' + "\n      ".join(geoms) + "\n    </body>"


def _leg_xml(robot: RobotParams, i: int, coxa: np.ndarray, l1: np.ndarray) -> str:
    """Leg i+1: the pantograph as the equivalent chain hinge θ → slide x → slide z that reproduces eq. (1)."""
    n = i + 1
    m_th, m_ca, m_sh = (robot.leg_mass * f for f in robot.leg_mass_split)
    return f"""
      <body name="coxa{n}" pos="{_v(coxa[i])}">
        <geom class="vis" type="cylinder" size="0.18 0.25" euler="0 1.5708 0" rgba=".25 .25 .28 1" mass="0"/>
        <body name="thigh{n}">
          <joint name="theta{n}" type="hinge" axis="1 0 0" range="{_v(robot.theta_range)}" armature="{robot.armature[0]}" damping="{robot.joint_damping[0]}"/>
          <inertial pos="0 {0.5 * l1[i]:.4f} {robot.thigh_com_z}" mass="{m_th:.6g}" diaginertia="{m_th * 0.15:.4g} {m_th * 0.15:.4g} {m_th * 0.05:.4g}"/>
          <geom class="vis" type="capsule" fromto="0 0 0 0 {l1[i]:.4f} {-robot.l2 * 0.6:.4f}" size="0.09" rgba=".85 .55 .15 1" mass="0"/>
          <body name="carriage{n}">
            <joint name="x{n}" type="slide" axis="1 0 0" range="{_v(robot.qx_range)}" armature="{robot.armature[1]}" damping="{robot.joint_damping[1]}"/>
            <inertial pos="0 {l1[i]:.4f} {-robot.l2 * robot.carriage_com_frac:.4f}" mass="{m_ca:.6g}" diaginertia="{m_ca * 0.05:.4g} {m_ca * 0.05:.4g} {m_ca * 0.05:.4g}"/>
            <geom class="vis" type="box" pos="0 {l1[i]:.4f} {-robot.l2 * 0.8:.4f}" size="0.22 0.07 0.12" rgba=".3 .3 .33 1" mass="0"/>
            <body name="shank{n}" pos="0 {l1[i]:.4f} {-robot.l2:.4f}">
              <joint name="z{n}" type="slide" axis="0 0 -1" range="{_v(robot.qz_range)}" armature="{robot.armature[2]}" damping="{robot.joint_damping[2]}"/>
              <inertial pos="0 0 {robot.shank_com_up}" mass="{m_sh:.6g}" diaginertia="{m_sh * 0.1:.4g} {m_sh * 0.1:.4g} {m_sh * 0.01:.4g}"/>
              <geom class="vis" type="capsule" fromto="0 0 {robot.foot_radius:.4f} 0 0 {robot.l2 * 0.9:.4f}" size="0.07" rgba=".85 .55 .15 1" mass="0"/>
              <geom name="foot{n}" class="foot" type="sphere" size="{robot.foot_radius}" pos="0 0 {robot.foot_radius}" mass="0"/>
              <site name="tip{n}" pos="0 0 0" size="0.03" rgba="1 0 0 1"/>
            </body>
          </body>
        </body>
      </body>"""


def _actuators(robot: RobotParams) -> list[str]:
    kp0 = robot.force_limit
    actuators = []
    for n in range(1, 7):
        for j, jn in enumerate(("theta", "x", "z")):
            actuators.append(f'<motor name="m_{jn}{n}" joint="{jn}{n}" ctrlrange="{-kp0[j]:.6g} {kp0[j]:.6g}"/>')
    for n in range(1, 7):
        for j, jn in enumerate(("theta", "x", "z")):
            # position servo for swing legs; gains are switched to 0 while the leg is in stance (sim.py)
            actuators.append(
                f'<general name="s_{jn}{n}" joint="{jn}{n}" gaintype="fixed" biastype="affine" gainprm="0" biasprm="0 0 0" forcerange="{-kp0[j]:.6g} {kp0[j]:.6g}"/>')
    return actuators


def _sensors(on_plate: bool) -> list[str]:
    sensors = ['<framequat name="imu_quat" objtype="site" objname="imu"/>',
               '<gyro name="imu_gyro" site="imu"/>',
               '<accelerometer name="imu_acc" site="imu"/>']
    for kind in ("jointpos", "jointvel"):
        prefix = "q" if kind == "jointpos" else "qd"
        for n in range(1, 7):
            for jn in ("theta", "x", "z"):
                sensors.append(f'<{kind} name="{prefix}_{jn}{n}" joint="{jn}{n}"/>')
    # torso–plate contact (a fall by definition): one cheap sensor instead of scanning the contacts
    ground = 'geom1="plate"' if on_plate else 'body1="terrain"'
    sensors.append(f'<contact name="torso_hit" {ground} geom2="torso" data="found" num="1"/>')
    for n in range(1, 7):
        # ground reaction on foot n from the plate (or terrain), world frame (object 1 = ground → force on geom2)
        sensors.append(f'<contact name="grf{n}" {ground} geom2="foot{n}" data="found force pos" reduce="netforce" num="1"/>')
    return sensors


def _platform_world(contact: ContactParams, stewart: StewartGeometry) -> str:
    """The Stewart scene (§5.2): ground, base, fixed cameras, the plate on a prescribed ball joint."""
    bpts = stewart.base_points()
    base_z = float(np.mean(bpts[:, 2]))
    return f"""<geom name="ground" class="vis" type="plane" pos="0 0 {base_z - 0.3:.4f}" size="40 40 0.1" rgba=".55 .58 .5 1"/>
    <geom name="base" class="vis" type="cylinder" pos="0 0 {base_z - 0.15:.4f}" size="{stewart.base_radius + 0.3:.4f} 0.15" rgba=".35 .35 .4 1"/>
    <camera name="iso" pos="8.5 -8.5 5.5" xyaxes="0.707 0.707 0 -0.28 0.28 0.92" mode="fixed"/>
    <camera name="side" pos="0 -13 2.2" xyaxes="1 0 0 0 0.08 1" mode="fixed"/>
    <camera name="front" pos="13 0 2.2" xyaxes="0 1 0 -0.08 0 1" mode="fixed"/>
    <camera name="wide" pos="16 -16 8" xyaxes="0.707 0.707 0 -0.25 0.25 0.93" mode="fixed"/>
    <body name="platform" pos="0 0 0" gravcomp="1">
      <joint name="platform" type="ball" damping="0"/>
      <inertial pos="0 0 0" mass="{contact.platform_mass:.6g}" diaginertia="{contact.platform_mass * 10:.6g} {contact.platform_mass * 10:.6g} {contact.platform_mass * 10:.6g}"/>
      <geom name="plate" type="cylinder" size="{stewart.platform_radius} {contact.platform_thickness / 2}" pos="0 0 {-contact.platform_thickness / 2}"
            contype="0" conaffinity="6" condim="3" friction="0.8 0.005 0.0001" material="grid" mass="0"/>
    </body>"""


def solver_tolerance_without_plate(model, body: str = "platform") -> float:
    """Rescale ``model.opt.tolerance`` so that the constraint solver stops at the accuracy its tolerance
    means for the robot alone, not for the robot plus the prescribed-motion plate ``body``; returns the
    tolerance set (unchanged when the model has no such body, e.g. on fixed terrain).

    MuJoCo's CG/Newton solver (3.17) stops when ``‖M q̈ − τ_smooth − Jᵀf‖ · s`` or the cost improvement
    ``· s`` falls below ``opt.tolerance``, with ``s = 1 / tr(M)`` of the island, and its line search uses
    the same scale (measured here: the reported gradient is exactly ‖residual‖ / tr(M);
    ``stat.meaninertia`` and disabling islands change nothing).  The plate is an "infinitely" heavy
    body (contact.platform_mass, inertia 10× that) whose attitude and rate are prescribed every tick;
    its three ball dofs put 3e8 kg·m² into tr(M) beside the robot's ≈ 5.0e4, so with the default
    tolerance 1e-8 the solver accepted residuals ~6000× larger than it would for the robot alone (up
    to 1.3 % of the weight on climb-135's free joint, benchmarks/check_physics.py).  The plate's own
    dynamics are irrelevant by construction, so the tolerance is multiplied by
    tr(M_robot) / tr(M) (at qpos0, ``dof_M0``): the stopping test then reads as MuJoCo's default
    tolerance at the robot's own scale.  Nothing physical changes — same model, same contact
    parameters; only how far the solver iterates (Newton: 1–3 more iterations on a few ticks).
    """
    import mujoco

    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if bid < 0:
        return float(model.opt.tolerance)
    m0 = np.asarray(model.dof_M0, dtype=float)
    robot = float(m0[model.dof_bodyid != bid].sum())
    total = float(m0.sum())
    if 0.0 < robot < total:
        model.opt.tolerance = float(model.opt.tolerance) * robot / total
    return float(model.opt.tolerance)


def free_joint_residual(model, data, dofadr: int) -> np.ndarray:
    """(6,) equation-of-motion residual of the free joint whose dofs start at ``dofadr``, from the fields
    of the last forward pass (after ``mj_step`` those of its last substep):
    ``M q̈ + c − τ_passive − τ_actuator − τ_applied − τ_xfrc − Jᵀf`` on those dofs -- force (N, world),
    then moment (N·m).  It is the part of Newton–Euler for the subtree (net contact force = m (a − g))
    that the constraint solver left unconverged."""
    import mujoco

    res = np.empty(model.nv)
    mujoco.mj_mulM(model, data, res, data.qacc)
    res += data.qfrc_bias
    res -= data.qfrc_passive + data.qfrc_actuator + data.qfrc_applied + data.qfrc_constraint
    for b in np.flatnonzero(np.any(data.xfrc_applied != 0.0, axis=1)):   # Cartesian forces, if any
        ext = np.zeros(model.nv)
        mujoco.mj_applyFT(model, data, data.xfrc_applied[b, :3], data.xfrc_applied[b, 3:], data.xipos[b], int(b), ext)
        res -= ext
    return res[dofadr:dofadr + 6]


CARGO_EQUALITY = """
  <contact>
    <pair name="cargo_deck" geom1="cargo" geom2="torso" condim="3" friction="0.5 0.5 0.005 0.0001 0.0001"/>
  </contact>
  <equality>
    <joint name="lash_x" joint1="cargo_x" polycoef="0 0 0 0 0"/>
    <joint name="lash_y" joint1="cargo_y" polycoef="0 0 0 0 0"/>
  </equality>"""


# on fixed ground the cameras keep the platform scene's names but follow the robot's CoM
_TRACKING_CAMERAS = """<camera name="iso" pos="8.5 -8.5 3.75" xyaxes="0.707 0.707 0 -0.28 0.28 0.92" mode="trackcom"/>
      <camera name="side" pos="0 -13 0.45" xyaxes="1 0 0 0 0.08 1" mode="trackcom"/>
      <camera name="front" pos="13 0 0.45" xyaxes="0 1 0 -0.08 0 1" mode="trackcom"/>
      <camera name="wide" pos="16 -16 6.25" xyaxes="0.707 0.707 0 -0.25 0.25 0.93" mode="trackcom"/>"""


# Issue #13's loose cargo (Scenario.cargo_*): a crate on the deck (the torso's top face), a child of the
# torso on three slide joints along the torso's axes (it translates on the deck, never rotates: assumed
# a crate too squat to topple), resting on the deck through one explicit contact pair whose friction is
# the crate's (a true Coulomb cone, the model's cone); the deck's rim stops it (the joints' ranges, set
# per episode); a lashing (two joint equalities, x and y) holds it until it gives way.  Its mass, size,
# start, friction and rim are set per episode by HexapodSim.set_cargo.  Only a model built with
# cargo=True has it: every other model's MJCF is unchanged.
CARGO_CONTACT_RADIUS = 0.1    # m, the crate's contact sphere (one point of contact, on the deck's top face)


def _cargo_xml() -> str:
    return """
      <body name="cargo" pos="0 0 1">
        <joint name="cargo_x" type="slide" axis="1 0 0" range="-1 1" damping="0"/>
        <joint name="cargo_y" type="slide" axis="0 1 0" range="-1 1" damping="0"/>
        <joint name="cargo_z" type="slide" axis="0 0 1" range="-0.2 1" damping="0"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.1 0.1 0.1"/>
        <geom name="cargo" type="sphere" size="%g" pos="0 0 -0.5" contype="0" conaffinity="0" mass="0" rgba=".6 .45 .2 1"/>
        <geom name="cargo_box" class="vis" type="box" size="0.5 0.5 0.5" rgba=".7 .5 .25 1" mass="0"/>
      </body>""" % CARGO_CONTACT_RADIUS


def build_mjcf(robot: RobotParams, contact: ContactParams, stewart: StewartGeometry | None, terrain=None,
               cargo: bool = False) -> str:
    """MJCF text. ``terrain=None``: the robot on the Stewart plate (§5.2); a
    :class:`~hexatip_gym.sim.terrain.Terrain`: on fixed ground (§5.1), no platform, cameras track the robot.
    ``cargo``: with the loose crate of issue #13 (see ``_cargo_xml``)."""
    body_i = box_inertia(robot.body_mass, robot.body_size)
    half = np.array(robot.body_size) / 2
    coxa, l1 = robot.coxa_positions(), robot.l1_signed()
    legs = [_leg_xml(robot, i, coxa, l1) for i in range(6)]
    actuators, sensors = _actuators(robot), _sensors(terrain is None)
    if terrain is None:
        world, cams = _platform_world(contact, stewart), ""
    else:
        world, cams = _terrain_xml(terrain), _TRACKING_CAMERAS
    payload_mass = 1e-6   # set per episode by HexapodSim.set_payload
    return f"""<mujoco model="hexatip">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{contact.timestep}" integrator="implicitfast" cone="{contact.cone}" impratio="{contact.impratio}"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="4096"/><map znear="0.05" zfar="200"/></visual>
  <default>
    <geom contype="0" conaffinity="0" solref="{_v(contact.solref)}" solimp="{_v(contact.solimp)}"/>
    <default class="vis"><geom contype="0" conaffinity="0" group="1"/></default>
    <default class="foot"><geom contype="2" conaffinity="0" condim="3" rgba=".1 .1 .1 1" friction="0.8 0.005 0.0001"/></default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".45 .5 .55" rgb2=".35 .4 .45" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="6 6" reflectance="0.05"/>
    <material name="ground" texture="grid" texrepeat="0.5 0.5" texuniform="true" reflectance="0.05"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1=".6 .75 .9" rgb2=".95 .95 1" width="256" height="256"/>
  </asset>
  <worldbody>
    <light pos="6 -8 25" dir="-0.3 0.4 -1" directional="true" diffuse=".8 .8 .8" castshadow="true"/>
    <light pos="-6 8 20" dir="0.3 -0.4 -1" directional="true" diffuse=".3 .3 .3" castshadow="false"/>
    {world}
    <body name="torso" pos="0 0 {robot.stance_height:.4f}">
      <freejoint name="root"/>
      <inertial pos="{_v(robot.body_com_offset)}" mass="{robot.body_mass}" diaginertia="{_v(body_i)}"/>
      <geom name="torso" type="box" size="{_v(half)}" contype="4" conaffinity="0" rgba=".75 .78 .8 1" mass="0"/>
      <geom class="vis" type="box" pos="{half[0] - 0.25:.3f} 0 {half[2] + 0.05:.3f}" size="0.25 {half[1] * 0.8:.3f} 0.05" rgba=".2 .4 .8 1" mass="0"/>
      <site name="imu" pos="0 0 0" size="0.05"/>
      {cams}
      <body name="payload" pos="0 0 0.3">
        <inertial pos="0 0 0" mass="{payload_mass:.6g}" diaginertia="{max(payload_mass, 1e-6) * 0.1:.6g} {max(payload_mass, 1e-6) * 0.1:.6g} {max(payload_mass, 1e-6) * 0.1:.6g}"/>
      </body>
      {''.join(legs)}{_cargo_xml() if cargo else ""}
    </body>
  </worldbody>{CARGO_EQUALITY if cargo else ""}
  <actuator>
    {chr(10).join('    ' + a for a in actuators)}
  </actuator>
  <sensor>
    {chr(10).join('    ' + s for s in sensors)}
  </sensor>
</mujoco>
"""
