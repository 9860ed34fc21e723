"""The analyser on bags it did and did not record: hand-computed metrics, MCAP = sqlite3, windows,
missing topics, damaged bags (one line, never a traceback), foreign bags, plots, speed."""
import csv
import io
import json
import math
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from bagtools import M, NS, TS, pose, status, vec3, wrench, write_bag
from quad_psmc.io import topics as T
from quad_psmc.analysis.analyze import analyze_bag, csv_text, markdown_table
from quad_psmc.cli.analyze import main as analyze_main
from quad_psmc.io.bag_reader import McapProgress, read_run
from quad_psmc.io.cdr import parse_diagnostic_array, parse_stamped
from quad_psmc.core.model import QuadParams

ROOT = Path(__file__).resolve().parents[1]
P = QuadParams()
DT = 10_000_000  # 10 ms

# Ten hand-made steps. Reference at the origin (yaw 0); the vehicle approaches it along x.
EX = [0.5, 0.3, 0.2, 0.05, 0.0, 0.02, 0.0, 0.0, 0.01, 0.0]        # x error (m) = x - 0
EY = [0.0, 0.0, 0.0, 0.0, 0.15, 0.0, 0.0, 0.0, 0.0, 0.0]           # y
YAW = [0.0, 0.0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01]        # psi (rad); attitude_ref is zero
CMD = [(4.0, 0.0, 0.0, 0.0), (4.5, 0.1, 0.0, 0.0), (5.0, 0.0, -0.6, 0.0), (5.0, 0.0, 0.0, 0.06), (4.8, 0, 0, 0),
       (4.8, 0, 0, 0), (4.8, 0, 0, 0), (4.8, 0, 0, 0), (4.8, 0, 0, 0), (4.8, 0, 0, 0)]
MS = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
FALLBACK = ['None', 'None', 'shifted', 'None', 'dsmc', 'None', 'None', 'None', 'None', 'None']
WIND = [(0.1 * k, -0.2, 0.0, 0.01, 0.0, 0.0) for k in range(10)]


def twist(ns, v):
    V = M['geometry_msgs/msg/Vector3']
    return M['geometry_msgs/msg/TwistStamped'](
        header=M['std_msgs/msg/Header'](stamp=M['builtin_interfaces/msg/Time'](sec=ns // NS, nanosec=ns % NS),
                                        frame_id='world'),
        twist=M['geometry_msgs/msg/Twist'](linear=V(x=v[0], y=v[1], z=v[2]), angular=V(x=v[3], y=v[4], z=v[5])))


def messages(skip=(), frames=None):
    msgs = []
    for k in range(10):
        ns = k * DT
        msgs.append((T.POSE, ns, pose(ns, (EX[k], EY[k], 1.0), (0.0, 0.0, YAW[k]))))
        if T.REF_POSE not in skip:
            msgs.append((T.REF_POSE, ns, pose(ns, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))))
        if T.ATT_REF not in skip:
            msgs.append((T.ATT_REF, ns, vec3(ns, (0.0, 0.0, 0.0))))
        if T.CMD not in skip:
            msgs.append((T.CMD, ns, wrench(ns, CMD[k])))
        if T.WIND not in skip:
            msgs.append((T.WIND, ns, twist(ns, WIND[k])))
        if T.CTRL_STATUS not in skip:
            msgs.append((T.CTRL_STATUS, ns, status(ns, {'mode': 'nmpc', 'compute_time_ms': MS[k],
                                                        'fallback': FALLBACK[k], 'fallbacks_total': [0, 0, 1, 1, 2][
                                                            min(k, 4)], 'solver_status': 'ok', 'safe_holds': 0})))
    return msgs


def make_run(tmp_path, name='run', storage='mcap', skip=(), scenario=None, params=None):
    """A run folder like run_scenario.sh leaves: DIR/bag, DIR/scenario.yaml, DIR/params/controller.yaml."""
    d = tmp_path / name
    d.mkdir()
    write_bag(d / 'bag', messages(skip), storage)
    if scenario is not None:
        (d / 'scenario.yaml').write_text(yaml.safe_dump(scenario))
    if params is not None:
        (d / 'params').mkdir()
        (d / 'params' / 'controller.yaml').write_text(yaml.safe_dump({'/**': {'ros__parameters': params}}))
    return d / 'bag'


SCEN = {'name': 'case2_square_wind', 'mode': 'dsmc', 'seed': 7, 'duration': 0.1,
        'wind': {'t_on': 0.02, 't_off': 0.05, 'w20': 'moderate'}, 'controller': {'dsmc': {'saturate': True}}}


# --- hand-computed metrics ----------------------------------------------------------------------------
def test_metrics_by_hand(tmp_path):
    m = analyze_bag(make_run(tmp_path, scenario=SCEN, params={'mode': 'dsmc', 'gain_set': 'paper'}))
    e2 = [x * x + y * y for x, y in zip(EX, EY)]
    assert m['steps'] == 10 and m['t0_s'] == 0.0 and m['t1_s'] == pytest.approx(0.09)
    assert m['prmse_cm'] == pytest.approx(100 * math.sqrt(sum(e2) / 10))
    assert m['max_position_error_m'] == pytest.approx(0.5)
    assert m["position_error_max_axis_m"] == pytest.approx([0.5, 0.15, 0.0], abs=1e-12)
    # error >= 0.1 m last at k = 4 (|e| = 0.15) -> settled at t_5
    assert m['settle_time_s'] == pytest.approx(0.05)
    assert m['armse_deg'] == pytest.approx(math.degrees(math.sqrt((0.02**2 + 0.01**2) / 10)))
    assert m['yaw_error_max_deg'] == pytest.approx(math.degrees(0.02))
    u = np.array(CMD, float)
    assert m['cse'] == pytest.approx((u**2).sum(axis=0).tolist())
    assert m['cee'] == pytest.approx([0.25 + 0.25 + 0 + 0.04, 0.01 + 0.01, 0.36 + 0.36, 0.0036 + 0.0036])
    # T 5.0 is within [0, 9.3585]; tau_y -0.6 < -0.5849 once; tau_z 0.06 > 0.0507 once
    assert m['bound_violations_cmd']['count'] == [0, 0, 1, 1]
    assert m['bound_violations_cmd']['any_steps'] == 2
    assert m['compute_time_ms']['mean'] == pytest.approx(5.5) and m['compute_time_ms']['max'] == 10.0
    assert m['fallbacks'] == 2 and m['fallback_steps'] == 2 and m['solver_status_counts'] == {'ok': 10}
    w = np.array(WIND)
    assert m['wind']['rms'] == pytest.approx(np.sqrt((w**2).mean(axis=0)).tolist())
    assert m['wind']['max_abs'][0] == pytest.approx(0.9)
    # metadata: scenario.yaml beside the bag, then params/controller.yaml
    assert (m['scenario'], m['mode'], m['seed'], m['gain_set'], m['saturate']) == (
        'case2_square_wind', 'dsmc', 7, 'paper', True)
    # the wind phase [0.02, 0.05] s: steps 2..5
    ph = m['phases']['wind']
    assert ph['steps'] == 4 and ph['window_s'] == [0.02, 0.05]
    assert ph['max_position_error_m'] == pytest.approx(0.2)
    assert ph['prmse_cm'] == pytest.approx(100 * math.sqrt(sum(e2[2:6]) / 4))
    assert ph['bound_violations_cmd']['count'] == [0, 0, 1, 1]
    assert 'run_status' in m['skipped']   # synthetic: no /sil/run_status


def test_metadata_from_the_bag_itself(tmp_path):
    """No run folder: the mode comes from /quad/controller/status; the rest is absent, not invented."""
    m = analyze_bag(make_run(tmp_path))
    assert m['mode'] == 'nmpc' and 'scenario' not in m and 'seed' not in m and 'gain_set' not in m
    assert 'phases' not in m


def test_window_by_hand(tmp_path):
    bag = make_run(tmp_path)
    m = analyze_bag(bag, window=(0.02, 0.05))       # steps 2, 3, 4, 5
    e2 = [x * x + y * y for x, y in zip(EX, EY)][2:6]
    assert m['steps'] == 4 and m['window_s'] == [0.02, 0.05]
    assert m['prmse_cm'] == pytest.approx(100 * math.sqrt(sum(e2) / 4))
    assert m['cse'][0] == pytest.approx(25 + 25 + 4.8**2 + 4.8**2)
    assert m['cee'][0] == pytest.approx(0 + 0.04 + 0)   # 5.0 -> 5.0 -> 4.8 -> 4.8
    assert m['compute_time_ms']['mean'] == pytest.approx(4.5)
    out = tmp_path / 'w.json'
    assert analyze_main([str(bag), '--window', '0.02:0.05', '--json', str(out), '--quiet']) == 0
    assert json.loads(out.read_text())['prmse_cm'] == pytest.approx(m['prmse_cm'])


def test_mcap_and_sqlite3_give_identical_tables(tmp_path):
    a = analyze_bag(make_run(tmp_path, 'a', 'mcap'))
    b = analyze_bag(make_run(tmp_path, 'b', 'sqlite3'))
    assert {k: v for k, v in a.items() if k != 'bag'} == {k: v for k, v in b.items() if k != 'bag'}
    ta, tb = (markdown_table([x]).splitlines() for x in (a, b))
    assert [ln.split('|', 2)[2] for ln in ta[2:3]] == [ln.split('|', 2)[2] for ln in tb[2:3]]
    ca, cb = (list(csv.reader(io.StringIO(csv_text([x])))) for x in (a, b))
    assert ca[0] == cb[0] and ca[1][1:] == cb[1][1:]


def test_missing_topics_skip_only_what_needs_them(tmp_path, capsys):
    bag = make_run(tmp_path, skip=(T.CMD, T.ATT_REF, T.CTRL_STATUS), scenario=SCEN)
    m = analyze_bag(bag)
    assert 'prmse_cm' in m and 'cse' not in m and 'armse_deg' not in m and 'compute_time_ms' not in m
    assert m['skipped']['cse'] == f'no {T.CMD}' and m['skipped']['armse_deg'] == f'no {T.ATT_REF}'
    assert m['skipped']['compute_time_ms'] == f'no {T.CTRL_STATUS}'
    assert analyze_main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert f'skipped cse (no {T.CMD})' in out and f'skipped armse_deg (no {T.ATT_REF})' in out
    # a scenario with wind but a bag without /quad/wind says so
    bag = make_run(tmp_path, 'nowind', skip=(T.WIND,), scenario=SCEN)
    assert 'no /quad/wind' in analyze_bag(bag)['skipped']['wind']


# --- damaged bags: one line naming the file and the damage ----------------------------------------------
def _one_error_line(capsys, argv):
    rc = analyze_main(argv)
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 1 and len(err) == 1, err
    assert 'Traceback' not in err[0]
    return err[0]


def test_truncated_and_garbage_bags(tmp_path, capsys):
    bag = make_run(tmp_path, 'good')
    mcap = next(bag.glob('*.mcap'))
    data = mcap.read_bytes()
    cut = tmp_path / 'cut'
    shutil.copytree(bag, cut)
    (cut / mcap.name).write_bytes(data[:len(data) // 2])
    line = _one_error_line(capsys, [str(cut)])
    assert str(cut / mcap.name) in line and 'truncated MCAP' in line and f'{len(data) // 2} bytes' in line
    junk = tmp_path / 'junk'
    shutil.copytree(bag, junk)
    (junk / mcap.name).write_bytes(np.random.default_rng(1).bytes(4096))
    line = _one_error_line(capsys, [str(junk)])
    assert str(junk / mcap.name) in line and 'not an MCAP file' in line
    # a storage file given directly, and a bare garbage file
    assert 'not an MCAP file' in _one_error_line(capsys, [str(junk / mcap.name)])
    g = tmp_path / 'noise.db3'
    g.write_bytes(b'\x00garbage' * 100)
    assert 'not an SQLite database' in _one_error_line(capsys, [str(g)])
    # a record whose bytes were overwritten (rosbags raises a bare OverflowError on some of these)
    mid = tmp_path / 'mid'
    shutil.copytree(bag, mid)
    b = bytearray(data)
    b[len(b) // 3:len(b) // 3 + 64] = b'\xff' * 64
    (mid / mcap.name).write_bytes(bytes(b))
    line = _one_error_line(capsys, [str(mid)])
    assert str(mid / mcap.name) in line and 'unreadable bag' in line
    # malformed metadata.yaml
    meta = tmp_path / 'meta'
    shutil.copytree(bag, meta)
    (meta / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2\n')
    line = _one_error_line(capsys, [str(meta)])
    assert 'metadata.yaml' in line and 'malformed' in line


def test_damaged_sqlite3_bag(tmp_path, capsys):
    bag = make_run(tmp_path, 'good', 'sqlite3')
    db = next(bag.glob('*.db3'))
    data = db.read_bytes()
    db.write_bytes(data[:100] + b'\xff' * (len(data) - 100))
    line = _one_error_line(capsys, [str(bag)])
    assert str(db) in line and 'unreadable bag' in line


def test_one_bad_bag_among_good_ones(tmp_path, capsys):
    good = make_run(tmp_path, 'good')
    rc = analyze_main([str(good), str(tmp_path / 'nope')])
    cap = capsys.readouterr()
    assert rc == 1 and len(cap.err.strip().splitlines()) == 1 and 'no such bag' in cap.err
    assert re.search(r'^nmpc +[0-9]', cap.out, re.M), cap.out     # the good bag's row is still printed


def test_bag_without_metadata_yaml_is_read_from_its_storage_file(tmp_path):
    bag = make_run(tmp_path)
    ref = analyze_bag(bag)
    (bag / 'metadata.yaml').unlink()
    m = analyze_bag(bag)
    assert m['prmse_cm'] == ref['prmse_cm'] and m['cse'] == ref['cse']


# --- foreign bags ----------------------------------------------------------------------------------------
@pytest.mark.parametrize('frame', ['', 'a', 'map', 'world', 'odom_1', 'base_link', 'a_rather_long_frame_name'])
@pytest.mark.parametrize('little', [True, False])
def test_raw_cdr_parser_equals_the_deserialiser(frame, little):
    """Every frame_id length (the doubles' alignment) and both byte orders."""
    V = M['geometry_msgs/msg/Vector3']
    hdr = M['std_msgs/msg/Header'](stamp=M['builtin_interfaces/msg/Time'](sec=12, nanosec=345), frame_id=frame)
    msgs = {
        'geometry_msgs/msg/PoseStamped': (M['geometry_msgs/msg/PoseStamped'](header=hdr, pose=M[
            'geometry_msgs/msg/Pose'](position=M['geometry_msgs/msg/Point'](x=1.5, y=-2.25, z=3.0),
            orientation=M['geometry_msgs/msg/Quaternion'](x=0.1, y=0.2, z=0.3, w=0.9))), 7,
            (1.5, -2.25, 3.0, 0.1, 0.2, 0.3, 0.9)),
        'geometry_msgs/msg/WrenchStamped': (M['geometry_msgs/msg/WrenchStamped'](header=hdr, wrench=M[
            'geometry_msgs/msg/Wrench'](force=V(x=1.0, y=2.0, z=3.0), torque=V(x=4.0, y=5.0, z=6.0))), 6,
            (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)),
        'geometry_msgs/msg/Vector3Stamped': (M['geometry_msgs/msg/Vector3Stamped'](header=hdr, vector=V(
            x=-1.0, y=0.5, z=7.0)), 3, (-1.0, 0.5, 7.0)),
    }
    for typ, (msg, n, want) in msgs.items():
        raw = TS.serialize_cdr(msg, typ, little_endian=little)
        ns, vals = parse_stamped(raw, n)
        assert ns == 12 * NS + 345 and vals == want, typ
    st = status(5 * NS + 7, {'mode': 'psmc', 'compute_time_ms': 1.25, '': ''}, message='m' * (len(frame) + 1))
    st.header.frame_id = frame
    raw = TS.serialize_cdr(st, 'diagnostic_msgs/msg/DiagnosticArray', little_endian=little)
    ns, entries = parse_diagnostic_array(raw)
    assert ns == 5 * NS + 7
    assert entries == [(0, 'controller', 'm' * (len(frame) + 1), 'x',
                        {'mode': 'psmc', 'compute_time_ms': '1.25', '': ''})]


def test_a_real_ros2_bag_record_gives_the_same_numbers(tmp_path):
    """What `ros2 bag record` writes differs from our recorder: rmw-serialised bytes (here rclpy's
    own serialisation when available), bag timestamps = receive time (not the header stamp, and
    out of order across topics), other frame_ids, extra topics, no run folder, no run status."""
    ours = analyze_bag(make_run(tmp_path, 'ours'))
    try:
        from rclpy.serialization import serialize_message

        from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
    except ImportError:   # pragma: no cover - rclpy is part of this workspace
        serialize_message = None

    def raw(topic, ns, msg):
        typ = T.BAG_TOPICS.get(topic, 'std_msgs/msg/String')
        if serialize_message is None or topic == T.CTRL_STATUS:
            return TS.serialize_cdr(msg, typ)
        cls = {T.POSE: PoseStamped, T.REF_POSE: PoseStamped, T.CMD: WrenchStamped, T.ATT_REF: Vector3Stamped,
               T.WIND: None}[topic]
        if cls is None:
            return TS.serialize_cdr(msg, typ)
        r = cls()
        r.header.stamp.sec, r.header.stamp.nanosec = ns // NS, ns % NS
        r.header.frame_id = 'map' if topic != T.CMD else 'fcu'
        if cls is PoseStamped:
            p, q = msg.pose.position, msg.pose.orientation
            r.pose.position.x, r.pose.position.y, r.pose.position.z = p.x, p.y, p.z
            r.pose.orientation.x, r.pose.orientation.y, r.pose.orientation.z, r.pose.orientation.w = q.x, q.y, q.z, q.w
        elif cls is WrenchStamped:
            r.wrench.force.z = msg.wrench.force.z
            r.wrench.torque.x, r.wrench.torque.y, r.wrench.torque.z = (msg.wrench.torque.x, msg.wrench.torque.y,
                                                                         msg.wrench.torque.z)
        else:
            r.vector.x, r.vector.y, r.vector.z = msg.vector.x, msg.vector.y, msg.vector.z
        return serialize_message(r)

    from rosbags.rosbag2 import StoragePlugin, Writer
    rng = np.random.default_rng(3)
    items = [(topic, ns, msg) for topic, ns, msg in messages()]
    rec = sorted(((1_700_000_000 * NS + ns + int(rng.integers(0, 5_000_000)), topic, ns, msg)
                  for topic, ns, msg in items), key=lambda x: x[0])
    path = tmp_path / 'recorded' / 'rosbag2_2024_01_01-00_00_00'
    path.parent.mkdir()
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for t_rx, topic, ns, msg in rec:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, T.BAG_TOPICS[topic], typestore=TS)
            w.write(conns[topic], t_rx, raw(topic, ns, msg))
        extra = w.add_connection('/rosout_like', 'std_msgs/msg/String', typestore=TS)
        w.write(extra, 1_700_000_000 * NS, TS.serialize_cdr(M['std_msgs/msg/String'](data='hi'), 'std_msgs/msg/String'))
    theirs = analyze_bag(path)
    for key in ('steps', 'prmse_cm', 'armse_deg', 'cse', 'cee', 'max_position_error_m', 'settle_time_s',
                'compute_time_ms', 'bound_violations_cmd', 'wind', 'mode'):
        assert theirs[key] == ours[key], key
    data = read_run(path)
    if serialize_message is not None:
        assert data.fast_path[T.POSE] == 10 and data.fast_path[T.CMD] == 10   # rmw bytes took the fast path


# --- figures ---------------------------------------------------------------------------------------------
def _img(path):
    from matplotlib.image import imread
    return imread(str(path))


def test_plots_show_the_runs(tmp_path):
    a = make_run(tmp_path, 'a', scenario=SCEN)
    # a different run: larger errors and commands
    b_dir = tmp_path / 'b'
    b_dir.mkdir()
    write_bag(b_dir / 'bag', [(t, ns, pose(ns, (3 * EX[ns // DT], 0.0, 1.0), (0, 0, 0)) if t == T.POSE else m)
                              for t, ns, m in messages()])
    assert analyze_main([str(a), '--plot', str(tmp_path / 'pa'), '--quiet']) == 0
    assert analyze_main([str(b_dir / 'bag'), '--plot', str(tmp_path / 'pb'), '--quiet']) == 0
    assert analyze_main([str(a), str(b_dir / 'bag'), '--plot', str(tmp_path / 'pab'), '--quiet']) == 0
    names = {'tracking.png', 'inputs.png', 'path3d.png', 'error.png', 'wind.png'}
    # one overview per bag, named by controller (a: DSMC with saturation, from its scenario.yaml)
    overviews = {'pa': {'overview-dsmc-sat.png'}, 'pb': {'overview-nmpc.png'},
                 'pab': {'overview-dsmc-sat.png', 'overview-nmpc.png'}}
    for d in ('pa', 'pb', 'pab'):
        assert {f.name for f in (tmp_path / d).glob('*.png')} == names | overviews[d]
    ov = _img(tmp_path / 'pa' / 'overview-dsmc-sat.png')
    assert ov.shape[:2] == (800, 1200) and ov.std() > 0.01
    assert not np.array_equal(ov, _img(tmp_path / 'pab' / 'overview-nmpc.png')[:, :, :ov.shape[2]])
    for f in names:
        ia = _img(tmp_path / 'pa' / f)
        assert ia.shape[:2] == (700, 1000), f          # 10 x 7 in at 100 dpi
        assert (tmp_path / 'pa' / f).stat().st_size < 300_000
        assert ia.std() > 0.01                          # not blank
    ta, tb, tab = (_img(tmp_path / d / 'tracking.png') for d in ('pa', 'pb', 'pab'))
    assert not np.array_equal(ta, tb) and not np.array_equal(ta, tab) and not np.array_equal(tb, tab)
    # the same bag again draws the same pixels
    assert analyze_main([str(a), '--plot', str(tmp_path / 'pa2'), '--quiet']) == 0
    assert np.array_equal(ta, _img(tmp_path / 'pa2' / 'tracking.png'))
    # the disturbance window from scenario.yaml is shaded: same bag without it draws differently
    bare = tmp_path / 'bare'
    shutil.copytree(a, bare)
    assert analyze_main([str(bare), '--plot', str(tmp_path / 'pbare'), '--quiet']) == 0
    assert not np.array_equal(ta, _img(tmp_path / 'pbare' / 'tracking.png'))
    # no /quad/wind -> no wind figure
    nw = make_run(tmp_path, 'nw', skip=(T.WIND,))
    assert analyze_main([str(nw), '--plot', str(tmp_path / 'pnw'), '--quiet']) == 0
    assert not (tmp_path / 'pnw' / 'wind.png').exists()


def test_csv_and_json_of_several_bags(tmp_path):
    a, b = make_run(tmp_path, 'a'), make_run(tmp_path, 'b', 'sqlite3')
    j, c = tmp_path / 'm.json', tmp_path / 'm.csv'
    assert analyze_main([str(a), str(b), '--json', str(j), '--csv', str(c), '--quiet']) == 0
    rows = json.loads(j.read_text())
    assert isinstance(rows, list) and len(rows) == 2
    table = list(csv.DictReader(c.open()))
    assert len(table) == 2 and float(table[0]['cse.T']) == pytest.approx(rows[0]['cse'][0])
    assert float(table[1]['compute_time_ms.mean']) == pytest.approx(5.5)
    assert table[0]['bound_violations_cmd.count.tau_y'] == '1'


# --- speed ----------------------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def bag60(tmp_path_factory):
    sys.path.insert(0, str(ROOT / 'tools'))
    try:
        from benchmark_analyze import write_run_bag
    finally:
        sys.path.pop(0)
    path = tmp_path_factory.mktemp('bench') / 'bag60'
    write_run_bag(path, 60.0)
    return path


def test_a_60s_bag_is_analysed_whole(bag60):
    # (its speed is shown by tools/benchmark_analyze.py, not timed here: a loaded CI machine
    # would make a wall-clock bound fail for no fault of the code)
    m = analyze_bag(bag60)
    assert m['steps'] == 6001 and len(read_run(bag60).series) == 7


def test_progress_of_a_growing_mcap(bag60, tmp_path):
    """McapProgress reads the last complete chunk's end stamp; a file cut anywhere never fails it."""
    mcap = next(bag60.glob('*.mcap'))
    data = mcap.read_bytes()
    grow = tmp_path / 'grow.mcap'
    seen = []
    prog = McapProgress(grow)
    for frac in (0.0, 0.001, 0.3, 0.31, 0.6, 0.9, 1.0):
        grow.write_bytes(data[:int(len(data) * frac)])
        seen.append(prog.poll())
    assert seen[0] is None and seen[1] is None
    done = [s for s in seen if s is not None]
    assert done == sorted(done) and len(set(done)) >= 2
    assert seen[-1] == 60 * NS           # the whole file: the last stamp


def test_the_bag_to_metrics_route_aligns_once(bag60, monkeypatch):
    """A bag's series are put on one time axis once (RunArrays.from_data) and every metric reads
    them through masks: io.record.align (the per-call alignment) is not called on the way."""
    from quad_psmc.io import record
    calls = {'from_data': 0}
    real = record.RunArrays.from_data.__func__

    def counted(cls, data):
        calls['from_data'] += 1
        return real(cls, data)

    def forbidden(*a, **k):
        raise AssertionError('align called')
    monkeypatch.setattr(record.RunArrays, 'from_data', classmethod(counted))
    monkeypatch.setattr(record, 'align', forbidden)
    m = analyze_bag(bag60)
    assert calls['from_data'] == 1 and m['steps'] == 6001 and 'phases' not in m
