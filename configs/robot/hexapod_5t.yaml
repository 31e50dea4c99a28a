# Every physical constant of the robot model, contact model and controller, with its provenance.
# "paper §x / eq. (n)" = taken from Zhang et al. 2024; "calibrated" = chosen so that a number the paper
# reports is reproduced; "assumed" = not in the paper, our choice and why.
# Lengths m, masses kg, angles rad unless stated; leg joints in foot-space units (kinematics.py).
robot:
  body_mass:        {value: 4400.0, source: "paper §2.1: 4.4 t body"}
  leg_mass:         {value: 100.0, source: "paper §2.1: 0.1 t per leg"}
  body_size:        {value: [4.7, 2.5, 0.5], source: "paper §2.1: 4.7 m long, 2.5 m wide; 0.5 m thickness assumed (2 m overall height = 1.75 m stance + 0.25 m half-thickness)"}
  body_com_offset:  {value: [0.06, 0.0, 0.0], source: "assumed: §5.2 says the CoG is in front of the body-frame origin; 0.06 m makes the whole-robot CoG ≈ +0.05 m, the midpoint of the §5.2 front/rear footholds (2490/−2390 mm)"}
  coxa_x:           {value: [2.49, 0.0, -2.39], source: "calibrated: §5.2 target footholds lie straight below the coxa (points R/L of Fig. 3 share H's x): front 2490, middle 0, rear −2390 mm"}
  coxa_y:           {value: 1.25, source: "assumed: coxae on the body side (2.5 m width, §2.1)"}
  coxa_z:           {value: 0.0, source: "assumed: coxae in the body mid-plane"}
  kx:               {value: 5.0, source: "paper eq. (1): K_x = 5"}
  kz:               {value: 4.0, source: "paper eq. (1): K_z = 4"}
  l1:               {value: 0.66, source: "calibrated: corner foot |y| = 1.910 m (§5.2, ERRATA E2) at J_θ = 0 with coxa_y = 1.25; sign + left / − right per §2.1"}
  l2:               {value: 1.0, source: "assumed: not given in the paper"}
  stance_height:    {value: 1.75, source: "paper §5.2: footholds at z ≈ −1.741 … −1.783 m"}
  foot_y_corner:    {value: 1.910, source: "paper §5.2 / ERRATA E2: corner feet |y| 1908–1913 mm"}
  foot_y_middle:    {value: 1.894, source: "paper §5.2 / ERRATA E2: middle feet |y| 1894 mm"}
  theta_range:      {value: [-0.35, 0.35], source: "assumed: swing-joint range (paper gives none; recalibrated in the baseline issue against §5.2's lateral foothold)"}
  qx_range:         {value: [-0.6, 0.6], source: "assumed: foot x travel ±0.6 m (J_x ±0.12 m at K_x = 5)"}
  qz_range:         {value: [0.15, 1.3], source: "assumed: leg length K_z J_z + L2 in [1.15, 2.3] m"}
  force_limit:      {value: [120000.0, 60000.0, 120000.0], source: "assumed: joint force limits (θ N·m, x N, z N in foot-space), ≥ 2× the tripod's static foot load"}
  armature:         {value: [500.0, 100.0, 100.0], source: "assumed: reflected rotor inertia of the electric drives (kg·m², kg, kg); keeps light links stable under a 4.4 t body"}
  joint_damping:    {value: [200.0, 200.0, 200.0], source: "assumed: drive viscous friction"}
  leg_mass_split:   {value: [0.4, 0.3, 0.3], source: "assumed: thigh / carriage / shank share of the 100 kg leg"}
  foot_radius:      {value: 0.12, source: "assumed"}
  thigh_com_z:      {value: -0.4, source: "assumed: thigh CoM at (0, L1/2, thigh_com_z) in the thigh frame (mass layout; shared with the robot's own CoG estimate)"}
  carriage_com_frac: {value: 0.8, source: "assumed: carriage CoM at (0, L1, −carriage_com_frac·L2) in the carriage frame"}
  shank_com_up:     {value: 0.4, source: "assumed: shank CoM this far (m) above the foot tip"}
  swing_lift:       {value: 0.5, source: "assumed: swing feet held 0.5 m above their stance height, high enough that a tipping robot is not caught passively before fall_tilt_deg"}
contact:   # the physics model: contact and the prescribed-motion plate
  timestep:         {value: 0.002, source: "assumed: physics step; 10 substeps per 0.02 s control tick"}
  solref:           {value: [0.02, 1.0], source: "assumed: contact time constant 0.02 s (≥ 2·timestep), critically damped — avoids foot chatter under the 4.4 t body without moving mass"}
  solimp:           {value: [0.95, 0.99, 0.002], source: "assumed"}
  cone:             {value: elliptic, source: "assumed: true Coulomb cone in the physics (the QP uses the inscribed pyramid)"}
  impratio:         {value: 10.0, source: "assumed: stiffer friction than normal, limits creep"}
  platform_mass:    {value: 1.0e+7, source: "assumed: an 'infinitely' heavy prescribed-motion plate (kg; diagonal inertia 10× this in kg·m²). Its 3e8 kg·m² would dominate tr(M), the scale of MuJoCo's solver tolerance, so sim.model.solver_tolerance_without_plate rescales opt.tolerance by tr(M_robot)/tr(M) after compile (issue #11: free-joint residual 1.7 % → < 0.01 % of m g, benchmarks/check_physics.py)"}
  platform_thickness: {value: 0.3, source: "assumed: plate thickness (m); the radius is the Stewart geometry's (§5.2)"}
control:
  control_dt:       {value: 0.02, source: "paper §5.1: sample time 0.02 s"}
  posture_freq_hz:  {value: 1.0, source: "assumed: body posture PD bandwidth"}
  posture_damping:  {value: 1.0, source: "assumed: critical damping"}
  swing_kp:         {value: [200000.0, 40000.0, 40000.0], source: "assumed: swing-leg servo stiffness"}
  swing_kv:         {value: [20000.0, 4000.0, 4000.0], source: "assumed: swing-leg servo damping"}
  swing_loaded_gain: {value: 25.0, source: "assumed: a swing leg's servo holds a foot that carries load (true contact force above contact_threshold) with kp × 25 (z: 1e6 N/m, 1.7 cm under a tripod foot's 17 kN; kv × 5 keeps the damping ratio) — a position drive's integral action, not a bare PD that lets a loaded foot sink 0.3 m (4e4 N/m); issue #11 item 2 (walking). Numerics v2 (issue #24): the standing env's lifted and stepping legs too (1: the bare PD, the numerics-1 standing records)"}
  stance_kv:        {value: [20000.0, 4000.0, 4000.0], source: "assumed: joint damping of the force-controlled stance legs (drive damping), keeps an unloaded stance foot from running away"}
  stance_gravity_comp: {value: true, source: "assumed (numerics v2, issue #24): each stance leg's joint forces add minus its own links' generalized gravity force to −Jᵀf, so the feet carry the QP's forces — computed from the robot's nominal link model (leg_mass, leg_mass_split, thigh_com_z, carriage_com_frac, shank_com_up), the IMU's attitude and the encoders (hexatip_gym/kernel/gravity.py), not MuJoCo's qfrc_bias (true state, privileged); equal to qfrc_bias at rest to 0.2 % (tests/test_kernel_gravity.py). Issue #11: with it the slow rolls hold to ≈ atan μ (benchmarks/check_physics.py --roll) instead of two sliding 2.4–3.0° early. false: the numerics-1 records"}
  qp_mu:            {value: null, source: "assumed: null = qp_mu_scale × the scenario's plate friction (the paper assumes no slipping, §2.2); the pyramid is turned so that the demanded tangential force lies on a pyramid edge (full μ there, never outside the cone)"}
  qp_mu_scale:      {value: 0.8, source: "assumed: safety factor on the plate friction (the QP's design pyramid); with the full μ the QP's equal spreading of tangential load drives the unloaded uphill feet onto the cone and they slip. Issue #11: when the demanded force's own friction ratio exceeds it, ForceQP widens the pyramid to that ratio (+2 %), up to the full μ (ForceQP friction_safety), so the robot holds to ≈ atan μ instead of sliding at ≈ 35°"}
  qp_fz_max_frac:   {value: 1.0, source: "assumed: max normal force per foot = robot weight"}
  qp_solver:        {value: daqp, source: "measured (benchmarks/bench_qp.py): the dense active-set solver daqp is exact and stateless (snapshots replay bit for bit) and ≈ 18× faster than the thin OSQP adapter on this 18-variable QP; 'osqp' (warm-started, unpolished, eps 1e-9) agrees to ≈ 1e-4 relative and is selectable"}
  contact_threshold: {value: 200.0, source: "assumed: N, a foot is in contact above this normal force"}
  xi_f_deg:         {value: 20.0, source: "paper §5.1: instability threshold ξ_f = 20°"}
  fall_tilt_deg:    {value: 10.0, source: "assumed: fallen = body tilted > 10° relative to the plate (the paper's controller stops once the posture changes severely, §5.1)"}
  press_speed:      {value: 0.25, source: "assumed: m/s, lowering speed of a swing foot after its quintic (or planned touchdown) until contact"}
  press_depth:      {value: 0.3, source: "assumed: m, how far below the planned foothold a landing foot searches for ground"}
  settle_s:         {value: 0.5, source: "assumed: s of settling inside reset() before the first observation (the paper's 'robot status adjustment stage', §5.2, shortened)"}
  edge_seat_tol:    {value: 0.02, source: "assumed: m, a foot over the void that touches within this of the top level sits on the edge (walking)"}
  cone_max_force_error: {value: 0.05, source: "assumed: fraction of m·g the stability-cone QP (§4.3) may miss the desired force before the cone is dropped"}
