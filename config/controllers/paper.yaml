# Table 2 of the paper, verbatim: the `paper` gain set (-p gain_set:=paper).
# With these DSMC gains the discrete loop diverges here (see README, "Parameter sets").
/**:
  ros__parameters:
    dsmc:
      lambda: [71.0, 71.0, 18.5, 10.0, 10.0, 25.0]
      mu: [7.9, 7.9, 0.9, 1.9, 1.9, 6.9]
      sigma: [0.02, 0.02, 0.18, 0.2, 0.2, 0.5]
      eta: 0.05                # pseudo-sign of eq. 20
      saturate: false
      rate_filter_tau: 0.02    # desired-angle rate filter (s); not in the paper
      max_tilt_deg: 90.0       # no tilt limit (the paper has none)
    # NMPC, Table 2 verbatim (Q, H = 10 Q, R; N = 15, h = 10 ms, RK4). Solved to convergence by
    # FATROP: the same optimum as the paper's IPOPT (tol 1e-6, 2000 it; `solver: ipopt_paper`,
    # test_mpc.py) at several times less cost per step, which the 20-seed campaigns need.
    # Tracks a trajectory it starts on only through the flatness feed-forward in the attitude
    # reference: the x-y feedback is too weak to remove an offset or reject a push (docs/mpc.md).
    nmpc:
      solver: fatrop
      horizon: 15
      prediction_step: 0.01
      integrator: rk4
      Q: [0.5, 0.05, 0.5, 0.05, 60.0, 20.0, 20.0, 3.0, 20.0, 3.0, 65.0, 53.5]
      H_scale: 10.0
      R: [1.0, 0.01, 0.01, 0.001]
      attitude_ref: flatness
      attitude_rate_ref: diff
      budget_ms: 0.0           # no time budget: results do not depend on the machine's speed
    # PSMC, Table 2 verbatim (R, lambda, mu, sigma); forward Euler as eq. 25c, N = 15, h = 10 ms.
    # The paper gives no surface weights: Ws = I, Wt = 10 I (as NMPC's H = 10 Q) are our choice.
    psmc:
      solver: fatrop           # converged, the same optimum as ipopt_paper (see NMPC)
      horizon: 15
      prediction_step: 0.01
      integrator: euler
      R: [1.0, 0.01, 0.01, 0.001]
      lambda: [0.05, 0.05, 18.5, 10.0, 10.0, 11.0]
      mu: [0.85, 0.85, 0.005, 0.22, 0.22, 0.35]
      sigma: [1.0, 1.0, 1.5, 0.55, 0.55, 1.85]
      eta: 0.05
      reaching_law: linear     # eq. 24 as printed
      Ws: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
      Wt: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
      terminal_band: true      # |s_i[N]| <= h mu_i / (1 - h sigma_i), soft
      band_penalty: 1000.0
      attitude_ref: flatness
      attitude_rate_ref: diff
      budget_ms: 0.0
    # SMC and IBC: the paper (Table 3, ref. [28]) gives no gains for these; same values as tuned.yaml.
    smc:
      lambda: [2.0, 2.0, 3.0, 15.0, 15.0, 3.0]
      k: [0.5, 0.5, 1.0, 2.0, 2.0, 0.3]
      phi: [0.05, 0.05, 0.05, 0.1, 0.1, 0.05]
      eta: [1.0, 1.0, 6.0, 40.0, 40.0, 15.0]
      rate_filter_tau: 0.02
      max_tilt_deg: 60.0
    ibc:
      c1: [2.0, 2.0, 3.0, 15.0, 15.0, 1.0]
      c2: [3.0, 3.0, 6.0, 40.0, 40.0, 3.0]
      lambda: [2.0, 2.0, 4.0, 20.0, 20.0, 1.0]
      chi_max: [1.0, 1.0, 1.0, 0.5, 0.5, 10.0]
      int_band: [0.2, 0.2, 0.2, 0.1, 0.1, 1.0]
      rate_filter_tau: 0.02
      max_tilt_deg: 60.0
