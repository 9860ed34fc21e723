"""The contract's messages as serialized bytes (CDR, XCDR1), encoded and decoded with ``struct``.

The nodes publish ``bytes`` and subscribe with ``raw=True``: no rclpy message object is built,
converted or taken apart on the per-step path (rclpy's Python <-> C conversion of a PoseStamped
costs more than everything else the plant does in a step). The values are the same doubles rclpy
would carry, so a bag recorded from these bytes reads exactly as before; the encoder writes
little-endian CDR with zeroed padding (rclpy leaves padding bytes uninitialised), the decoders
accept either byte order and any ``frame_id``, i.e. also messages other ROS tools publish.

Layout (docs/model.md §8): 4-byte encapsulation header (0x00 0x01 = CDR little endian), then the
payload, every field aligned to its size relative to the payload start; a string is a uint32
length (NUL included) and its bytes; a sequence a uint32 count and its elements.

No rclpy import: this module is plain ``struct``/numpy and can be tested without a ROS graph.
"""
from __future__ import annotations

import math
import struct

import numpy as np

from quad_psmc.core.model import body_to_euler_rates, euler_from_quaternion, quaternion_from_euler
from quad_psmc.core.reference import Preview
from quad_psmc.io.topics import CTRL_STATUS_UNCHANGED, NS_PER_S, PREVIEW_FIELDS

LE = b'\x00\x01\x00\x00'   # encapsulation: CDR, little endian


class WireError(ValueError):
    """Bytes that are not the expected message (too short, not plain CDR)."""


def _endian(data) -> str:
    if len(data) < 12 or data[0] != 0 or data[1] > 1:
        raise WireError('not a plain CDR message')
    return '<' if data[1] == 1 else '>'


def _split_ns(ns: int) -> tuple[int, int]:
    return divmod(int(ns), NS_PER_S)


_TIME = {e: struct.Struct(e + 'iI') for e in '<>'}
_HEADER = {e: struct.Struct(e + 'iII') for e in '<>'}
_U32 = {e: struct.Struct(e + 'I') for e in '<>'}


def stamp_ns(data) -> int:
    """Stamp of a serialized message whose first field is a Header or a Time (all of the contract's)."""
    sec, nsec = _TIME[_endian(data)].unpack_from(data, 4)
    return sec * NS_PER_S + nsec


class Stamped:
    """A ``*Stamped`` message: a Header, then ``n`` doubles (PoseStamped 7, TwistStamped and
    WrenchStamped 6, Vector3Stamped 3). ``encode`` packs one message in a single ``struct`` call."""

    def __init__(self, n: int, frame: str):
        self.n = n
        self.frame = frame
        f = frame.encode() + b'\x00'
        pad = (-(12 + len(f))) % 8
        self._out = struct.Struct(f'<4siII{len(f)}s{pad}x{n}d')
        self._frame = f
        self._doubles = {e: struct.Struct(f'{e}{n}d') for e in '<>'}

    def encode(self, ns: int, values) -> bytes:
        sec, nsec = _split_ns(ns)
        return self._out.pack(LE, sec, nsec, len(self._frame), self._frame, *values)

    def decode(self, data) -> tuple[int, tuple]:
        """(stamp ns, the n doubles) of a message with any frame_id, in either byte order."""
        e = _endian(data)
        sec, nsec, flen = _HEADER[e].unpack_from(data, 4)
        off = 4 + ((12 + flen + 7) & ~7)
        if off + 8 * self.n > len(data):
            raise WireError(f'message of {len(data)} bytes is shorter than its layout')
        return sec * NS_PER_S + nsec, self._doubles[e].unpack_from(data, off)


POSE = Stamped(7, 'world')          # position (3), orientation quaternion x y z w
TWIST = Stamped(6, 'world')         # linear (3), angular (3)
WRENCH = Stamped(6, 'base_link')    # force (3), torque (3)
VECTOR3 = Stamped(3, 'world')
_CLOCK = struct.Struct('<4siI')


# --- the contract's conversions -------------------------------------------------------------------
def clock(ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return _CLOCK.pack(LE, *_split_ns(ns))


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


class OdometryCodec:
    """nav_msgs/Odometry: a Header, ``child_frame_id``, then 85 doubles: pose (position 3,
    quaternion x y z w), its covariance (36), twist (linear 3, angular 3), its covariance (36)."""

    N = 85

    def __init__(self, frame: str = 'world', child: str = 'base_link'):
        f, c = frame.encode() + b'\x00', child.encode() + b'\x00'
        pad1 = (-(12 + len(f))) % 4
        pad2 = (-(12 + len(f) + pad1 + 4 + len(c))) % 8
        self._out = struct.Struct(f'<4siII{len(f)}s{pad1}xI{len(c)}s{pad2}x{self.N}d')
        self._frame, self._child = f, c
        self._doubles = {e: struct.Struct(f'{e}{self.N}d') for e in '<>'}

    def encode(self, ns: int, values) -> bytes:
        sec, nsec = _split_ns(ns)
        return self._out.pack(LE, sec, nsec, len(self._frame), self._frame, len(self._child), self._child, *values)

    def decode(self, data) -> tuple[int, tuple]:
        """(stamp ns, the 85 doubles) of an Odometry with any frame ids, in either byte order."""
        e = _endian(data)
        sec, nsec, flen = _HEADER[e].unpack_from(data, 4)
        off = (12 + flen + 3) & ~3
        if 4 + off + 4 > len(data):
            raise WireError(f'message of {len(data)} bytes is shorter than its layout')
        (clen,) = _U32[e].unpack_from(data, 4 + off)
        off = (off + 4 + clen + 7) & ~7
        if 4 + off + 8 * self.N > len(data):
            raise WireError(f'message of {len(data)} bytes is shorter than its layout')
        return sec * NS_PER_S + nsec, self._doubles[e].unpack_from(data, 4 + off)


ODOM = OdometryCodec()


def string(data) -> str:
    """The text of a serialized std_msgs/String."""
    e = _endian(data) if len(data) >= 12 else '<'
    (n,) = _U32[e].unpack_from(data, 4)
    return bytes(data[8:8 + max(n - 1, 0)]).decode('utf-8', 'replace')


# --- preview (std_msgs/Float64MultiArray, rows of PREVIEW_FIELDS) ------------------------------------
_NF = len(PREVIEW_FIELDS)


def _align(buf: bytearray, n: int) -> None:
    """Zero padding up to a multiple of ``n`` relative to the payload (after the 4-byte header)."""
    buf += b'\x00' * ((-(len(buf) - 4)) % n)


def _cdr_string(buf: bytearray, s: str) -> None:
    """Append a CDR string: uint32 length (NUL included), its bytes, NUL."""
    b = s.encode('utf-8') + b'\x00'
    _align(buf, 4)
    buf += struct.pack('<I', len(b))
    buf += b


class PreviewCodec:
    """A Preview of ``n`` rows as a labelled (n x 12) Float64MultiArray (``messages.make_preview``):
    the layout is encoded once, each message is that prefix and the rows' bytes."""

    def __init__(self, n: int):
        buf = bytearray(LE)
        buf += struct.pack('<I', 2)
        for label, size, stride in (('sample', n, n * _NF), (' '.join(PREVIEW_FIELDS), _NF, _NF)):
            _cdr_string(buf, label)
            _align(buf, 4)
            buf += struct.pack('<II', size, stride)
        buf += struct.pack('<II', 0, n * _NF)             # data_offset, len(data)
        _align(buf, 8)                                    # the doubles are 8-aligned
        self.n = n
        self._prefix = bytes(buf)

    def encode(self, ref: Preview) -> bytes:
        if len(ref) != self.n:
            raise ValueError(f'preview of {len(ref)} rows, codec for {self.n}')
        rows = np.column_stack([ref.t, ref.pos, ref.vel, ref.acc, ref.yaw, ref.yaw_rate])
        return self._prefix + rows.astype('<f8', copy=False).tobytes()


def preview_from_bytes(data) -> Preview:
    """A Preview from a serialized Float64MultiArray of PREVIEW_FIELDS rows (any layout labels)."""
    e = _endian(data)
    u32 = _U32[e].unpack_from
    size = len(data)
    (ndim,) = u32(data, 4)
    off = 4
    if ndim > 16:
        raise WireError('implausible number of dimensions')
    for _ in range(ndim):
        (n,) = u32(data, 4 + off)
        off += 4 + n
        off = (off + 3) & ~3
        off += 8                                          # size, stride
    off += 4                                              # data_offset
    (count,) = u32(data, 4 + off)
    off = (off + 4 + 7) & ~7
    if 4 + off + 8 * count > size or count % _NF:
        raise WireError(f'preview of {count} doubles in {size} bytes')
    a = np.frombuffer(data, dtype=e + 'f8', count=count, offset=4 + off).reshape(-1, _NF).astype(float)
    return Preview(a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7:10], a[:, 10], a[:, 11])


# --- diagnostics (diagnostic_msgs/DiagnosticArray) ----------------------------------------------------
def fmt(v) -> str:
    """A diagnostic value as text (``messages.make_diagnostics``'s format)."""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return str(v)


def diagnostics(ns: int, name: str, level: int, message: str, values: dict, hardware_id='quad_psmc') -> bytes:
    """A DiagnosticArray of one DiagnosticStatus (``messages.make_diagnostics``), encoded directly."""
    sec, nsec = _split_ns(ns)
    buf = bytearray(LE)
    buf += struct.pack('<iII', sec, nsec, 1)
    buf += b'\x00'                                           # frame_id ''
    _align(buf, 4)
    buf += struct.pack('<IB', 1, level)
    for s in (name, message, hardware_id):
        _cdr_string(buf, s)
    _align(buf, 4)
    buf += struct.pack('<I', len(values))
    for k, v in values.items():
        _cdr_string(buf, str(k))
        _cdr_string(buf, fmt(v))
    return bytes(buf)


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
