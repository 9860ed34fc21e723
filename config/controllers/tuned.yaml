# Tuned gain set (the default, -p gain_set:=tuned): tracks every trajectory of config/scenarios.
# Position loops slower than attitude loops (time-scale separation), yaw gentle enough that
# its torque demand does not starve roll/pitch at the rotors (|tau_z| <= 0.0507 N m).
/**:
  ros__parameters:
    dsmc:
      lambda: [2.0, 2.0, 3.0, 10.0, 10.0, 3.0]
      mu: [0.3, 0.3, 0.3, 0.5, 0.5, 0.1]
      sigma: [1.0, 1.0, 2.0, 4.0, 4.0, 1.0]
      eta: 0.05
      saturate: false
      rate_filter_tau: 0.02
      max_tilt_deg: 60.0
