"""Scenario files (config/scenarios/*.yaml): one file holds everything a run needs. No ROS.

``python -m quad_psmc.cli.scenario prepare NAME|PATH --mode M --out DIR [--seed N] [--realtime]``
validates the scenario and writes ``DIR/params/<node>.yaml`` (ROS 2 parameter files, one per
node) plus ``DIR/scenario.yaml`` (the resolved scenario), then prints the nodes to start, one
per line. A malformed file gets one line naming the bad key and exit code 2.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from quad_psmc.core.disturbances import RecordedWind
from quad_psmc.core.state import ANGLE_RATES, ANGLES, POS, VEL
from quad_psmc.io.config import ConfigError, config_dir, read_yaml
from quad_psmc.io.realism import node_parameters, resolve_realism, seeded
from quad_psmc.controllers import MODES
from quad_psmc.io.topics import BAG_TOPICS, ODOM, REALISM_TOPICS, WIND
from quad_psmc.core.trajectories import TRAJECTORIES, trajectory_params
from quad_psmc.core.wind.dryden import DrydenParams
from quad_psmc.io.config import gain_set

TOP_KEYS = {'description', 'duration', 'seed', 'dt', 'trajectory', 'initial_state', 'wind', 'uncertainty',
            'controller', 'substeps', 'realism'}
STATE_KEYS = {'position', 'velocity', 'euler_deg', 'euler_rate_deg'}
UNCERTAINTY_KEYS = {'mass_window', 'amplitude', 'frequency', 'gamma', 'du_window', 'du', 'du_after_mixer',
                    'inertia_error', 'du_scale'}
WIND_COUPLING_KEYS = {'force_gain', 'torque_gain'}
#: ``wind: {from_bag: PATH}``: the gusts recorded in an earlier bag (t_on/t_off only label the
#: analyser's wind phase; by default the source run's)
FROM_BAG_KEYS = {'from_bag', 't_on', 't_off'} | WIND_COUPLING_KEYS


def scenario_names() -> list[str]:
    """The shipped scenarios (the files in config/scenarios/), sorted."""
    return sorted(f.stem for f in (config_dir() / 'scenarios').glob('*.yaml'))


def scenario_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') or p.exists():
        return p
    cand = config_dir() / 'scenarios' / f'{name_or_path}.yaml'
    if not cand.is_file():
        avail = scenario_names()
        raise ConfigError(f"unknown scenario '{name_or_path}'; available: {', '.join(avail)} (or a .yaml path)")
    return cand


def _num(where, v, lo=-math.inf, hi=math.inf, integer=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
        raise ConfigError(f"{where}: expected {'an integer' if integer else 'a number'}, got {v!r}")
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ConfigError(f'{where}: must be in [{lo}, {hi}], got {v}')
    return int(v) if integer else float(v)


def _vec(where, v, n):
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise ConfigError(f'{where}: expected a list of {n} numbers, got {v!r}')
    return [_num(f'{where}[{i}]', a) for i, a in enumerate(v)]


def _keys(where, d, allowed):
    if not isinstance(d, dict):
        raise ConfigError(f'{where}: expected a mapping, got {type(d).__name__}')
    bad = sorted(set(d) - set(allowed))
    if bad:
        raise ConfigError(f"{where}: unknown key '{bad[0]}'; allowed: {', '.join(sorted(allowed))}")


def load_scenario(name_or_path: str) -> dict:
    """Read and validate a scenario; returns it with defaults filled in."""
    path = scenario_path(name_or_path)
    s = read_yaml(path)
    where = path.name
    _keys(where, s, TOP_KEYS)
    out = {'name': path.stem, 'description': str(s.get('description', ''))}
    if 'duration' not in s:
        raise ConfigError(f"{where}: missing key 'duration' (simulated seconds)")
    out['duration'] = _num(f'{where}: duration', s['duration'], 0.01, 86400)
    out['seed'] = _num(f'{where}: seed', s.get('seed', 0), 0, 2**31 - 1, integer=True)
    out['dt'] = _num(f'{where}: dt', s.get('dt', 0.01), 1e-3, 0.1)
    out['substeps'] = _num(f'{where}: substeps', s.get('substeps', 5), 1, 1000, integer=True)
    traj = s.get('trajectory')
    if traj is None:
        raise ConfigError(f"{where}: missing key 'trajectory'")
    _keys(f'{where}: trajectory', traj, set(traj) | {'kind'})
    kind = traj.get('kind')
    if kind not in TRAJECTORIES:
        raise ConfigError(f"{where}: trajectory.kind must be one of {', '.join(sorted(TRAJECTORIES))}, got {kind!r}")
    allowed = {'kind', 'origin', 'yaw'} | set(trajectory_params(kind))
    _keys(f'{where}: trajectory', traj, allowed)
    t = {'kind': kind}
    for k, v in traj.items():
        if k == 'kind':
            continue
        default = trajectory_params(kind).get(k, (0, 0, 0) if k == 'origin' else 0.0)
        t[k] = _vec(f'{where}: trajectory.{k}', v, len(default)) if isinstance(default, (tuple, list)) \
            else _num(f'{where}: trajectory.{k}', v)
    out['trajectory'] = t
    st = s.get('initial_state') or {}
    _keys(f'{where}: initial_state', st, STATE_KEYS)
    x0 = np.zeros(12)
    pos = _vec(f'{where}: initial_state.position', st.get('position', [0, 0, 0]), 3)
    vel = _vec(f'{where}: initial_state.velocity', st.get('velocity', [0, 0, 0]), 3)
    ang = _vec(f'{where}: initial_state.euler_deg', st.get('euler_deg', [0, 0, 0]), 3)
    rate = _vec(f'{where}: initial_state.euler_rate_deg', st.get('euler_rate_deg', [0, 0, 0]), 3)
    if any(abs(a) >= 90 for a in ang[:2]):
        raise ConfigError(f'{where}: initial_state.euler_deg roll and pitch must be within (-90, 90)')
    x0[POS], x0[VEL] = pos, vel
    x0[ANGLES], x0[ANGLE_RATES] = np.radians(ang), np.radians(rate)
    out['initial_state'] = x0.tolist()
    unc = s.get('uncertainty')
    if unc is not None:
        _keys(f'{where}: uncertainty', unc, UNCERTAINTY_KEYS)
        u = {}
        for k in ('mass_window', 'du_window'):
            if k in unc:
                u[k] = _vec(f'{where}: uncertainty.{k}', unc[k], 2)
                if u[k][1] < u[k][0]:
                    raise ConfigError(f'{where}: uncertainty.{k} must be [start, end] with end >= start')
        if 'du' in unc:
            u['du'] = _vec(f'{where}: uncertainty.du', unc['du'], 4)
        if 'amplitude' in unc:
            u['amplitude'] = _num(f'{where}: uncertainty.amplitude', unc['amplitude'], 0, 0.99)
        if 'frequency' in unc:
            u['frequency'] = _num(f'{where}: uncertainty.frequency', unc['frequency'], 0, 100)
        if 'du_after_mixer' in unc:
            if not isinstance(unc['du_after_mixer'], bool):
                raise ConfigError(f'{where}: uncertainty.du_after_mixer must be true or false')
            u['du_after_mixer'] = unc['du_after_mixer']
        if 'gamma' in unc:
            u['gamma'] = _num(f'{where}: uncertainty.gamma', unc['gamma'], -0.5, 0.5)
        if 'inertia_error' in unc:    # I~ = (1 + a sin(f t) + inertia_error) I in the mass window
            u['inertia_error'] = _num(f'{where}: uncertainty.inertia_error', unc['inertia_error'], -0.9, 10)
        if 'du_scale' in unc:         # u~ = u + du_scale du in the du window
            u['du_scale'] = _num(f'{where}: uncertainty.du_scale', unc['du_scale'], -100, 100)
        out['uncertainty'] = u
    wind = s.get('wind')
    if isinstance(wind, dict) and 'from_bag' in wind:
        out['wind'] = _recorded_wind(f'{where}: wind', wind, path.parent, out['dt'])
    elif wind is not None:
        out['wind'] = _check_wind(f'{where}: wind', wind)
    ctrl = s.get('controller') or {}
    _keys(f'{where}: controller', ctrl, {'gain_set'} | set(MODES))
    out['controller'] = ctrl
    if s.get('realism') is not None:   # a profile name (config/realism/) or its values (docs/realism.md)
        out['realism'] = resolve_realism(s['realism'], f'{where}: realism')
    return out


def uses_seed(s: dict) -> bool:
    """Whether a resolved scenario's run depends on its seed: the seed draws the Dryden gusts (a
    wind replayed ``from_bag`` does not use it) and case 3's mass offset gamma (unless given).
    A realism profile's sensor noise is drawn with the seed too.
    Nothing else in a run is random, so a scenario without any of these flies the same run at any seed."""
    w = s.get('wind')
    if w and 'from_bag' not in w:
        return True
    if seeded(s.get('realism')):
        return True
    u = s.get('uncertainty')
    return bool(u) and u.get('gamma') is None


def _check_wind(where, wind):
    if not isinstance(wind, dict):
        raise ConfigError(f'{where}: expected a mapping')
    model = {k: v for k, v in wind.items() if k not in WIND_COUPLING_KEYS}
    try:
        DrydenParams.from_dict(model)
    except ValueError as exc:
        raise ConfigError(f'{where}: {exc}') from None
    for k in WIND_COUPLING_KEYS & set(wind):
        _vec(f'{where}.{k}', wind[k], 3)
    return dict(wind)


def _recorded_wind(where, wind: dict, base: Path, dt: float) -> dict:
    """``wind: {from_bag: PATH}``: the source bag's /quad/wind, checked, as a RecordedWind in
    ``recorded`` (not written to scenario.yaml); the source run's wind window when it has one."""
    _keys(where, wind, FROM_BAG_KEYS)
    src = wind['from_bag']
    if not isinstance(src, str) or not src:
        raise ConfigError(f'{where}.from_bag: expected the path of a bag or run folder, got {src!r}')
    path = Path(src).expanduser()
    if not path.is_absolute() and not path.exists():
        path = base / path
    from quad_psmc.io.bag_reader import BagError, read_run   # only when a scenario replays a bag's wind
    try:
        data = read_run(path, topics=[WIND])
    except BagError as exc:
        raise ConfigError(f'{where}.from_bag: {exc}') from None
    if not data.has(WIND):
        raise ConfigError(f'{where}.from_bag: {path} has no {WIND} messages')
    gusts = data.series[WIND]
    if np.any(gusts.t_ns % int(round(dt * 1e9))):
        raise ConfigError(f"{where}.from_bag: the gusts in {path} are not on this scenario's {dt:g} s steps")
    out = {'from_bag': str(path.resolve())}
    near = (path / 'scenario.yaml', path.parent / 'scenario.yaml', path.parent.parent / 'scenario.yaml')
    source = next((f for f in near if f.is_file()), None)   # the source run folder's scenario
    src_wind = ((read_yaml(source) or {}).get('wind') or {}) if source else {}
    for k in ('t_on', 't_off'):
        v = wind.get(k, src_wind.get(k) if isinstance(src_wind, dict) else None)
        if v is not None:
            out[k] = _num(f'{where}.{k}', v, 0)
    for k in WIND_COUPLING_KEYS & set(wind):
        out[k] = _vec(f'{where}.{k}', wind[k], 3)
    out['recorded'] = RecordedWind(gusts.t_ns, gusts.values, dt, str(path))
    return out


def _params_file(path: Path, params: dict) -> None:
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': params}}, sort_keys=False))


def preview_for(mode: str, gain_set_name: str) -> tuple[int, float]:
    """(rows, step) of the trajectory's preview that ``mode`` needs with that gain set: the MPC's
    own horizon and prediction step (so it gets its rows exactly, no interpolation); for the other
    modes, which use row 0 only, the tuned MPCs' so that a run-time switch to them works."""
    source = mode if mode in ('nmpc', 'psmc') else 'nmpc'
    g = gain_set(gain_set_name if mode in ('nmpc', 'psmc') else 'tuned', source)
    return int(g.get('horizon', 15)) + 1, float(g.get('prediction_step', 0.01))


def _realism_nodes(s: dict, plant: dict, ctrl: dict, rec: dict, nodes: list, pdir: Path) -> None:
    """A realism profile's parameters: the plant's actuators and sensors, the estimator node
    (with the same actuators and sensors, and the plant's substeps), the controller's state
    source, and the sensors' and the estimate's topics in the bag."""
    r = s['realism']
    params = node_parameters(r)
    plant.update({k: v for k, v in params.items() if not k.startswith('estimator.')})
    plant['sensors.seed'] = s['seed']
    ctrl['state_source'] = r['state_source']
    topics = list(rec.get('topics') or BAG_TOPICS)
    if r.get('sensors') is not None:
        topics += [t for t in REALISM_TOPICS if t != ODOM or r.get('estimator') is not None]
    rec['topics'] = topics
    if r.get('estimator') is not None:
        nodes.append('estimator')
        plant['wait_for'].append('estimator')
        _params_file(pdir / 'estimator.yaml', {'dt': s['dt'], 'substeps': s['substeps'], 'exit_on_finish': True,
                                               **params})


def prepare(scenario: dict, mode: str, out: Path, seed: int | None = None, realtime: bool = False,
            preview_points: int | None = None, preview_step: float | None = None,
            gain_set: str | None = None, sched_priority: int = 0, realism: str | None = None) -> list[str]:
    """Write the per-node parameter files for one run; returns the nodes to start.
    ``sched_priority`` > 0 puts the plant and the controller on SCHED_FIFO (ros/scheduling.py);
    ``realism`` (a profile name or path) replaces the scenario's realism profile."""
    if mode not in MODES:
        raise ConfigError(f"unknown mode '{mode}'; valid modes: {', '.join(MODES)}")
    s = dict(scenario)
    if seed is not None:
        s['seed'] = int(seed)
    if realism is not None:
        s['realism'] = resolve_realism(realism, '--realism')
    pdir = out / 'params'
    pdir.mkdir(parents=True, exist_ok=True)
    dt = s['dt']
    gs = gain_set or (s.get('controller') or {}).get('gain_set', 'tuned')
    rows, step = preview_for(mode, gs)
    preview_points = preview_points or rows
    preview_step = preview_step or step
    nodes = ['recorder', 'trajectory', 'controller']
    if 'wind' in s:
        nodes.append('wind')
    wait_for = [n for n in nodes]
    plant = {'duration': s['duration'], 'dt': dt, 'substeps': s['substeps'], 'initial_state': s['initial_state'],
             'realtime': realtime, 'wait_for': wait_for, 'heartbeat_file': str(out / 'logs' / 'plant.heartbeat'),
             'sched_priority': int(sched_priority)}
    for k, v in (s.get('uncertainty') or {}).items():
        plant[f'uncertainty.{k}'] = v
    plant['uncertainty.seed'] = s['seed']
    wind = dict(s.get('wind') or {})
    for k in WIND_COUPLING_KEYS:
        if k in wind:
            plant[f'wind_coupling.{k}'] = wind.pop(k)
    traj = {'kind': s['trajectory']['kind'], 'dt': dt, 'duration': s['duration'], 'preview.points': preview_points,
            'preview.step': preview_step, 'exit_on_finish': True}
    for k, v in s['trajectory'].items():
        if k in ('origin', 'yaw'):
            traj[k] = v
        elif k != 'kind':
            traj[f"{s['trajectory']['kind']}.{k}"] = v
    if realtime:   # a steady flow ahead of the plant: no bursts queued before a pose (docs/graph.md)
        traj['top_up_steps'] = 1
    ctrl = {'mode': mode, 'dt': dt, 'exit_on_finish': True, 'sched_priority': int(sched_priority)}
    c = s.get('controller') or {}
    if gain_set or 'gain_set' in c:
        ctrl['gain_set'] = gain_set or c['gain_set']
    if realtime:
        # a solve that would miss the 10 ms period is replaced by the shifted plan (lockstep runs
        # have no budget, so that their results never depend on the machine's speed)
        for m in ('nmpc', 'psmc'):
            ctrl[f'{m}.budget_ms'] = 0.8 * dt * 1e3
    for m in MODES:
        for k, v in (c.get(m) or {}).items():
            ctrl[f'{m}.{k}'] = v
    rec = {'output': str(out / 'bag'), 'dt': dt, 'overwrite': True}
    if 'wind' not in s:
        rec['topics'] = [t for t in BAG_TOPICS if t != WIND]
    if s.get('realism'):
        _realism_nodes(s, plant, ctrl, rec, nodes, pdir)
    _params_file(pdir / 'plant.yaml', plant)
    _params_file(pdir / 'trajectory.yaml', traj)
    _params_file(pdir / 'controller.yaml', ctrl)
    _params_file(pdir / 'recorder.yaml', rec)
    if 'from_bag' in wind:
        _params_file(pdir / 'wind.yaml', {'exit_on_finish': True, 'duration': s['duration'],
                                          'from_bag': wind['from_bag'], 'dryden.dt': dt})
    elif 'wind' in s:
        wind['seed'] = s['seed']
        wind['dt'] = dt
        _params_file(pdir / 'wind.yaml', {'exit_on_finish': True, 'duration': s['duration'],
                                          **({'top_up_steps': 1} if realtime else {}),
                                          **{f'dryden.{k}': v for k, v in wind.items()}})
    resolved = dict(s, mode=mode, realtime=realtime, sched_priority=int(sched_priority))
    if 'wind' in s:
        resolved['wind'] = {k: v for k, v in s['wind'].items() if k != 'recorded'}
    (out / 'scenario.yaml').write_text(yaml.safe_dump(resolved, sort_keys=False))
    return ['plant'] + nodes


def disturbance_windows(scenario: dict | None) -> dict:
    """Phase name -> (t0, t1) s of the scenario's wind and uncertainty windows (pure)."""
    out = {}
    if not scenario:
        return out
    w = scenario.get('wind')
    if isinstance(w, dict) and 't_on' in w and 't_off' in w:
        out['wind'] = (float(w['t_on']), float(w['t_off']))
    u = scenario.get('uncertainty')
    if isinstance(u, dict):
        if u.get('mass_window'):
            out['mass_variation'] = tuple(float(x) for x in u['mass_window'])
        if u.get('du_window'):
            out['input_disturbance'] = tuple(float(x) for x in u['du_window'])
    return out
