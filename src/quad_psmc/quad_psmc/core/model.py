"""Quadrotor physics: parameters, rotor mixer, truth dynamics and the controllers' model.

No ROS here. Conventions (docs/model.md §1-3): world ENU with z up, body FLU, ZYX Euler angles.

Two state layouts are used:
- *paper state* (docs/model.md §1, paper eq. 5), what controllers see:
  ``[x, xd, y, yd, z, zd, phi, phid, theta, thetad, psi, psid]``;
- *plant state*, what the truth model integrates:
  ``[x, y, z, vx, vy, vz, phi, theta, psi, p, q, r]`` with body rates ``p, q, r``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from quad_psmc.core import native_rk4
from quad_psmc.core.state import PHI, PHID, PSI, PSID, THETA, THETAD, XD, YD, ZD, X, Y, Z

#: Index helpers into the paper state.
POS = (0, 2, 4)
VEL = (1, 3, 5)
ANG = (6, 8, 10)
ANG_RATE = (7, 9, 11)


@dataclass(frozen=True)
class QuadParams:
    """Table 1 of the paper (SI units). Defaults are the paper's values."""

    m: float = 0.486
    g: float = 9.806
    l: float = 0.25  # noqa: E741 - the paper's name for the arm length
    b: float = 2.9842e-5
    d: float = 3.232e-7
    Ix: float = 3.8278e-3
    Iy: float = 3.8288e-3
    Iz: float = 7.6566e-3
    kx: float = 5.567e-4
    ky: float = 5.567e-4
    kz: float = 6.354e-4
    w_min: float = 0.0
    w_max: float = 280.0

    @classmethod
    def from_dict(cls, values: dict) -> QuadParams:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown quadrotor parameter(s) {unknown}; allowed: {sorted(known)}")
        out = cls(**{k: float(v) for k, v in values.items()})
        out.validate()
        return out

    def validate(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v):
                raise ValueError(f"quadrotor parameter '{f.name}' must be finite, got {v}")
            if f.name not in ('w_min',) and v <= 0.0:
                raise ValueError(f"quadrotor parameter '{f.name}' must be > 0, got {v}")
        if not 0.0 <= self.w_min < self.w_max:
            raise ValueError(f"rotor speed limits need 0 <= w_min < w_max, got [{self.w_min}, {self.w_max}]")

    @property
    def inertia(self) -> np.ndarray:
        return np.array([self.Ix, self.Iy, self.Iz])

    @property
    def mixer(self) -> np.ndarray:
        """Paper eq. 4: ``u = M w^2`` with ``u = [T, tau_x, tau_y, tau_z]``."""
        b, lb, d = self.b, self.l * self.b, self.d
        return np.array([[b, b, b, b],
                         [0.0, -lb, 0.0, lb],
                         [-lb, 0.0, lb, 0.0],
                         [d, -d, d, -d]])

    @property
    def u_min(self) -> np.ndarray:
        """Lower input bounds of eq. 6 / eq. 28."""
        t_min, tx, ty, tz = 4 * self.b * self.w_min**2, *self.u_max[1:]
        return np.array([t_min, -tx, -ty, -tz])

    @property
    def u_max(self) -> np.ndarray:
        """Upper input bounds of eq. 6 / eq. 28 (T <= 9.3585 N, |tau| <= 0.5849, 0.5849, 0.0507)."""
        dw2 = self.w_max**2 - self.w_min**2
        return np.array([4 * self.b * self.w_max**2, self.b * self.l * dw2, self.b * self.l * dw2,
                         2 * self.d * dw2])

    @property
    def hover_thrust(self) -> float:
        return self.m * self.g


def rotation_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """Paper eq. 1: body-to-world rotation for ZYX Euler angles."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([[ct * cp, -cf * sp + sf * st * cp, sf * sp + cf * st * cp],
                     [ct * sp, cf * cp + sf * st * sp, -sf * cp + cf * st * sp],
                     [-st, sf * ct, cf * ct]])


def euler_rates_to_body(phi: float, theta: float, rates) -> np.ndarray:
    """``Omega = W(phi, theta) eta_dot`` (docs/model.md §2, the corrected eq. 3)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    dphi, dtheta, dpsi = rates
    return np.array([dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi])


def body_to_euler_rates(phi: float, theta: float, omega) -> np.ndarray:
    """``eta_dot = W^-1 Omega``; singular at theta = +-90 deg."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    p, q, r = omega
    return np.array([p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct])


def quaternion_from_euler(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """ZYX Euler angles to a unit quaternion ``(x, y, z, w)``."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def euler_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` to ZYX Euler angles ``(phi, theta, psi)``."""
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = max(-1.0, min(1.0, 2 * (w * y - z * x)))
    theta = math.asin(s)
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


def wrap_angle(a):
    """Wrap to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


class RotorMixer:
    """Commanded wrench -> rotor speeds (clipped to [w_min, w_max]) -> applied wrench."""

    def __init__(self, params: QuadParams):
        self.params = params
        self.M = params.mixer
        self.M_inv = np.linalg.inv(self.M)
        self.w2_min = params.w_min**2
        self.w2_max = params.w_max**2

    def rotor_speeds(self, u) -> np.ndarray:
        """Rotor speeds (rad/s) for the wanted wrench, clipped to the motors' range."""
        w2 = self.M_inv @ np.asarray(u, dtype=float)
        return np.sqrt(np.clip(w2, self.w2_min, self.w2_max))

    def apply(self, u) -> np.ndarray:
        """The wrench the rotors really produce for the commanded ``u`` (docs/model.md §2)."""
        u = np.asarray(u, dtype=float)
        if not np.all(np.isfinite(u)):
            raise ValueError(f'non-finite command {u.tolist()}')
        w2 = np.clip(self.M_inv @ u, self.w2_min, self.w2_max)
        return self.M @ w2


def plant_derivative(s, T, tau, p: QuadParams, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0),
                     mass=None, inertia=None):
    """Truth dynamics (docs/model.md §2) on the plant state; plain floats for speed.

    ``force``/``torque`` are external disturbances (world-frame N, body-frame N·m); ``mass``
    and ``inertia`` override the nominal values (uncertainty schedule).
    """
    return derivative(T, tau, p, force, torque, mass, inertia)(s)


def derivative_params(T, tau, p: QuadParams, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0), mass=None,
                      inertia=None) -> tuple:
    """What :func:`derivative` works out once for a held input and disturbance, as the 18 numbers
    ``core.native_rk4.PARAMS`` names (the compiled RK4 takes them)."""
    m = float(p.m if mass is None else mass)      # doubles, as the compiled RK4 computes in
    ix, iy, iz = (float(v) for v in ((p.Ix, p.Iy, p.Iz) if inertia is None else inertia))
    f, t, q = (tuple(float(v) for v in vec) for vec in (force, tau, torque))
    if len(f) != 3 or len(t) != 3 or len(q) != 3:
        raise ValueError('force, tau and torque take 3 values each')
    return (m, float(T) / m, -p.kx, -p.ky, -p.kz, p.g, *f, *t, *q, ix, iy, iz)


def derivative(T, tau, p: QuadParams, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0), mass=None, inertia=None):
    """``f(s)``: :func:`plant_derivative` for one held input and disturbance, with everything that
    does not depend on the state worked out once (the plant calls it 4 x substeps times a step)."""
    return derivative_of(derivative_params(T, tau, p, force, torque, mass, inertia))


def derivative_of(params):
    """``f(s)`` of :func:`derivative` from :func:`derivative_params`'s 18 numbers."""
    m, tm, nkx, nky, nkz, g, f0, f1, f2, t0, t1, t2, q0, q1, q2, ix, iy, iz = params
    iyz, izx, ixy = iy - iz, iz - ix, ix - iy
    cos, sin = math.cos, math.sin

    def f(s):
        _, _, _, vx, vy, vz, phi, theta, psi, wx, wy, wz = s
        cf, sf = cos(phi), sin(phi)
        ct, st = cos(theta), sin(theta)
        cp, sp = cos(psi), sin(psi)
        tt = st / ct
        return (vx, vy, vz,
                (cf * st * cp + sf * sp) * tm + (nkx * vx + f0) / m,
                (cf * st * sp - sf * cp) * tm + (nky * vy + f1) / m,
                cf * ct * tm - g + (nkz * vz + f2) / m,
                wx + sf * tt * wy + cf * tt * wz,
                cf * wy - sf * wz,
                (sf * wy + cf * wz) / ct,
                (iyz * wy * wz + t0 + q0) / ix,
                (izx * wz * wx + t1 + q1) / iy,
                (ixy * wx * wy + t2 + q2) / iz)
    return f


def rk4_step(f, s, dt):
    """One classical RK4 step of ``s' = f(s)`` on tuples of floats."""
    return rk4(f, s, dt, 1)


def rk4(f, s, dt, n: int):
    """``n`` classical RK4 steps of ``s' = f(s)`` on tuples of floats (list comprehensions: about
    twice as fast as generators; the arithmetic, and so every bit of the result, is the same)."""
    hh, d6 = 0.5 * dt, dt / 6.0
    for _ in range(n):
        k1 = f(s)
        k2 = f([a + hh * b for a, b in zip(s, k1)])
        k3 = f([a + hh * b for a, b in zip(s, k2)])
        k4 = f([a + dt * b for a, b in zip(s, k3)])
        s = tuple([a + d6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)])
    return s


def integrate(s, dt: float, n: int, T, tau, p: QuadParams, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0),
              mass=None, inertia=None, native: bool = True) -> tuple:
    """``n`` RK4 steps of length ``dt`` of the truth dynamics under a held input: ``rk4`` on
    ``derivative``, in C where ``core.native_rk4`` is built (the same doubles) unless ``native`` is
    False, else in Python. A state that leaves the doubles comes back as NaN on either path (where
    Python's ``math`` raises, e.g. ``sin(inf)``, the C library returns NaN)."""
    s = [float(v) for v in s]
    params = derivative_params(T, tau, p, force, torque, mass, inertia)
    lib = native_rk4.load() if native else None
    if lib is not None:
        return lib.rk4(params, s, dt, n)
    try:
        return rk4(derivative_of(params), s, dt, n)
    except (ValueError, ZeroDivisionError, OverflowError):   # sin(inf), a zero inertia: as the C code
        return (math.nan,) * 12


def measured_paper_state(pos, quat, vel, body_rates) -> np.ndarray:
    """Paper state from what the pose and twist messages carry (docs/model.md §8.3): position,
    orientation quaternion (x, y, z, w), world velocity and body rates."""
    phi, theta, psi = euler_from_quaternion(*quat)
    dphi, dtheta, dpsi = body_to_euler_rates(phi, theta, body_rates)
    return np.array([pos[0], vel[0], pos[1], vel[1], pos[2], vel[2], phi, dphi, theta, dtheta, psi, dpsi])


def plant_to_paper(s) -> np.ndarray:
    """Plant state -> paper state (Euler rates from body rates)."""
    x, y, z, vx, vy, vz, phi, theta, psi, wx, wy, wz = s
    dphi, dtheta, dpsi = body_to_euler_rates(phi, theta, (wx, wy, wz))
    return np.array([x, vx, y, vy, z, vz, phi, dphi, theta, dtheta, psi, dpsi], dtype=float)


def paper_to_plant(x) -> tuple:
    """Paper state -> plant state (body rates from Euler rates)."""
    x = np.asarray(x, dtype=float)
    om = euler_rates_to_body(x[PHI], x[THETA], (x[PHID], x[THETAD], x[PSID]))
    return (x[X], x[Y], x[Z], x[XD], x[YD], x[ZD], x[PHI], x[THETA], x[PSI], om[0], om[1], om[2])


def controller_model(x, u, p: QuadParams) -> np.ndarray:
    """The controllers' model, docs/model.md §3 (paper eqs. 7, 32, 33 corrected), numpy version."""
    _, xd, _, yd, _, zd, phi, phid, theta, thetad, psi, psid = x
    T, tx, ty, tz = u
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([
        xd, (cf * st * cp + sf * sp) * T / p.m - p.kx / p.m * xd,
        yd, (cf * st * sp - sf * cp) * T / p.m - p.ky / p.m * yd,
        zd, cf * ct * T / p.m - p.g - p.kz / p.m * zd,
        phid, (p.Iy - p.Iz) / p.Ix * thetad * psid + tx / p.Ix,
        thetad, (p.Iz - p.Ix) / p.Iy * phid * psid + ty / p.Iy,
        psid, (p.Ix - p.Iy) / p.Iz * phid * thetad + tz / p.Iz,
    ])


class Plant:
    """Truth simulator: ZOH input over one control period, RK4 substeps, rotor clipping.

    ``step(u_cmd, ...)`` returns the applied (post-saturation) wrench. ``actuators``: an actuator
    model (``core.actuators.ActuatorModel``: delay, rotor lag) between the command and the rigid
    body; None: the paper's ideal rotors (the mixer alone).
    """

    def __init__(self, params: QuadParams, dt: float = 0.01, substeps: int = 10, state=None, actuators=None):
        if substeps < 1:
            raise ValueError(f'substeps must be >= 1, got {substeps}')
        self.p = params
        self.dt = dt
        self.substeps = substeps
        self.mixer = RotorMixer(params)
        self.actuators = actuators
        self.s = tuple(float(v) for v in (state if state is not None else np.zeros(12)))
        self.t = 0.0
        self.k = 0
        self.native = True   # the substeps in C where they are built (bit for bit the Python code)

    @property
    def paper_state(self) -> np.ndarray:
        return plant_to_paper(self.s)

    @property
    def measured_state(self) -> np.ndarray:
        """The paper state as the controller receives it over /quad/pose and /quad/twist: the
        attitude through its quaternion (so angles are in their canonical range, phi and psi in
        (-pi, pi], theta in [-pi/2, pi/2]) and the Euler rates from the body rates at those angles."""
        s = self.s
        return measured_paper_state(s[0:3], quaternion_from_euler(s[6], s[7], s[8]), s[3:6], s[9:12])

    def set_paper_state(self, x) -> None:
        self.s = tuple(float(v) for v in paper_to_plant(x))

    def step(self, u_cmd, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0), mass=None, inertia=None,
             input_disturbance=None, disturbance_after_mixer: bool = False) -> np.ndarray:
        """Advance one control period; returns the applied wrench.

        ``input_disturbance`` (case 3's ``du``) is added to the command before the rotor mixer by
        default, so the rotors realise ``u + du`` within their speed limits; with
        ``disturbance_after_mixer`` it is added to the rotors' wrench instead (an external wrench
        the rotors cannot bound).
        """
        u_cmd = np.asarray(u_cmd, dtype=float)
        before = input_disturbance is not None and not disturbance_after_mixer
        if self.actuators is not None:   # the disturbance joins the delayed command at the mixer
            applied = self.actuators.step(u_cmd, input_disturbance if before else None)
        else:
            applied = self.mixer.apply(u_cmd + np.asarray(input_disturbance, dtype=float) if before else u_cmd)
        if input_disturbance is not None and disturbance_after_mixer:
            applied = applied + np.asarray(input_disturbance, dtype=float)
        T, tau = float(applied[0]), (float(applied[1]), float(applied[2]), float(applied[3]))
        force = tuple(float(v) for v in force)
        torque = tuple(float(v) for v in torque)
        s = integrate(self.s, self.dt / self.substeps, self.substeps, T, tau, self.p, force, torque, mass, inertia,
                      native=self.native)
        # a finite sum means every term is finite (a NaN or inf makes it NaN or inf); only a sum
        # that overflowed from finite terms needs the look at each value
        if not math.isfinite(sum(s)) and not all(math.isfinite(v) for v in s):
            raise FloatingPointError(f'plant state became non-finite at t={self.t + self.dt:.3f} s')
        self.s = s
        self.k += 1
        self.t = self.k * self.dt
        return applied
