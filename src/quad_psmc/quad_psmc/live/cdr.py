"""CDR (XCDR1, little endian) of the messages the live view adds for a 3-D panel: the body frame
as a tf2_msgs/TFMessage and the paths as nav_msgs/Path. Plain ``struct``, no ROS import.

Every field is aligned to its size relative to the payload start (after the 4-byte encapsulation
header); a string is a uint32 length (NUL included) and its bytes, a sequence a uint32 count and
its elements. A :class:`PathBuilder` appends each pose's bytes once, so sending a path of n poses
costs one copy of its bytes, not n encodings.
"""
from __future__ import annotations

import struct

from quad_psmc.io.topics import NS_PER_S

ENCAPSULATION = b'\x00\x01\x00\x00'   # CDR, little endian


class CdrWriter:
    """Appends CDR fields to ``buf``; ``start`` is the payload offset of ``buf[0]`` (alignment)."""

    def __init__(self, start: int = 0):
        self.start = start
        self.buf = bytearray()

    @property
    def pos(self) -> int:
        return self.start + len(self.buf)

    def align(self, n: int) -> None:
        self.buf += b'\x00' * ((-self.pos) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack('<I', v)

    def time(self, ns: int) -> None:
        sec, nsec = divmod(int(ns), NS_PER_S)
        self.align(4)
        self.buf += struct.pack('<iI', sec, nsec)

    def string(self, s: str) -> None:
        b = s.encode() + b'\x00'
        self.u32(len(b))
        self.buf += b

    def doubles(self, values) -> None:
        self.align(8)
        self.buf += struct.pack(f'<{len(values)}d', *values)

    def header(self, ns: int, frame: str) -> None:
        self.time(ns)
        self.string(frame)


def transform(ns: int, parent: str, child: str, position, quaternion) -> bytes:
    """A tf2_msgs/TFMessage of one geometry_msgs/TransformStamped: ``child`` at ``position``
    (x, y, z) and ``quaternion`` (x, y, z, w) in ``parent``."""
    w = CdrWriter()
    w.u32(1)
    w.header(ns, parent)
    w.string(child)
    w.doubles((*position, *quaternion))
    return ENCAPSULATION + bytes(w.buf)


class PathBuilder:
    """A nav_msgs/Path in frame ``frame`` that grows one geometry_msgs/PoseStamped at a time."""

    def __init__(self, frame: str = 'world'):
        self.frame = frame
        head = CdrWriter()
        head.header(0, frame)
        head.u32(0)                                 # the count, after the header (its stamp: a fixed size)
        self._poses = CdrWriter(start=head.pos)    # the poses start at a fixed payload offset
        self.count = 0
        self.last_ns: int | None = None

    def append(self, ns: int, position, quaternion=(0.0, 0.0, 0.0, 1.0)) -> None:
        self._poses.header(ns, self.frame)
        self._poses.doubles((*position, *quaternion))
        self.count += 1
        self.last_ns = ns

    def message(self) -> bytes:
        """The path so far, stamped with its last pose's time."""
        w = CdrWriter()
        w.header(self.last_ns or 0, self.frame)
        w.u32(self.count)
        return ENCAPSULATION + bytes(w.buf) + bytes(self._poses.buf)


__all__ = ['CdrWriter', 'ENCAPSULATION', 'PathBuilder', 'transform']
