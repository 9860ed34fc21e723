"""The one closed-loop control step, taken identically by the controller node and the in-process
loop (docs/model.md §4, §6): input guard, domain guard with its rescue controller, the law's call
on its own resampled preview, output guard, and the accounting (safe holds, rescues, fallbacks).

No ROS and no controller imports: the law and its rescue are passed in, so this module sits below
``controllers/`` and both the graph and ``core.simulation`` use the same code.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from quad_psmc.core.reference import Preview, resample
from quad_psmc.core.state import PHI, PHID, PSID, THETA, THETAD

#: diagnostic levels (diagnostic_msgs/DiagnosticStatus)
LEVEL_OK, LEVEL_WARN, LEVEL_ERROR = 0, 1, 2

#: per-step controller facts forwarded to /quad/controller/status when the law reports them
#: (``u_raw``: an optimiser's own first input before any clipping, one key per input)
STATUS_KEYS = ('solver_status', 'iterations', 'fallback', 'fallbacks_total', 'terminal_band_active', 'saturated',
               'u_raw')
U_RAW_KEYS = ('u_raw_T', 'u_raw_tau_x', 'u_raw_tau_y', 'u_raw_tau_z')
#: status keys whose value changes every step (the compact status carries them)
PER_STEP_KEYS = ('mode', 'compute_time_ms', 'iterations') + U_RAW_KEYS


def status_values(info: dict) -> dict:
    """The STATUS_KEYS of a step's ``info`` as status values; ``u_raw`` becomes four float keys."""
    out = {}
    for key in STATUS_KEYS:
        if key not in info:
            continue
        if key == 'u_raw':
            v = info[key]
            if v is not None:
                out.update({k: float(a) for k, a in zip(U_RAW_KEYS, np.asarray(v, dtype=float).ravel())})
        else:
            out[key] = info[key]
    return out


@dataclass(frozen=True)
class DomainLimits:
    """The state region an optimiser is handed (beyond it the rescue controller flies).

    fatrop was seen not to return on a tumbling vehicle's state; the OCP's angle bounds are
    +-1.5 rad, so a state outside them has no feasible plan anyway."""

    max_tilt_rad: float = 1.5
    max_rate_rad_s: float = 30.0

    def __post_init__(self):
        if not (0.0 < self.max_tilt_rad <= 3.2):
            raise ValueError(f'rescue max tilt must be in (0, 3.2] rad, got {self.max_tilt_rad}')
        if not (0.0 < self.max_rate_rad_s):
            raise ValueError(f'rescue max rate must be > 0 rad/s, got {self.max_rate_rad_s}')

    def contains(self, x) -> bool:
        return (abs(x[PHI]) < self.max_tilt_rad and abs(x[THETA]) < self.max_tilt_rad
                and max(abs(x[PHID]), abs(x[THETAD]), abs(x[PSID])) < self.max_rate_rad_s)


@dataclass
class StepOutput:
    u: np.ndarray              # command [T, tau_x, tau_y, tau_z]
    attitude_ref: np.ndarray   # [phi_d, theta_d, psi_d] (rad)
    level: int                 # LEVEL_OK / LEVEL_WARN / LEVEL_ERROR
    message: str
    info: dict = field(default_factory=dict)
    compute_s: float = 0.0     # wall time of the whole step
    rescued: bool = False
    safe_hold: bool = False


class ControlStep:
    """``step(x, ref)``: the command for state ``x`` (paper state) and a preview ``ref`` whose row 0
    is this step. ``controller`` is the active law (a ``controllers.base.Controller``: its
    ``horizon``, ``preview_step`` and ``needs_domain`` are read), ``rescue`` the controller that flies when a law
    that ``needs_domain`` is handed a state outside ``limits`` (None: no rescue), ``hover_thrust``
    the command held when the inputs or the law's output are not finite."""

    def __init__(self, controller, hover_thrust: float, dt: float, rescue=None,
                 limits: DomainLimits | None = None):
        self.controller = controller
        self.rescue = rescue
        self.limits = limits or DomainLimits()
        self.hover = np.array([hover_thrust, 0.0, 0.0, 0.0])
        self.dt = dt
        self.safe_holds = 0
        self.rescues = 0

    def __call__(self, x, ref: Preview) -> StepOutput:
        t0 = time.perf_counter()
        out = self._compute(np.asarray(x, dtype=float), ref)
        out.compute_s = time.perf_counter() - t0
        return out

    def _compute(self, x, ref: Preview) -> StepOutput:
        ctrl = self.controller
        if not (np.all(np.isfinite(x)) and ref.is_finite()):
            return self._hold('non-finite state or reference')
        if self.rescue is not None and ctrl.needs_domain and not self.limits.contains(x):
            self.rescues += 1
            res = self.rescue.compute(x, resample(ref, 1, self.dt))
            return StepOutput(res.u, res.attitude_ref, LEVEL_WARN, 'state outside the OCP domain: DSMC',
                              {'fallback': 'dsmc'}, rescued=True)
        res = ctrl.compute(x, resample(ref, ctrl.horizon + 1, ctrl.preview_step or self.dt))
        if not (np.all(np.isfinite(res.u)) and np.all(np.isfinite(res.attitude_ref))):
            return self._hold('controller output non-finite')
        level = LEVEL_WARN if res.info.get('fallback') else LEVEL_OK
        return StepOutput(res.u, res.attitude_ref, level, '', res.info)

    def _hold(self, why: str) -> StepOutput:
        """A hover command within the input bounds, for inputs that cannot be trusted."""
        self.safe_holds += 1
        return StepOutput(self.hover.copy(), np.zeros(3), LEVEL_ERROR, why, safe_hold=True)
