"""The real-time miss breakdown (analysis/deadlines.py) on timing logs written by hand: every
segment against its hand value, each miss put down to the part that was slow, GC overlaps."""
import csv

import numpy as np
import pytest

from quad_psmc.analysis.deadlines import SEGMENTS, TimingError, deadline_report, format_report, main
from quad_psmc.ros.timing_log import GcLog, TimingLog

DT = 0.01
MS = 1e-3


def write(path, head, rows):
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(head)
        w.writerows(rows)


def make_run(folder, plan, gc=()):
    """plan: per step (plant_late, state_in, preview_wait, queued, compute, cmd_out) in ms;
    a step misses when its command arrives after the period's end (as the plant decides)."""
    t0 = 1000.0
    plant, cmds, ctrl = [], [], []
    for k, (late, s_in, p_wait, q, comp, out) in enumerate(plan):
        start = t0 + k * DT
        pub = start + late * MS
        state = pub + s_in * MS
        preview = state + p_wait * MS
        begin = preview + q * MS
        done = begin + comp * MS
        arrive = done + out * MS
        deadline = start + DT
        plant.append((k, pub, deadline, int(arrive > deadline)))
        cmds.append((k * 10_000_000, arrive))
        ctrl.append((k * 10_000_000, state - 0.1 * MS, state, preview, begin, done, done, 3))
    write(folder / 'plant.timing.csv', ('step', 'published', 'deadline', 'missed'), plant)
    write(folder / 'plant-cmd.timing.csv', ('stamp_ns', 'arrived'), cmds)
    write(folder / 'controller.timing.csv', ('stamp_ns', 'pose_rx', 'twist_rx', 'preview_rx', 'start', 'computed',
                                             'published', 'iterations'), ctrl)
    write(folder / 'controller-gc.timing.csv', ('generation', 'start', 'end', 'collected'),
          [(2, t0 + a * MS, t0 + b * MS, 10) for a, b in gc])


NORMAL = (0.1, 0.3, 0.0, 0.02, 2.0, 0.3)


def test_each_segment_and_each_miss_cause(tmp_path):
    plan = [NORMAL] * 10
    plan[3] = (0.1, 0.3, 0.0, 0.02, 11.0, 0.3)    # a slow law
    plan[5] = (0.1, 0.3, 0.0, 0.02, 2.0, 9.0)     # a command delivered late
    plan[7] = (0.1, 0.3, 8.5, 0.02, 2.0, 0.3)     # the preview came late
    make_run(tmp_path, plan, gc=[(30.5, 38.0)])   # a 7.5 ms collection inside step 3's period
    r = deadline_report(tmp_path, DT)
    assert r.steps == 10 and r.missed == 3
    assert list(r.miss_steps) == [3, 5, 7]
    assert r.miss_cause == ['compute', 'cmd_out', 'preview_wait']
    assert r.miss_gc[0] == 'controller GC 7.5 ms' and r.miss_gc[1] == '' and r.miss_gc[2] == ''
    for k, name in enumerate(SEGMENTS):    # every segment back as written, on a normal step
        assert r.segments_ms[name][0] == pytest.approx(NORMAL[k], abs=1e-6)
    assert r.segments_ms['compute'][3] == pytest.approx(11.0, abs=1e-6)
    assert r.causes() == {'compute': 1, 'cmd_out': 1, 'preview_wait': 1}
    text = format_report(r)
    assert '10 steps, 3 deadline misses' in text and 'misses with a garbage collection in the step: 1 of 3' in text
    assert r.gc['controller'][0] == pytest.approx(7.5, abs=1e-6)


def test_a_command_that_never_came_and_a_late_plant(tmp_path):
    plan = [NORMAL] * 6
    plan[2] = (6.0, 0.3, 0.0, 0.02, 4.0, 0.3)     # the plant itself published 6 ms into the period
    make_run(tmp_path, plan)
    rows = list(csv.reader(open(tmp_path / 'plant-cmd.timing.csv')))
    write(tmp_path / 'plant-cmd.timing.csv', rows[0], [r for r in rows[1:] if r[0] != str(4 * 10_000_000)])
    with open(tmp_path / 'plant.timing.csv') as f:
        plant = list(csv.reader(f))
    plant[5][3] = '1'                             # step 4: the plant held the last command
    write(tmp_path / 'plant.timing.csv', plant[0], plant[1:])
    r = deadline_report(tmp_path, DT)
    assert list(r.miss_steps) == [2, 4]
    assert r.miss_cause == ['plant_late', 'command never arrived']
    assert np.isnan(r.segments_ms['cmd_out'][4])


def test_bad_folders_are_one_line_errors(tmp_path, capsys):
    with pytest.raises(TimingError, match='QUAD_PSMC_TIMING_DIR'):
        deadline_report(tmp_path)
    assert main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('deadlines: error:') and err.count('\n') == 1


def test_timing_log_writes_at_close_only_when_asked(tmp_path):
    off = TimingLog('plant', ('a', 'b'), directory='')
    off.add(1, 2.0)
    off.close()
    assert not off.on and list(tmp_path.iterdir()) == []
    log = TimingLog('plant', ('a', 'b'), directory=str(tmp_path))
    log.add(1, 2.5)
    log.add(2, float('nan'))
    assert not (tmp_path / 'plant.timing.csv').exists()      # nothing during the run
    log.close()
    rows = list(csv.reader(open(tmp_path / 'plant.timing.csv')))
    assert rows == [['a', 'b'], ['1', '2.5'], ['2', 'nan']]


def test_gc_log_sees_a_full_collection(tmp_path):
    import gc
    log = GcLog('x', directory=str(tmp_path))
    gc.collect()
    log.close()
    rows = list(csv.reader(open(tmp_path / 'x-gc.timing.csv')))
    assert rows[0] == ['generation', 'start', 'end', 'collected']
    gen, start, end = int(rows[-1][0]), float(rows[-1][1]), float(rows[-1][2])
    assert gen == 2 and end >= start
    assert log._on_gc not in gc.callbacks
