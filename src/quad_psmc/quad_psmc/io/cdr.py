"""The one CDR codec of the project (XCDR1, plain, either byte order), with ``struct``: the nodes
publish and take these bytes (``ros/wire.py``), the bag reader parses them (``io/bag_reader.py``).

Layout (docs/model.md §8): 4-byte encapsulation header (0x00 0x01 = CDR little endian, 0x00 0x00
= big endian), then the payload, every field aligned to its size relative to the payload start;
a string is a uint32 length (NUL included) and its bytes; a sequence a uint32 count and its
elements. The encoders write little-endian CDR with zeroed padding; the decoders accept either
byte order and any ``frame_id``, so also messages other ROS tools wrote. No ROS import.
"""
from __future__ import annotations

import math
import struct

from quad_psmc.io.topics import NS_PER_S

LE = b'\x00\x01\x00\x00'   # encapsulation: CDR, little endian


class CdrError(ValueError):
    """Bytes that are not the expected message (too short, not plain CDR)."""


def endian(data) -> str:
    """'<' or '>' from a message's encapsulation header (CdrError if it is not plain CDR)."""
    if len(data) < 12 or data[0] != 0 or data[1] > 1:
        raise CdrError('not a plain CDR message')
    return '<' if data[1] == 1 else '>'


def split_ns(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a stamp in nanoseconds."""
    return divmod(int(ns), NS_PER_S)


TIME = {e: struct.Struct(e + 'iI') for e in '<>'}
HEADER = {e: struct.Struct(e + 'iII') for e in '<>'}
U32 = {e: struct.Struct(e + 'I') for e in '<>'}


def stamp_ns(data) -> int:
    """Stamp of a serialized message whose first field is a Header or a Time (all of the contract's)."""
    sec, nsec = TIME[endian(data)].unpack_from(data, 4)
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
        sec, nsec = split_ns(ns)
        return self._out.pack(LE, sec, nsec, len(self._frame), self._frame, *values)

    def decode(self, data) -> tuple[int, tuple]:
        """(stamp ns, the n doubles) of a message with any frame_id, in either byte order."""
        e = endian(data)
        sec, nsec, flen = HEADER[e].unpack_from(data, 4)
        off = 4 + ((12 + flen + 7) & ~7)
        if off + 8 * self.n > len(data):
            raise CdrError(f'message of {len(data)} bytes is shorter than its layout')
        return sec * NS_PER_S + nsec, self._doubles[e].unpack_from(data, off)


POSE = Stamped(7, 'world')          # position (3), orientation quaternion x y z w
TWIST = Stamped(6, 'world')         # linear (3), angular (3)
WRENCH = Stamped(6, 'base_link')    # force (3), torque (3)
VECTOR3 = Stamped(3, 'world')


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
        sec, nsec = split_ns(ns)
        return self._out.pack(LE, sec, nsec, len(self._frame), self._frame, len(self._child), self._child, *values)

    def decode(self, data) -> tuple[int, tuple]:
        """(stamp ns, the 85 doubles) of an Odometry with any frame ids, in either byte order."""
        e = endian(data)
        sec, nsec, flen = HEADER[e].unpack_from(data, 4)
        off = (12 + flen + 3) & ~3
        if 4 + off + 4 > len(data):
            raise CdrError(f'message of {len(data)} bytes is shorter than its layout')
        (clen,) = U32[e].unpack_from(data, 4 + off)
        off = (off + 4 + clen + 7) & ~7
        if 4 + off + 8 * self.N > len(data):
            raise CdrError(f'message of {len(data)} bytes is shorter than its layout')
        return sec * NS_PER_S + nsec, self._doubles[e].unpack_from(data, 4 + off)


ODOM = OdometryCodec()


def string(data) -> str:
    """The text of a serialized std_msgs/String."""
    e = endian(data) if len(data) >= 12 else '<'
    (n,) = U32[e].unpack_from(data, 4)
    return bytes(data[8:8 + max(n - 1, 0)]).decode('utf-8', 'replace')


# --- writing helpers ---------------------------------------------------------------------------
def align(buf: bytearray, n: int) -> None:
    """Zero padding up to a multiple of ``n`` relative to the payload (after the 4-byte header)."""
    buf += b'\x00' * ((-(len(buf) - 4)) % n)


_U32_LE = struct.Struct('<I').pack


def cdr_string(buf: bytearray, s: str) -> None:
    """Append a CDR string: uint32 length (NUL included), its bytes, NUL."""
    b = s.encode('utf-8') + b'\x00'
    pad = len(buf) & 3      # the payload starts at 4: aligned on the payload is aligned on the buffer
    if pad:
        buf += b'\x00' * (4 - pad)
    buf += _U32_LE(len(b))
    buf += b


def fmt(v) -> str:
    """A diagnostic value as text (``messages.make_diagnostics``'s format)."""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return str(v)


_DIAG_HEAD: dict = {}   # (name, level, message, hardware_id, count) -> the bytes after the stamp


def diagnostics(ns: int, name: str, level: int, message: str, values: dict, hardware_id='quad_psmc') -> bytes:
    """A DiagnosticArray of one DiagnosticStatus (``messages.make_diagnostics``), encoded directly.
    The bytes between the stamp and the first key are the same for the same name, level, message,
    hardware id and number of values: they are built once (the controller sends one per step)."""
    sec, nsec = split_ns(ns)
    key = (name, level, message, hardware_id, len(values))
    head = _DIAG_HEAD.get(key)
    if head is None:
        buf = bytearray(LE)
        buf += struct.pack('<iII', 0, 0, 1)
        buf += b'\x00'                                           # frame_id ''
        align(buf, 4)
        buf += struct.pack('<IB', 1, level)
        for s in (name, message, hardware_id):
            cdr_string(buf, s)
        align(buf, 4)
        buf += struct.pack('<I', len(values))
        head = _DIAG_HEAD[key] = bytes(buf[16:])
        if len(_DIAG_HEAD) > 256:     # not a per-step pattern: do not keep every message's head
            _DIAG_HEAD.clear()
    buf = bytearray(LE)
    buf += TIME['<'].pack(sec, nsec)
    buf += b'\x01\x00\x00\x00'                                   # frame_id length (1)
    buf += head
    for k, v in values.items():
        cdr_string(buf, str(k))
        cdr_string(buf, fmt(v))
    return bytes(buf)




_STAMPED = {}


def parse_stamped(raw, n_doubles: int) -> tuple[int, tuple]:
    """(stamp ns, the ``n_doubles`` doubles after the header) of a ``*Stamped`` message."""
    if n_doubles not in _STAMPED:
        _STAMPED[n_doubles] = Stamped(n_doubles, '')
    return _STAMPED[n_doubles].decode(raw)


def parse_stamped_many(raws, n_doubles: int):
    """``parse_stamped`` of every message in ``raws`` at once, as (stamps ns int64 (k,), doubles
    (k, n_doubles)): the same numbers, read as arrays. None unless every message has the same
    size, encapsulation header and frame_id length (then each has the same layout); the caller
    then parses them one by one (which also names a bad message)."""
    import numpy as np   # only when a reader parses many messages at once (the nodes never do)
    k = len(raws)
    if k == 0:
        return None
    size = len(raws[0])
    try:
        e = endian(raws[0])
        flen = HEADER[e].unpack_from(raws[0], 4)[2]
    except (CdrError, struct.error):
        return None
    off = 4 + ((12 + flen + 7) & ~7)
    if off + 8 * n_doubles > size or any(len(r) != size for r in raws):
        return None
    a = np.frombuffer(b''.join(raws), dtype=np.uint8).reshape(k, size)
    if not ((a[:, :4] == a[0, :4]).all() and (a[:, 12:16] == a[0, 12:16]).all()):
        return None
    sec = np.ascontiguousarray(a[:, 4:8]).view(e + 'i4')[:, 0].astype(np.int64)
    nsec = np.ascontiguousarray(a[:, 8:12]).view(e + 'u4')[:, 0].astype(np.int64)
    vals = np.ascontiguousarray(a[:, off:off + 8 * n_doubles]).view(e + 'f8').astype(float)
    return sec * NS_PER_S + nsec, vals


def parse_odometry(raw) -> tuple[int, tuple]:
    """(stamp ns, the 85 doubles) of a nav_msgs/Odometry."""
    return ODOM.decode(raw)


def parse_diagnostic_array(raw) -> tuple[int, list]:
    """(stamp ns, [(level, name, message, hardware_id, {key: value})]) of a DiagnosticArray."""
    e = endian(raw)
    u32 = U32[e].unpack_from
    size = len(raw)
    sec, nsec, n = HEADER[e].unpack_from(raw, 4)
    off = 12 + n

    def string(off):
        off = (off + 3) & ~3
        (n,) = u32(raw, 4 + off)
        end = 4 + off + 4 + n
        if end > size:
            raise CdrError('string past the end of the message')
        return (bytes(raw[4 + off + 4:end - 1]).decode('utf-8', 'replace') if n else ''), off + 4 + n

    off = (off + 3) & ~3
    (count,) = u32(raw, 4 + off)
    off += 4
    if count > size:
        raise CdrError('implausible status count')
    out = []
    for _ in range(count):
        if 4 + off >= size:
            raise CdrError('status past the end of the message')
        level = raw[4 + off]
        off += 1
        name, off = string(off)
        message, off = string(off)
        hw, off = string(off)
        off = (off + 3) & ~3
        (nkv,) = u32(raw, 4 + off)
        off += 4
        if nkv > size:
            raise CdrError('implausible key-value count')
        values = {}
        for _ in range(nkv):
            k, off = string(off)
            v, off = string(off)
            values[k] = v
        out.append((int(level), name, message, hw, values))
    return sec * 1_000_000_000 + nsec, out
