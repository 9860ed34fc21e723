"""Message conversions of the contract (docs/model.md §8): stamps, state, command, preview,
diagnostics. Every message of one control step carries that step's simulation-time stamp."""
from __future__ import annotations

import array
import importlib
import struct

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from quad_psmc.core.model import measured_paper_state, quaternion_from_euler
from quad_psmc.core.reference import Preview
from quad_psmc.io.topics import NS_PER_S, PREVIEW_FIELDS  # noqa: F401 - NS_PER_S is ri.NS_PER_S
from quad_psmc.ros.wire import fmt as _fmt


# --- stamps ---------------------------------------------------------------------------------------
def stamp_ns(stamp) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


def set_stamp(header_or_time, ns: int) -> None:
    t = header_or_time.stamp if hasattr(header_or_time, 'stamp') else header_or_time
    t.sec, t.nanosec = divmod(int(ns), NS_PER_S)


def raw_stamp_ns(data: bytes) -> int:
    """Stamp of a serialized message whose first field is a Header or Time (all of ours)."""
    sec, nsec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
    return sec * NS_PER_S + nsec


# --- conversions ----------------------------------------------------------------------------------
def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Name``."""
    pkg, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def make_clock(ns: int) -> Clock:
    m = Clock()
    set_stamp(m.clock, ns)
    return m


def make_pose(ns: int, pos, euler, frame='world') -> PoseStamped:
    m = PoseStamped()
    set_stamp(m.header, ns)
    m.header.frame_id = frame
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in pos)
    q = m.pose.orientation
    q.x, q.y, q.z, q.w = quaternion_from_euler(*(float(v) for v in euler))
    return m


def make_twist(ns: int, linear, angular, frame='world') -> TwistStamped:
    m = TwistStamped()
    set_stamp(m.header, ns)
    m.header.frame_id = frame
    m.twist.linear.x, m.twist.linear.y, m.twist.linear.z = (float(v) for v in linear)
    m.twist.angular.x, m.twist.angular.y, m.twist.angular.z = (float(v) for v in angular)
    return m


def make_wrench(ns: int, u, frame='base_link') -> WrenchStamped:
    m = WrenchStamped()
    set_stamp(m.header, ns)
    m.header.frame_id = frame
    m.wrench.force.z = float(u[0])
    m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = float(u[1]), float(u[2]), float(u[3])
    return m


def wrench_to_u(m: WrenchStamped) -> np.ndarray:
    w = m.wrench
    return np.array([w.force.z, w.torque.x, w.torque.y, w.torque.z])


def make_vector3(ns: int, v, frame='world') -> Vector3Stamped:
    m = Vector3Stamped()
    set_stamp(m.header, ns)
    m.header.frame_id = frame
    m.vector.x, m.vector.y, m.vector.z = (float(a) for a in v)
    return m


def state_from_msgs(pose: PoseStamped, twist: TwistStamped) -> np.ndarray:
    """Paper state (docs/model.md §1) from the plant's pose and twist (body rates -> Euler rates)."""
    p, q = pose.pose.position, pose.pose.orientation
    v, w = twist.twist.linear, twist.twist.angular
    return measured_paper_state((p.x, p.y, p.z), (q.x, q.y, q.z, q.w), (v.x, v.y, v.z), (w.x, w.y, w.z))


def make_preview(ref: Preview) -> Float64MultiArray:
    """A Preview as a labelled (n x 12) Float64MultiArray; column 't' holds absolute sim time."""
    m = Float64MultiArray()
    n = len(ref)
    m.layout.dim = [MultiArrayDimension(label='sample', size=n, stride=n * len(PREVIEW_FIELDS)),
                    MultiArrayDimension(label=' '.join(PREVIEW_FIELDS), size=len(PREVIEW_FIELDS),
                                        stride=len(PREVIEW_FIELDS))]
    rows = np.column_stack([ref.t, ref.pos, ref.vel, ref.acc, ref.yaw, ref.yaw_rate])
    m.data = array.array('d', rows.tobytes())   # 7x faster than a list (no per-element checks)
    return m


def preview_from_msg(m: Float64MultiArray) -> Preview:
    a = np.asarray(m.data, dtype=float).reshape(-1, len(PREVIEW_FIELDS))
    return Preview(a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7:10], a[:, 10], a[:, 11])


def make_diagnostics(ns: int, name: str, level: int, message: str, values: dict) -> DiagnosticArray:
    m = DiagnosticArray()
    set_stamp(m.header, ns)
    st = DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id='quad_psmc')
    st.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
    m.status = [st]
    return m


def diagnostics_values(m: DiagnosticArray) -> dict:
    return {kv.key: kv.value for st in m.status for kv in st.values}


DIAG_OK, DIAG_WARN, DIAG_ERROR = 0, 1, 2
