"""A state estimator between the sensors and the controller: an extended Kalman filter (docs/realism.md).

No ROS. State (15): position (m, world), velocity (m/s, world), ZYX Euler angles (rad), body rates
(rad/s), and the gyro's bias (rad/s): the truth model's plant state (docs/model.md §2) and the bias.

- Prediction: the truth model's own equations (``core.model.integrate``, RK4 with the plant's
  substeps) with Table 1's nominal parameters, driven by the wrench the commanded inputs produce
  through the estimator's copy of the actuator model (delay, rotor lag: ``core.actuators``; the
  estimator knows its motors, not the wind or case 3's disturbances). Covariance: the analytic
  Jacobian ``A`` of those equations, ``F = I + A dt + (A dt)^2 / 2``; process noise: a random
  acceleration (world, m/s^2) and angular acceleration (body, rad/s^2), each held over one period
  with standard deviations ``accel_std`` and ``ang_accel_std``, and the bias's random walk.
- Update: every step, from the sensor messages (``core.sensors``): position, velocity, Euler
  angles (the innovation's angles wrapped, the measured attitude in the Euler form nearest the
  estimate: ``euler_difference``), gyro rates = rates + bias; measurement noise
  from the sensors' standard deviations. Linear in the state, so the update is exact; Joseph form.
- Latency: a measurement taken ``latency_steps`` periods ago is fused at its own step and the
  estimate is carried forward to now through the commands since then.
- Divergence: a non-finite estimate, a position standard deviation above ``MAX_POSITION_STD_M``,
  or ``DIVERGE_STEPS`` updates in a row whose position innovation exceeds ``LOST_POSITION_M`` or
  whose attitude innovation exceeds ``LOST_ATTITUDE_RAD`` (the estimate that far from what the
  millimetre-accurate sensors report: lost) raises :class:`EstimatorDiverged` with a one-line
  reason. An estimate that is only inconsistent (its normalised innovation far above its chi-square
  band under unmodelled gusts or case 3's input disturbance, yet millimetres from the truth:
  tools/realism_consistency.py) is not lost and flies on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_psmc.core.actuators import ActuatorParams, RotorActuators
from quad_psmc.core.model import (QuadParams, euler_from_quaternion, integrate, measured_paper_state,
                                  quaternion_from_euler)
from quad_psmc.core.sensors import Measurement, SensorParams

N_EST = 15
N_CORE = 12
#: the 12 core states' slices (plant state layout) and the bias's
P_, V_, ETA, W_, B_ = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)
#: an update whose position (m) or attitude (rad) innovation exceeds these is one of a lost estimate
LOST_POSITION_M = 0.5
LOST_ATTITUDE_RAD = 0.5
#: such updates in a row that make the estimate a diverged one
DIVERGE_STEPS = 10
#: a position standard deviation above this (m) is a lost estimate
MAX_POSITION_STD_M = 100.0


class EstimatorDiverged(RuntimeError):
    """The estimate can no longer be trusted (one-line reason)."""


@dataclass(frozen=True)
class EstimatorParams:
    """The filter's process noise (its measurement noise is the sensors' own).

    Parameters
    ----------
    accel_std : float
        Standard deviation of the random acceleration held over one control period, m/s^2 (world).
    ang_accel_std : float
        Standard deviation of the random angular acceleration held over one period, rad/s^2 (body).
    """

    accel_std: float = 1.0
    ang_accel_std: float = 3.0

    def __post_init__(self):
        for name in ('accel_std', 'ang_accel_std'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f'estimator.{name} must be a finite number > 0, got {v!r}')

    def as_dict(self) -> dict:
        return {'accel_std': self.accel_std, 'ang_accel_std': self.ang_accel_std}

    @classmethod
    def from_dict(cls, values: dict) -> EstimatorParams:
        if not isinstance(values, dict):
            raise ValueError(f'estimator: expected a mapping, got {values!r}')
        unknown = sorted(set(values) - {'accel_std', 'ang_accel_std'})
        if unknown:
            raise ValueError(f"estimator: unknown key '{unknown[0]}'; allowed: accel_std, ang_accel_std")
        return cls(**values)


@dataclass
class Estimate:
    """The estimate at one step: ``x`` (15, the module's state), ``P`` (15 x 15), ``nis`` of the
    last update (nan if this step brought no new measurement)."""

    x: np.ndarray
    P: np.ndarray
    nis: float = math.nan

    def odom(self) -> tuple:
        """The /quad/odom message's doubles (:func:`odom_values`)."""
        return odom_values(self.x, self.P)

    def paper_state(self) -> np.ndarray:
        """The paper state the controller decodes from /quad/odom (same arithmetic)."""
        return odom_paper_state(self.odom())


_POSE_IDX = np.array([0, 1, 2, 6, 7, 8])
_TWIST_IDX = np.array([3, 4, 5, 9, 10, 11])


def odom_values(x, P) -> tuple:
    """nav_msgs/Odometry's 85 doubles: pose (position, quaternion x y z w), its 6 x 6 covariance
    (position, then roll, pitch, yaw: the covariance of the Euler angles), twist (world velocity,
    body rates), its 6 x 6 covariance; row-major."""
    v = np.asarray(x, dtype=float).tolist()
    q = quaternion_from_euler(v[6], v[7], v[8])
    cp = P[_POSE_IDX][:, _POSE_IDX].ravel().tolist()
    ct = P[_TWIST_IDX][:, _TWIST_IDX].ravel().tolist()
    return (*v[0:3], *q, *cp, *v[3:6], *v[9:12], *ct)


def odom_paper_state(values) -> np.ndarray:
    """The paper state of an odometry's doubles (:func:`odom_values`), as from a pose and a twist."""
    return measured_paper_state(values[0:3], values[3:7], values[43:46], values[46:49])


def dynamics_jacobian(s, u, p: QuadParams) -> np.ndarray:
    """``A = df/ds`` (12 x 12) of the truth model's equations at plant state ``s`` under the applied
    wrench ``u`` = [T, tau_x, tau_y, tau_z], nominal parameters, no disturbance."""
    _, _, _, _, _, _, phi, theta, psi, wx, wy, wz = (float(v) for v in s)
    tm = float(u[0]) / p.m
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), \
        math.sin(psi)
    tt, a, c2 = st / ct, sf * wy + cf * wz, ct * ct
    ix, iy, iz = p.Ix, p.Iy, p.Iz
    jx, jy, jz = (iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz
    o = 0.0
    return np.array([
        [o, o, o, 1.0, o, o, o, o, o, o, o, o],
        [o, o, o, o, 1.0, o, o, o, o, o, o, o],
        [o, o, o, o, o, 1.0, o, o, o, o, o, o],
        [o, o, o, -p.kx / p.m, o, o, (-sf * st * cp + cf * sp) * tm, cf * ct * cp * tm, (-cf * st * sp + sf * cp) * tm,
         o, o, o],
        [o, o, o, o, -p.ky / p.m, o, (-sf * st * sp - cf * cp) * tm, cf * ct * sp * tm, (cf * st * cp + sf * sp) * tm,
         o, o, o],
        [o, o, o, o, o, -p.kz / p.m, -sf * ct * tm, -cf * st * tm, o, o, o, o],
        [o, o, o, o, o, o, cf * tt * wy - sf * tt * wz, a / c2, o, 1.0, sf * tt, cf * tt],
        [o, o, o, o, o, o, -sf * wy - cf * wz, o, o, o, cf, -sf],
        [o, o, o, o, o, o, (cf * wy - sf * wz) / ct, a * st / c2, o, o, sf / ct, cf / ct],
        [o, o, o, o, o, o, o, o, o, o, jx * wz, jx * wy],
        [o, o, o, o, o, o, o, o, o, jy * wz, o, jy * wx],
        [o, o, o, o, o, o, o, o, o, jz * wy, jz * wx, o]])


def measurement_vector(m: Measurement) -> np.ndarray:
    """[position, velocity, Euler angles, gyro rates] (the state's order) of one measurement."""
    phi, theta, psi = euler_from_quaternion(*m.pose[3:7])
    return np.array([*m.pose[0:3], *m.twist[0:3], phi, theta, psi, *m.twist[3:6]], dtype=float)


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def euler_difference(measured, estimate) -> np.ndarray:
    """``measured - estimate`` of two ZYX Euler triples (rad), each angle wrapped, taking the
    measured attitude in whichever of its two Euler forms lies nearer the estimate:
    ``(phi, theta, psi)`` and ``(phi + pi, pi - theta, psi + pi)`` are the same rotation. A sensor's
    angles come from a quaternion with pitch in [-pi/2, pi/2]; an estimate integrated through a flip
    may sit on the other form, and the plain difference would call the same attitude far off."""
    m = np.asarray(measured, dtype=float)
    e = np.asarray(estimate, dtype=float)
    plain = _wrap(m - e)
    other = _wrap(np.array([m[0] + math.pi, math.pi - m[1], m[2] + math.pi]) - e)
    return other if np.max(np.abs(other)) < np.max(np.abs(plain)) else plain


class Estimator:
    """Template of a state estimator, called once per control step in this order:
    ``step(measurement) -> Estimate`` (the estimate at this step from the sensors' messages of this
    step), then ``command(u)`` with the command the controller computed from it (N, N m)."""

    def step(self, measurement: Measurement) -> Estimate:
        raise NotImplementedError

    def command(self, u) -> None:
        raise NotImplementedError


class Ekf(Estimator):
    """The module docstring's filter for a vehicle of Table 1 parameters ``quad``, control period
    ``dt`` (s), ``substeps`` RK4 substeps per period, the actuators ``actuators`` and sensors
    ``sensors`` of the truth (known to the filter), and process noise ``params``."""

    def __init__(self, quad: QuadParams, dt: float, substeps: int, sensors: SensorParams,
                 params: EstimatorParams | None = None, actuators: ActuatorParams | None = None):
        std = sensors.vector('std')
        if not np.all(std > 0):
            raise ValueError('the estimator needs a positive std on every sensor channel (position, attitude, '
                             'velocity, rate)')
        self.quad, self.dt, self.substeps = quad, float(dt), int(substeps)
        self.params = params or EstimatorParams()
        self.actuators = RotorActuators(quad, dt, actuators or ActuatorParams())
        order = np.r_[0:3, 6:9, 3:6, 9:12]          # sensors' vector: position, attitude, velocity, rate
        self.R = np.diag((std**2)[order])
        self.bias0 = sensors.vector('bias_std')[order]
        walk = sensors.rate.bias_walk
        self.Qb = np.eye(3) * walk**2 * self.dt
        self.H = np.zeros((N_CORE, N_EST))
        self.H[:, :N_CORE] = np.eye(N_CORE)
        self.H[9:12, 12:15] = np.eye(3)
        self.Bdt = np.zeros((N_CORE, 6))
        self.Bdt[3:6, 0:3] = self.Bdt[9:12, 3:6] = np.eye(3) * self.dt
        self._I12, self._I15, self._F = np.eye(N_CORE), np.eye(N_EST), np.eye(N_EST)
        self.W = np.diag([self.params.accel_std**2] * 3 + [self.params.ang_accel_std**2] * 3)
        self.latency = int(sensors.latency_steps)
        self.x = self.P = None          # the fused estimate, at step self.j
        self.j = -1
        self.k = 0                       # the step of the next call of step()
        self.applied: dict[int, np.ndarray] = {}
        self.outliers = 0

    # -- the two calls of a step ----------------------------------------------------------------------
    def step(self, measurement: Measurement) -> Estimate:
        nis = math.nan
        if self.x is None:
            self._initialise(measurement)
        elif measurement.step > self.j:
            while self.j < measurement.step:
                self.x, self.P = self.predict(self.x, self.P, self.applied.pop(self.j))
                self.j += 1
            nis = self._update(measurement)
        x, P = self.x, self.P
        for i in range(self.j, self.k):
            x, P = self.predict(x, P, self.applied[i])
        self._check(x, P)
        return Estimate(x, P, nis)

    def command(self, u) -> None:
        self.applied[self.k] = self.actuators.step(u)
        self.k += 1

    # -- the filter ---------------------------------------------------------------------------------------
    def _initialise(self, m: Measurement) -> None:
        z = measurement_vector(m)
        self.x = np.concatenate([z, np.zeros(3)])
        var = np.diag(self.R) + self.bias0**2
        self.P = np.diag(np.concatenate([var, self.bias0[9:12]**2]))
        self.P[W_, B_] = self.P[B_, W_] = -np.diag(self.bias0[9:12]**2)   # rates = gyro - bias
        self.j = m.step

    def predict(self, x, P, u) -> tuple[np.ndarray, np.ndarray]:
        """One period ahead under the applied wrench ``u`` (mean, covariance)."""
        T, tau = float(u[0]), (float(u[1]), float(u[2]), float(u[3]))
        core = x[:N_CORE].tolist()
        s = integrate(core, self.dt / self.substeps, self.substeps, T, tau, self.quad)
        A = dynamics_jacobian(core, u, self.quad) * self.dt
        F = self._F
        F[:N_CORE, :N_CORE] = self._I12 + A + A @ A / 2
        G = (self._I12 + A / 2) @ self.Bdt
        Pn = F @ P @ F.T
        Pn[:N_CORE, :N_CORE] += G @ self.W @ G.T
        Pn[N_CORE:, N_CORE:] += self.Qb
        return np.concatenate([s, x[N_CORE:]]), Pn

    def _update(self, m: Measurement) -> float:
        x, P, H = self.x, self.P, self.H
        z = measurement_vector(m)
        nu = z - H @ x
        nu[6:9] = euler_difference(z[6:9], x[6:9])
        Si = np.linalg.inv(H @ P @ H.T + self.R)
        K = P @ H.T @ Si
        nis = float(nu @ Si @ nu)
        x = x + K @ nu
        x[6], x[8] = _wrap(x[6]), _wrap(x[8])
        IKH = self._I15 - K @ H
        P = IKH @ P @ IKH.T + K @ self.R @ K.T
        self.x, self.P = x, (P + P.T) / 2
        far, turned = float(np.linalg.norm(nu[0:3])), float(np.max(np.abs(nu[6:9])))
        lost = not (far <= LOST_POSITION_M and turned <= LOST_ATTITUDE_RAD)
        self.outliers = self.outliers + 1 if lost else 0
        if self.outliers >= DIVERGE_STEPS:
            raise EstimatorDiverged(f'estimator diverged at t={m.step * self.dt:.2f} s: the sensors report a '
                                    f'position {far:.3g} m and an attitude {turned:.3g} rad away from the estimate '
                                    f'(limits {LOST_POSITION_M:g} m, {LOST_ATTITUDE_RAD:g} rad) for {DIVERGE_STEPS} '
                                    'steps in a row')
        return nis

    def _check(self, x, P) -> None:
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            raise EstimatorDiverged(f'estimator diverged at t={self.k * self.dt:.2f} s: non-finite estimate')
        worst = math.sqrt(max(P[0, 0], P[1, 1], P[2, 2]))
        if worst > MAX_POSITION_STD_M:
            raise EstimatorDiverged(f'estimator diverged at t={self.k * self.dt:.2f} s: position standard '
                                    f'deviation {worst:.3g} m > {MAX_POSITION_STD_M:g} m')


def nees(err, P) -> float:
    """Normalised estimation error squared ``e^T P^-1 e`` of an error ``e`` (estimate - truth)."""
    err = np.asarray(err, dtype=float)
    return float(err @ np.linalg.solve(P, err))


def state_error(x_est, s_true) -> np.ndarray:
    """Estimate minus truth of the 12 core states (plant state layout), angles wrapped, the truth's
    attitude in its Euler form nearest the estimate (:func:`euler_difference`)."""
    e = np.asarray(x_est[:N_CORE], dtype=float) - np.asarray(s_true[:N_CORE], dtype=float)
    e[6:9] = -euler_difference(s_true[6:9], x_est[6:9])
    return e
