"""The live view (live/): its CDR, the shipped Foxglove layout, the server's messages checked by a
WebSocket client on 127.0.0.1 against what was fed and against the bag, a lockstep run that is
bit for bit the same with it on, and ``play --live``."""
import json
import os
import shutil
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import run_scenario, start_scenario
from foxglove_client import collect
from rosbags.typesys import Stores, get_typestore

from quad_psmc.io import topics as T
from quad_psmc.io.bag_reader import read_messages, read_run
from quad_psmc.io.config import quad_params
from quad_psmc.live import layout as L
from quad_psmc.live.cdr import PathBuilder, transform
from quad_psmc.live.view import BOUNDS_LOWER, BOUNDS_UPPER, EXTRA_TOPICS, PATH_FLOWN, PATH_REFERENCE, \
    POSITION_ERROR, SERVED_TOPICS, TF, LiveError, LiveView
from quad_psmc.ros import wire

STORE = get_typestore(Stores.ROS2_JAZZY)
ROOT = Path(__file__).resolve().parents[1]
HELIX = {'description': 'short helix for the live view', 'duration': 6.0, 'seed': 3,
         'trajectory': {'kind': 'helix', 'radius': 1.0, 'period': 15.0, 'climb_rate': 0.05, 't_ramp': 3.0}}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def decode(topic, payload):
    return STORE.deserialize_cdr(payload, SERVED_TOPICS[topic])


# --- CDR of the extras ---------------------------------------------------------------------------
@pytest.mark.parametrize('frame', ['world', 'map', 'a_longer_frame_name'])
def test_path_and_transform_cdr_decode_to_what_was_put_in(frame):
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(7, 7))
    path = PathBuilder(frame)
    for k, p in enumerate(pts):
        path.append(k * 10_000_000 + 3, p[:3], p[3:])
    m = STORE.deserialize_cdr(path.message(), 'nav_msgs/msg/Path')
    assert m.header.frame_id == frame and (m.header.stamp.sec, m.header.stamp.nanosec) == (0, 60_000_003)
    assert len(m.poses) == 7
    for k, (ps, p) in enumerate(zip(m.poses, pts)):
        assert ps.header.frame_id == frame and ps.header.stamp.nanosec == k * 10_000_000 + 3
        got = [ps.pose.position.x, ps.pose.position.y, ps.pose.position.z, ps.pose.orientation.x,
               ps.pose.orientation.y, ps.pose.orientation.z, ps.pose.orientation.w]
        assert got == list(p)                       # bit for bit
    # rosbags' own encoder writes the same bytes
    assert STORE.serialize_cdr(m, 'nav_msgs/msg/Path') == path.message()
    tf = transform(2_500_000_001, frame, 'base_link', pts[0][:3], pts[0][3:])
    t = STORE.deserialize_cdr(tf, 'tf2_msgs/msg/TFMessage')
    assert STORE.serialize_cdr(t, 'tf2_msgs/msg/TFMessage') == tf
    (ts,) = t.transforms
    assert (ts.header.stamp.sec, ts.header.stamp.nanosec, ts.header.frame_id, ts.child_frame_id) == \
           (2, 500_000_001, frame, 'base_link')
    assert [ts.transform.translation.x, ts.transform.rotation.w] == [pts[0][0], pts[0][6]]


# --- the layout ----------------------------------------------------------------------------------
def _has_field(msgtype: str, field: str) -> bool:
    for name in field.split('.'):
        fields = dict(STORE.fielddefs[msgtype][1])
        if name not in fields:
            return False
        kind = fields[name]
        msgtype = kind[1] if kind[0].name == 'NAME' else ''
    return True


def test_the_shipped_layout_is_generated_and_plots_only_what_is_served():
    assert L.LAYOUT_FILE.read_text() == L.layout_text(), 'python -m quad_psmc.live.layout writes it again'
    data = json.loads(L.LAYOUT_FILE.read_text())
    fields = L.plotted_fields(data)
    assert len(fields) == 3 + 3 + 4 * 3
    for topic, field in fields:
        assert topic in SERVED_TOPICS, topic
        assert _has_field(SERVED_TOPICS[topic], field), (topic, field)
    assert not _has_field('geometry_msgs/msg/WrenchStamped', 'wrench.force.w')   # the check can fail
    three_d = data['configById']['3D!path']['topics']
    assert {PATH_FLOWN, PATH_REFERENCE, T.POSE, TF} <= set(three_d) <= set(SERVED_TOPICS)
    # every panel is placed in the layout tree, and only those
    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node['first']) + leaves(node['second'])
    assert sorted(leaves(data['layout'])) == sorted(data['configById'])


# --- the server, fed by hand ---------------------------------------------------------------------
def test_the_server_sends_each_topic_with_its_schema_and_the_extras_it_computes():
    p = quad_params()
    view = LiveView(port=0, bounds=(p.u_min, p.u_max), path_every=2)
    with pytest.raises(LiveError, match=f'cannot serve the live view on 127.0.0.1:{view.port}'):
        LiveView(port=view.port)                           # the port is taken: one line
    n = 40
    ref = [(0.1 * k, np.sin(k), 1.0) for k in range(n)]
    pos = [(0.1 * k + 0.003 * k, np.sin(k) - 0.01, 1.0 + 1e-3 * k) for k in range(n)]
    import threading

    def feed():
        view.subscribed.wait(20)
        time.sleep(0.3)
        for k in range(n):
            ns = k * 10_000_000
            view.forward(T.CLOCK, wire.clock(ns))
            if k % 2:       # the two halves of a stamp in either order
                view.forward(T.REF_POSE, wire.pose(ns, ref[k], (0, 0, 0)))
                view.forward(T.POSE, wire.pose(ns, pos[k], (0.1, -0.2, 0.3)))
            else:
                view.forward(T.POSE, wire.pose(ns, pos[k], (0.1, -0.2, 0.3)))
                view.forward(T.REF_POSE, wire.pose(ns, ref[k], (0, 0, 0)))
            view.forward(T.CMD, wire.wrench(ns, (5.0, 0.01, 0.0, 0.0)))
        view.forward(T.RUN_STATUS, wire.diagnostics(n * 10_000_000, 'plant', 0, 'finished', {}))
    th = threading.Thread(target=feed)
    th.start()
    want = [T.POSE, POSITION_ERROR, TF, PATH_FLOWN, PATH_REFERENCE, BOUNDS_LOWER, BOUNDS_UPPER]
    channels, got = collect(view.port, want, until=lambda g: any(t == PATH_REFERENCE and decode(t, b).poses
                                                                  and len(decode(t, b).poses) == n // 2
                                                                  for t, _, b in g), timeout_s=20)
    th.join()
    view.close()
    for topic, msgtype in SERVED_TOPICS.items():
        c = channels[topic]
        assert (c['encoding'], c['schemaName'], c['schemaEncoding']) == ('cdr', msgtype, 'ros2msg')
    assert channels[T.POSE]['schema'].startswith('std_msgs/Header header\ngeometry_msgs/Pose pose')
    by = {t: [(ns, b) for tt, ns, b in got if tt == t] for t in want}
    assert [b for _, b in by[T.POSE]] == [wire.pose(k * 10_000_000, pos[k], (0.1, -0.2, 0.3)) for k in range(n)]
    err = np.array([[m.vector.x, m.vector.y, m.vector.z] for m in (decode(POSITION_ERROR, b)
                                                                   for _, b in by[POSITION_ERROR])])
    assert err.shape == (n, 3) and np.array_equal(err, np.array(pos) - np.array(ref))
    tfs = [decode(TF, b).transforms[0] for _, b in by[TF]]
    assert [t.transform.translation.z for t in tfs] == [p[2] for p in pos]
    for topic, b in ((BOUNDS_LOWER, p.u_min), (BOUNDS_UPPER, p.u_max)):
        msgs = [decode(topic, m).wrench for _, m in by[topic]]
        assert len(msgs) == n // 2
        assert [msgs[0].force.z, msgs[0].torque.x, msgs[0].torque.y, msgs[0].torque.z] == list(b)
    final = decode(PATH_FLOWN, by[PATH_FLOWN][-1][1])
    assert [ps.pose.position.x for ps in final.poses] == [pos[k][0] for k in range(0, n, 2)]


# --- with ROS ------------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def scen(tmp_path_factory):
    f = tmp_path_factory.mktemp('live') / 'helix_live.yaml'
    f.write_text(yaml.safe_dump(HELIX))
    return f


def _check_against_bag(bag, got, path_every=5):
    """Every received /quad/pose is the bag's message of that stamp, byte for byte; the last flown
    path holds the bag's poses, one every ``path_every`` steps, from the first pose the view got
    on. Returns (poses received, points of the last path, the path's first stamp)."""
    _, msgs, _ = read_messages(bag, [T.POSE])
    recorded = {wire.stamp_ns(raw): bytes(raw) for _, _, raw in msgs}
    poses = [(ns, b) for t, ns, b in got if t == T.POSE]
    assert poses, 'no pose was received'
    for ns, b in poses:
        assert wire.stamp_ns(b) == ns and recorded[ns] == b
    paths = [decode(PATH_FLOWN, b) for t, _, b in got if t == PATH_FLOWN]
    assert paths, 'no flown path was received'
    pts = [(ps.header.stamp.sec * 10**9 + ps.header.stamp.nanosec, ps.pose.position.x, ps.pose.position.z)
           for ps in paths[-1].poses]
    order = sorted(recorded)
    first = order.index(pts[0][0])
    expect = [(ns, *(lambda v: (v[0], v[2]))(wire.POSE.decode(recorded[ns])[1]))
              for ns in order[first:first + len(pts) * path_every:path_every]]
    assert pts == expect
    return len(poses), len(pts), pts[0][0]


@pytest.mark.ros
def test_a_lockstep_run_is_the_same_with_the_live_view_and_the_view_serves_it(scen, tmp_path):
    base = tmp_path / 'off'
    r = run_scenario(scen, 'dsmc', base)
    assert r.returncode == 0, r.stderr
    port = free_port()
    p = start_scenario(scen, 'dsmc', tmp_path / 'on', '--live', str(port))
    try:
        channels, got = collect(port, [T.POSE, PATH_FLOWN], timeout_s=120, connect_s=60)
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    assert set(channels) == set(SERVED_TOPICS)
    live = tmp_path / 'on'
    assert 'serving the run on ws://127.0.0.1:' in (live / 'logs' / 'live.log').read_text()
    a, b = (json.loads((d / 'metrics.json').read_text()) for d in (base, live))
    for key in ('prmse_cm', 'armse_deg', 'cse', 'cee', 'max_position_error_m', 'steps', 'bound_violations_cmd'):
        assert a[key] == b[key], key                           # bit for bit
    da, db = read_run(base / 'bag'), read_run(live / 'bag')
    assert set(da.series) == set(db.series)
    for topic in da.series:
        assert np.array_equal(da.series[topic].values, db.series[topic].values), topic
        assert np.array_equal(da.series[topic].t_ns, db.series[topic].t_ns), topic
    # (the live node may have come up after the plant's first steps: it never holds the run back)
    _check_against_bag(live / 'bag', got)


def _claim_domain() -> tuple[int, Path]:
    """A free ROS_DOMAIN_ID, claimed the way scripts/lib_graph.sh claims one (a lock folder)."""
    root = Path('/tmp/quad_psmc-domains')
    root.mkdir(exist_ok=True)
    for i in range(100):
        d = (os.getpid() + i) % 100 + 1
        lock = root / str(d)
        try:
            lock.mkdir()
        except FileExistsError:
            continue
        (lock / 'pid').write_text(str(os.getpid()))
        return d, lock
    pytest.fail('no free ROS_DOMAIN_ID')


@pytest.mark.ros
def test_play_live_serves_the_whole_bag_from_a_client_subscribing_until_it_leaves(scen, tmp_path):
    run = tmp_path / 'src'
    r = run_scenario(scen, 'dsmc', run)
    assert r.returncode == 0, r.stderr
    domain, lock = _claim_domain()
    port = free_port()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    p = subprocess.Popen(['ros2', 'run', 'quad_psmc', 'play', str(run / 'bag'), '--rate', '4', '--live', str(port)],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(3)
        assert p.poll() is None, p.communicate()[1]     # it waits for a client: nothing is played yet
        n = int(HELIX['duration'] / 0.01)

        def everything(got):    # every pose, and a path of all of them: then the client leaves
            return sum(t == T.POSE for t, _, _ in got) >= n and any(
                t == PATH_FLOWN and len(decode(t, b).poses) >= n // 5 for t, _, b in got[-50:])
        channels, got = collect(port, [T.POSE, PATH_FLOWN], until=everything, timeout_s=120)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
        shutil.rmtree(lock, ignore_errors=True)
    assert p.returncode == 0, err
    assert 'waiting for a Foxglove client' in err and 'until its viewers disconnect' in err
    poses, points, first = _check_against_bag(run / 'bag', got)
    assert (poses, points, first) == (n, n // 5, 0)     # all of it: play started once the client subscribed
    assert set(EXTRA_TOPICS) <= set(channels)


def test_the_live_options_of_run_scenario_and_play():
    from quad_psmc.cli.run_scenario import UsageError, parse_args
    assert parse_args(['hover', 'dsmc'])['live'] is None
    assert parse_args(['hover', 'dsmc', '--live'])['live'] == 8765
    assert parse_args(['--live', 'hover', 'dsmc'])['live'] == 8765          # the next word is no port
    got = parse_args(['hover', 'dsmc', '--live', '9000', '--seed', '2'])
    assert (got['live'], got['seed'], got['scenario'], got['mode']) == (9000, 2, 'hover', 'dsmc')
    with pytest.raises(UsageError, match='0..65535'):
        parse_args(['hover', 'dsmc', '--live', '70000'])
    assert parse_args(['hover', 'dsmc', '--param', 'live:path_every:=2'])['params'] == ['live:path_every:=2']
    from quad_psmc.nodes.play_node import parse_args as play_args
    assert play_args(['bag']).live is None
    assert play_args(['bag', '--live']).live == 8765 and play_args(['bag', '--live', '0']).live == 0
    with pytest.raises(SystemExit):
        play_args(['bag', '--live', '99999'])
