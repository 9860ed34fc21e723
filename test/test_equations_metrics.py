"""Every metric of model.md §7 by hand, and bag alignment by stamp with a lost, a duplicated
and a late message: the expected numbers are computed here from the per-step values that went
into the bag, pairing steps by their stamps, never with the code's own alignment.
"""
import math
import warnings

import numpy as np
import pytest

from bagtools import pose, status, vec3, wrench, write_bag
from quad_psmc.io import topics as T
from quad_psmc.analysis.analyze import analyze_bag
from quad_psmc.io.bag_reader import quaternions_to_euler, read_run
from quad_psmc.io.record import align, status_series, status_strings
from quad_psmc.analysis.metrics import (armse_deg, axis_max_errors_m, bound_violations, cee, cse, flatten,
                               intersect_windows,
                               max_position_error_m, prmse_cm, settle_time_s, timing, tracking_metrics,
                               wind_stats)
from quad_psmc.core.model import QuadParams

P = QuadParams()
MS = 1_000_000
NAN = float('nan')


# --------------------------------------------------------------------------------------------
# metrics on arrays
# --------------------------------------------------------------------------------------------
def test_window_intersection_by_hand():
    """The gust window of a run cut to the window asked for on the command line (analyze --window)."""
    assert intersect_windows((2.0, 8.0), None) == (2.0, 8.0)
    assert intersect_windows((2.0, 8.0), (0.0, 30.0)) == (2.0, 8.0)
    assert intersect_windows((2.0, 8.0), (5.0, 30.0)) == (5.0, 8.0)
    assert intersect_windows((2.0, 8.0), (0.0, 6.5)) == (2.0, 6.5)
    assert intersect_windows((2.0, 8.0), (3.0, 4.0)) == (3.0, 4.0)
    assert intersect_windows((3.0, 4.0), (2.0, 8.0)) == (3.0, 4.0)
    assert intersect_windows((2.0, 8.0), (8.0, 9.0)) is None     # touching windows share no time
    assert intersect_windows((2.0, 8.0), (9.0, 10.0)) is None
    assert intersect_windows((2.0, 8.0), (0.0, 1.0)) is None
# --------------------------------------------------------------------------------------------
def test_control_energies_by_hand():
    u = np.array([[1.0, 0.1, -0.2, 0.01], [3.0, -0.1, 0.0, 0.02], [2.0, 0.0, 0.3, -0.01]])
    assert cse(u) == pytest.approx([1 + 9 + 4, 0.01 + 0.01, 0.04 + 0.09, 1e-4 + 4e-4 + 1e-4])
    assert cee(u) == pytest.approx([4 + 1, 0.04 + 0.01, 0.04 + 0.09, 1e-4 + 9e-4])
    assert cee(u[:1]) == [0.0, 0.0, 0.0, 0.0]          # one step: no differences
    assert cse(u[:1]) == pytest.approx([1.0, 0.01, 0.04, 1e-4])


def test_tracking_errors_by_hand():
    ref = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [2.0, 1.0, 1.0], [3.0, 1.0, 0.0]])
    pos = np.array([[0.0, 0.3, 1.0], [1.0, 0.0, 0.6], [2.0, 1.0, 1.0], [2.0, 1.0, 0.0]])
    # squared errors 0.09, 0.16, 0, 1 -> mean 1.25 / 4
    assert prmse_cm(ref, pos) == pytest.approx(100 * math.sqrt(1.25 / 4))
    assert max_position_error_m(ref, pos) == pytest.approx(1.0)
    assert axis_max_errors_m(ref, pos) == pytest.approx([1.0, 0.3, 0.4])
    assert math.isnan(prmse_cm(np.zeros((0, 3)), np.zeros((0, 3))))
    assert math.isnan(max_position_error_m(np.zeros((0, 3)), np.zeros((0, 3))))
    empty = axis_max_errors_m(np.zeros((0, 3)), np.zeros((0, 3)))
    assert len(empty) == 3 and all(math.isnan(v) for v in empty)


def test_armse_by_hand_with_wrapping():
    ref = np.radians([[0.0, 0.0, 179.0], [10.0, 0.0, 0.0], [0.0, -5.0, -170.0]])
    eul = np.radians([[0.0, 0.0, -179.0], [7.0, 0.0, 0.0], [0.0, -1.0, 170.0]])
    # errors (deg): 2 (wrapped), 3, 4 and 20 (wrapped) -> mean of 4, 9, 16 + 400 over 3 steps
    assert armse_deg(ref, eul) == pytest.approx(math.sqrt((4 + 9 + 416) / 3))
    assert armse_deg(np.radians([[0, 0, 180.0]]), np.radians([[0, 0, -180.0]])) == pytest.approx(0.0, abs=1e-9)
    assert math.isnan(armse_deg(np.zeros((0, 3)), np.zeros((0, 3))))


def test_settle_time_by_hand():
    t = np.arange(6) * 0.5
    ref = np.zeros((6, 3))

    ref[:, 1] = 5.0                     # a reference away from the origin: error = ref - pos, not ref + pos

    def pos(errs):
        p = np.zeros((6, 3))
        p[:, 1] = 5.0 - np.asarray(errs)
        return p
    assert settle_time_s(t, ref, pos([0.5, 0.2, 0.05, 0.2, 0.05, 0.01])) == pytest.approx(2.0)
    assert settle_time_s(t, ref, pos([0.0] * 6)) == 0.0
    assert settle_time_s(t, ref, pos([0.0, 0.0, 0.0, 0.0, 0.0, 0.125]), tol_m=0.125) is None   # at the tolerance
    assert settle_time_s(t, ref, pos([0.0, 0.0, 0.0, 0.0, 0.0, 0.2])) is None
    assert settle_time_s(t, ref, pos([0.5, 0.09, NAN, 0.0, 0.0, 0.0])) == pytest.approx(1.5)   # NaN: not settled
    assert settle_time_s(t, ref, pos([0.5, 0.3, 0.0, 0.0, 0.0, 0.0]), tol_m=0.4) == pytest.approx(0.5)
    assert settle_time_s(t[:0], ref[:0], ref[:0]) is None


def test_wind_stats_and_timing_by_hand():
    w = np.array([[3.0, 0.0, -1.0, 0.1, 0.0, 0.0], [-4.0, 2.0, 1.0, -0.3, 0.0, 0.2]])
    s = wind_stats(w)
    assert s['rms'] == pytest.approx([math.sqrt(12.5), math.sqrt(2), 1.0, math.sqrt(0.05), 0.0, math.sqrt(0.02)])
    assert s['max_abs'] == pytest.approx([4.0, 2.0, 1.0, 0.3, 0.0, 0.2])
    empty = wind_stats(np.zeros((0, 6)))
    assert set(empty) == {'rms', 'max_abs'} and len(empty['rms']) == len(empty['max_abs']) == 6
    assert all(math.isnan(v) for v in empty['rms'] + empty['max_abs'])
    ms = np.arange(1, 101, dtype=float)[::-1]
    tm = timing(ms)
    assert tm['mean'] == pytest.approx(50.5) and tm['max'] == 100.0
    assert tm['p50'] == pytest.approx(50.5) and tm['p99'] == pytest.approx(99.01)   # linear interpolation
    assert timing(np.array([2.0, 4.0])) == pytest.approx({'mean': 3.0, 'p50': 3.0, 'p99': 3.98, 'max': 4.0})
    assert set(timing(np.zeros(0))) == {'mean', 'p50', 'p99', 'max'}
    assert all(math.isnan(v) for v in timing(np.zeros(0)).values())


def test_empty_inputs_give_nan_without_numpy_warnings():
    empty3, empty4 = np.zeros((0, 3)), np.zeros((0, 4))
    with warnings.catch_warnings():
        warnings.simplefilter('error')            # 'mean of empty slice' would be an error here
        assert math.isnan(prmse_cm(empty3, empty3)) and math.isnan(armse_deg(empty3, empty3))
        assert math.isnan(max_position_error_m(empty3, empty3))
        assert cse(empty4) == [0.0] * 4 and cee(empty4) == [0.0] * 4
        assert all(math.isnan(v) for v in timing(np.zeros(0)).values())
        assert settle_time_s(np.zeros(0), empty3, empty3) is None


def test_bound_violations_by_hand():
    hi, lo = P.u_max, P.u_min
    u = np.array([[hi[0] + 0.5, 0.0, 0.0, 0.0],
                  [hi[0], hi[1] * (1 + 1e-12), lo[2] - 0.1, 0.0],      # at the bound, within tol: not counted
                  [lo[0] - 1.0, lo[1] - 0.2, 0.0, hi[3] + 0.01],
                  [1.0, 0.0, 0.0, 0.0]])
    v = bound_violations(u, P)
    assert v['count'] == [2, 1, 1, 1]
    assert v['share'] == pytest.approx([0.5, 0.25, 0.25, 0.25])
    assert v['worst_excess'] == pytest.approx([1.0, 0.2, 0.1, 0.01])
    # the excess averaged over all four steps (inside steps count 0): T (0.5 + 1.0) / 4
    assert v['mean_excess'] == pytest.approx([1.5 / 4, 0.2 / 4, 0.1 / 4, 0.01 / 4])
    assert v['any_steps'] == 3
    assert all(type(c) is int for c in v['count']) and type(v['any_steps']) is int
    one = bound_violations(np.array([[hi[0] + 1.0, 0.0, 0.0, 0.0]]), P)
    assert one['count'] == [1, 0, 0, 0] and one['share'] == pytest.approx([1.0, 0, 0, 0])
    # exactly at the tolerance is not a violation: excess 2 = tol 0.5 x max(1, |4|) (binary-exact numbers)
    q = QuadParams(b=1 / 1024, l=0.25, w_max=32.0)
    assert q.u_max[0] == 4.0
    assert bound_violations(np.array([[6.0, 0, 0, 0]]), q, tol=0.5)['count'][0] == 0
    assert bound_violations(np.array([[6.5, 0, 0, 0]]), q, tol=0.5)['count'][0] == 1
    ok = bound_violations(np.array([[1.0, 0, 0, 0]]), P)
    assert ok == {'count': [0, 0, 0, 0], 'share': [0.0] * 4, 'worst_excess': [0.0] * 4, 'mean_excess': [0.0] * 4,
                  'any_steps': 0}
    # the tolerance is relative to max(1, |bound|): 1e-9 N over 9.36 N is within it, 1e-7 N is not
    assert bound_violations(np.array([[hi[0] + 5e-9, 0, 0, 0]]), P)['count'][0] == 0
    assert bound_violations(np.array([[hi[0] + 1e-7, 0, 0, 0]]), P)['count'][0] == 1
    assert bound_violations(np.array([[0, 0, 0, hi[3] + 2e-9]]), P)['count'][3] == 1


def test_tracking_metrics_assembles_the_parts():
    ref = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    pos = np.array([[0.3, 0.0, 0.0], [0.0, 0.4, 0.0]])
    eul = np.radians([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    u = np.array([[4.0, 0, 0, 0], [5.0, 0, 0, 0]])
    m = tracking_metrics(ref, pos, np.zeros((2, 3)), eul, u, u_applied=2 * u, compute_ms=np.array([1.0, 3.0]))
    assert m['steps'] == 2
    assert m['prmse_cm'] == pytest.approx(100 * math.sqrt(0.125))
    assert m['max_position_error_m'] == pytest.approx(0.4)
    assert m['armse_deg'] == pytest.approx(math.sqrt(0.5))
    assert m['cse'] == pytest.approx([41, 0, 0, 0]) and m['cee'] == pytest.approx([1, 0, 0, 0])
    assert m['cse_applied'] == pytest.approx([164, 0, 0, 0]) and m['cee_applied'] == pytest.approx([4, 0, 0, 0])
    assert m['bound_violations_applied']['count'] == [1, 0, 0, 0]        # 10 N > 9.3585 N
    assert m['bound_violations_cmd']['count'] == [0, 0, 0, 0]
    assert m['compute_time_ms']['mean'] == pytest.approx(2.0)
    only = tracking_metrics(None, pos, None, eul, None)
    assert only == {'steps': 2}


def test_flatten_names_the_elements():
    flat = flatten({'cse': [1, 2, 3, 4], 'compute_time_ms': {'mean': 1.0}, 'phases': {'wind': {'cee': [5, 6, 7, 8]}},
                    'skipped': {'a': 'why', 'b': 'because'}, 'other': [9, 10], 'mode': 'dsmc'})
    assert flat == {'cse.T': 1, 'cse.tau_x': 2, 'cse.tau_y': 3, 'cse.tau_z': 4, 'compute_time_ms.mean': 1.0,
                    'phases.wind.cee.T': 5, 'phases.wind.cee.tau_x': 6, 'phases.wind.cee.tau_y': 7,
                    'phases.wind.cee.tau_z': 8, 'skipped': 'a: why; b: because', 'other.0': 9, 'other.1': 10,
                    'mode': 'dsmc'}
    # more elements than names: the extra ones are numbered
    assert flatten({'cse': [1, 2, 3, 4, 5]})['cse.4'] == 5


def test_quaternion_batch_conversion_clips_the_pitch():
    r = math.sqrt(0.5)
    q = np.array([[0.0, r + 1e-12, 0.0, r], [0.0, -r - 1e-12, 0.0, r], [0.0, 0.0, math.sin(0.3), math.cos(0.3)]])
    e = quaternions_to_euler(q)
    assert e[:, 1] == pytest.approx([math.pi / 2, -math.pi / 2, 0.0]) and np.all(np.isfinite(e))
    assert e[2] == pytest.approx([0.0, 0.0, 0.6])


# --------------------------------------------------------------------------------------------
# bag alignment: a lost, a duplicated and a late message
# --------------------------------------------------------------------------------------------
N = 10
STEP = 10 * MS
POS = [(0.1 * k, 0.02 * k * k, 1.0 - 0.03 * k) for k in range(N)]
REF = [(0.1 * k + 0.05 * (-1)**k, 0.0, 1.0) for k in range(N)]
EUL = [(0.01 * k, -0.02 * k, 0.1 + 0.05 * k) for k in range(N)]
ATT = [(0.015 * k, 0.0, 0.1) for k in range(N)]
CMD = [(4.0 + 0.3 * k, 0.01 * k, -0.02 * (k % 3), 0.001 * k) for k in range(N)]
MSEC = [1.0 + k for k in range(N)]
LOST_POSE, DUP_REF, LATE_POSE, LOST_ATT, DUP_CMD, LATE_CMD = 3, 5, 6, 8, 4, 2


def faulty_messages():
    """Step by step, as a recorder would write them, with the faults the issue names."""
    msgs, late = [], []
    for k in range(N):
        ns = k * STEP
        if k != LOST_POSE:                                   # lost: never written
            item = (T.POSE, ns, pose(ns, POS[k], EUL[k]))
            (late if k == LATE_POSE else msgs).append(item)
        msgs.append((T.REF_POSE, ns, pose(ns, REF[k], (0.0, 0.0, 0.0))))
        if k in (DUP_REF, LOST_POSE):                        # duplicated: the same message twice
            msgs.append((T.REF_POSE, ns, pose(ns, REF[k], (0.0, 0.0, 0.0))))
        if k != LOST_ATT:
            msgs.append((T.ATT_REF, ns, vec3(ns, ATT[k])))
        cmd = (T.CMD, ns, wrench(ns, CMD[k]))
        if k == LATE_CMD:
            late.append(cmd)
        else:
            msgs.append(cmd)
        if k == DUP_CMD:
            msgs.append(cmd)
        msgs.append((T.CTRL_STATUS, ns, status(ns, {'mode': 'dsmc', 'compute_time_ms': MSEC[k]})))
    # late: arrives (is written, with a later bag time) after every other message of the run
    return msgs + [(topic, (N + 2) * STEP, m) for topic, _, m in late]


def hand_alignment(*present):
    """Steps whose stamps are in every one of the given step sets."""
    return sorted(set.intersection(*[set(p) for p in present]))


POSE_STEPS = [k for k in range(N) if k != LOST_POSE]
ATT_STEPS = [k for k in range(N) if k != LOST_ATT]


@pytest.fixture(scope='module')
def faulty_bag(tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp('faulty') / 'bag', faulty_messages())


def test_align_pairs_steps_by_stamp(faulty_bag):
    data = read_run(faulty_bag)
    assert data.counts[T.POSE] == N - 1 and data.counts[T.REF_POSE] == N + 2 and data.counts[T.CMD] == N + 1
    t, a = align(data, [T.POSE, T.REF_POSE])
    steps = hand_alignment(POSE_STEPS, range(N))
    assert list(t) == [k * STEP for k in steps]
    assert a[T.POSE][:, :3] == pytest.approx(np.array([POS[k] for k in steps]))
    assert a[T.REF_POSE][:, :3] == pytest.approx(np.array([REF[k] for k in steps]))
    assert a[T.POSE][:, 3:] == pytest.approx(np.array([EUL[k] for k in steps]), abs=1e-12)
    # three topics: the lost attitude reference drops step 8 too
    t, a = align(data, [T.POSE, T.REF_POSE, T.ATT_REF])
    steps = hand_alignment(POSE_STEPS, range(N), ATT_STEPS)
    assert list(t) == [k * STEP for k in steps]
    assert a[T.ATT_REF] == pytest.approx(np.array([ATT[k] for k in steps]))
    assert a[T.REF_POSE][:, 0] == pytest.approx([REF[k][0] for k in steps])
    # one topic: every stamp once, in stamp order (the late command in its place, the duplicate once)
    t, a = align(data, [T.CMD])
    assert list(t) == [k * STEP for k in range(N)]
    assert a[T.CMD] == pytest.approx(np.array(CMD))


def test_align_window_is_inclusive(faulty_bag):
    data = read_run(faulty_bag)
    t, a = align(data, [T.POSE, T.REF_POSE], window=(0.02, 0.07))
    steps = [k for k in hand_alignment(POSE_STEPS, range(N)) if 2 <= k <= 7]
    assert list(t) == [k * STEP for k in steps] and steps == [2, 4, 5, 6, 7]
    assert a[T.REF_POSE][:, 0] == pytest.approx([REF[k][0] for k in steps])
    t, _ = align(data, [T.CMD], window=(0.5, 0.9))
    assert len(t) == 0
    # both ends are included with a 1e-12 s slack: a window from 1e-12 s still holds the step at 0
    assert list(align(data, [T.CMD], window=(1e-12, 0.01))[0]) == [0, STEP]
    assert list(align(data, [T.CMD], window=(-1.0, -1e-12))[0]) == [0]
    t, a = align(data, [])
    assert len(t) == 0 and t.dtype == np.int64 and a == {}
    assert status_series(data, 'compute_time_ms', window=(0.02, 0.04)) == pytest.approx([3.0, 4.0, 5.0])
    assert status_series(data, 'compute_time_ms', window=(1e-12, 0.01)) == pytest.approx([1.0, 2.0])
    assert status_series(data, 'compute_time_ms', window=(-1.0, -1e-12)) == pytest.approx([1.0])
    assert status_strings(data, 'mode', window=(0.0, 0.01)) == ['dsmc', 'dsmc']
    assert status_strings(data, 'mode', window=(0.02, 0.04)) == ['dsmc'] * 3
    assert status_strings(data, 'mode', window=(1e-12, 0.01)) == ['dsmc'] * 2
    assert status_strings(data, 'mode', window=(-1.0, -1e-12)) == ['dsmc']


def test_metrics_of_the_faulty_bag_by_hand(faulty_bag):
    m = analyze_bag(faulty_bag)
    assert m['steps'] == N - 1
    pr = hand_alignment(POSE_STEPS, range(N))
    sq = [sum((REF[k][i] - POS[k][i])**2 for i in range(3)) for k in pr]
    assert m['prmse_cm'] == pytest.approx(100 * math.sqrt(sum(sq) / len(sq)))
    assert m['max_position_error_m'] == pytest.approx(math.sqrt(max(sq)))
    ar = hand_alignment(POSE_STEPS, ATT_STEPS)
    asq = [sum((ATT[k][i] - EUL[k][i])**2 for i in range(3)) for k in ar]
    assert m['armse_deg'] == pytest.approx(math.degrees(math.sqrt(sum(asq) / len(asq))))
    assert m['cse'] == pytest.approx([sum(CMD[k][j]**2 for k in range(N)) for j in range(4)])
    assert m['cee'] == pytest.approx([sum((CMD[k][j] - CMD[k - 1][j])**2 for k in range(1, N)) for j in range(4)])
    assert m['compute_time_ms']['mean'] == pytest.approx(sum(MSEC) / N)
    w = analyze_bag(faulty_bag, window=(0.03, 0.08))
    pr = [k for k in pr if 3 <= k <= 8]
    sq = [sum((REF[k][i] - POS[k][i])**2 for i in range(3)) for k in pr]
    assert w['prmse_cm'] == pytest.approx(100 * math.sqrt(sum(sq) / len(sq)))
    assert w['cse'][0] == pytest.approx(sum(CMD[k][0]**2 for k in range(3, 9)))
    assert w['steps'] == len(pr) and w['window_s'] == [0.03, 0.08]
