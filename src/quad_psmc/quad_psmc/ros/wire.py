"""The contract's messages as the nodes publish and take them: serialized bytes of the project's
one CDR codec (``io/cdr.py``), built from and turned into the nodes' values.

The nodes publish ``bytes`` and subscribe with ``raw=True``: no rclpy message object is built,
converted or taken apart on the per-step path (rclpy's Python <-> C conversion of a PoseStamped
costs more than everything else the plant does in a step). The values are the same doubles rclpy
would carry, so a bag recorded from these bytes reads exactly as before (rclpy leaves padding
bytes uninitialised, the codec zeroes them). No rclpy import: tested without a ROS graph.
"""
from __future__ import annotations

import struct

import numpy as np

from quad_psmc.core.model import body_to_euler_rates, euler_from_quaternion, quaternion_from_euler
from quad_psmc.core.reference import Preview
from quad_psmc.io.cdr import (  # noqa: F401 - the codec's messages, as the nodes use them
    LE, ODOM, POSE, TWIST, U32, VECTOR3, WRENCH, CdrError, OdometryCodec, Stamped, align, cdr_string, diagnostics,
    endian, fmt, split_ns, stamp_ns, string)
from quad_psmc.io.topics import CTRL_STATUS_UNCHANGED, PREVIEW_FIELDS

#: the contract's rosgraph_msgs/Clock
CLOCK = struct.Struct('<4siI')



# --- the contract's conversions -------------------------------------------------------------------
def clock(ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return CLOCK.pack(LE, *split_ns(ns))


def pose(ns: int, pos, euler) -> bytes:
    """PoseStamped from a position and ZYX Euler angles (as ``messages.make_pose``)."""
    q = quaternion_from_euler(float(euler[0]), float(euler[1]), float(euler[2]))
    return POSE.encode(ns, (float(pos[0]), float(pos[1]), float(pos[2]), *q))


def twist(ns: int, linear, angular) -> bytes:
    return TWIST.encode(ns, (float(linear[0]), float(linear[1]), float(linear[2]),
                             float(angular[0]), float(angular[1]), float(angular[2])))


def wrench(ns: int, u) -> bytes:
    """WrenchStamped of a command [T, tau_x, tau_y, tau_z]: force.z = T, torque = tau."""
    return WRENCH.encode(ns, (0.0, 0.0, float(u[0]), float(u[1]), float(u[2]), float(u[3])))


def wrench_u(data) -> tuple[int, np.ndarray]:
    """(stamp ns, [T, tau_x, tau_y, tau_z]) of a serialized WrenchStamped."""
    ns, w = WRENCH.decode(data)
    return ns, np.array([w[2], w[3], w[4], w[5]])


def vector3(ns: int, v) -> bytes:
    return VECTOR3.encode(ns, (float(v[0]), float(v[1]), float(v[2])))


def paper_state(pose_values, twist_values) -> np.ndarray:
    """Paper state (docs/model.md §1) from a pose's 7 and a twist's 6 doubles (body rates -> Euler rates);
    the same arithmetic as ``messages.state_from_msgs``."""
    px, py, pz, qx, qy, qz, qw = pose_values
    vx, vy, vz, wx, wy, wz = twist_values
    phi, theta, psi = euler_from_quaternion(qx, qy, qz, qw)
    dphi, dtheta, dpsi = body_to_euler_rates(phi, theta, (wx, wy, wz))
    return np.array([px, vx, py, vy, pz, vz, phi, dphi, theta, dtheta, psi, dpsi])


# --- preview (std_msgs/Float64MultiArray, rows of PREVIEW_FIELDS) ------------------------------------
_NF = len(PREVIEW_FIELDS)


class PreviewCodec:
    """A Preview of ``n`` rows as a labelled (n x 12) Float64MultiArray (``messages.make_preview``):
    the layout is encoded once, each message is that prefix and the rows' bytes."""

    def __init__(self, n: int):
        buf = bytearray(LE)
        buf += struct.pack('<I', 2)
        for label, size, stride in (('sample', n, n * _NF), (' '.join(PREVIEW_FIELDS), _NF, _NF)):
            cdr_string(buf, label)
            align(buf, 4)
            buf += struct.pack('<II', size, stride)
        buf += struct.pack('<II', 0, n * _NF)             # data_offset, len(data)
        align(buf, 8)                                    # the doubles are 8-aligned
        self.n = n
        self._prefix = bytes(buf)

    def encode(self, ref: Preview) -> bytes:
        if len(ref) != self.n:
            raise ValueError(f'preview of {len(ref)} rows, codec for {self.n}')
        rows = np.column_stack([ref.t, ref.pos, ref.vel, ref.acc, ref.yaw, ref.yaw_rate])
        return self._prefix + rows.astype('<f8', copy=False).tobytes()


def preview_from_bytes(data) -> Preview:
    """A Preview from a serialized Float64MultiArray of PREVIEW_FIELDS rows (any layout labels)."""
    e = endian(data)
    u32 = U32[e].unpack_from
    size = len(data)
    (ndim,) = u32(data, 4)
    off = 4
    if ndim > 16:
        raise CdrError('implausible number of dimensions')
    for _ in range(ndim):
        (n,) = u32(data, 4 + off)
        off += 4 + n
        off = (off + 3) & ~3
        off += 8                                          # size, stride
    off += 4                                              # data_offset
    (count,) = u32(data, 4 + off)
    off = (off + 4 + 7) & ~7
    if 4 + off + 8 * count > size or count % _NF:
        raise CdrError(f'preview of {count} doubles in {size} bytes')
    a = np.frombuffer(data, dtype=e + 'f8', count=count, offset=4 + off).reshape(-1, _NF).astype(float)
    return Preview(a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7:10], a[:, 10], a[:, 11], rows=a)


# --- diagnostics (diagnostic_msgs/DiagnosticArray) ----------------------------------------------------
class StatusThrottle:
    """The controller's per-step status at a lower cost: a full status (every key) when anything
    but the per-step keys changed, or every ``full_every`` steps; else a compact status holding only
    ``per_step`` keys, with message CTRL_STATUS_UNCHANGED (the analyser fills in the rest from the last
    full status; see quad_psmc.analysis.analyze.expand_ctrl_status)."""

    def __init__(self, full_every: int, per_step=('mode', 'compute_time_ms', 'iterations')):
        if full_every < 1:
            raise ValueError(f'full_every must be >= 1, got {full_every}')
        self.full_every = full_every
        self.per_step = per_step
        self._last = None
        self._since = 0
        self.full = self.compact = 0

    def encode(self, ns: int, name: str, level: int, message: str, values: dict) -> bytes:
        rest = (level, message, [(k, v) for k, v in values.items() if k not in self.per_step])
        self._since += 1
        if rest != self._last or self._since >= self.full_every:
            self._last, self._since = rest, 0
            self.full += 1
            return diagnostics(ns, name, level, message, values)
        self.compact += 1
        return diagnostics(ns, name, level, CTRL_STATUS_UNCHANGED,
                           {k: values[k] for k in self.per_step if k in values})
