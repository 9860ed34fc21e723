"""Shared machinery of the predictive controllers (NMPC, PSMC), one module per concern:

- ``dynamics``   the controllers' model in CasADi, RK4 / Euler steps, a numpy copy for checks
- ``nlp``        the multiple-shooting problem (decision vector, cost, constraints, bounds, layouts)
- ``cache``      the on-disk cache of compiled CasADi functions
- ``nlpsolver``  converged solvers: FATROP, IPOPT (warm), IPOPT as in the paper
- ``rti``        the real-time iteration: Gauss-Newton SQP steps, QPs solved by HPIPM
- ``flatness``   the horizon reference from the preview (flatness), the angle-canonical state
- ``gains``      gain checking (one-line errors) and the common gain keys
- ``fallback``   shifted plan, then saturated DSMC
- ``controller`` ``PredictiveController``: one control step (reference, warm start, solve, fallback)

See docs/mpc.md.
"""
from quad_psmc.controllers.ocp.cache import CFLAGS
from quad_psmc.controllers.ocp.controller import PredictiveController
from quad_psmc.controllers.ocp.dynamics import INTEGRATORS, NU, NX, discrete_step, model_sx, numpy_step
from quad_psmc.controllers.ocp.fallback import FallbackChain, shifted_input
from quad_psmc.controllers.ocp.flatness import (canonical_euler, flatness_attitude, flatness_attitude_sx,
                                                horizon_reference_sx)
from quad_psmc.controllers.ocp.gains import (ATT_RATE_REFS, ATT_REFS, COMMON_GAIN_KEYS, NLP_SOLVERS, RTI_QP_SOLVERS,
                                             SOLVERS, CommonGains, RTIOptions, gain_bool, gain_choice, gain_dict,
                                             gain_float, gain_int, gain_vector)
from quad_psmc.controllers.ocp.nlp import OCPCosts, ShootingOCP, shift_map
from quad_psmc.controllers.ocp.nlpsolver import NLPSolver
from quad_psmc.controllers.ocp.rti import RTISolver
from quad_psmc.core.cache import cache_dir

__all__ = ['ATT_RATE_REFS', 'ATT_REFS', 'CFLAGS', 'COMMON_GAIN_KEYS', 'CommonGains', 'FallbackChain',
           'INTEGRATORS', 'NLPSolver', 'NLP_SOLVERS', 'NU', 'NX', 'OCPCosts', 'PredictiveController',
           'RTIOptions', 'RTISolver', 'RTI_QP_SOLVERS', 'SOLVERS', 'ShootingOCP', 'cache_dir', 'canonical_euler',
           'discrete_step', 'flatness_attitude', 'flatness_attitude_sx', 'gain_bool', 'gain_choice', 'gain_dict',
           'gain_float', 'gain_int', 'gain_vector', 'horizon_reference_sx', 'model_sx', 'numpy_step',
           'shift_map', 'shifted_input']
