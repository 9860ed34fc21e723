# Hand-tuned gain set (`hand`, -p gain_set:=hand): the values tuned by hand before the tuner,
# kept verbatim (as main's tuned.yaml had them, RTI solver included). The controller node's rescue
# and the MPCs' DSMC fallback use this set's DSMC (io.config.RESCUE_GAIN_SET), so regenerating
# `tuned` never changes the rescue law.
# Original notes (by hand; the one-seed report showed that this PSMC diverges in case 3's du window):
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
    # NMPC tuned: the same cost with a 50 ms prediction step (0.75 s horizon, N = 15) and position
    # weights that dominate the attitude ones. Real-time iteration (one Gauss-Newton SQP step a
    # control step, HPIPM); solver: fatrop or ipopt give the converged optimum (docs/mpc.md).
    nmpc:
      solver: rti
      horizon: 15
      prediction_step: 0.05
      integrator: rk4
      Q: [10.0, 1.0, 10.0, 1.0, 60.0, 10.0, 1.0, 0.1, 1.0, 0.1, 20.0, 2.0]
      H_scale: 10.0
      R: [1.0, 0.01, 0.01, 0.001]
      attitude_ref: flatness
      attitude_rate_ref: diff
      tol: 1.0e-7
      max_iter: 100
      mu_init: 0.001
      budget_ms: 0.0           # lockstep: no budget, results do not depend on the machine (run_scenario --realtime sets 8 ms: a later solve is replaced by the shifted plan)
    # PSMC tuned: 50 ms prediction step, RK4, surfaces as fast as the tuned DSMC's, position
    # surfaces weighted 100x the roll/pitch ones (those carry only the feed-forward attitude).
    psmc:
      solver: rti
      horizon: 15
      prediction_step: 0.05
      integrator: rk4
      R: [1.0, 0.01, 0.01, 0.001]
      lambda: [3.0, 3.0, 4.0, 10.0, 10.0, 3.0]
      mu: [0.5, 0.5, 0.5, 0.5, 0.5, 0.2]
      sigma: [3.0, 3.0, 3.0, 4.0, 4.0, 2.0]
      eta: 0.05
      reaching_law: linear
      Ws: [10.0, 10.0, 10.0, 0.1, 0.1, 1.0]
      Wt: [100.0, 100.0, 100.0, 1.0, 1.0, 10.0]
      terminal_band: true
      band_penalty: 1000.0
      attitude_ref: flatness
      attitude_rate_ref: diff
      tol: 1.0e-7
      max_iter: 100
      mu_init: 0.001
      budget_ms: 0.0
    # SMC (Table 3): continuous Slotine surface with a boundary layer, the continuous
    # counterpart of DSMC: lambda as DSMC's, eta = DSMC's sigma, k/phi a stiff boundary layer.
    smc:
      lambda: [2.0, 2.0, 3.0, 15.0, 15.0, 3.0]
      k: [0.5, 0.5, 1.0, 2.0, 2.0, 0.3]
      phi: [0.05, 0.05, 0.05, 0.1, 0.1, 0.05]
      eta: [1.0, 1.0, 6.0, 40.0, 40.0, 15.0]
      rate_filter_tau: 0.02
      max_tilt_deg: 60.0
    # IBC (Table 3): integral backstepping, Bouabdallah & Siegwart 2007. Error dynamics
    # s^3 + (c1 + c2) s^2 + (c1 c2 + 1 + lambda) s + lambda c2. Anti-windup: chi integrates only
    # while |e1| <= int_band and is clamped to chi_max. Yaw slow (a yaw torque demand near |tau_z| <=
    # 0.0507 takes all rotor authority and starves roll/pitch in case 1's 40 deg start), but with a
    # wide integral (band 1 rad, clamp 10) against case 3's 0.05 N m yaw input disturbance: docs/ibc_smc.md.
    ibc:
      c1: [2.0, 2.0, 3.0, 15.0, 15.0, 1.0]
      c2: [3.0, 3.0, 6.0, 40.0, 40.0, 3.0]
      lambda: [2.0, 2.0, 4.0, 20.0, 20.0, 1.0]
      chi_max: [1.0, 1.0, 1.0, 0.5, 0.5, 10.0]
      int_band: [0.2, 0.2, 0.2, 0.1, 0.1, 1.0]
      rate_filter_tau: 0.02
      max_tilt_deg: 60.0
