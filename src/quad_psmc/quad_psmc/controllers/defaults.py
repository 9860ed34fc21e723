"""The gains a gain set may leave out, per law, and the value they then get (no solver imports:
``io.config.gain_set`` completes every set from here, so a law always receives a whole dict).

Only the predictive laws have such gains: their solver options and the paper's Table 2 values.
The cascade laws (DSMC, SMC, IBC) have none: every gain of theirs must be in the set.
"""
from __future__ import annotations

#: NMPC's and PSMC's solver options (``prediction_step: None`` is the control period)
COMMON = {'solver': 'rti', 'horizon': 15, 'prediction_step': None, 'R': [1.0, 1e-2, 1e-2, 1e-3],
          'tol': 1e-7, 'max_iter': 100, 'mu_init': 0.1, 'budget_ms': 0.0, 'force_failure_every': 0,
          'attitude_ref': 'flatness', 'attitude_rate_ref': 'diff', 'compile': True, 'rti_qp': 'hpipm',
          'rti_iterations': 1, 'rti_cold_iterations': 30, 'rti_tol': 1e-8, 'rti_time_ms': 0.0,
          'fallback_dsmc': None}
#: Table 2's NMPC state weights
PAPER_Q = [0.5, 0.05, 0.5, 0.05, 60.0, 20.0, 20.0, 3.0, 20.0, 3.0, 65.0, 53.5]
#: Table 2's PSMC surfaces
PAPER_PSMC = {'lambda': [0.05, 0.05, 18.5, 10.0, 10.0, 11.0], 'mu': [0.85, 0.85, 0.005, 0.22, 0.22, 0.35],
              'sigma': [1.0, 1.0, 1.5, 0.55, 0.55, 1.85]}

GAIN_DEFAULTS = {
    'dsmc': {}, 'smc': {}, 'ibc': {},
    # the terminal weight as H or as H_scale x Q (both None: H = 10 Q, Table 2)
    'nmpc': {**COMMON, 'integrator': 'rk4', 'Q': PAPER_Q, 'H': None, 'H_scale': None},
    # Table 2's surfaces and reaching law, Euler prediction; Wt None is 10 Ws
    'psmc': {**COMMON, 'integrator': 'euler', **PAPER_PSMC, 'eta': 0.05, 'reaching_law': 'linear',
             'Ws': [1.0] * 6, 'Wt': None, 'terminal_band': True, 'band_penalty': 1e3, 'band_tol': 1e-6},
}
