"""Robot control: stance force control (posture PD → eq. 16 wrench → QP → −Jᵀf, swing servo targets)
and the §5.1 tripod gait."""
