"""The reference over the horizon (docs/mpc.md, "Formulation"): states from the trajectory preview,
roll/pitch from the flatness of the reference acceleration, ``u_ref`` the thrust that realises it.

Built as CasADi expressions of the preview so that the whole step's parameter vector comes out of one
compiled function call. ``canonical_euler`` puts the measured attitude into the OCP's angle box.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from quad_psmc.core.model import QuadParams, wrap_angle
from quad_psmc.core.state import PHI, PSI, THETA, THETAD
from quad_psmc.controllers.ocp.dynamics import NU

TWO_PI = 2 * math.pi


def canonical_euler(x) -> np.ndarray:
    """The same attitude with ``phi, psi`` in [-pi, pi) and ``|theta| <= pi/2``.

    The plant integrates Euler angles without wrapping: after a full roll ``phi = -2 pi`` is level
    but lies outside the OCP's angle box (the problem would stay infeasible). ZYX angles
    ``(phi, theta, psi)`` and ``(phi + pi, pi - theta, psi + pi)`` are one rotation (pitch rate
    changes sign).
    """
    x = np.array(x, dtype=float)
    phi, theta, psi = wrap_angle(float(x[PHI])), wrap_angle(float(x[THETA])), wrap_angle(float(x[PSI]))
    if abs(theta) > math.pi / 2:
        phi, theta, psi = wrap_angle(phi + math.pi), wrap_angle(math.pi - theta), wrap_angle(psi + math.pi)
        x[THETAD] = -x[THETAD]
    x[PHI], x[THETA], x[PSI] = phi, theta, psi
    return x


def flatness_attitude_sx(acc, yaw, g: float):
    """Roll, pitch and ``|V|`` realising the reference acceleration ``acc`` (n, 3) for the yaw (n, 1).

    ``V = a + g e_z`` (``V_3`` floored at 1e-3: never a downward thrust);
    ``phi = asin((V1 s_psi - V2 c_psi)/|V|)``, ``theta = atan2(V1 c_psi + V2 s_psi, V3)`` (the same
    eq. 17-19 reading as DSMC). Row-wise on CasADi matrices.
    """
    v1, v2, v3 = acc[:, 0], acc[:, 1], ca.fmax(acc[:, 2] + g, 1e-3)
    nv = ca.sqrt(v1 ** 2 + v2 ** 2 + v3 ** 2)
    c, s = ca.cos(yaw), ca.sin(yaw)
    phi = ca.asin(ca.fmin(ca.fmax((v1 * s - v2 * c) / nv, -1.0), 1.0))
    theta = ca.atan2(v1 * c + v2 * s, v3)
    return phi, theta, nv


def flatness_attitude(acc, yaw, g: float):
    """``flatness_attitude_sx`` evaluated on numbers: (phi, theta, |V|) as arrays, one per row."""
    acc = np.atleast_2d(np.asarray(acc, dtype=float))
    yaw = np.atleast_1d(np.asarray(yaw, dtype=float)).reshape(-1, 1)
    a, y = ca.SX.sym('a', *acc.shape), ca.SX.sym('y', yaw.shape[0])
    f = ca.Function('flatness', [a, y], list(flatness_attitude_sx(a, y, g)))
    return tuple(np.asarray(v, dtype=float).ravel() for v in f(acc, yaw))


def _central_differences(v, h: float):
    """``np.gradient(v, h)`` on a column: central inside, one-sided at both ends."""
    n = v.shape[0]
    inner = [(v[j + 1] - v[j - 1]) / (2 * h) for j in range(1, n - 1)]
    return ca.vertcat((v[1] - v[0]) / h, *inner, (v[n - 1] - v[n - 2]) / h)


@dataclass
class PreviewSX:
    """Symbols of one preview (N+1 rows): pos/vel/acc (N+1, 3), yaw/yaw_rate (N+1, 1)."""

    pos: ca.SX
    vel: ca.SX
    acc: ca.SX
    yaw: ca.SX
    yaw_rate: ca.SX

    #: columns of pos, vel, acc, yaw, yaw_rate
    COLUMNS = (3, 3, 3, 1, 1)

    @classmethod
    def from_vector(cls, v, n: int) -> PreviewSX:
        """The preview packed row-major array by array: ``[pos (n*3), vel, acc, yaw (n), yaw_rate]``."""
        parts, o = [], 0
        for c in cls.COLUMNS:
            parts.append(ca.reshape(v[o:o + c * n], c, n).T)
            o += c * n
        return cls(*parts)

    @classmethod
    def size(cls, n: int) -> int:
        return sum(cls.COLUMNS) * n

    @staticmethod
    def views(buf: np.ndarray, n: int) -> list:
        """Writable views of a packed preview vector, shaped like the Preview's arrays."""
        out, o = [], 0
        for c in PreviewSX.COLUMNS:
            out.append(buf[o:o + c * n].reshape(n, c) if c > 1 else buf[o:o + n])
            o += c * n
        return out


def horizon_reference_sx(ref: PreviewSX, psi0, h: float, p: QuadParams, feedforward, rates):
    """State reference r (N+1, 12), u_ref (N+1, 4) and the attitude reference of row 0 (3).

    The yaw reference is unwrapped to the branch nearest the measured (wrapped) yaw ``psi0`` so the
    yaw error is the short way round. ``feedforward`` (1: flatness, 0: ``attitude_ref: level``)
    scales roll/pitch in the state reference (the reported attitude stays the flatness one);
    ``rates`` (1: ``diff``, 0: ``zero``) their rates, central differences over the horizon.
    """
    phi, theta, nv = flatness_attitude_sx(ref.acc, ref.yaw, p.g)
    att0 = ca.vertcat(phi[0], theta[0], ref.yaw[0])
    a = ref.yaw - psi0 + math.pi
    yaw = psi0 + a - TWO_PI * ca.floor(a / TWO_PI) - math.pi
    phi, theta = feedforward * phi, feedforward * theta
    dphi, dtheta = rates * _central_differences(phi, h), rates * _central_differences(theta, h)
    pos, vel = ref.pos, ref.vel
    r = ca.horzcat(pos[:, 0], vel[:, 0], pos[:, 1], vel[:, 1], pos[:, 2], vel[:, 2],
                   phi, dphi, theta, dtheta, yaw, ref.yaw_rate)
    u_ref = ca.horzcat(p.m * nv, ca.SX.zeros(nv.shape[0], NU - 1))
    return r, u_ref, att0
