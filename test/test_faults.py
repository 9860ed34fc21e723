"""Fault injection: dead, hung and interrupted nodes, bad data at run time, killed recorders,
parallel runs and real time under load. Every fault is detected, reported by name and costs at
most the last second of data; nothing is left running."""
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import start_scenario
import yaml

from bagtools import wait_for_sim_time
from quad_psmc.io import topics as T
from quad_psmc.analysis.analyze import analyze_bag
from quad_psmc.io.bag_reader import read_run
from quad_psmc.core.model import QuadParams, RotorMixer

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.ros


def scenario_file(tmp_path, duration=20.0, kind='helix', name='fault'):
    f = tmp_path / f'{name}.yaml'
    f.write_text(yaml.safe_dump({'description': 'fault test', 'duration': duration, 'seed': 0,
                                 'trajectory': {'kind': kind}}))
    return f


def start(scenario, out, *extra, mode='dsmc'):
    return start_scenario(scenario, mode, out, *extra)


def wait_for_segments(out, n, timeout=60):
    """Until the bag holds what the old recorder's bag_<n>.mcap meant: (n + 1) closed 0.5 s files
    (the bag is one chunked file now)."""
    wait_for_sim_time(out, 0.5 * (n + 1), timeout)


def node_pid(out, node):
    """The pid the runner wrote for ``node`` (OUT/logs/NODE.pid), checked to be that running node."""
    pid = int((out / 'logs' / f'{node}.pid').read_text())
    assert Path(f'/proc/{pid}/comm').read_text().strip() == node, f'{node} not running'
    return pid


def leftovers(out):
    r = subprocess.run(['pgrep', '-f', str(out)], capture_output=True, text=True)
    return r.stdout.split()


def shm_segments():
    """FastDDS data segments (the per-port files fastrtps_port* are shared and reused by design)."""
    return {p.name for p in Path('/dev/shm').glob('fastrtps_*') if not p.name.startswith('fastrtps_port')}


def test_killed_controller_is_named_and_everything_stops(tmp_path):
    shm_before = shm_segments()
    out = tmp_path / 'run'
    p = start(scenario_file(tmp_path), out)
    wait_for_segments(out, 2)
    os.kill(node_pid(out, 'controller'), signal.SIGKILL)
    t_kill = time.monotonic()
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1
    assert "node 'controller' exited with status" in err
    assert time.monotonic() - t_kill < 15.0     # detection is 0.1 s; the rest is the orderly stop
    assert leftovers(out) == []
    assert shm_segments() - shm_before == set()   # the killed node's DDS shared memory is cleaned
    # the bag is closed and readable, and holds the run up to the fault
    m = analyze_bag(out / 'bag')
    assert m['steps'] >= 150 and 'stopped by SIGINT' in m['run_status']   # 1.5 s on disk at least


def test_stopped_controller_is_detected_by_the_watchdog(tmp_path):
    out = tmp_path / 'run'
    p = start(scenario_file(tmp_path), out)
    wait_for_segments(out, 2)
    os.kill(node_pid(out, 'controller'), signal.SIGSTOP)
    t0 = time.monotonic()
    _, err = p.communicate(timeout=60)
    detected = time.monotonic() - t0
    assert p.returncode == 1
    assert "node 'controller' is stopped" in err or 'no input from controller' in err
    assert detected < 12.0
    assert leftovers(out) == []


def test_stalled_input_names_the_step_and_the_node(tmp_path):
    """A hung controller that still runs (here: stopped, with the script's watchdog disabled) is
    caught by the plant's lockstep timeout, which names the step and the node."""
    out = tmp_path / 'run'
    env = dict(os.environ, GRAPH_WATCHDOG_S='1000')
    p = start_scenario(scenario_file(tmp_path), 'dsmc', out, '--param', 'plant:step_timeout:=1.5', env=env)
    wait_for_segments(out, 2)
    os.kill(node_pid(out, 'controller'), signal.SIGSTOP)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1
    assert re.search(r'lockstep stalled at step \d+ \(t=[\d.]+ s\): no input from controller \(/quad/cmd\)', err), err
    data = read_run(out / 'bag')
    assert 'lockstep stalled' in data.run_status['message']   # the reason is in the bag
    assert leftovers(out) == []


def test_recorder_killed_with_sigkill_loses_at_most_one_second(tmp_path):
    out = tmp_path / 'run'
    p = start(scenario_file(tmp_path), out)
    wait_for_segments(out, 6)
    os.kill(node_pid(out, 'recorder'), signal.SIGKILL)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1 and 'recorder failed' in err
    plant_log = (out / 'logs' / 'plant.log').read_text()
    k_stop = int(re.search(r'stopped by SIGINT at step (\d+)', plant_log).group(1))
    m = analyze_bag(out / 'bag')     # readable as it is: every complete chunk (an unclosed file)
    assert m['steps'] >= k_stop - 100, (m['steps'], k_stop)    # at most 1 s of 100 Hz steps lost
    assert m['prmse_cm'] < 1.0
    assert leftovers(out) == []


def test_ctrl_c_of_the_script_stops_cleanly(tmp_path):
    out = tmp_path / 'run'
    p = start(scenario_file(tmp_path), out)
    wait_for_segments(out, 2)
    os.killpg(p.pid, signal.SIGINT)    # what a terminal's Ctrl-C does: the whole foreground group
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130
    assert leftovers(out) == []
    data = read_run(out / 'bag')
    assert 'stopped by SIGINT' in data.run_status['message']
    assert analyze_bag(out / 'bag')['steps'] >= 150


def test_nan_command_stops_the_plant_with_the_reason(tmp_path):
    out = tmp_path / 'run'
    p = start(scenario_file(tmp_path, duration=5.0), out, '--param', 'controller:fault_injection.nan_command_at:=2.0')
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1
    assert 'non-finite command' in err and 'step 200' in err
    data = read_run(out / 'bag')
    assert 'non-finite command' in data.run_status['message']
    pos = data.series[T.POSE].values
    assert np.all(np.isfinite(pos)) and len(pos) == 201   # never integrated the NaN
    # a failed run's plant never says 'closed' (which lets the runner count a lingering plant's run)
    assert (out / 'logs' / 'plant.heartbeat').read_text().split()[4] == 'ended'


def test_nan_reference_gives_a_safe_finite_command(tmp_path):
    out = tmp_path / 'run'
    p = start(scenario_file(tmp_path, duration=4.0, kind='hover'), out,
              '--param', 'trajectory:fault_injection.nan_reference_at:=1.0')
    _, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    data = read_run(out / 'bag')
    u = data.series[T.CMD].values
    assert np.all(np.isfinite(u))
    p_ = QuadParams()
    assert np.all(u[100:] == [p_.m * p_.g, 0, 0, 0])   # hover-like hold within the bounds
    levels = [lvl for t, lvl, _, _ in data.ctrl_status if t >= 1e9]
    assert levels and all(lvl == 2 for lvl in levels)
    assert analyze_bag(out / 'bag')['safe_holds'] == 300


def test_nan_wind_stops_the_plant_naming_the_wind(tmp_path):
    f = tmp_path / 'w.yaml'
    f.write_text(yaml.safe_dump({'duration': 4.0, 'trajectory': {'kind': 'hover'},
                                 'wind': {'w20': 'light', 't_on': 0.5, 't_off': 3.0}}))
    out = tmp_path / 'run'
    p = start(f, out, '--param', 'wind:fault_injection.nan_wind_at:=1.5')
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1 and 'non-finite wind sample' in err and 'step 150' in err


def test_a_killed_script_leaves_no_orphans(tmp_path):
    out = tmp_path / 'run'
    p = start(scenario_file(tmp_path), out)
    wait_for_segments(out, 2)
    p.kill()                     # SIGKILL: the script's traps never run
    p.wait()
    t0 = time.monotonic()
    while leftovers(out) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert leftovers(out) == []  # the nodes noticed their parent is gone and stopped
    assert analyze_bag(out / 'bag')['steps'] >= 150


def test_parallel_runs_never_see_each_other(tmp_path):
    a = start(scenario_file(tmp_path, 6.0, 'hover', 'a'), tmp_path / 'a')
    b = start(scenario_file(tmp_path, 6.0, 'helix', 'b'), tmp_path / 'b')
    for p in (a, b):
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    da, db = read_run(tmp_path / 'a' / 'bag'), read_run(tmp_path / 'b' / 'bag')
    assert len(da.series[T.POSE].t_ns) == len(db.series[T.POSE].t_ns) == 600
    assert np.all(da.series[T.REF_POSE].values[:, :3] == 0)          # hover's reference only
    assert np.abs(db.series[T.REF_POSE].values[:, :3]).max() > 0.5   # helix's only
    assert np.abs(da.series[T.POSE].values[:, :3]).max() < 1e-9
    ids = {(tmp_path / r / 'logs' / 'ros_domain_id').read_text().strip() for r in 'ab'}
    assert len(ids) == 2   # each in its own ROS_DOMAIN_ID, chosen by run_scenario.sh


def test_realtime_under_load_holds_100hz_or_counts_every_miss(tmp_path):
    hog = subprocess.Popen(['python3', '-c', 'while True: pass'])
    try:
        out = tmp_path / 'rt'
        p = start(scenario_file(tmp_path, 5.0, 'helix', 'rt'), out, '--realtime')
        _, err = p.communicate(timeout=60)
        assert p.returncode == 0, err
    finally:
        hog.kill()
        hog.wait()
    m = json.loads((out / 'metrics.json').read_text())
    assert m['steps'] == 500
    assert m['wall_time_s'] == pytest.approx(5.0, rel=0.1)    # the wall clock schedule held
    data = read_run(out / 'bag')
    # every miss is visible: a missed step applies the previous command (zero-order hold)
    cmd, applied = data.series[T.CMD], data.series[T.APPLIED]
    mix = RotorMixer(QuadParams())
    by_t = dict(zip(cmd.t_ns.tolist(), cmd.values))
    held = sum(1 for t, a in zip(applied.t_ns.tolist(), applied.values)
               if t not in by_t or not np.allclose(mix.apply(by_t[t]), a, atol=1e-12))
    # a miss whose late command equals the one held is invisible in the bag: e.g. a miss at step 0
    # of a flight that starts in hover, where the plant holds the hover command the controller sends
    p = QuadParams()
    before = [mix.apply(np.array([p.hover_thrust, 0.0, 0.0, 0.0]))] + list(applied.values[:-1])
    same = sum(1 for t, a, b in zip(applied.t_ns.tolist(), applied.values, before)
               if t in by_t and np.allclose(mix.apply(by_t[t]), a, atol=1e-12) and np.allclose(a, b, atol=1e-12))
    assert held <= m['deadline_misses'] <= held + same, (held, same)
