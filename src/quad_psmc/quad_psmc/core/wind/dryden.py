"""Discrete Dryden turbulence, MIL-F-8785C low-altitude form (docs/model.md §5). No ROS here.

Six gust components are produced: linear ``u, v, w`` (m/s) and angular ``p, q, r`` (rad/s).
Each is white noise shaped by the MIL-F-8785C transfer functions, realised as one 8-state linear
system driven by four independent unit white noises (u, v, w, p); ``q`` is derived from the
``w`` filter and ``r`` from the ``v`` filter, so their correlations are the ones the spec implies.
The system is discretised *exactly* (matrix exponential for the transition, Van Loan for the
noise covariance), so the sampled sequence has exactly the continuous process' statistics: the
stationary variance equals the analytic one for every ``dt`` and the PSD is the analytic one
(plus the usual aliasing near Nyquist). See docs/wind.md for equations, defaults and checks.

Units at the API are SI (altitude in m, speeds in m/s, span in m, time in s); the MIL-F-8785C
altitude formulas are evaluated in feet internally and the scale lengths converted back to m.

Usage::

    wind = DrydenWind(DrydenParams(w20='moderate', t_on=10.0, t_off=30.0, seed=1))
    g = wind.step()   # [u_E, v_N, w_U, p, q, r] at wind.t, then t += dt

Analytic spectra: ``quad_psmc.core.wind.spectra``; samples and statistics from the shell:
``ros2 run quad_psmc dryden --duration 600 --seed 1 --w20 moderate --out FILE``.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

FT = 0.3048  #: metres per foot
KT = 1852.0 / 3600.0  #: m/s per knot
H_MIN_FT = 10.0  #: MIL-F-8785C low-altitude model is used from 10 ft up (clip below)

#: W20 (wind speed at 20 ft) presets of MIL-F-8785C, in m/s.
W20_PRESETS = {'light': 15.0 * KT, 'moderate': 30.0 * KT, 'severe': 45.0 * KT}

#: Output column names of step()/sample() (world ENU linear gust, then gust angular rates).
COLUMNS = ('u_E', 'v_N', 'w_U', 'p', 'q', 'r')
#: Component names of raw_sample() (gust axes: u along the mean wind, v left, w up).
COMPONENTS = ('u', 'v', 'w', 'p', 'q', 'r')

_CHUNK = 256  # steps computed per refill of the internal buffer (fixed: keeps runs reproducible)


def _resolve_w20(value, key: str = 'w20') -> float:
    """W20 in m/s from a preset name or a number >= 0."""
    allowed = "'light', 'moderate', 'severe' or a number >= 0 (m/s)"
    if isinstance(value, str):
        name = value.strip().lower()
        if name in W20_PRESETS:
            return W20_PRESETS[name]
        try:
            value = float(name)
        except ValueError:
            raise ValueError(f"{key}: unknown preset {value!r}; allowed: {allowed}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{key}: expected {allowed}, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value < 0.0:
        raise ValueError(f"{key}: must be finite and >= 0 (m/s) or a preset ({allowed}), got {value!r}")
    return value


def _h_ft(altitude_m: float) -> float:
    return max(float(altitude_m) / FT, H_MIN_FT)


def dryden_scales(altitude_m: float) -> dict:
    """Turbulence scale lengths (m) at an altitude (m): ``{'L_u', 'L_v', 'L_w', 'h_ft'}``.

    ``h`` is in ft and clipped to >= 10 ft; ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``.
    """
    h = _h_ft(altitude_m)
    luv_ft = h / (0.177 + 0.000823 * h) ** 1.2
    return {'L_u': luv_ft * FT, 'L_v': luv_ft * FT, 'L_w': h * FT, 'h_ft': h}


def dryden_sigmas(altitude_m: float, w20) -> dict:
    """Turbulence intensities (m/s): ``{'sigma_u', 'sigma_v', 'sigma_w'}``.

    ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4`` (h in ft,
    clipped to >= 10 ft). ``w20`` is in m/s or one of 'light', 'moderate', 'severe'.
    """
    h = _h_ft(altitude_m)
    sw = 0.1 * _resolve_w20(w20)
    suv = sw / (0.177 + 0.000823 * h) ** 0.4
    return {'sigma_u': suv, 'sigma_v': suv, 'sigma_w': sw}


@dataclass(frozen=True)
class DrydenParams:
    """Parameters of the Dryden wind (SI units). ``w20`` may be given as a preset name.

    altitude_m: height above ground (m); the model clips it to >= 10 ft (3.048 m).
    w20: wind speed at 20 ft (m/s) or 'light' (15 kt), 'moderate' (30 kt), 'severe' (45 kt).
    airspeed: nominal airspeed V (m/s) of the frozen-turbulence model (fixed for the run);
        the filters use ``V = max(airspeed, v_min)``.
    v_min: lower bound on V (m/s) so that hover (V ~ 0) keeps finite time constants.
    span: b of the angular-gust filters (m); 2 l = 0.5 m for the paper's quadrotor.
    dt: sample time (s).
    mean_speed, mean_direction_deg: horizontal mean wind (m/s) blowing *towards* the direction
        measured from world +x (East) counter-clockwise (towards +y, North). The gust axes are
        aligned with it: u along it, v to its left, w up.
    t_on, t_off: gust window (s); the envelope is 0 outside, 1 inside, ramps inside the window.
        ``t_off = inf`` means never off.
    ramp_time: duration (s) of each ramp (clipped to half the window).
    ramp_shape: 'smooth' (smoothstep 3x^2 - 2x^3, C1) or 'linear'.
    mean_always: if True the mean wind is added at all times; if False (default) it is scaled by
        the same envelope as the gusts (the whole wind event switches on in the window).
    seed: integer >= 0 for numpy Generator(PCG64(seed)).
    """

    altitude_m: float = 2.0
    w20: float = W20_PRESETS['light']
    airspeed: float = 2.0
    v_min: float = 1.0
    span: float = 0.5
    dt: float = 0.01
    mean_speed: float = 0.0
    mean_direction_deg: float = 0.0
    t_on: float = 0.0
    t_off: float = math.inf
    ramp_time: float = 1.0
    ramp_shape: str = 'smooth'
    mean_always: bool = False
    seed: int = 0

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, 'w20', _resolve_w20(self.w20))
        for key in ('altitude_m', 'airspeed', 'v_min', 'span', 'dt', 'mean_speed', 'mean_direction_deg',
                    't_on', 't_off', 'ramp_time'):
            val = getattr(self, key)
            if key == 't_off' and val is None:
                val = math.inf
            if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
                raise ValueError(f"{key}: expected a number, got {val!r}")
            val = float(val)
            if math.isnan(val) or (math.isinf(val) and not (key == 't_off' and val > 0)):
                what = 'a finite number or inf' if key == 't_off' else 'a finite number'
                raise ValueError(f"{key}: must be {what}, got {val!r}")
            set_(self, key, val)
        for key in ('v_min', 'span', 'dt'):
            if getattr(self, key) <= 0.0:
                raise ValueError(f"{key}: must be > 0, got {getattr(self, key)!r}")
        for key in ('altitude_m', 'airspeed', 'mean_speed', 't_on', 'ramp_time'):
            if getattr(self, key) < 0.0:
                raise ValueError(f"{key}: must be >= 0, got {getattr(self, key)!r}")
        if not self.t_off > self.t_on:
            raise ValueError(f"t_off: must be > t_on ({self.t_on!r}), got {self.t_off!r}")
        if self.ramp_shape not in ('smooth', 'linear'):
            raise ValueError(f"ramp_shape: allowed 'smooth' or 'linear', got {self.ramp_shape!r}")
        if not isinstance(self.mean_always, (bool, np.bool_)):
            raise ValueError(f"mean_always: expected true or false, got {self.mean_always!r}")
        set_(self, 'mean_always', bool(self.mean_always))
        seed = self.seed
        if isinstance(seed, (float, np.floating)) and float(seed).is_integer():
            seed = int(seed)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed: expected an integer >= 0, got {self.seed!r}")
        set_(self, 'seed', int(seed))

    @property
    def V(self) -> float:
        """Airspeed used by the filters: ``max(airspeed, v_min)`` (m/s)."""
        return max(self.airspeed, self.v_min)

    @classmethod
    def keys(cls) -> tuple:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, d: Mapping | None) -> DrydenParams:
        """Build from a mapping (e.g. a YAML block); ValueError with a one-line message if bad."""
        if d is None:
            d = {}
        if not isinstance(d, Mapping):
            raise ValueError(f"Dryden params: expected a mapping, got {type(d).__name__}")
        allowed = cls.keys()
        for key in d:
            if key not in allowed:
                raise ValueError(f"unknown key {key!r} in Dryden params; allowed: {', '.join(allowed)}")
        return cls(**dict(d))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# --------------------------------------------------------------------------------------------
# Continuous model
# --------------------------------------------------------------------------------------------
# State x = [xu, xv1, xv2, xw1, xw2, xp, zq, zr], noise n = [nu, nv, nw, np] (unit intensity).
#   u : H_u = K_u / (1 + T_u s)                               -> xu
#   v : H_v = K_v (1 + sqrt3 T_v s) / (1 + T_v s)^2            -> two cascaded lags xv1, xv2,
#       v = K_v (sqrt3 xv1 + (1 - sqrt3) xv2)  (partial fractions)
#   w : like v with T_w, K_w                                   -> xw1, xw2
#   p : H_p = K_p / (1 + T_p s)                                -> xp
#   q : H_q = -(s/V) / (1 + T_q s) H_w = -(w - zq) / (V T_q),  zq' = (w - zq) / T_q
#   r : H_r = +(s/V) / (1 + T_r s) H_v = +(v - zr) / (V T_r),  zr' = (v - zr) / T_r
# MIL-F-8785C PSDs are one-sided in omega (sigma^2 = int_0^inf Phi d omega). With white noise of
# unit intensity (E n(t) n(s) = delta(t - s)) the one-sided PSD of H n is |H|^2 / pi, so every
# input matrix carries sqrt(pi).

_S3 = math.sqrt(3.0)


def filter_constants(p: DrydenParams) -> dict:
    """The shaping filters' constants (scales, intensities, time constants) of ``p`` (docs/model.md §5)."""
    V = p.V
    sc = dryden_scales(p.altitude_m)
    sg = dryden_sigmas(p.altitude_m, p.w20)
    Lu, Lv, Lw = sc['L_u'], sc['L_v'], sc['L_w']
    su, sv, sw = sg['sigma_u'], sg['sigma_v'], sg['sigma_w']
    b = p.span
    return {
        'V': V, 'L_u': Lu, 'L_v': Lv, 'L_w': Lw, 'sigma_u': su, 'sigma_v': sv, 'sigma_w': sw,
        'T_u': Lu / V, 'T_v': Lv / V, 'T_w': Lw / V,
        'T_p': 4.0 * b / (math.pi * V), 'T_q': 4.0 * b / (math.pi * V), 'T_r': 3.0 * b / (math.pi * V),
        'K_u': su * math.sqrt(2.0 * Lu / (math.pi * V)),
        'K_v': sv * math.sqrt(Lv / (math.pi * V)),
        'K_w': sw * math.sqrt(Lw / (math.pi * V)),
        'K_p': sw * math.sqrt(0.8 / V) * (math.pi / (4.0 * b)) ** (1.0 / 6.0) / Lw ** (1.0 / 3.0),
    }


def continuous_model(p: DrydenParams):
    """(A, B, C, consts): 8-state continuous model, 4 unit-intensity noises, 6 outputs u..r."""
    k = filter_constants(p)
    V = k['V']
    A = np.zeros((8, 8))
    B = np.zeros((8, 4))
    C = np.zeros((6, 8))
    sp = math.sqrt(math.pi)
    # u
    A[0, 0] = -1.0 / k['T_u']
    B[0, 0] = sp / k['T_u']
    C[0, 0] = k['K_u']
    # v (states 1, 2) and w (states 3, 4): cascaded lags
    for i0, T, K, row, col in ((1, k['T_v'], k['K_v'], 1, 1), (3, k['T_w'], k['K_w'], 2, 2)):
        A[i0, i0] = -1.0 / T
        A[i0 + 1, i0] = 1.0 / T
        A[i0 + 1, i0 + 1] = -1.0 / T
        B[i0, col] = sp / T
        C[row, i0] = K * _S3
        C[row, i0 + 1] = K * (1.0 - _S3)
    # p
    A[5, 5] = -1.0 / k['T_p']
    B[5, 3] = sp / k['T_p']
    C[3, 5] = k['K_p']
    # q from w: zq' = (w - zq)/T_q, q = -(w - zq)/(V T_q)
    Tq = k['T_q']
    A[6, :] += C[2, :] / Tq
    A[6, 6] -= 1.0 / Tq
    C[4, :] = -C[2, :] / (V * Tq)
    C[4, 6] += 1.0 / (V * Tq)
    # r from v: zr' = (v - zr)/T_r, r = +(v - zr)/(V T_r)
    Tr = k['T_r']
    A[7, :] += C[1, :] / Tr
    A[7, 7] -= 1.0 / Tr
    C[5, :] = C[1, :] / (V * Tr)
    C[5, 7] -= 1.0 / (V * Tr)
    return A, B, C, k


def _psd_sqrt(P: np.ndarray) -> np.ndarray:
    """A square root L with L L^T = P for a symmetric positive (semi)definite P."""
    P = 0.5 * (P + P.T)
    try:
        return np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        lam, U = np.linalg.eigh(P)
        return U * np.sqrt(np.clip(lam, 0.0, None))


_MODEL_KEYS = ('altitude_m', 'w20', 'airspeed', 'v_min', 'span', 'dt')


@lru_cache(maxsize=64)
def _discrete(p_key: tuple):
    import scipy.linalg   # only when a gust model is built: importing SciPy costs more than a short run's start-up
    p = DrydenParams(**dict(p_key))
    A, B, C, k = continuous_model(p)
    n = A.shape[0]
    dt = p.dt
    Phi = scipy.linalg.expm(A * dt)
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)  # A P + P A^T + B B^T = 0
    P = 0.5 * (P + P.T)
    # Qd = int_0^dt e^{A s} B B^T e^{A^T s} ds. Van Loan (accurate for small dt) while the fastest
    # pole times dt is moderate; beyond that exp(-A dt) overflows its accuracy and the equivalent
    # identity Qd = P - Phi P Phi^T (exact for the stable LTI system) is used instead.
    if np.abs(np.diag(A)).max() * dt <= 10.0:
        # expm([[-A, B B^T], [0, A^T]] dt) = [[., F12], [0, F22]], F22 = Phi^T, Qd = Phi F12.
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n] = -A
        M[:n, n:] = B @ B.T
        M[n:, n:] = A.T
        F = scipy.linalg.expm(M * dt)
        Qd = Phi @ F[:n, n:]
    else:
        Qd = P - Phi @ P @ Phi.T
    Qd = 0.5 * (Qd + Qd.T)
    for arr in (Phi, Qd, P, C):
        arr.setflags(write=False)
    Lq = _psd_sqrt(Qd)
    L0 = _psd_sqrt(P)
    Lq.setflags(write=False)
    L0.setflags(write=False)
    return Phi, Qd, Lq, P, L0, C, k


def discrete_model(p: DrydenParams):
    """(Phi, Qd, P, C): exact discretisation x[k+1] = Phi x[k] + w[k], cov(w) = Qd, y = C x;
    P is the stationary (continuous Lyapunov) state covariance, and P = Phi P Phi^T + Qd."""
    Phi, Qd, _, P, _, C, _ = _discrete(_key(p))
    return Phi, Qd, P, C


def _key(p: DrydenParams) -> tuple:
    """Cache key: only the fields the filter matrices depend on (not seed, window, mean wind)."""
    return tuple((k, getattr(p, k)) for k in _MODEL_KEYS)


def analytic_variance(component: str, params: DrydenParams | None = None) -> float:
    """Stationary variance of a raw component ('u','v','w' in (m/s)^2, 'p','q','r' in (rad/s)^2).

    Computed from the continuous Lyapunov equation ``A P + P A^T + B B^T = 0`` of the cascaded
    filters (for u, v, w this equals sigma^2 exactly; for p it equals the closed form
    ``sigma_w^2 0.8 (pi/(4b))^(1/3) L_w^(-2/3) pi^2/(8b)``).
    """
    p = params if params is not None else DrydenParams()
    i = component_index(component)
    _, _, _, P, _, C, _ = _discrete(_key(p))
    return float(C[i] @ P @ C[i])


def component_index(component: str) -> int:
    """The index of a gust component name (u, v, w, p, q, r); one-line ValueError if unknown."""
    try:
        return COMPONENTS.index(component)
    except ValueError:
        raise ValueError(f"component: allowed {', '.join(COMPONENTS)}, got {component!r}") from None


# --------------------------------------------------------------------------------------------
# Generator
# --------------------------------------------------------------------------------------------
class DrydenWind:
    """Seeded discrete Dryden gust generator.

    ``step()`` returns ``[u_E, v_N, w_U, p, q, r]`` at time ``t`` and then advances ``t`` by dt.
    Linear gusts are in world ENU (gust axes rotated by the mean-wind direction) and include the
    mean wind; angular rates are in the gust axes (p about the along-wind axis, q about the
    lateral (left) axis, r about up). Everything is multiplied by the window envelope
    (the mean wind only if ``mean_always`` is False).
    """

    def __init__(self, params: DrydenParams | None = None):
        self.params = params if params is not None else DrydenParams()
        p = self.params
        self._Phi, self._Qd, self._Lq, self._P, self._L0, self._C, consts = _discrete(_key(p))
        self.consts = dict(consts)  #: filter constants (V, L_*, sigma_*, T_*, K_*), SI units
        self._PhiT = np.ascontiguousarray(self._Phi.T)
        self._LqT = np.ascontiguousarray(self._Lq.T)
        c = math.cos(math.radians(p.mean_direction_deg))
        s = math.sin(math.radians(p.mean_direction_deg))
        R6 = np.eye(6)
        R6[:2, :2] = [[c, -s], [s, c]]
        self._CwT = np.ascontiguousarray((R6 @ self._C).T)
        self._CT = np.ascontiguousarray(self._C.T)
        self._mean = np.array([p.mean_speed * c, p.mean_speed * s, 0.0, 0.0, 0.0, 0.0])
        self._dt = p.dt
        self._t_on, self._t_off = p.t_on, p.t_off
        self._ramp = min(p.ramp_time, 0.5 * (p.t_off - p.t_on))
        self._smooth = p.ramp_shape == 'smooth'
        self._mean_always = p.mean_always
        self.reset()

    # -- bookkeeping --------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to t = 0 with the same seed: the same sequence is produced again."""
        self._rng = np.random.Generator(np.random.PCG64(self.params.seed))
        self._x = self._L0 @ self._rng.standard_normal(8)  # stationary start
        self._k = 0
        self._buf0 = 0
        self._raw = np.empty((0, 6))
        self._world = np.empty((0, 6))

    @property
    def t(self) -> float:
        """Time (s) of the sample the next step() returns."""
        return self._k * self._dt

    @property
    def sigmas(self) -> dict:
        return {c: math.sqrt(analytic_variance(c, self.params)) for c in COMPONENTS}

    def _refill(self) -> None:
        """Compute the next _CHUNK states (chunk boundaries are fixed multiples of _CHUNK)."""
        n = _CHUNK
        noise = self._rng.standard_normal((n, 8)) @ self._LqT
        X = np.empty((n, 8))
        x = self._x
        PhiT = self._PhiT
        for i in range(n):
            X[i] = x
            x = x @ PhiT + noise[i]
        self._x = x
        self._buf0 += self._raw.shape[0]
        self._raw = X @ self._CT
        self._world = X @ self._CwT

    def envelope(self, t: float) -> float:
        """Gain envelope: 0 outside [t_on, t_off], 1 inside, ramps of ramp_time inside the window."""
        if t < self._t_on or t > self._t_off:
            return 0.0
        r = self._ramp
        if r <= 0.0:
            return 1.0
        x = min((t - self._t_on) / r, (self._t_off - t) / r)
        if x >= 1.0:
            return 1.0
        if self._smooth:
            return x * x * (3.0 - 2.0 * x)
        return x

    # -- outputs ------------------------------------------------------------------------------
    def step(self) -> np.ndarray:
        """[u_E, v_N, w_U, p, q, r] at time t (then t += dt)."""
        j = self._k - self._buf0
        if j >= self._raw.shape[0]:
            self._refill()
            j = 0
        e = self.envelope(self._k * self._dt)
        self._k += 1
        if self._mean_always:
            return e * self._world[j] + self._mean
        return e * self._world[j] + e * self._mean

    def _take(self, n: int, which: str) -> tuple:
        n = int(n)
        if n < 0:
            raise ValueError(f"n: must be >= 0, got {n}")
        out = np.empty((n, 6))
        k0 = self._k
        i = 0
        while i < n:
            j = self._k - self._buf0
            if j >= self._raw.shape[0]:
                self._refill()
                j = 0
            m = min(n - i, self._raw.shape[0] - j)
            out[i:i + m] = (self._world if which == 'world' else self._raw)[j:j + m]
            self._k += m
            i += m
        return out, k0

    def sample(self, n: int) -> np.ndarray:
        """(n, 6) array: exactly the next n results of step() (bit for bit)."""
        Y, k0 = self._take(n, 'world')
        dt = self._dt
        env = np.array([self.envelope(k * dt) for k in range(k0, k0 + len(Y))]).reshape(-1, 1)
        if self._mean_always:
            return env * Y + self._mean
        return env * Y + env * self._mean

    def raw_sample(self, n: int) -> np.ndarray:
        """(n, 6) stationary, un-enveloped, un-rotated (u, v, w, p, q, r) in gust axes, no mean.

        Advances the generator like sample(n): after reset(), ``raw_sample(n)`` and ``sample(n)``
        are the same realisation (sample = envelope * rotate(raw) + mean).
        """
        return self._take(n, 'raw')[0]
