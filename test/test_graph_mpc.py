"""NMPC and PSMC in the ROS graph: every trajectory closes the loop with the tuned sets, and the
controller's mode can be switched at run time (parameter service) without a jump beyond what
the new law asks for."""
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import run_scenario
import yaml

from quad_psmc.io import topics as T
from quad_psmc.analysis.analyze import analyze_bag
from quad_psmc.cli.progress import read_heartbeat_times
from quad_psmc.io.bag_reader import read_run
from quad_psmc.io.record import align
from quad_psmc.io.config import gain_set, quad_params
from quad_psmc.controllers import make_controller
from quad_psmc.core.model import body_to_euler_rates
from quad_psmc.core.trajectories import make_trajectory

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.ros


@pytest.fixture(scope='module', autouse=True)
def compiled_solvers():
    """Build (or load) the tuned solvers once, so a node start or a mode switch finds them cached."""
    for mode in ('nmpc', 'psmc'):
        make_controller(mode, quad_params(), 0.01, gain_set('tuned', mode)).warmup()


def scenario(tmp_path, kind, duration=6.0):
    f = tmp_path / f'{kind}.yaml'
    f.write_text(yaml.safe_dump({'duration': duration, 'seed': 0, 'trajectory': {'kind': kind}}))
    return f


@pytest.mark.parametrize('mode', ['nmpc', 'psmc'])
@pytest.mark.parametrize('kind,bound_cm', [('hover', 0.01), ('line', 0.5), ('helix', 0.5), ('figure8', 0.5),
                                           ('square', 0.5)])
def test_mpc_modes_track_every_trajectory_in_the_graph(tmp_path, mode, kind, bound_cm):
    out = tmp_path / 'run'
    r = run_scenario(scenario(tmp_path, kind), mode, out)
    assert r.returncode == 0, r.stderr
    m = analyze_bag(out / 'bag')
    assert m['steps'] == 600 and m['mode'] == mode
    assert m['prmse_cm'] < bound_cm
    v = m['bound_violations_cmd']
    assert v['any_steps'] == 0          # the MPCs keep the command inside eq. 28


def wait_for_file(path, timeout, proc):
    """The text of ``path`` once it exists and is not empty (the run's ``proc`` still going)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if path.exists() and path.read_text().strip():
            return path.read_text().strip()
        assert proc.poll() is None, f'run ended (status {proc.returncode}) before writing {path.name}'
        time.sleep(0.02)
    raise AssertionError(f'{path} not written within {timeout} s')


def wait_for_step(heartbeat, step, timeout, proc):
    """Until the plant's heartbeat says it has stepped ``step`` times (the run still going)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        beat = read_heartbeat_times(heartbeat)
        if beat is not None and beat[0] >= step:
            return
        assert proc.poll() is None, f'run ended (status {proc.returncode}) before step {step}'
        time.sleep(0.02)
    raise AssertionError(f'the plant did not reach step {step} within {timeout} s')


def _state(pose_row, twist_row):
    x, y, z, phi, theta, psi = pose_row
    vx, vy, vz, p, q, r = twist_row
    dphi, dtheta, dpsi = body_to_euler_rates(phi, theta, (p, q, r))
    return np.array([x, vx, y, vy, z, vz, phi, dphi, theta, dtheta, psi, dpsi])


def test_mode_switch_at_run_time(tmp_path):
    import rclpy
    import rclpy.executors
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rcl_interfaces.msg import Parameter as ParamMsg

    out = tmp_path / 'run'
    # A long run (300 s simulated, about 30 s of lockstep DSMC) stopped with Ctrl-C once the switch
    # is done and PSMC has flown 3 s: with 30 s, DDS discovery of the controller's service (a few
    # seconds on a loaded machine) raced the whole run, and lost in CI twice (the second time
    # with the run at SCHED_FIFO speed, about 3 s of wall time).
    p = subprocess.Popen([str(ROOT / 'scripts' / 'run_scenario.sh'), str(scenario(tmp_path, 'helix', 300.0)), 'dsmc',
                          '--out', str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    heartbeat = out / 'logs' / 'plant.heartbeat'
    try:
        # the run's domain joined as soon as the script has picked it: discovery runs beside the
        # graph's own start-up
        domain = int(wait_for_file(out / 'logs' / 'ros_domain_id', 60, p))
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        node = rclpy.create_node('mode_switcher', context=ctx)
        executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        cli = node.create_client(SetParameters, '/controller/set_parameters')
        assert cli.wait_for_service(timeout_sec=60.0), \
            f'no /controller/set_parameters within 60 s (run {"still going" if p.poll() is None else "over"})'
        wait_for_step(heartbeat, 200, 60, p)

        def set_mode(value):
            req = SetParameters.Request(parameters=[ParamMsg(name='mode', value=ParameterValue(
                type=ParameterType.PARAMETER_STRING, string_value=value))])
            fut = cli.call_async(req)
            executor.spin_until_future_complete(fut, timeout_sec=30.0)
            return fut.result().results[0]

        bad = set_mode('bogus')
        assert not bad.successful and 'valid modes' in bad.reason
        ok = set_mode('psmc')
        assert ok.successful, ok.reason
        switched_by = read_heartbeat_times(heartbeat)[0]
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        wait_for_step(heartbeat, switched_by + 300, 120, p)     # 3 s of PSMC, then Ctrl-C
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        assert p.returncode == 130, err                         # stopped by the user, cleanly
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)   # the script's own clean-up stops its nodes
            p.wait(timeout=30)
    data = read_run(out / 'bag')
    modes = [values['mode'] for _, _, _, values in data.ctrl_status]
    k = modes.index('psmc')
    assert k > 200 and set(modes[:k]) == {'dsmc'} and set(modes[k:]) == {'psmc'}
    # the first PSMC command is exactly what a fresh PSMC computes for that state and reference
    t, a = align(data, [T.POSE, T.TWIST, T.CMD])
    x = _state(a[T.POSE][k], a[T.TWIST][k])
    ctrl = make_controller('psmc', quad_params(), 0.01, gain_set('tuned', 'psmc'))
    ref = make_trajectory('helix').preview(t[k] / 1e9, ctrl.horizon + 1, ctrl.preview_step)
    assert np.abs(ctrl.compute(x, ref).u - a[T.CMD][k]).max() < 1e-5
    m = analyze_bag(out / 'bag')
    assert m['max_position_error_m'] < 0.01     # no bump at the switch
