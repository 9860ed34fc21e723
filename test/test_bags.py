"""Bags as rosbag2 (Jazzy) writes them, checked by readers that are not ours; corruption, killed
writers, full disks, replay and recorded wind. The graph tests are marked ``ros``."""
import errno
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_scenario
import yaml

from bagtools import wait_for_sim_time
from mcap_check import check_mcap, log_times_never_decrease
from quad_psmc.io import topics as T
from quad_psmc.analysis.analyze import analyze_bag, json_text
from quad_psmc.cli.analyze import main as analyze_main
from quad_psmc.io.bag_reader import BagError, read_messages, read_run
from quad_psmc.io.bag_writer import BagWriter, compression_available
from quad_psmc.cli.bag_recover import main as recover_main
from quad_psmc.io import mcap_scan
from quad_psmc.io.rosbag2_meta import qos_profile

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tools'))
from benchmark_analyze import run_messages, write_run_bag  # noqa: E402

NS = 1_000_000_000
EXPECTED = [t for t in T.BAG_TOPICS if t != T.RUN_STATUS]


def writer(path, **kw):
    w = BagWriter(path, dict(T.BAG_TOPICS), expected=EXPECTED, **kw)
    for t in T.BAG_TOPICS:
        w.add_topic(t, T.BAG_TOPICS[t], [qos_profile(**T.contract_qos(t))])
    return w


def meta(bag):
    return yaml.safe_load((Path(bag) / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def assert_rosbag2_v9(bag, topics=None):
    """metadata.yaml version 9 as Jazzy writes it: QoS maps per topic, RIHS01 type hashes."""
    m = meta(bag)
    assert m['version'] == 9 and m['storage_identifier'] == 'mcap' and m['ros_distro'] == 'jazzy'
    assert list(m) == ['version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
                       'topics_with_message_count', 'compression_format', 'compression_mode', 'relative_file_paths',
                       'files', 'custom_data', 'ros_distro']
    for t in m['topics_with_message_count']:
        tm = t['topic_metadata']
        if topics is not None and tm['name'] not in topics:
            continue
        assert tm['type_description_hash'].startswith('RIHS01_') and len(tm['type_description_hash']) == 71
        qos = tm['offered_qos_profiles']
        assert isinstance(qos, list) and qos, tm['name']
        for q in qos:
            assert q['history'] in ('keep_last', 'keep_all', 'unknown') and q['reliability'] == 'reliable'
            assert q['durability'] == 'transient_local' and set(q['deadline']) == {'sec', 'nsec'}
    assert m['message_count'] == sum(t['message_count'] for t in m['topics_with_message_count'])
    return m


def assert_channels_like_rosbag2(chk):
    assert chk['header'].profile == 'ros2'
    for ch in chk['channels'].values():
        assert ch.message_encoding == 'cdr'
        assert yaml.safe_load(ch.metadata['offered_qos_profiles'])[0]['history'] in ('keep_last', 'unknown')
        assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
    for sc in chk['schemas'].values():
        assert sc.encoding == 'ros2msg' and sc.data


# --- what the writer writes, read by mcap's own reader ------------------------------------------------------
@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_the_bag_passes_an_independent_crc_checked_read(tmp_path, compression):
    if not compression_available(compression):
        pytest.skip(f'{compression} is not importable from the pinned packages')
    bag = tmp_path / 'bag'
    n = write_run_bag(bag, 5.0, compression=compression)
    assert sorted(p.name for p in bag.iterdir()) == ['bag_0.mcap', 'metadata.yaml']   # one file per run
    chk = check_mcap(bag / 'bag_0.mcap')
    assert len(chk['messages']) == n
    assert log_times_never_decrease(chk['messages'])                 # the trajectory/wind lead is reordered
    assert all(c.compression == ('' if compression == 'none' else compression) for c in chk['chunks'])
    # chunks of at most ~0.2 s of log time (what a SIGKILL can lose)
    assert max(c.message_end_time - c.message_start_time for c in chk['chunks']) <= 0.21 * NS
    assert all(log == pub for _, log, pub, _ in chk['messages'])     # log time = header stamp
    assert_channels_like_rosbag2(chk)
    m = assert_rosbag2_v9(bag)
    assert m['message_count'] == n and m['relative_file_paths'] == ['bag_0.mcap']
    # the "rosbag2" metadata record rosbag2_storage_mcap writes in every file
    from mcap.reader import make_reader
    with (bag / 'bag_0.mcap').open('rb') as f:
        recs = list(make_reader(f).iter_metadata())
    assert [r.name for r in recs] == ['rosbag2']
    assert yaml.safe_load(recs[0].metadata['serialized_metadata'])['version'] == 9
    # rosbags (another reader) reads it too, with the QoS
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as r:
        assert r.message_count == n and all(c.ext.offered_qos_profiles for c in r.connections)
    data = read_run(bag)
    assert data.warnings == [] and len(data.series[T.POSE].t_ns) == 501


def test_split_by_size_keeps_every_file_time_ordered_after_the_previous(tmp_path):
    bag = tmp_path / 'bag'
    n = write_run_bag(bag, 6.0, max_bag_size=150_000)
    files = meta(bag)['relative_file_paths']
    assert len(files) >= 3 and files == [f'bag_{i}.mcap' for i in range(len(files))]
    last, total = -1, 0
    for f in files:
        chk = check_mcap(bag / f)
        assert_channels_like_rosbag2(chk)
        msgs = chk['messages']
        assert log_times_never_decrease(msgs) and msgs[0][1] >= last
        last = msgs[-1][1]
        total += len(msgs)
    assert total == n == meta(bag)['message_count']
    assert_rosbag2_v9(bag)
    assert len(read_run(bag).series[T.POSE].t_ns) == 601
    assert analyze_bag(bag)['steps'] == 601


def test_messages_ahead_of_time_are_held_until_the_others_catch_up(tmp_path):
    bag = tmp_path / 'bag'
    w = writer(bag)
    arrival = list(run_messages(3.0))
    for topic, ns, raw in arrival:
        w.write(topic, ns, raw)
    assert w.late == 0
    w.close()
    msgs = check_mcap(bag / 'bag_0.mcap')['messages']
    assert log_times_never_decrease(msgs)
    # the file holds the very same messages, only ordered by stamp
    assert sorted((t, d) for t, _, _, d in msgs) == sorted((t, raw) for t, _, raw in arrival)


def test_a_topic_that_falls_far_behind_does_not_stall_the_bag(tmp_path):
    """A topic more than buffer_s behind no longer holds the others: its late messages are logged
    at the current log time (stamps untouched), and the file stays ordered."""
    bag = tmp_path / 'bag'
    w = writer(bag, buffer_s=0.5)
    held = []
    for topic, ns, raw in run_messages(3.0):
        if topic == T.ATT_REF and 1.0 * NS <= ns < 2.0 * NS:
            held.append((topic, ns, raw))       # this topic stops for a second...
            continue
        w.write(topic, ns, raw)
        if topic == T.ATT_REF and ns == 2.0 * NS:
            for m in held:                      # ...then its backlog comes in
                w.write(*m)
    w.close()
    assert w.late > 0
    msgs = check_mcap(bag / 'bag_0.mcap')['messages']
    assert log_times_never_decrease(msgs) and len(msgs) == sum(w.counts.values())
    assert len(read_run(bag).series[T.ATT_REF].t_ns) == 301


# --- corruption ------------------------------------------------------------------------------------------------
def _chunk_payload_offset(path, which=0.5):
    """Byte offset of a double inside a chunk's records, roughly ``which`` through the file."""
    s = mcap_scan.scan(path)
    c = s.chunks[int(len(s.chunks) * which)]
    return c.offset + c.length // 2, c


def test_a_flipped_byte_inside_a_chunk_is_detected(tmp_path, capsys):
    bag = tmp_path / 'run' / 'bag'
    write_run_bag(bag, 10.0)
    f = bag / 'bag_0.mcap'
    off, chunk = _chunk_payload_offset(f)
    raw = bytearray(f.read_bytes())
    raw[off] ^= 0x40
    f.write_bytes(bytes(raw))
    with pytest.raises(Exception, match='crc'):        # the official reader agrees it is damaged
        check_mcap(f)
    rc = analyze_main([str(bag), '--quiet'])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 1 and len(err) == 1
    lost = mcap_scan.fmt_range(chunk.start_ns, chunk.end_ns)
    assert str(f) in err[0] and 'chunk CRC mismatch' in err[0] and f'{lost} lost' in err[0], err[0]
    # --salvage: the rest is analysed, with a warning, and the metrics say what was skipped
    out = tmp_path / 'm.json'
    assert analyze_main([str(bag), '--salvage', '--quiet', '--json', str(out)]) == 0
    err = capsys.readouterr().err
    assert 'warning' in err and 'chunk CRC mismatch' in err
    m = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f'non-strict JSON: {c}'))
    assert m['damage'][0]['t0_s'] == chunk.start_ns / NS and m['damage'][0]['t1_s'] == chunk.end_ns / NS
    steps_lost = round((chunk.end_ns - chunk.start_ns) / 1e7) + 1
    assert m['steps'] == 1001 - steps_lost


def test_damage_outside_the_messages_is_detected_too(tmp_path, capsys):
    bag = tmp_path / 'bag'
    write_run_bag(bag, 3.0)
    f = bag / 'bag_0.mcap'
    raw = bytearray(f.read_bytes())
    raw[len(raw) - 8 - 29 - 40] ^= 0x01          # inside the summary
    f.write_bytes(bytes(raw))
    rc = analyze_main([str(bag), '--quiet'])
    err = capsys.readouterr().err
    assert rc == 1 and 'summary CRC mismatch' in err and 'no message lost' in err
    assert analyze_bag(bag, salvage=True)['steps'] == 301
    # bag-recover rebuilds the summary: the file passes the independent check again
    assert recover_main([str(bag)]) == 0
    assert len(check_mcap(f)['messages']) == meta(bag)['message_count']
    assert read_run(bag).warnings == []


def test_a_damaged_record_header_is_skipped_with_the_summary_index(tmp_path, capsys):
    bag = tmp_path / 'bag'
    write_run_bag(bag, 4.0)
    f = bag / 'bag_0.mcap'
    s = mcap_scan.scan(f)
    c = s.chunks[5]
    raw = bytearray(f.read_bytes())
    raw[c.offset] = 0x42                        # the chunk's opcode: the walk cannot step over it
    f.write_bytes(bytes(raw))
    line = (pytest.raises(BagError, read_run, bag)).value.args[0]
    assert 'corrupt MCAP' in line and mcap_scan.fmt_range(c.start_ns, c.end_ns) in line
    data = read_run(bag, salvage=True)
    t = data.series[T.POSE].t_ns
    assert len(t) == 401 - (round((c.end_ns - c.start_ns) / 1e7) + 1)
    assert not np.any((t >= c.start_ns) & (t <= c.end_ns))


def test_metrics_json_is_strict_json():
    text = json_text([{'bag': 'x', 'prmse_cm': math.inf, 'cse': [1.0, math.nan, 2.0, 3.0], 'ok': 1.5}])
    m = json.loads(text, parse_constant=lambda c: pytest.fail(f'non-strict JSON: {c}'))
    assert m['prmse_cm'] is None and m['cse'] == [1.0, None, 2.0, 3.0] and m['ok'] == 1.5
    assert m['non_finite'] == ['prmse_cm', 'cse[1]']


# --- a writer that dies ----------------------------------------------------------------------------------------
def test_an_unclosed_bag_is_readable_and_recovers(tmp_path, capsys):
    """What a SIGKILL leaves: flushed chunks, no summary, no metadata.yaml, maybe half a record."""
    bag = tmp_path / 'bag'
    w = writer(bag)
    for topic, ns, raw in run_messages(5.0):
        w.write(topic, ns, raw)
        if ns >= 3.0 * NS and topic == T.POSE:
            break
    durable = w.durable_ns
    os.close(w.file.stream.fd)                  # the process is gone: nothing else gets written
    f = bag / 'bag_0.mcap'
    with f.open('ab') as fh:
        fh.write(b'\x06' + (5000).to_bytes(8, 'little') + b'\x00' * 100)   # a torn chunk record
    assert not (bag / 'metadata.yaml').exists()
    data = read_run(bag)                        # readable directly, with a warning
    assert len(data.warnings) == 1 and 'unclosed' in data.warnings[0] and 'bag-recover' in data.warnings[0]
    t = data.series[T.POSE].t_ns
    assert t[-1] >= durable and t[-1] >= 3.0 * NS - 0.25 * NS     # at most the open chunk is lost
    assert recover_main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'closed' in out and 'cut 109 bytes' in out and 'metadata.yaml' in out
    chk = check_mcap(f)
    assert log_times_never_decrease(chk['messages'])
    assert_rosbag2_v9(bag)
    after = read_run(bag)
    assert after.warnings == [] and np.array_equal(after.series[T.POSE].values, data.series[T.POSE].values)
    assert recover_main([str(bag)]) == 0 and 'unchanged' in capsys.readouterr().out   # idempotent


def test_a_write_error_is_named_and_the_bag_closed(tmp_path, monkeypatch):
    bag = tmp_path / 'bag'
    w = writer(bag)
    real = os.write
    budget = {'left': 300_000}

    def write(fd, data):
        if fd == w.file.stream.fd:
            if budget['left'] <= 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            n = min(len(data), budget['left'])
            budget['left'] -= n
            return real(fd, bytes(data)[:n])
        return real(fd, data)
    monkeypatch.setattr(os, 'write', write)
    for topic, ns, raw in run_messages(10.0):
        w.write(topic, ns, raw)
    monkeypatch.setattr(os, 'write', real)
    w.close()
    assert w.error is not None
    assert w.error.startswith('no space left on device while writing bag_0.mcap; bag holds 0.00-'), w.error
    held_to = float(w.error.split('-')[-1].split()[0])
    chk = check_mcap(bag / 'bag_0.mcap')          # closed from its intact chunks: CRCs and all
    assert chk['messages'][-1][1] / NS == pytest.approx(held_to, abs=0.011)
    assert read_run(bag).warnings == [] and meta(bag)['message_count'] == len(chk['messages'])


def test_old_style_segmented_bags_are_still_read(tmp_path):
    """The previous recorder's layout: many rosbags-written files (no CRCs) and one metadata.yaml
    (version 8), a segment left open as .open_N/."""
    from bagtools import write_bag
    from test_analyze import messages
    msgs = messages()
    bag = tmp_path / 'old'
    bag.mkdir()
    files = []
    for i, part in enumerate((msgs[:30], msgs[30:])):
        seg = write_bag(tmp_path / f'seg{i}', part)
        shutil.move(str(seg / f'seg{i}.mcap'), str(bag / f'bag_{i}.mcap'))
        files.append(f'bag_{i}.mcap')
    (bag / '.open_2').mkdir()
    m = yaml.safe_load((tmp_path / 'seg0' / 'metadata.yaml').read_text())
    m['rosbag2_bagfile_information']['relative_file_paths'] = files
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(m))
    data = read_run(bag)
    assert len(data.series[T.POSE].t_ns) == 10 and data.warnings == []


# --- replayed wind, in process ---------------------------------------------------------------------------------
def test_wind_from_bag_reproduces_the_recorded_gusts_in_process(tmp_path):
    from quad_psmc.core.model import QuadParams
    from quad_psmc.io.scenario import load_scenario, prepare
    from quad_psmc.core.simulation import scenario_disturbance
    src = tmp_path / 'src' / 'bag'
    write_run_bag(src, 2.0)
    (tmp_path / 'src' / 'scenario.yaml').write_text(yaml.safe_dump({'wind': {'t_on': 0.5, 't_off': 1.5}}))
    f = tmp_path / 'replay.yaml'
    f.write_text(yaml.safe_dump({'duration': 2.5, 'trajectory': {'kind': 'hover'},
                                 'wind': {'from_bag': '../' + tmp_path.name + '/src', 'force_gain': [0.3, 0.3, 0.3]}}))
    s = load_scenario(str(f))
    assert s['wind']['t_on'] == 0.5 and s['wind']['t_off'] == 1.5      # the source run's window
    recorded = read_run(src).series[T.WIND]
    dist = scenario_disturbance(s, QuadParams())
    for k in range(250):
        out = dist(k, k * 0.01)
        want = recorded.values[k] if k < len(recorded.t_ns) else np.zeros(6)
        assert out['force'] == tuple(0.3 * want[:3]) and out['torque'] == tuple(
            np.array([0.02, 0.02, 0.002]) * want[3:]), k
    # the graph's parameter files: the wind node replays the bag, scenario.yaml names it
    nodes = prepare(s, 'dsmc', tmp_path / 'run')
    assert 'wind' in nodes
    assert yaml.safe_load((tmp_path / 'run' / 'params' / 'wind.yaml').read_text())['/**']['ros__parameters'][
        'from_bag'] == str((tmp_path / 'src').resolve())
    assert 'recorded' not in yaml.safe_load((tmp_path / 'run' / 'scenario.yaml').read_text())['wind']


def test_wind_from_bag_errors_are_one_line(tmp_path):
    from quad_psmc.io.config import ConfigError
    from quad_psmc.io.scenario import load_scenario
    f = tmp_path / 's.yaml'
    f.write_text(yaml.safe_dump({'duration': 1.0, 'trajectory': {'kind': 'hover'},
                                 'wind': {'from_bag': str(tmp_path / 'nope')}}))
    with pytest.raises(ConfigError, match='wind.from_bag: .*no such bag'):
        load_scenario(str(f))
    f.write_text(yaml.safe_dump({'duration': 1.0, 'trajectory': {'kind': 'hover'},
                                 'wind': {'from_bag': str(tmp_path), 'w20': 'light'}}))
    with pytest.raises(ConfigError, match="unknown key 'w20'"):
        load_scenario(str(f))


def test_read_messages_gives_the_recorded_qos_and_order(tmp_path):
    bag = tmp_path / 'bag'
    n = write_run_bag(bag, 1.0)
    topics, msgs, warnings = read_messages(bag)
    assert len(msgs) == n and warnings == [] and log_times_never_decrease([(None, t) for t, _, _ in msgs])
    assert topics[T.POSE].qos[0]['depth'] == 500 and topics[T.RUN_STATUS].qos[0]['depth'] == 20


# --- the graph (ROS) -------------------------------------------------------------------------------------------
WIND_RUN = {'description': 'bag tests', 'duration': 4.0, 'seed': 5, 'trajectory': {'kind': 'helix', 't_ramp': 1.0},
            'wind': {'w20': 'moderate', 't_on': 0.5, 't_off': 3.5, 'ramp_time': 0.5}}
DOMAINS = iter(range(160, 170))    # this helper's range for nodes started by hand


def ros_env():
    return dict(os.environ, ROS_DOMAIN_ID=str(next(DOMAINS)), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


@pytest.fixture(scope='module')
def source_run(tmp_path_factory):
    d = tmp_path_factory.mktemp('bags')
    f = d / 'wind_run.yaml'
    f.write_text(yaml.safe_dump(WIND_RUN))
    r = run_scenario(f, 'dsmc', d / 'src')
    assert r.returncode == 0, r.stderr
    return d / 'src'


@pytest.mark.ros
def test_the_recorders_bag_passes_the_independent_checks(source_run):
    bag = source_run / 'bag'
    chk = check_mcap(bag / 'bag_0.mcap')
    assert log_times_never_decrease(chk['messages'])
    assert_channels_like_rosbag2(chk)
    m = assert_rosbag2_v9(bag)
    counts = {t['topic_metadata']['name']: t['message_count'] for t in m['topics_with_message_count']}
    assert counts[T.POSE] == counts[T.WIND] == 400 and counts[T.RUN_STATUS] == 1
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
           for t in m['topics_with_message_count']}
    assert qos[T.POSE][0]['depth'] == 500 and qos[T.RUN_STATUS][0]['depth'] == 20   # what our publishers offer


def _recorder(env, out, topics=None, require=None):
    # ready (on /sil/ready) once each topic of ``require`` (default: ``topics``) but /sil/run_status
    # has a matched publisher
    required = [t for t in (require or topics or []) if t != T.RUN_STATUS] or ['all']
    cmd = ['ros2', 'run', 'quad_psmc', 'recorder', '--ros-args', '-p', f'output:={out}',
           '-p', 'require:=[' + ','.join(f"'{t}'" for t in required) + ']']
    if topics:
        cmd += ['-p', 'topics:=[' + ','.join(f"'{t}'" for t in topics) + ']']
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _play(env, bag, *args):
    # both ends matched: play's publishers see the recorder, and the recorder says its readers see play
    # (publisher-side matching alone let the first steps go out before the recorder accepted them)
    return subprocess.run(['ros2', 'run', 'quad_psmc', 'play', str(bag), '--wait-for-subscribers',
                           '--wait-for-ready', 'recorder', *args], env=env, capture_output=True, text=True,
                          timeout=120)


@pytest.mark.ros
def test_play_republishes_a_bag_whose_rerecording_is_the_same(source_run, tmp_path):
    env = ros_env()
    rec = _recorder(env, tmp_path / 'again', require=list(read_messages(source_run / 'bag')[0]))
    try:
        r = _play(env, source_run / 'bag', '--rate', '8')
        assert r.returncode == 0, r.stderr
        rec.wait(timeout=60)
    finally:
        rec.kill() if rec.poll() is None else None
    assert rec.returncode == 0, rec.stdout.read()
    a_topics, a, _ = read_messages(source_run / 'bag')
    b_topics, b, _ = read_messages(tmp_path / 'again')
    # every message, its bytes and log time (messages of one log time may come in either order)
    assert len(a) == 3601 and sorted(a) == sorted(b)
    assert [m[0] for m in b] == sorted(m[0] for m in b)   # and the re-recording is time-ordered
    assert {k: (v.count, v.qos) for k, v in a_topics.items()} == {k: (v.count, v.qos) for k, v in b_topics.items()}
    check_mcap(tmp_path / 'again' / 'again_0.mcap')   # named as rosbag2 names it: <bag dir>_<n>.mcap


@pytest.mark.ros
def test_play_drives_clock_when_the_bag_has_none_and_honours_start(source_run, tmp_path):
    env = ros_env()
    rec = _recorder(env, tmp_path / 'clocked', topics=[T.CLOCK, T.POSE, T.RUN_STATUS])
    try:
        r = _play(env, source_run / 'bag', '--rate', '8', '--topics', T.POSE, T.RUN_STATUS, '--start', '1.0')
        assert r.returncode == 0, r.stderr
        rec.wait(timeout=60)
    finally:
        rec.kill() if rec.poll() is None else None
    data = read_run(tmp_path / 'clocked')
    pose = data.series[T.POSE].t_ns
    assert pose[0] == 1 * NS and len(pose) == 300
    _, msgs, _ = read_messages(tmp_path / 'clocked', [T.CLOCK])
    from bagtools import TS
    clock = [int(TS.deserialize_cdr(raw, 'rosgraph_msgs/msg/Clock').clock.sec) * NS
             + TS.deserialize_cdr(raw, 'rosgraph_msgs/msg/Clock').clock.nanosec for _, _, raw in msgs]
    assert clock == sorted(clock) and set(pose.tolist()) <= set(clock)   # /clock at every replayed time
    assert r.returncode == 0 and 'not in the bag' in _play(env, source_run / 'bag', '--topics', '/nope').stderr


@pytest.mark.ros
def test_wind_from_bag_flies_a_new_run_through_the_same_gusts(source_run, tmp_path):
    from quad_psmc.controllers.smc import SMC  # noqa: F401 - the mode exists in this build
    f = tmp_path / 'replay.yaml'
    f.write_text(yaml.safe_dump({'duration': 4.0, 'trajectory': {'kind': 'helix', 't_ramp': 1.0},
                                 'wind': {'from_bag': str(source_run)}}))
    r = run_scenario(f, 'smc', tmp_path / 'replay')
    assert r.returncode == 0, r.stderr
    a, b = read_run(source_run / 'bag').series[T.WIND], read_run(tmp_path / 'replay' / 'bag').series[T.WIND]
    assert np.array_equal(a.t_ns, b.t_ns) and np.array_equal(a.values, b.values)   # bit for bit
    assert np.abs(a.values).max() > 0.5
    # the in-process loop flies the same gusts: the graph run equals it
    from quad_psmc.controllers import make_controller
    from quad_psmc.io.config import gain_set, quad_params
    from quad_psmc.io.scenario import load_scenario
    from quad_psmc.core.simulation import run_scenario_in_process
    sim = run_scenario_in_process(load_scenario(str(f)), make_controller('smc', quad_params(), 0.01,
                                                                         gain_set('tuned', 'smc')))
    pos = read_run(tmp_path / 'replay' / 'bag').series[T.POSE].values[:, :3]
    assert np.max(np.abs(pos - sim.x[:, [0, 2, 4]])) < 1e-9
    m = json.loads((tmp_path / 'replay' / 'metrics.json').read_text())
    assert m['phases']['wind']['window_s'] == [0.5, 3.5]     # the source run's gust window


def _pid(out, node):
    return int((out / 'logs' / f'{node}.pid').read_text())


@pytest.mark.ros
def test_a_killed_recorder_loses_at_most_a_second_and_the_bag_recovers(tmp_path, capsys):
    f = tmp_path / 'long.yaml'
    f.write_text(yaml.safe_dump({'duration': 30.0, 'trajectory': {'kind': 'helix'}}))
    out = tmp_path / 'run'
    p = subprocess.Popen([str(ROOT / 'scripts' / 'run_scenario.sh'), str(f), 'dsmc', '--out', str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    wait_for_sim_time(out, 3.0, 60, p)
    os.kill(_pid(out, 'recorder'), signal.SIGKILL)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1 and 'recorder failed (status 137)' in err and 'bag-recover' in err, err
    k_stop = int(re.search(r'stopped by SIGINT at step (\d+)', (out / 'logs' / 'plant.log').read_text()).group(1))
    bag = out / 'bag'
    data = read_run(bag)                                  # readable as it is
    assert any('unclosed' in w for w in data.warnings)
    steps = len(data.series[T.POSE].t_ns)
    assert steps >= k_stop - 100, (steps, k_stop)          # at most 1 s of 100 Hz steps lost
    assert recover_main([str(out)]) == 0                  # a run folder is fine too
    chk = check_mcap(bag / 'bag_0.mcap')
    assert log_times_never_decrease(chk['messages'])
    assert_rosbag2_v9(bag)
    after = read_run(bag)
    assert after.warnings == [] and len(after.series[T.POSE].t_ns) == steps
    assert analyze_bag(bag)['prmse_cm'] < 1.0


@pytest.fixture
def small_disk(tmp_path):
    mnt = tmp_path / 'small'
    mnt.mkdir()
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=1m', 'tmpfs', str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {r.stderr.strip()}')
    try:
        yield mnt
    finally:
        subprocess.run(['umount', '-l', str(mnt)], check=False)


@pytest.mark.ros
def test_a_full_disk_ends_the_run_with_the_reason_printed(small_disk, tmp_path):
    f = tmp_path / 'long.yaml'
    f.write_text(yaml.safe_dump({'duration': 30.0, 'trajectory': {'kind': 'helix'}}))
    out = small_disk / 'run'
    r = run_scenario(f, 'dsmc', out)
    assert r.returncode == 1
    m = re.search(r'recorder failed \(status 1\): recorder: error: no space left on device while writing '
                  r'bag_0\.mcap; bag holds 0\.00-([\d.]+) s', r.stderr)
    assert m, r.stderr
    held = float(m.group(1))
    assert 1.0 < held < 30.0
    # the room it held from the start closed the bag: summary, CRCs, metadata.yaml, all of it readable
    bag = out / 'bag'
    assert sorted(p.name for p in bag.iterdir()) == ['bag_0.mcap', 'metadata.yaml']
    chk = check_mcap(bag / 'bag_0.mcap')
    assert log_times_never_decrease(chk['messages'])
    assert_rosbag2_v9(bag)
    data = read_run(bag)
    t = data.series[T.POSE].t_ns
    assert data.warnings == [] and t[0] == 0 and abs(t[-1] / NS - held) <= 0.011   # what it says it holds
    assert not (out / 'metrics.json').exists()


def test_an_unchunked_mcap_without_crcs_reads_the_same(tmp_path):
    """rosbag2's own MCAP layouts: schemas and channels outside chunks, no chunk CRCs (its
    default), or no chunks at all (its 'fastwrite' preset)."""
    from mcap.writer import CompressionType, Writer
    ours = tmp_path / 'ours'
    write_run_bag(ours, 2.0)
    want = analyze_bag(ours)
    _, msgs, _ = read_messages(ours)
    topics, _, _ = read_messages(ours)
    for chunked in (False, True):
        bag = tmp_path / f'fast{chunked}'
        bag.mkdir()
        with (bag / 'fast_0.mcap').open('wb') as f:
            w = Writer(f, use_chunking=chunked, enable_crcs=False, compression=CompressionType.NONE)
            w.start(profile='ros2', library='rosbag2-like')
            ids = {}
            for name, t in topics.items():
                sid = w.register_schema(t.type, 'ros2msg', b'')
                ids[name] = w.register_channel(name, 'cdr', sid, {'offered_qos_profiles': '', 'topic_type_hash': ''})
            for log, topic, raw in msgs:
                w.add_message(ids[topic], log + 1_700_000_000 * NS, raw, log)
            w.finish()
        got = analyze_bag(bag)
        for key in ('steps', 'prmse_cm', 'armse_deg', 'cse', 'cee', 'compute_time_ms', 'wind', 'run_status'):
            assert got[key] == want[key], (chunked, key)


def test_sqlite3_storage_is_still_written_and_read(tmp_path):
    bag = tmp_path / 'bag'
    w = BagWriter(bag, dict(T.BAG_TOPICS), storage='sqlite3', expected=EXPECTED)
    for t in T.BAG_TOPICS:
        w.add_topic(t, T.BAG_TOPICS[t], [qos_profile(**T.contract_qos(t))])
    for topic, ns, raw in run_messages(2.0):
        w.write(topic, ns, raw)
    w.close()
    m = meta(bag)
    assert m['version'] == 9 and m['storage_identifier'] == 'sqlite3'
    assert all(t['topic_metadata']['offered_qos_profiles'] for t in m['topics_with_message_count'])
    assert analyze_bag(bag)['steps'] == 201
    topics, msgs, _ = read_messages(bag)
    assert len(msgs) == sum(t.count for t in topics.values()) and topics[T.POSE].qos[0]['depth'] == 500


def test_a_topic_nobody_publishes_does_not_hold_the_bag_back(tmp_path):
    bag = tmp_path / 'bag'
    w = writer(bag)
    w.set_expected([t for t in EXPECTED if t != T.WIND])    # (the recorder: topics with a publisher)
    for topic, ns, raw in run_messages(2.0):
        if topic != T.WIND:
            w.write(topic, ns, raw)
    assert w.durable_ns >= 1.7 * NS and w.late == 0
    w.close()
    assert log_times_never_decrease(check_mcap(bag / 'bag_0.mcap')['messages'])


def test_the_cached_message_definitions_are_the_type_stores(tmp_path):
    """The schemas a bag carries come from a cache file (io/msgdefs.py) once known: the same text,
    MD5 and RIHS01 hash as rosbags' store, for every type a bag may hold; a second reader of the
    file answers without building the store; a damaged file is rebuilt."""
    from rosbags.typesys import Stores, get_typestore

    from quad_psmc.io.msgdefs import MessageDefinitions
    from quad_psmc.io.topics import TOPIC_TYPES
    store = get_typestore(Stores.ROS2_JAZZY)
    path = tmp_path / 'msgdefs.json'
    first = MessageDefinitions(path)
    types = sorted(set(TOPIC_TYPES.values()))
    for t in types:
        assert first.generate_msgdef(t) == store.generate_msgdef(t, ros_version=2)
        assert first.hash_rihs01(t) == store.hash_rihs01(t)
    assert first.store_built
    second = MessageDefinitions(path)
    assert [second.generate_msgdef(t) for t in types] == [first.generate_msgdef(t) for t in types]
    assert [second.hash_rihs01(t) for t in types] == [store.hash_rihs01(t) for t in types]
    assert not second.store_built                       # the file alone answered
    with pytest.raises(Exception, match='unknown'):
        second.hash_rihs01('foo_msgs/msg/Nothing')      # not a type: the store says so, nothing cached
    path.write_text('{"geometry_msgs/msg/PoseStamped": 3')  # a damaged file
    third = MessageDefinitions(path)
    assert third.hash_rihs01('geometry_msgs/msg/PoseStamped') == store.hash_rihs01('geometry_msgs/msg/PoseStamped')
    assert third.store_built
