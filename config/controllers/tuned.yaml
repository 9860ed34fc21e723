# Tuned gain set (the default, -p gain_set:=tuned): tracks every scenario of config/scenarios.
# DSMC: position loops slower than attitude loops (time-scale separation); a stiff attitude
# sigma (40) so that case 3's input disturbance (0.5 N m on roll and pitch) leaves a bounded
# attitude error (no integral action in DSMC); yaw lambda small so that its torque demand does
# not starve roll/pitch at the rotors (|tau_z| <= 0.0507 N m). h (lambda + sigma + mu/eta) < 2
# in every channel (discrete stability). Selection and numbers: README, "Parameter sets".
/**:
  ros__parameters:
    dsmc:
      lambda: [2.0, 2.0, 3.0, 15.0, 15.0, 3.0]
      mu: [0.3, 0.3, 0.3, 0.5, 0.5, 0.1]
      sigma: [1.0, 1.0, 6.0, 40.0, 40.0, 15.0]
      eta: 0.05
      saturate: false
      rate_filter_tau: 0.02
      max_tilt_deg: 60.0
