"""One campaign run, executed on a Dask worker: ``run_task(task) -> result``.

``inproc``: the in-process closed loop (``simulation.run_scenario_in_process``), recorded as the
bag of the same run would hold it (``io.record.record_from_sim``: the same quaternion round trip
of the poses, the same status strings) and measured by the analyser's own
``metrics_from_record``, so an in-process row and a graph row come from the same record type.
``graph``: ``python -m quad_psmc.cli.run_scenario`` (installed with the package; it claims its
own ROS_DOMAIN_ID), then the ``metrics.json`` it leaves.

A run that diverges (position error above ``DIVERGENCE_LIMIT_M`` or a non-finite state) is
``diverged`` with the time; in-process it stops there. Any error is ``fault`` with a one-line
reason; nothing is raised to Dask (a deterministic error retried would fail again). Nothing
global is seeded or read: the ``Task`` carries everything the run depends on.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from quad_psmc.analysis.analyze import analyze_bag, metrics_from_record
from quad_psmc.controllers import make_controller, rescue_law
from quad_psmc.core.simulation import run_scenario_in_process
from quad_psmc.core.step import DomainLimits
from quad_psmc.core.trajectories import make_trajectory
from quad_psmc.io import topics as T
from quad_psmc.io.bag_reader import read_run
from quad_psmc.io.record import align
from quad_psmc.io.record import RunRecord, record_from_sim
from quad_psmc.io.realism import realism_meta
from quad_psmc.campaign.task import DIVERGENCE_LIMIT_M, Task

#: test hook: "RUN_ID:N:FILE[,...]" kills the worker process running RUN_ID on its first N
#: attempts (each attempt appends a line to FILE), to exercise the retry and the ``fault`` row
KILL_HOOK_ENV = 'QUAD_PSMC_CAMPAIGN_KILL'


def one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return f'{type(exc).__name__}: {text.splitlines()[0]}' if text else type(exc).__name__


# --- divergence ----------------------------------------------------------------------------------
def divergence_reason(t: float, x, err_m: float, limit: float = DIVERGENCE_LIMIT_M) -> str | None:
    if not np.all(np.isfinite(x)):
        return f'non-finite state at t={t:.2f} s'
    if not err_m <= limit:
        return f'position error {err_m:.3g} m > {limit:g} m at t={t:.2f} s'
    return None


class DivergenceGuard:
    """``stop_when(t, x, ref_pos)`` hook of the in-process loop; remembers when and why it fired."""

    def __init__(self, trajectory, limit: float = DIVERGENCE_LIMIT_M):
        self.traj, self.limit = trajectory, limit
        self.t: float | None = None
        self.reason: str | None = None

    def __call__(self, t: float, x, ref_pos=None) -> str | None:
        """``ref_pos``: the reference position at t when the caller has it already (the loop's
        preview row 0), which saves evaluating the trajectory again every step."""
        if ref_pos is None:
            ref_pos = self.traj.preview(t, 1, 0.0).pos[0]
        px, py, pz = x[0:5:2]          # the paper state's positions: x, y, z at 0, 2, 4
        err = math.sqrt((ref_pos[0] - px) ** 2 + (ref_pos[1] - py) ** 2 + (ref_pos[2] - pz) ** 2)
        reason = divergence_reason(t, x, err, self.limit)
        if reason:
            self.t, self.reason = t, reason
        return reason


def first_divergence(t_s, ref_pos, pos, limit: float = DIVERGENCE_LIMIT_M):
    """(time, reason) of the first recorded step beyond the limit (or non-finite), else None."""
    pos = np.asarray(pos, float)
    e = np.linalg.norm(np.asarray(ref_pos, float) - pos, axis=1)
    bad = np.flatnonzero(~(e <= limit) | ~np.all(np.isfinite(pos), axis=1))
    if not len(bad):
        return None
    i = int(bad[0])
    return float(t_s[i]), divergence_reason(float(t_s[i]), pos[i], float(e[i]), limit)


# --- the in-process run ---------------------------------------------------------------------------
def run_meta(task: Task) -> dict:
    """What the analyser takes from a graph run's folder (analyze.run_metadata)."""
    s = task.scenario
    meta = {'scenario': s['name'], 'mode': task.mode, 'seed': s['seed'], 'gain_set': task.gain_set}
    sat = ((s.get('controller') or {}).get('dsmc') or {}).get('saturate')
    if sat is not None:
        meta['saturate'] = bool(sat)
    if s.get('realism'):
        meta.update(realism_meta(s['realism']))
    return meta


def inproc_record(task: Task) -> tuple[RunRecord, object, DivergenceGuard]:
    """Fly ``task`` in process: (its record, as the bag of the same run would give it; the loop's
    result; the divergence guard)."""
    s, mode = task.scenario, task.mode
    ctrl = make_controller(mode, task.params, s['dt'], dict(task.gains))
    # the controller node's rescue: saturated DSMC (hand set) when an MPC is handed a tumbling state
    rescue = rescue_law(task.params, s['dt'], task.rescue_gains)
    guard = DivergenceGuard(make_trajectory(**s['trajectory']), task.limit_m)
    t0 = time.perf_counter()
    sim = run_scenario_in_process(s, ctrl, task.params, rescue=rescue, limits=DomainLimits(), stop_when=guard)
    wall = time.perf_counter() - t0
    return record_from_sim(sim, s, run_meta(task), wall, sim.stopped), sim, guard


def run_inproc(task: Task) -> dict:
    rec, sim, guard = inproc_record(task)
    metrics = metrics_from_record(rec, params=task.params)
    if sim.stopped:
        return {'status': 'diverged', 'reason': sim.stopped, 'diverged_at_s': guard.t, 'metrics': metrics}
    return {'status': 'finished', 'reason': '', 'diverged_at_s': None, 'metrics': metrics}


# --- the graph run -------------------------------------------------------------------------------
def _first_complaint(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:
        if ln.startswith(('run_scenario', 'error')) or ': error' in ln:
            return ln[:300]
    return lines[-1][:300] if lines else ''


def _run_script(cmd, env, timeout: float) -> tuple[int, str]:
    """Run the script in its own session (stoppable as a group); it gets SIGTERM if this worker
    process dies (setpriv --pdeathsig), so a killed campaign leaves no graph behind."""
    if shutil.which('setpriv'):
        cmd = ['setpriv', '--pdeathsig', 'TERM', '--'] + cmd
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            text=True, env=env, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
        return proc.returncode, out
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)          # the script stops its graph on SIGINT
        try:
            out, _ = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
        return -1, f'run_scenario: no result within {timeout:.0f} s (stopped)\n{out}'


def run_graph(task: Task) -> dict:
    s = task.scenario
    run_dir = Path(task.run_dir)
    if run_dir.exists():
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True)
    cmd = [sys.executable, '-m', 'quad_psmc.cli.run_scenario', str(task.scenario_file), task.mode,
           '--seed', str(s['seed']), '--out', str(run_dir), '--gain-set', task.gain_set_source]
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}   # the script claims one
    rc, out = _run_script(cmd, env, timeout=120 + 30 * s['duration'])
    (run_dir / 'logs').mkdir(exist_ok=True)
    (run_dir / 'logs' / 'run_scenario.log').write_text(out)
    mfile = run_dir / 'metrics.json'
    metrics = None
    if mfile.is_file():
        metrics = json.loads(mfile.read_text())
    elif (run_dir / 'bag').is_dir():
        try:
            metrics = analyze_bag(run_dir / 'bag', params=task.params)
        except Exception:  # noqa: BLE001 - the run's own failure is the reason to report
            metrics = None
    res = {'status': 'finished', 'reason': '', 'diverged_at_s': None, 'metrics': metrics or {}}
    err = (metrics or {}).get('max_position_error_m')
    if metrics and (err is None or not err <= task.limit_m):
        data = read_run(run_dir / 'bag', topics=[T.POSE, T.REF_POSE])
        t, a = align(data, [T.POSE, T.REF_POSE])
        hit = first_divergence(t / 1e9, a[T.REF_POSE][:, :3], a[T.POSE][:, :3], task.limit_m)
        if hit:
            return dict(res, status='diverged', diverged_at_s=hit[0], reason=hit[1])
    if rc != 0 or not metrics:
        return dict(res, status='fault', reason=_first_complaint(out) or f'run_scenario exited {rc}')
    return res


# --- entry point on the worker -------------------------------------------------------------------
def _kill_hook(run_id: str) -> None:
    for spec in filter(None, os.environ.get(KILL_HOOK_ENV, '').split(',')):
        rid, _, rest = spec.partition(':')
        if rid != run_id:
            continue
        times, _, marker = rest.partition(':')
        with open(marker, 'a+') as f:
            f.seek(0)
            attempts = len(f.read().splitlines())
            f.write(f'{os.getpid()}\n')
            f.flush()
        if attempts < int(times):
            os.kill(os.getpid(), signal.SIGKILL)


def run_task(task: Task) -> dict:
    """Run one campaign task; returns status, reason, diverged_at_s, metrics and wall_s."""
    _kill_hook(task.run_id)
    t0 = time.perf_counter()
    try:
        res = run_graph(task) if task.engine == 'graph' else run_inproc(task)
    except Exception as exc:  # noqa: BLE001 - a run's failure is a row, never a crashed campaign
        res = {'status': 'fault', 'reason': one_line(exc), 'diverged_at_s': None, 'metrics': {}}
    res['wall_s'] = time.perf_counter() - t0
    res['run_id'] = task.run_id
    return res
