"""Writing small synthetic bags with rosbags (no ROS graph), for analyser tests."""
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from quad_psmc.io import topics as T
from quad_psmc.core.model import quaternion_from_euler

TS = get_typestore(Stores.ROS2_JAZZY)
M = TS.types
NS = 1_000_000_000


def _header(ns, frame='world'):
    return M['std_msgs/msg/Header'](stamp=M['builtin_interfaces/msg/Time'](sec=ns // NS, nanosec=ns % NS),
                                   frame_id=frame)


def pose(ns, pos, euler):
    q = quaternion_from_euler(*euler)
    P = M['geometry_msgs/msg/Point'](x=pos[0], y=pos[1], z=pos[2])
    Q = M['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3])
    return M['geometry_msgs/msg/PoseStamped'](header=_header(ns), pose=M['geometry_msgs/msg/Pose'](position=P,
                                                                                                   orientation=Q))


def wrench(ns, u):
    V = M['geometry_msgs/msg/Vector3']
    return M['geometry_msgs/msg/WrenchStamped'](header=_header(ns, 'base_link'), wrench=M['geometry_msgs/msg/Wrench'](
        force=V(x=0.0, y=0.0, z=float(u[0])), torque=V(x=float(u[1]), y=float(u[2]), z=float(u[3]))))


def vec3(ns, v):
    return M['geometry_msgs/msg/Vector3Stamped'](header=_header(ns), vector=M['geometry_msgs/msg/Vector3'](
        x=float(v[0]), y=float(v[1]), z=float(v[2])))


def status(ns, values, message='dsmc'):
    KV = M['diagnostic_msgs/msg/KeyValue']
    st = M['diagnostic_msgs/msg/DiagnosticStatus'](level=0, name='controller', message=message, hardware_id='x',
                                                   values=[KV(key=k, value=str(v)) for k, v in values.items()])
    return M['diagnostic_msgs/msg/DiagnosticArray'](header=_header(ns), status=[st])


def write_bag(path, messages, storage='mcap'):
    """messages: list of (topic, ns, msg). Topic types from quad_psmc.io.topics.BAG_TOPICS."""
    path = Path(path)
    plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=8, storage_plugin=plugin) as w:
        conns = {}
        for topic, ns, msg in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, T.BAG_TOPICS[topic], typestore=TS)
            w.write(conns[topic], ns, TS.serialize_cdr(msg, T.BAG_TOPICS[topic]))
    return path


def wait_for_sim_time(out, seconds, timeout=60, proc=None):
    """Until the run in ``out`` (run_scenario.sh's folder) has ``seconds`` of simulation time on
    disk (the end of its bag's last complete chunk)."""
    import time

    from quad_psmc.io.bag_reader import McapProgress
    prog = McapProgress(Path(out) / 'bag' / 'bag_0.mcap')
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        ns = prog.poll()
        if ns is not None and ns >= seconds * NS:
            return
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f'run ended (status {proc.returncode}) before {seconds} s were recorded')
        time.sleep(0.05)
    raise AssertionError(f'run did not reach {seconds} s of simulation time')
