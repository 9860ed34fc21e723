"""The nodes' serialized messages (ros/wire.py) against rclpy's own serialization: the same bytes
(up to padding, which rclpy leaves uninitialised) and the same values both ways."""
import struct

import numpy as np
import pytest

serialization = pytest.importorskip('rclpy.serialization')
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from quad_psmc.core.trajectories import make_trajectory  # noqa: E402
from quad_psmc.io import topics as T  # noqa: E402
from quad_psmc.ros import messages as M  # noqa: E402
from quad_psmc.io.topics import NS_PER_S  # noqa: E402
from quad_psmc.ros import wire as W  # noqa: E402

ser, deser = serialization.serialize_message, serialization.deserialize_message
NS = 12 * NS_PER_S + 340_000_000
RNG = np.random.default_rng(0)


def same_but_padding(a: bytes, b: bytes, fields):
    """Equal length, and equal everywhere except the padding bytes ``fields`` does not cover."""
    assert len(a) == len(b)
    for lo, hi in fields:
        assert a[lo:hi] == b[lo:hi], (lo, hi)


def test_stamped_messages_match_rclpy():
    x = RNG.normal(size=12)
    cases = [(W.pose(NS, x[0:3], x[6:9]), M.make_pose(NS, x[0:3], x[6:9]), PoseStamped, 7, 'world'),
             (W.twist(NS, x[3:6], x[9:12]), M.make_twist(NS, x[3:6], x[9:12]), TwistStamped, 6, 'world'),
             (W.wrench(NS, x[:4]), M.make_wrench(NS, x[:4]), WrenchStamped, 6, 'base_link'),
             (W.vector3(NS, x[:3]), M.make_vector3(NS, x[:3]), Vector3Stamped, 3, 'world')]
    for raw, typed, cls, n, frame in cases:
        ref = ser(typed)
        head = 4 + 12 + len(frame) + 1
        start = 4 + ((12 + len(frame) + 1 + 7) & ~7)
        same_but_padding(raw, ref, [(0, head), (start, start + 8 * n)])
        assert ser(deser(raw, cls)) [start:] == ref[start:]          # rclpy reads our bytes
        codec = {7: W.POSE, 3: W.VECTOR3}.get(n, W.TWIST if frame == 'world' else W.WRENCH)
        ns, values = codec.decode(ref)                                # and we read rclpy's
        assert ns == NS and values == codec.decode(raw)[1]
    assert W.clock(NS) == ser(M.make_clock(NS)) and W.stamp_ns(ser(M.make_clock(NS))) == NS
    assert M.stamp_ns(deser(W.clock(NS), Clock).clock) == NS
    ns, u = W.wrench_u(ser(M.make_wrench(NS, x[:4])))
    assert ns == NS and np.array_equal(u, M.wrench_to_u(M.make_wrench(NS, x[:4])))


def test_decoders_take_any_frame_id_and_big_endian():
    m = M.make_pose(NS, (1.0, 2.0, 3.0), (0.1, 0.2, 0.3), frame='a_much_longer_frame')
    ns, v = W.POSE.decode(ser(m))
    assert ns == NS and v[:3] == (1.0, 2.0, 3.0)
    be = bytearray(W.POSE.encode(NS, range(7)))
    be[1] = 0
    payload = bytes(be[4:])
    swapped = (payload[0:4][::-1] + payload[4:8][::-1] + payload[8:12][::-1] + payload[12:24]
               + b''.join(payload[24 + 8 * i:32 + 8 * i][::-1] for i in range(7)))
    assert W.POSE.decode(bytes(be[:4]) + swapped) == (NS, tuple(float(i) for i in range(7)))
    with pytest.raises(W.CdrError):
        W.POSE.decode(b'\x00\x01\x00\x00' + b'\x00' * 20)


def test_preview_round_trip_matches_rclpy():
    ref = make_trajectory('figure8').preview(3.21, 16, 0.05)
    raw = W.PreviewCodec(16).encode(ref)
    typed = ser(M.make_preview(ref))
    n = 8 * 16 * len(T.PREVIEW_FIELDS)
    assert len(raw) == len(typed) and raw[-n:] == typed[-n:]
    assert deser(raw, Float64MultiArray).layout == M.make_preview(ref).layout
    for got in (W.preview_from_bytes(raw), M.preview_from_msg(deser(raw, Float64MultiArray))):
        for field in ('t', 'pos', 'vel', 'acc', 'yaw', 'yaw_rate'):
            assert np.array_equal(getattr(got, field), getattr(ref, field)), field
    got = W.preview_from_bytes(raw)
    got.pos[0, 0] = 1.0      # writable, like the typed path's arrays
    with pytest.raises(ValueError):
        W.PreviewCodec(15).encode(ref)


def test_diagnostics_match_rclpy():
    values = {'mode': 'nmpc', 'compute_time_ms': 0.123456789, 'safe_holds': 0, 'fallback': None, 'x': float('nan'),
              'terminal_band_active': False, 'iterations': 8}
    raw = W.diagnostics(NS, 'controller', 1, 'a message', values)
    m = deser(raw, DiagnosticArray)
    typed = M.make_diagnostics(NS, 'controller', 1, 'a message', values)
    assert M.stamp_ns(m.header.stamp) == NS and m.status[0].level == typed.status[0].level
    assert (m.status[0].name, m.status[0].message, m.status[0].hardware_id) == ('controller', 'a message', 'quad_psmc')
    assert M.diagnostics_values(m) == M.diagnostics_values(typed)
    assert len(raw) == len(ser(typed))
    # the same name, level, message and count again (the part built once is reused): other
    # stamps, keys of other lengths and values give rclpy's message every time
    rng = np.random.default_rng(2)
    for j in range(30):
        ns = NS + j * 10_000_003
        vals = {'k' * int(rng.integers(1, 9)): float(rng.normal()), 'mode': 'psmc' if j % 2 else 'dsmc',
                'n' * int(rng.integers(1, 5)): int(rng.integers(0, 10**int(rng.integers(1, 12))))}
        raw = W.diagnostics(ns, 'controller', 0, 'unchanged', vals)
        typed = M.make_diagnostics(ns, 'controller', 0, 'unchanged', vals)
        m = deser(raw, DiagnosticArray)
        assert M.stamp_ns(m.header.stamp) == ns and M.diagnostics_values(m) == M.diagnostics_values(typed)
        assert m.status[0].message == 'unchanged' and len(raw) == len(ser(typed))


def test_status_throttle_sends_full_on_change_and_every_n():
    th = W.StatusThrottle(full_every=4)
    base = {'mode': 'psmc', 'compute_time_ms': 1.0, 'iterations': 3, 'safe_holds': 0, 'fallbacks_total': 0}
    steps = [dict(base), dict(base, compute_time_ms=2.0), dict(base, iterations=5), dict(base, fallbacks_total=1),
             dict(base, fallbacks_total=1), dict(base, fallbacks_total=1), dict(base, fallbacks_total=1),
             dict(base, fallbacks_total=1), dict(base, fallbacks_total=1)]
    msgs = [deser(th.encode(k, 'controller', 0, 'psmc', v), DiagnosticArray).status[0] for k, v in enumerate(steps)]
    full = [st.message != T.CTRL_STATUS_UNCHANGED for st in msgs]
    assert full == [True, False, False, True, False, False, False, True, False]
    compact = {kv.key: kv.value for kv in msgs[1].values}
    assert compact == {'mode': 'psmc', 'compute_time_ms': '2.0', 'iterations': '3'}
    assert (th.full, th.compact) == (3, 6)
    with pytest.raises(ValueError):
        W.StatusThrottle(0)


def test_many_stamped_messages_read_as_arrays_are_read_one_by_one():
    """io/cdr.py's ``parse_stamped_many`` (the bag reader's array read) gives exactly what
    ``parse_stamped`` gives message by message, in either byte order and for any frame_id; a
    group whose messages differ in layout is refused (None) so that it is read one by one."""
    from quad_psmc.io.cdr import parse_stamped, parse_stamped_many
    rng = np.random.default_rng(5)
    values = rng.normal(size=(40, 7)) * 10.0 ** rng.integers(-300, 300, size=(40, 7))
    stamps = [int(v) for v in rng.integers(-2**31 * NS_PER_S // 2, 2**31 * NS_PER_S // 2, size=40)]
    stamps = [max(s, 0) for s in stamps]   # Time.sec is int32, nanosec uint32
    for frame in ('world', '', 'a_much_longer_frame'):
        raws = [ser(M.make_pose(ns, v[:3], (0.1, 0.2, 0.3), frame=frame)) for ns, v in zip(stamps, values)]
        raws = [bytes(r[:-56]) + np.asarray(v, '<f8').tobytes() for r, v in zip(raws, values)]
        ns, vals = parse_stamped_many([memoryview(r) for r in raws], 7)
        one = [parse_stamped(r, 7) for r in raws]
        assert ns.tolist() == [o[0] for o in one] == stamps
        assert vals.tolist() == [list(o[1]) for o in one]
        assert np.array_equal(vals.view(np.int64), values.view(np.int64))   # every bit
    be = []
    for ns, v in zip(stamps[:5], values[:5]):
        sec, nsec = divmod(ns, NS_PER_S)
        be.append(b'\x00\x00\x00\x00' + struct.pack('>iII6s6x7d', sec, nsec, 6, b'world\x00', *v))
    ns, vals = parse_stamped_many(be, 7)
    assert ns.tolist() == [parse_stamped(r, 7)[0] for r in be] and vals.tolist() == values[:5].tolist()
    a = ser(M.make_pose(NS, (1.0, 2.0, 3.0), (0, 0, 0), frame='abcd'))
    b = ser(M.make_pose(NS, (1.0, 2.0, 3.0), (0, 0, 0), frame='abcdefg'))   # the same size after padding
    assert len(a) == len(b) and parse_stamped_many([a, b], 7) is None
    assert parse_stamped_many([a, a[:-8]], 7) is None and parse_stamped_many([a], 9) is None
    assert parse_stamped_many([], 7) is None


def test_the_bag_reader_reads_the_same_with_and_without_array_reads(tmp_path, monkeypatch):
    from quad_psmc.io import bag_reader
    from quad_psmc.io.bag_writer import BagWriter
    topics = {T.POSE: 'geometry_msgs/msg/PoseStamped', T.CMD: 'geometry_msgs/msg/WrenchStamped',
              T.ATT_REF: 'geometry_msgs/msg/Vector3Stamped'}
    w = BagWriter(tmp_path / 'bag', topics)
    rng = np.random.default_rng(1)
    for k in range(300):
        ns = k * 10_000_000
        w.write(T.POSE, ns, W.POSE.encode(ns, rng.normal(size=7)))
        w.write(T.CMD, ns, W.WRENCH.encode(ns, rng.normal(size=6)))
        w.write(T.ATT_REF, ns, W.VECTOR3.encode(ns, rng.normal(size=3)))
    w.close()
    fast = bag_reader.read_run(tmp_path / 'bag')
    monkeypatch.setattr(bag_reader, 'parse_stamped_many', lambda raws, n: None)
    slow = bag_reader.read_run(tmp_path / 'bag')
    assert set(fast.series) == set(slow.series) == set(topics)
    for topic in topics:
        a, b = fast.series[topic], slow.series[topic]
        assert np.array_equal(a.t_ns, b.t_ns) and np.array_equal(a.values, b.values), topic
        assert a.values.shape[0] == 300


def test_a_decoded_preview_is_checked_for_finite_values_once():
    """A preview decoded from its message carries the one array its fields are views of; a NaN or
    inf in any field is found there, as by the field-by-field check."""
    traj = make_trajectory('helix')
    ref = traj.preview(1.0, 16, 0.01)
    raw = W.PreviewCodec(16).encode(ref)
    for name in ('t', 'pos', 'vel', 'acc', 'yaw', 'yaw_rate'):
        for bad in (float('nan'), float('inf')):
            dec = W.preview_from_bytes(raw)
            assert dec.rows is not None and dec.is_finite()
            field = getattr(dec, name)
            field[(3, 1) if field.ndim == 2 else 3] = bad
            assert not dec.is_finite(), (name, bad)
            dec.rows = None
            assert not dec.is_finite(), (name, bad)   # the field-by-field check agrees
