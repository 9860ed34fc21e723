"""The ROS side of the contract (SPEC 8): topic names, QoS, message conversions, node helpers.

Everything ROS-specific that more than one node needs lives here, so the nodes stay thin.
"""
from __future__ import annotations

import array
import importlib
import json
import math
import os
import signal
import struct
import sys
import traceback

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy.signals
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from .config import ConfigError
from .controllers.base import Preview
from .model import body_to_euler_rates, euler_from_quaternion, quaternion_from_euler

from .topics import (  # noqa: F401 - re-exported for the nodes
    APPLIED, ATT_REF, BAG_TOPICS, CLOCK, CMD, CTRL_STATUS, POSE, PREVIEW, PREVIEW_FIELDS, READY,
    RECORDER_PROGRESS, REF_POSE, RUN_STATUS, TWIST, WIND)

# --- QoS ------------------------------------------------------------------------------------------
#: Per-step data: reliable and transient-local so that a subscriber matched a little late (DDS
#: discovery) still gets every sample; deep enough for the trajectory's look-ahead and the
#: recorder's lag window.
STEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=500, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Latched state (readiness, run status).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

NS = 1_000_000_000


def qos_from_recorded(profiles: list[dict]) -> QoSProfile:
    """The QoS a replay offers for a topic recorded with ``profiles`` (rosbag2 version-9 dicts),
    by rosbag2's rule (``Rosbag2QoS::adapt_offer_to_recorded_offers``): the recorded profile when
    every publisher offered the same compatibility policies, else the default (reliable,
    volatile, depth 10). Unlike rosbag2, a recorded history and depth are kept when known (rmw
    reports them 'unknown': then keep_last 10, as rosbag2 always does)."""
    if not profiles:
        return QoSProfile(depth=10)
    keys = ('reliability', 'durability', 'deadline', 'liveliness', 'liveliness_lease_duration')
    if any(tuple(str(p.get(k)) for k in keys) != tuple(str(profiles[0].get(k)) for k in keys) for p in profiles):
        return QoSProfile(depth=10)
    p = profiles[0]
    rel = {'reliable': ReliabilityPolicy.RELIABLE, 'best_effort': ReliabilityPolicy.BEST_EFFORT}
    dur = {'transient_local': DurabilityPolicy.TRANSIENT_LOCAL, 'volatile': DurabilityPolicy.VOLATILE}
    if p.get('history') == 'keep_all':
        q = QoSProfile(history=HistoryPolicy.KEEP_ALL)
    else:
        known = p.get('history') == 'keep_last' and int(p.get('depth') or 0) > 0
        q = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(p['depth']) if known else 10)
    q.reliability = rel.get(p.get('reliability'), ReliabilityPolicy.RELIABLE)
    q.durability = dur.get(p.get('durability'), DurabilityPolicy.VOLATILE)
    return q


# --- stamps ---------------------------------------------------------------------------------------
def stamp_ns(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


def set_stamp(header_or_time, ns: int) -> None:
    t = header_or_time.stamp if hasattr(header_or_time, 'stamp') else header_or_time
    t.sec, t.nanosec = divmod(int(ns), NS)


def raw_stamp_ns(data: bytes) -> int:
    """Stamp of a serialized message whose first field is a Header or Time (all of ours)."""
    sec, nsec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
    return sec * NS + nsec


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
    """Paper state (SPEC 1) from the plant's pose and twist (body rates -> Euler rates)."""
    p, q = pose.pose.position, pose.pose.orientation
    phi, theta, psi = euler_from_quaternion(q.x, q.y, q.z, q.w)
    v, w = twist.twist.linear, twist.twist.angular
    dphi, dtheta, dpsi = body_to_euler_rates(phi, theta, (w.x, w.y, w.z))
    return np.array([p.x, v.x, p.y, v.y, p.z, v.z, phi, dphi, theta, dtheta, psi, dpsi])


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


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return str(v)


def diagnostics_values(m: DiagnosticArray) -> dict:
    return {kv.key: kv.value for st in m.status for kv in st.values}


DIAG_OK, DIAG_WARN, DIAG_ERROR = 0, 1, 2


# --- parameters -------------------------------------------------------------------------------------
def describe(text: str, lo=None, hi=None, integer=False, read_only=False) -> ParameterDescriptor:
    d = ParameterDescriptor(description=text, read_only=read_only)
    if lo is not None and hi is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    return d


def announce_ready(node, role: str, **extra):
    """Publish (latched) that ``role`` has its inputs matched and is ready for step 0."""
    pub = node.create_publisher(String, READY, LATCHED_QOS)
    pub.publish(String(data=json.dumps({'role': role, 'node': node.get_fully_qualified_name(), **extra})))
    return pub


def make_executor():
    """EventsExecutor where available (several times less overhead per callback), else the default."""
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    except ImportError:  # pragma: no cover - older rclpy
        return rclpy.executors.SingleThreadedExecutor()


def report_fault(line: str) -> None:
    """Also write a node's last word to ``$QUAD_PSMC_FAULT_FILE`` (run_scenario.sh keeps it off
    the run folder, so the reason survives a full disk under the logs); best effort."""
    path = os.environ.get('QUAD_PSMC_FAULT_FILE')
    if path:
        try:
            with open(path, 'w') as f:
                f.write(line + '\n')
        except OSError:
            pass


class FatalNodeError(RuntimeError):
    """Stops a node with a one-line message and a non-zero exit code."""

    def __init__(self, message: str, code: int = 1):
        super().__init__(message)
        self.code = code


_STOP = {'signal': None}


def _terminate(signum, frame):
    _STOP['signal'] = signal.Signals(signum).name


_PARENT = os.getppid() if os.environ.get('QUAD_PSMC_EXIT_WITH_PARENT') else None


def stop_requested():
    """Why this node should stop: the signal (SIGINT/SIGTERM) that asked it to, or, under
    run_scenario.sh (QUAD_PSMC_EXIT_WITH_PARENT=1), 'parent exited' when the script that started
    it is gone (e.g. SIGKILLed: its clean-up never ran); else None."""
    if _STOP['signal'] is None and _PARENT is not None and os.getppid() != _PARENT:
        _STOP['signal'] = 'parent exited'
    return _STOP['signal']


def _say(line: str) -> None:
    report_fault(line)
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:   # stderr on a full disk
        pass


def run_node(factory, prog: str, args=None) -> int:
    """The five-line main of every node: init, build, spin, clean shutdown, exit code.

    Configuration errors (bad parameters, files, modes) become one line on stderr and exit
    code 2; faults during the run (FatalNodeError) exit with their code; anything else is a bug:
    one line (the traceback with QUAD_PSMC_DEBUG=1) and exit code 70. SIGINT and SIGTERM raise
    KeyboardInterrupt in the node's own code (rclpy's handler would shut the context down first),
    so a node can still publish its last word and close its files.
    """
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    # explicitly: a node started in the background of a script inherits SIGINT ignored
    signal.signal(signal.SIGINT, _terminate)
    signal.signal(signal.SIGTERM, _terminate)
    node = None
    code = 0
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        if hasattr(node, 'run'):
            node.run(executor)
        else:
            while rclpy.ok() and not getattr(node, 'done', False) and not stop_requested():
                executor.spin_once(timeout_sec=0.1)
        code = getattr(node, 'exit_code', 0)
    except (ConfigError, ValueError, ParameterException, InvalidParameterTypeException) as exc:
        _say(f'{prog}: error: {exc}')
        code = 2
    except FatalNodeError as exc:
        _say(f'{prog}: error: {exc}')
        code = exc.code
    except (KeyboardInterrupt, ExternalShutdownException):
        code = getattr(node, 'exit_code', 0) if node is not None else 0
    except Exception as exc:  # a bug: one line by default, the traceback with QUAD_PSMC_DEBUG=1
        if os.environ.get('QUAD_PSMC_DEBUG'):
            traceback.print_exc()
        _say(f'{prog}: internal error: {type(exc).__name__}: {exc} (QUAD_PSMC_DEBUG=1 shows the traceback)')
        code = 70
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # a second Ctrl-C must not cut the clean-up short
        if node is not None:
            if hasattr(node, 'close'):
                node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
