"""Campaign engine: determinism over worker counts and a separate Dask cluster,
resume after kill -9, worker death, divergence stop, in-process vs graph rows, bad arguments,
the summary's bootstrap and the progress display."""
import csv
import io
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_psmc.campaign.results import MACHINE_COLUMNS_PREFIX
from quad_psmc.campaign.runner import DivergenceGuard, first_divergence
from quad_psmc.campaign.spec import CampaignError, apply_overrides, build_plan, parse_param, parse_seeds
from quad_psmc.analysis.bootstrap import bootstrap_ci
from quad_psmc.campaign.summary import summarize
from quad_psmc.cli.progress import Progress
from quad_psmc.core.trajectories import make_trajectory

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).parent / 'dask'

# Two tiny scenarios whose results depend on the seed: gusts, and case 3's seeded mass offset.
WINDY = {'description': 'short windy helix', 'duration': 3.0, 'seed': 0,
         'trajectory': {'kind': 'helix', 'radius': 1.0, 'period': 15.0, 'climb_rate': 0.05, 't_ramp': 1.0},
         'wind': {'w20': 'moderate', 'altitude_m': 1.0, 'airspeed': 2.0, 't_on': 0.5, 't_off': 2.5,
                  'ramp_time': 0.2}}
MASS = {'description': 'short helix, mass variation', 'duration': 3.0, 'seed': 0,
        'trajectory': {'kind': 'helix', 'radius': 1.0, 'period': 15.0, 'climb_rate': 0.05, 't_ramp': 1.0},
        'uncertainty': {'mass_window': [0.5, 2.5], 'amplitude': 0.4, 'frequency': 0.5,
                        'du_window': [2.0, 2.5], 'du': [0.5, 0.1, 0.1, 0.01]}}


def campaign(*args, timeout=180, env=None):
    return subprocess.run([sys.executable, '-m', 'quad_psmc.cli.campaign', *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=env or os.environ.copy(), cwd=ROOT)


def rows_of(out: Path) -> dict:
    with open(out / 'runs.csv', newline='') as f:
        return {(r['scenario'], r['mode'], r['gain_set'], r['seed']): r for r in csv.DictReader(f)}


def without_machine(row: dict) -> dict:
    return {k: v for k, v in row.items() if not k.startswith(MACHINE_COLUMNS_PREFIX)}


@pytest.fixture(scope='module')
def scen(tmp_path_factory):
    d = tmp_path_factory.mktemp('scenarios')
    (d / 'windy.yaml').write_text(yaml.safe_dump(WINDY))
    (d / 'mass.yaml').write_text(yaml.safe_dump(MASS))
    return f"{d / 'windy.yaml'},{d / 'mass.yaml'}"


def grid(scen, seeds='0-3'):
    return ['--scenarios', scen, '--modes', 'dsmc,smc', '--gain-sets', 'tuned', '--seeds', seeds]


@pytest.fixture(scope='module')
def one_worker(scen, tmp_path_factory):
    out = tmp_path_factory.mktemp('w1') / 'c'
    r = campaign(*grid(scen), '--out', out, '--workers', 1)
    assert r.returncode == 0, r.stderr
    return out


# --- pure parts ----------------------------------------------------------------------------------
def test_bootstrap_ci_hand_case():
    # x = [0, 0, 1]: a resample's mean is k/3 with k ~ Binomial(3, 1/3):
    # P(0) = 8/27 = 0.296 > 0.025 and P(k <= 2) = 26/27 = 0.963 < 0.975, so the interval is [0, 1]
    assert bootstrap_ci([0, 0, 1], np.mean, n_boot=20000, seed=1) == (0.0, 1.0)
    # the median of [0, 0, 1] resampled is 1 only when two or three draws are 1 (7/27 = 0.26)
    assert bootstrap_ci([0, 0, 1], np.median, n_boot=20000, seed=1) == (0.0, 1.0)
    assert bootstrap_ci([2.5] * 7) == (2.5, 2.5)
    assert bootstrap_ci([4.0]) == (4.0, 4.0)
    assert all(math.isnan(v) for v in bootstrap_ci([]))
    assert all(math.isnan(v) for v in bootstrap_ci([math.nan]))
    # seeded: the same interval every time; a different seed moves it a little
    x = np.random.Generator(np.random.PCG64(5)).normal(10.0, 2.0, 40)
    a, b = bootstrap_ci(x, np.mean, seed=3), bootstrap_ci(x, np.mean, seed=3)
    assert a == b and a[0] < np.mean(x) < a[1]
    # the percentile interval of the mean is about mean -/+ 1.96 s/sqrt(n)
    half = 1.96 * np.std(x, ddof=1) / math.sqrt(len(x))
    assert a[0] == pytest.approx(np.mean(x) - half, abs=0.25 * half)
    assert a[1] == pytest.approx(np.mean(x) + half, abs=0.25 * half)


def test_summary_counts_and_divergence_rate():
    rows = [{'scenario': 's', 'mode': 'dsmc', 'gain_set': 'tuned', 'status': st, 'prmse_cm': v}
            for st, v in (('finished', '1'), ('finished', '3'), ('diverged', '900'), ('fault', ''))]
    (s,) = summarize(rows, n_boot=200)
    assert (s['runs'], s['finished'], s['diverged'], s['faults']) == (4, 2, 1, 1)
    assert s['divergence_rate'] == pytest.approx(1 / 3)
    assert s['prmse_cm']['median'] == 2.0 and s['prmse_cm']['mean'] == 2.0 and s['prmse_cm']['n'] == 2


def test_seed_lists():
    assert parse_seeds('0-3,7,2') == [0, 1, 2, 3, 7]
    assert parse_seeds('5') == [5]
    for bad in ('3-1', 'a', '1-', '-2', '1,,2', '0-x'):
        with pytest.raises(CampaignError):
            parse_seeds(bad)


def test_overrides_follow_the_scenario_schema():
    raw = {'duration': 10.0, 'wind': {'w20': 'moderate'}, 'trajectory': {'kind': 'helix'}}
    new, applied = apply_overrides(raw, {'wind.force_gain': 0.1, 'duration': 2, 'trajectory.radius': 2.0})
    assert new['wind']['force_gain'] == [0.1, 0.1, 0.1] and new['duration'] == 2
    assert raw['duration'] == 10.0   # not modified in place
    _, applied = apply_overrides({'duration': 1.0, 'trajectory': {'kind': 'hover'}}, {'wind.force_gain': 0.1})
    assert applied == {}             # never adds gusts to a calm scenario
    plan = build_plan(['case2_square_wind', 'hover'], ['dsmc'], ['tuned'], [0, 1],
                      dict([parse_param('wind.force_gain=0.1'), parse_param('duration=2')]))
    assert plan.scenario_for(plan.specs[0])['wind']['force_gain'] == [0.1, 0.1, 0.1]
    assert [s.overrides for s in plan.specs] == ['duration=2;wind.force_gain=[0.1,0.1,0.1]'] * 2 + ['duration=2'] * 2
    assert plan.notes and 'hover' in plan.notes[0]
    for bad, word in (('wind.forcegain=0.1', 'forcegain'), ('trajectory.radiuss=2', 'radiuss'),
                      ('duration=abc', 'duration'), ('bogus=1', 'bogus')):
        with pytest.raises(CampaignError, match=word):
            build_plan(['case2_square_wind'], ['dsmc'], ['tuned'], [0], dict([parse_param(bad)]))
    for bad in ('seed=3', 'controller.gain_set=paper', 'novalue', 'x='):
        with pytest.raises(CampaignError):
            parse_param(bad)


def test_divergence_guard_and_post_hoc_check_agree():
    traj = make_trajectory('hover')
    g = DivergenceGuard(traj, 10.0)
    x = np.zeros(12)
    assert g(0.5, x) is None
    x[0] = 10.5
    assert 'position error' in g(1.25, x) and g.t == 1.25
    x[0] = math.nan
    assert 'non-finite' in DivergenceGuard(traj)(2.0, x)
    t = np.array([0.0, 0.01, 0.02])
    pos = np.array([[0, 0, 0], [9.9, 0, 0], [10.2, 0, 0]])
    assert first_divergence(t, np.zeros((3, 3)), pos)[0] == 0.02
    assert first_divergence(t[:2], np.zeros((2, 3)), pos[:2]) is None


def test_progress_lines_and_bar():
    now = [0.0]
    buf = io.StringIO()
    p = Progress(10, 'campaign', 'runs', stream=buf, interval=5.0, tty=False, clock=lambda: now[0])
    for i in range(1, 11):
        now[0] = i * 1.0
        p.update(i, failures=1 if i > 3 else 0)
    p.close()
    lines = buf.getvalue().splitlines()
    assert len(lines) == 3, lines              # t = 1 s, 6 s (every 5 s), and done: 10/10
    assert lines[1].startswith('campaign: 6/10 runs (60 %)') and 'ETA 00:04' in lines[1] and 'failed: 1' in lines[1]
    assert '10/10' in lines[-1] and 'done' in lines[-1]
    tty = io.StringIO()
    p = Progress(4, 'x', stream=tty, tty=True, tty_interval=0.0, clock=lambda: now[0], done_at_start=2)
    p.update(3)
    p.close()
    assert tty.getvalue().startswith('\r') and '[' in tty.getvalue() and tty.getvalue().endswith('\n')


# --- the command ---------------------------------------------------------------------------------
@pytest.mark.parametrize('args, words', [
    (['--scenarios', 'hover', '--modes', 'dsmc,bogus'], ["unknown mode 'bogus'"]),
    (['--scenarios', 'no_such_case', '--modes', 'dsmc'], ["unknown scenario 'no_such_case'"]),
    (['--scenarios', 'hover', '--modes', 'dsmc', '--seeds', '0-x'], ['malformed seed']),
    (['--scenarios', 'hover', '--modes', 'dsmc', '--seeds', '9-2'], ['malformed seed range']),
    (['--scenarios', 'hover', '--modes', 'dsmc', '--gain-sets', 'best'], ["unknown gain set 'best'"]),
    (['--scenarios', 'hover', '--modes', 'dsmc', '--param', 'trajectory.radiuss=2'], ['radiuss']),
    (['--scenarios', 'hover', '--modes', 'dsmc', '--engine', 'k8s'], ['invalid choice']),
    (['--scenarios', 'hover', '--modes', 'dsmc', '--scheduler', 'tcp://127.0.0.1:PORT'], ['cannot reach']),
    (['--scenarios', 'hover', '--modes', 'dsmc', '--scheduler', 'nonsense'], ['expected tls://HOST:PORT']),
    (['--scenarios', 'hover', '--modes', 'dsmc', '--scheduler', 'tls://127.0.0.1:PORT'], ['--tls-ca']),
])
def test_bad_arguments_one_line_exit_2_fast(tmp_path, args, words):
    with socket.socket() as s:           # a port nothing listens on
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    args = [a.replace('PORT', str(port)) for a in args]
    t0 = time.monotonic()
    r = campaign(*args, '--out', tmp_path / 'c', timeout=30)
    assert time.monotonic() - t0 < 10
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith('campaign: error: ') and all(w in lines[0] for w in words), lines[0]
    assert not (tmp_path / 'c' / 'runs.csv').exists()


def test_existing_folder_needs_resume(one_worker, scen):
    r = campaign(*grid(scen), '--out', one_worker)
    assert r.returncode == 2 and '--resume' in r.stderr
    r = campaign(*grid(scen), '--out', one_worker, '--resume', '--param', 'duration=2')
    assert r.returncode == 2 and 'overrides' in r.stderr
    r = campaign(*grid(scen), '--out', one_worker, '--resume')     # everything recorded: nothing to run
    assert r.returncode == 0 and '16 already recorded, 0 to run' in r.stderr


def test_rows_and_run_folders(one_worker):
    rows = rows_of(one_worker)
    assert len(rows) == 16 and {r['status'] for r in rows.values()} == {'finished'}
    r = rows[('windy', 'dsmc', 'tuned', '1')]
    for col in ('prmse_cm', 'armse_deg', 'max_position_error_m', 'cse.T', 'cee.tau_x', 'compute_time_ms.p99',
                'bound_violations_cmd.any_steps', 'phases.wind.max_position_error_m', 'wall_s', 'code_revision'):
        assert r[col] != '', col
    assert r['engine'] == 'inproc' and r['steps'] == '300'
    m = json.loads((one_worker / 'runs' / 'windy-dsmc-tuned-1' / 'metrics.json').read_text())
    assert m['prmse_cm'] == float(r['prmse_cm']) and m['campaign']['status'] == 'finished'
    # the seed matters (gusts; mass offset gamma), so these are 4 samples, not one
    assert len({rows[('windy', 'dsmc', 'tuned', str(s))]['prmse_cm'] for s in range(4)}) == 4
    assert len({rows[('mass', 'smc', 'tuned', str(s))]['prmse_cm'] for s in range(4)}) == 4


@pytest.fixture(scope='module')
def tls_cluster(tmp_path_factory):
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 (no dashboard) that speak
    only TLS, with certificates of a CA made here. Yields (address, CA, client's TLS options)."""
    from distributed import Client
    from tlscerts import CA
    logs = tmp_path_factory.mktemp('dask')
    ca = CA(logs / 'certs')
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES='1',
               DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION='1.0')
    addr = f'tls://127.0.0.1:{port}'

    def tls(name):
        cert, key = ca.issue(name)
        return ['--tls-ca-file', str(ca.ca_file), '--tls-cert', str(cert), '--tls-key', str(key)]
    procs = [subprocess.Popen([str(DASK), 'scheduler', '--host', '127.0.0.1', '--port', str(port), '--protocol', 'tls',
                               '--no-dashboard', *tls('scheduler')],
                              stdout=open(logs / 'scheduler.log', 'w'), stderr=subprocess.STDOUT, env=env)]
    client_cert, client_key = ca.issue('client')
    client_args = ['--tls-ca', ca.ca_file, '--tls-cert', client_cert, '--tls-key', client_key]
    try:
        for i in range(2):
            procs.append(subprocess.Popen([str(DASK), 'worker', addr, '--host', '127.0.0.1', '--nthreads', '1',
                                           '--nworkers', '1', '--no-dashboard', *tls(f'worker{i}')], env=env,
                                          stderr=subprocess.STDOUT, stdout=open(logs / f'worker{i}.log', 'w')))
        from distributed import Security
        sec = Security(tls_ca_file=str(ca.ca_file), tls_client_cert=str(client_cert),
                       tls_client_key=str(client_key), require_encryption=True)
        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(addr, timeout=5, security=sec) as c:
                    c.wait_for_workers(2, timeout=60)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        yield addr, ca, client_args
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_one_worker_two_workers_and_a_separate_tls_cluster_give_identical_rows(one_worker, scen, tmp_path,
                                                                               tls_cluster):
    addr, _, client_args = tls_cluster
    two = tmp_path / 'w2'
    r = campaign(*grid(scen), '--out', two, '--workers', 2)
    assert r.returncode == 0, r.stderr
    ext = tmp_path / 'ext'
    r = campaign(*grid(scen), '--out', ext, '--scheduler', addr, *client_args)
    assert r.returncode == 0, r.stderr
    assert '16 to run (2 workers)' in r.stderr       # the cluster's two workers, not a local one
    base = rows_of(one_worker)
    for other in (rows_of(two), rows_of(ext)):
        assert other.keys() == base.keys()
        for k in base:
            assert without_machine(other[k]) == without_machine(base[k]), k
    # and the file itself is in grid order, whatever order the runs finished in
    assert [ln.split(',')[:4] for ln in (two / 'runs.csv').read_text().splitlines()] == \
           [ln.split(',')[:4] for ln in (one_worker / 'runs.csv').read_text().splitlines()]


def test_the_tls_cluster_refuses_a_client_without_a_certificate_or_with_another_cas(scen, tmp_path, tls_cluster):
    """The scheduler's side of the rule: Dask's TLS is mutual, so a client must show a certificate
    the cluster's CA signed. Checked with the campaign command (another CA's certificate) and with
    a bare TLS handshake that trusts the scheduler but shows no certificate (and passes with one)."""
    import ssl
    from tlscerts import CA
    addr, ca, _ = tls_cluster
    other = CA(tmp_path / 'other', 'another-ca')
    cert, key = other.issue('intruder')
    r = campaign(*grid(scen, '0'), '--out', tmp_path / 'c', '--scheduler', addr, '--tls-ca', ca.ca_file,
                 '--tls-cert', cert, '--tls-key', key)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith(f'campaign: error: cannot reach the Dask scheduler at {addr}'), lines[0]
    assert not (tmp_path / 'c' / 'runs.csv').exists()
    host, port = addr[len('tls://'):].rsplit(':', 1)
    def handshake(cert=None):
        ctx = ssl.create_default_context(cafile=str(ca.ca_file))    # trusts the scheduler
        ctx.check_hostname = False
        if cert:
            ctx.load_cert_chain(*map(str, cert))
        with socket.create_connection((host, int(port)), timeout=10) as raw:
            with ctx.wrap_socket(raw, server_hostname=host) as conn:
                conn.sendall(b'\0' * 8)   # TLS 1.3: the server's verdict on the client comes with the first read
                return conn.recv(1)
    # The scheduler refuses with a 'certificate required' alert; on a loaded machine it may close
    # the socket before the alert is read, which the client sees as an EOF inside the handshake.
    with pytest.raises((ssl.SSLError, ConnectionResetError),
                       match='CERTIFICATE_REQUIRED|EOF occurred in violation of protocol|reset by peer'):
        handshake()
    assert handshake(ca.issue('good-client')) != b''    # the same handshake with a certificate of the CA passes


def _children(pid: int) -> list[int]:
    out = subprocess.run(['ps', '-o', 'pid=', '--ppid', str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def test_resume_after_kill_9_loses_nothing_and_recomputes_nothing(one_worker, scen, tmp_path):
    out = tmp_path / 'killed'
    args = grid(scen, '0-19') + ['--out', out, '--workers', 2]
    p = subprocess.Popen([sys.executable, '-m', 'quad_psmc.cli.campaign', *map(str, args)], cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None:
        f = out / 'runs.csv'
        if f.exists() and len(f.read_text().splitlines()) >= 6:
            break
        time.sleep(0.02)
    assert p.poll() is None, 'the campaign ended before it could be killed'
    workers = _children(p.pid)
    p.send_signal(signal.SIGKILL)
    p.wait()
    recorded = {d.name: d.joinpath('row.json').read_bytes() for d in (out / 'runs').iterdir()
                if d.joinpath('row.json').exists()}
    assert 5 <= len(recorded) < 80
    # the client's worker processes go with it
    t0 = time.monotonic()
    while any(Path(f'/proc/{w}').exists() for w in workers) and time.monotonic() - t0 < 15:
        time.sleep(0.1)
    assert not [w for w in workers if Path(f'/proc/{w}').exists()]
    r = campaign(*args, '--resume')
    assert r.returncode == 0, r.stderr
    assert f'{len(recorded)} already recorded, {80 - len(recorded)} to run' in r.stderr
    for name, content in recorded.items():     # not one recorded run was done again
        assert (out / 'runs' / name / 'row.json').read_bytes() == content, name
    rows = rows_of(out)
    assert len(rows) == 80 and {r['status'] for r in rows.values()} == {'finished'}
    assert len((out / 'runs.csv').read_text().splitlines()) == 81
    base = rows_of(one_worker)
    for k in base:
        assert without_machine(rows[k]) == without_machine(base[k]), k


def test_uses_seed():
    from quad_psmc.io.scenario import uses_seed
    calm = {'trajectory': {'kind': 'helix'}}
    assert uses_seed(WINDY) and uses_seed(MASS) and not uses_seed(calm)
    assert not uses_seed(dict(MASS, uncertainty=dict(MASS['uncertainty'], gamma=0.1)))   # offset given
    assert not uses_seed(dict(calm, wind={'from_bag': 'x', 'recorded': None}))          # replayed gusts


def test_the_studys_seed_independent_scenarios_are_those_that_do_not_use_their_seed():
    """analysis.claims.SEED_INDEPENDENT (the study's list) and io.scenario.uses_seed (the engine's
    rule) must not drift apart."""
    from quad_psmc.analysis.claims import SEED_INDEPENDENT
    from quad_psmc.io.scenario import load_scenario, uses_seed
    from quad_psmc.tuning.training import TRAINING
    assert set(SEED_INDEPENDENT) == {t.name for t in TRAINING if not uses_seed(load_scenario(t.name))}


def test_seed_twins_fly_once_and_equal_the_runs_they_stand_for(scen, tmp_path):
    """A scenario without gusts or a drawn mass offset: its lowest seed flies, the others are
    copies (same_as_seed, wall_s 0); --every-seed flies them all and gets the same rows."""
    calm = tmp_path / 'calm.yaml'
    calm.write_text(yaml.safe_dump({'description': 'calm', 'duration': 2.0, 'trajectory': {'kind': 'helix'}}))
    args = ['--scenarios', f'{calm},{scen.split(",")[0]}', '--modes', 'dsmc', '--gain-sets', 'tuned']
    r = campaign(*args, '--seeds', '0', '--out', tmp_path / 'twins', '--workers', 1)
    assert r.returncode == 0, r.stderr
    first = (tmp_path / 'twins' / 'runs' / 'calm-dsmc-tuned-0' / 'row.json').read_bytes()
    # resumed with more seeds: calm's twins are copied from the recorded seed 0, windy's seeds fly
    r = campaign(*args, '--seeds', '0-2', '--out', tmp_path / 'twins', '--workers', 1, '--resume')
    assert r.returncode == 0, r.stderr
    assert (tmp_path / 'twins' / 'runs' / 'calm-dsmc-tuned-0' / 'row.json').read_bytes() == first
    resumed = rows_of(tmp_path / 'twins')
    r = campaign(*args, '--seeds', '0-2', '--out', tmp_path / 'fresh', '--workers', 1)   # twins in one session
    assert r.returncode == 0, r.stderr
    twins = rows_of(tmp_path / 'fresh')
    assert resumed.keys() == twins.keys()
    for k in twins:
        assert without_machine(resumed[k]) == without_machine(twins[k]), k
    r = campaign(*args, '--seeds', '0-2', '--out', tmp_path / 'all', '--workers', 1, '--every-seed')
    assert r.returncode == 0, r.stderr
    flown = rows_of(tmp_path / 'all')
    assert twins.keys() == flown.keys() and len(twins) == 6
    for seed in ('1', '2'):
        t, f = twins[('calm', 'dsmc', 'tuned', seed)], flown[('calm', 'dsmc', 'tuned', seed)]
        assert t['same_as_seed'] == '0' and float(t['wall_s']) == 0.0 and f.get('same_as_seed', '') == ''
        assert float(f['wall_s']) > 0
        drop = ('same_as_seed',)
        assert {k: v for k, v in without_machine(t).items() if k not in drop} == \
               {k: v for k, v in without_machine(f).items() if k not in drop}
        m = json.loads((tmp_path / 'twins' / 'runs' / f'calm-dsmc-tuned-{seed}' / 'metrics.json').read_text())
        assert m['seed'] == int(seed) and m['same_as_seed'] == 0 and 'compute_time_ms' not in m   # nothing timed
        w = twins[('windy', 'dsmc', 'tuned', seed)]
        assert w.get('same_as_seed', '') == '' and float(w['wall_s']) > 0   # gusts: every seed flies
    assert twins[('windy', 'dsmc', 'tuned', '1')]['prmse_cm'] != twins[('windy', 'dsmc', 'tuned', '2')]['prmse_cm']
    # the seed that would fly faults (its worker dies twice): its twins fly on their own
    once = tmp_path / 'killed'
    env = dict(os.environ, QUAD_PSMC_CAMPAIGN_KILL=f'calm-dsmc-tuned-0:2:{once}')
    r = campaign(*args, '--seeds', '0-2', '--out', tmp_path / 'fault', '--workers', 1, env=env)
    assert r.returncode == 1, r.stderr
    rows = rows_of(tmp_path / 'fault')
    assert rows[('calm', 'dsmc', 'tuned', '0')]['status'] == 'fault' and len(rows) == 6
    for seed in ('1', '2'):
        row = rows[('calm', 'dsmc', 'tuned', seed)]
        assert row['status'] == 'finished' and row.get('same_as_seed', '') == '' and float(row['wall_s']) > 0
        assert without_machine(row) == without_machine(flown[('calm', 'dsmc', 'tuned', seed)])


def test_worker_death_is_retried_once_then_a_fault(scen, tmp_path):
    out = tmp_path / 'c'
    once, twice = tmp_path / 'once', tmp_path / 'twice'
    env = dict(os.environ, QUAD_PSMC_CAMPAIGN_KILL=f'windy-dsmc-tuned-1:1:{once},windy-smc-tuned-2:2:{twice}')
    r = campaign(*grid(scen), '--out', out, '--workers', 1, env=env)
    assert r.returncode == 1, r.stderr
    assert len(once.read_text().splitlines()) == 2 and len(twice.read_text().splitlines()) == 2
    rows = rows_of(out)
    assert rows[('windy', 'dsmc', 'tuned', '1')]['status'] == 'finished'
    fault = rows[('windy', 'smc', 'tuned', '2')]
    assert fault['status'] == 'fault' and 'KilledWorker' in fault['reason']
    assert sum(r['status'] == 'finished' for r in rows.values()) == 15
    assert 'fault: windy-smc-tuned-2' in r.stderr
    r = campaign(*grid(scen), '--out', out, '--workers', 1, '--resume')   # a fault is run again
    assert r.returncode == 0 and '15 already recorded, 1 to run' in r.stderr
    assert rows_of(out)[('windy', 'smc', 'tuned', '2')]['status'] == 'finished'


def test_divergence_stops_the_run_at_once(tmp_path):
    out = tmp_path / 'c'
    t0 = time.monotonic()
    r = campaign('--scenarios', 'hover,table3_line', '--modes', 'dsmc', '--gain-sets', 'paper,tuned',
                 '--out', out, '--workers', 1)
    assert r.returncode == 0, r.stderr
    rows = rows_of(out)
    for scen_name, duration in (('hover', 10.0), ('table3_line', 20.0)):
        d = rows[(scen_name, 'dsmc', 'paper', '0')]
        assert d['status'] == 'diverged', d
        t_div = float(d['diverged_at_s'])
        assert 0 < t_div < duration and 'position error' in d['reason']
        assert int(d['steps']) == round(t_div / 0.01) < duration / 0.01   # nothing simulated past it
        assert float(d['max_position_error_m']) <= 10.0
        assert rows[(scen_name, 'dsmc', 'tuned', '0')]['status'] == 'finished'
    assert time.monotonic() - t0 < 60


def test_summary_command(one_worker, tmp_path):
    out = tmp_path / 's'
    r = subprocess.run([sys.executable, '-m', 'quad_psmc.cli.campaign_summary', str(one_worker), '--out', str(out),
                        '--n-boot', '500'], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert '| windy | dsmc | tuned | 4 | 0 | 0 |' in r.stdout
    with open(out / 'summary.csv', newline='') as f:
        s = list(csv.DictReader(f))
    assert len(s) == 4 and float(s[0]['divergence_rate']) == 0.0
    prm = [float(r['prmse_cm']) for r in rows_of(one_worker).values()
           if r['scenario'] == 'windy' and r['mode'] == 'dsmc']
    assert float(s[0]['prmse_cm.median']) == pytest.approx(np.median(prm))
    assert float(s[0]['prmse_cm.ci_lo']) <= float(s[0]['prmse_cm.median']) <= float(s[0]['prmse_cm.ci_hi'])
    for f in ('prmse_box.png', 'max_error_box.png', 'cee_box.png'):
        assert (out / 'figures' / f).stat().st_size > 5000
    r = subprocess.run([sys.executable, '-m', 'quad_psmc.cli.campaign_summary', str(tmp_path / 'none')],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


# --- the graph engine ----------------------------------------------------------------------------
POSITION = ('prmse_cm', 'max_position_error_m', 'position_error_max_axis_m.', 'phases.wind.prmse_cm',
            'phases.wind.max_position_error_m', 'phases.wind.position_error_max_axis_m.')


@pytest.mark.ros
def test_inproc_and_graph_rows_agree(scen, tmp_path):
    windy = scen.split(',')[0]
    args = ['--scenarios', windy, '--modes', 'dsmc', '--seeds', '2']
    rg = campaign(*args, '--out', tmp_path / 'g', '--engine', 'graph', timeout=300)
    r = campaign(*args, '--out', tmp_path / 'i')
    assert r.returncode == 0, r.stderr
    (g,), (i,) = rows_of(tmp_path / 'g').values(), rows_of(tmp_path / 'i').values()
    log = tmp_path / 'g' / 'runs' / 'windy-dsmc-tuned-2' / 'logs' / 'run_scenario.log'
    assert rg.returncode == 0, (rg.stderr, g['reason'], log.read_text() if log.exists() else '')
    assert (tmp_path / 'g' / 'runs' / 'windy-dsmc-tuned-2' / 'bag' / 'metadata.yaml').is_file()
    assert g['status'] == i['status'] == 'finished' and g['engine'] == 'graph'
    graph_only = {'startup_s', 'first_step_unix_s'}
    assert set(without_machine(g)) - graph_only == set(without_machine(i)), \
        set(without_machine(g)) ^ set(without_machine(i))
    for k, v in without_machine(i).items():
        if k in ('engine',):
            continue
        try:
            a, b = float(v), float(g[k])
        except ValueError:
            assert v == g[k], k
            continue
        if k.startswith(POSITION):
            scale = 0.01 if 'cm' in k else 1.0      # m per unit
            assert abs(a - b) * scale < 1e-6, k
        else:
            assert a == pytest.approx(b, rel=1e-6, abs=1e-9), k
    # the run record is one type whichever way the run was flown: the graph's bag and the in-process
    # loop give the same series on the same steps (poses to the quaternion round trip's rounding)
    from quad_psmc.campaign.engine import Campaign, Options
    from quad_psmc.campaign.runner import inproc_record
    from quad_psmc.io import topics as T
    from quad_psmc.io.record import RunRecord
    bag_rec, _ = RunRecord.from_bag(tmp_path / 'g' / 'runs' / 'windy-dsmc-tuned-2' / 'bag')
    plan = build_plan([windy], ['dsmc'], ['tuned'], [2])
    sim_rec, _, _ = inproc_record(Campaign(plan, tmp_path / 'x', Options()).task(plan.specs[0]))
    a, b = bag_rec.arrays, sim_rec.arrays
    n = len(b.t_ns)
    assert np.array_equal(a.t_ns[:n], b.t_ns) and len(a.t_ns) in (n, n + 1)     # + the run status's stamp
    for topic, tol in ((T.POSE, 1e-9), (T.REF_POSE, 1e-9), (T.CMD, 1e-7), (T.APPLIED, 1e-7), (T.WIND, 0.0),
                       (T.ATT_REF, 1e-7)):
        assert np.array_equal(a.present[topic][:n], b.present[topic]), topic
        assert np.max(np.abs(a.values[topic][:n] - b.values[topic])) <= tol, topic
    for key in ('mode', 'rescues', 'safe_holds'):
        assert a.status_strings(key) == b.status_strings(key), key
    assert bag_rec.meta == sim_rec.meta and bag_rec.run_status['message'] == sim_rec.run_status['message']
