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
