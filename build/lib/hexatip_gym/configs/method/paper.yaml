# Constants of the paper's judgment and recovery method (§3–§4), with provenance.
# Constructor arguments of baselines.paper.PaperPolicy (and of the env's stability-cone QP).
xi_f_deg:            {value: 20.0, source: "paper §5.1: ξ_f = 20°"}
rho:                 {value: 0.46, source: "calibrated: ϱ (§4.2, eqs. 11–13; 0 < ϱ < 1, value not given) against the §5.2 footholds' |y| = 1.894–1.913 m (points L/R); gives |y| ≈ 1.90 m"}
varkappa:            {value: 0.1, source: "calibrated: ϰ of eq. (15) (0 < ϰ < 1, value not given) so that the adjustment times fall in the paper's 0.74–2.31 s (§5.2) at our margin rates"}
t_min_s:             {value: 0.5, source: "assumed: shortest swing a 100 kg leg is commanded"}
t_max_s:             {value: 2.5, source: "assumed: longest swing (≈ the paper's longest, 2.31 s)"}
angle_threshold_deg: {value: 45.0, source: "assumed: §4.2 angle threshold between boundary segment and tipping axis (value not given); the paper's six footholds all lie on the L–R line, which needs a threshold > 33.2°"}
leg_rule:            {value: table, source: "paper §4.1: Table II ('geometric' = the general rule, same legs for tripods)"}
rate_window_s:       {value: 0.4, source: "assumed: margin rate/acceleration (eq. 15's v_s, a_s) from a quadratic fit over the last 0.4 s"}
cone_lambda:         {value: 0.5, source: "assumed: λ of §4.3 (circle radius λ·d_min, λ > 0, value not given)"}
