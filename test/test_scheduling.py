"""Real-time priority (ros/scheduling.py): who decides it, what reaches the nodes, and that every
thread of a process really ends up on SCHED_FIFO."""
import os
import subprocess
import sys
import textwrap

import pytest
import yaml

from quad_psmc.cli import scenario as scenario_cli
from quad_psmc.io.scenario import load_scenario, prepare
from quad_psmc.ros import scheduling
from quad_psmc.ros.scheduling import DEFAULT_PRIORITY, SchedulingError, choose_priority, fifo_refused, use_fifo

REFUSED = 'SCHED_FIFO priority 40 not permitted (Operation not permitted): it needs root'


def refused(p):
    return REFUSED.replace('40', str(p))


def test_default_is_fifo_where_allowed(monkeypatch):
    monkeypatch.setattr(scheduling, 'fifo_refused', lambda p: None)
    assert choose_priority(None, realtime=True) == (DEFAULT_PRIORITY, None)
    assert choose_priority(None, realtime=False) == (DEFAULT_PRIORITY, None)   # lockstep too (speed only)
    assert choose_priority(0, realtime=True) == (0, None)           # asked off: off
    assert choose_priority(7, realtime=False) == (7, None)          # asked: given


def test_refused_default_is_a_note_and_a_refused_request_an_error(monkeypatch):
    monkeypatch.setattr(scheduling, 'fifo_refused', lambda p: REFUSED)
    prio, note = choose_priority(None, realtime=True)
    assert prio == 0 and REFUSED in note and 'deadline misses' in note
    assert choose_priority(None, realtime=False) == (0, None)   # lockstep: only slower, no note
    with pytest.raises(SchedulingError, match='not permitted'):
        choose_priority(30, realtime=True)
    with pytest.raises(SchedulingError, match='outside 0..98'):
        choose_priority(99, realtime=True)


def test_fifo_refused_names_the_reason(monkeypatch):
    def deny(*a):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(os, 'sched_setscheduler', deny)
    why = fifo_refused(40)
    assert 'not permitted' in why and 'ulimit -r 40' in why
    with pytest.raises(SchedulingError, match='CAP_SYS_NICE'):
        use_fifo(40)
    assert use_fifo(0) == 0          # 0 touches nothing (the denying call is never made)


def test_prepare_gives_the_priority_to_plant_and_controller_only(tmp_path):
    s = load_scenario('helix')
    prepare(s, 'psmc', tmp_path, realtime=True, sched_priority=33)
    params = {f.stem: yaml.safe_load(f.read_text())['/**']['ros__parameters'] for f in (tmp_path / 'params').iterdir()}
    assert params['plant']['sched_priority'] == 33 and params['controller']['sched_priority'] == 33
    assert all('sched_priority' not in p for n, p in params.items() if n not in ('plant', 'controller'))
    assert yaml.safe_load((tmp_path / 'scenario.yaml').read_text())['sched_priority'] == 33


def test_cli_prints_the_note_or_fails_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(scheduling, 'fifo_refused', refused)
    assert scenario_cli.main(['prepare', 'helix', '--mode', 'dsmc', '--out', str(tmp_path / 'a'), '--realtime']) == 0
    err = capsys.readouterr().err
    assert err.startswith('note: real time at the normal scheduler') and err.count('\n') == 1
    assert scenario_cli.main(['prepare', 'helix', '--mode', 'dsmc', '--out', str(tmp_path / 'b'), '--realtime',
                              '--rt-priority', '20']) == 2
    err = capsys.readouterr().err
    assert err.startswith('error: SCHED_FIFO priority 20 not permitted') and err.count('\n') == 1


@pytest.mark.skipif(fifo_refused(10) is not None, reason='this machine refuses SCHED_FIFO to this user')
def test_every_thread_of_the_process_moves_to_fifo():
    code = textwrap.dedent('''
        import os, threading, time
        from quad_psmc.ros.scheduling import use_fifo
        stop = threading.Event()
        threads = [threading.Thread(target=stop.wait) for _ in range(3)]
        for t in threads: t.start()
        moved = use_fifo(10)
        late = threading.Thread(target=stop.wait); late.start()     # started after: inherits
        tids = [int(t) for t in os.listdir('/proc/self/task')]
        pol = {os.sched_getscheduler(t) for t in tids}
        prio = {os.sched_getparam(t).sched_priority for t in tids}
        stop.set()
        print(moved, len(tids), pol == {os.SCHED_FIFO}, prio == {10})
    ''')
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    moved, total, all_fifo, all_prio = r.stdout.split()
    assert int(moved) == 4 and int(total) == 5 and all_fifo == 'True' and all_prio == 'True'
