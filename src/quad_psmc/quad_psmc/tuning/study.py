"""Optuna ask/tell in batches on an RDB storage (one SQLite file per study); each batch of trials
is one campaign (campaign.engine) on one Dask cluster.

Resumable: every trial lives in the storage from the moment it is asked. A run stopped by Ctrl-C
or kill -9 leaves its batch's trials RUNNING; the next ``tune`` with the same study flies exactly
those trials again (their stored parameters, their numbers; the batch's campaign folder is resumed,
so runs already recorded are not flown again) and tells them, then goes on. No trial is lost and
none is told twice: a trial is told once, when its batch's campaign is complete.

Deterministic: the sampler of each batch is a TPE sampler seeded from (the study's sampler seed,
the batch's first trial number), built afresh on the stored trials, and runs are pure functions of
(scenario, gains, seed); so the same seed and budget give the same trials and best set, whatever
the number of workers and however often the study was stopped and resumed between batches.

Every mode gets the same budget: ``trials`` trials, of which the first two are the hand-tuned and
the paper's (Table 2) values, flown as themselves (for the MPCs with their own structure), then
TPE proposals.
"""
from __future__ import annotations

import importlib
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from quad_psmc.campaign.engine import Campaign, Options, close, connect
from quad_psmc.campaign.security import TLSFiles
from quad_psmc.campaign.spec import CampaignError
from quad_psmc.controllers.search import Choice, apply_values, outside, values_of
from quad_psmc.io.config import gain_set
from quad_psmc.tuning import objective as O
from quad_psmc.tuning.compute import SCENARIO as CPU_SCENARIO
from quad_psmc.tuning.compute import SECONDS as CPU_SECONDS
from quad_psmc.tuning.compute import WARMUP_STEPS as CPU_WARMUP
from quad_psmc.tuning.compute import step_cpu_ms
from quad_psmc.tuning.training import TRAINING, durations, training_plan

STARTUP_TRIALS = 8          # TPE's random start-up trials (after the two enqueued ones)
DEFAULT_BATCH = 4
BASE_SET = 'hand'           # gains outside the search space come from here
SEEDED_SETS = ('hand', 'paper')
#: the MPCs' per-step compute cap (in-process p99 of CPU time, ms): a structure over it is inadmissible
COMPUTE_CAP_MS = 5.0
COMPUTE_MEASURE = (f'p99 of the law\'s CPU time per step (time.thread_time) on {CPU_SCENARIO} [0, {CPU_SECONDS:g}] s '
                   f'after {CPU_WARMUP} steps, in the tuner\'s process, once per structure and study')
#: the value of a trial whose structure breaks the compute cap (worse than any diverged run)
P_OVER_CAP = 3.0 * O.P_DIVERGED
PROTOCOL = 2                # 1: the first tuner's single in-memory study; 2: RDB storage, seeds, raw bound term


def search_space(mode: str) -> dict:
    """``mode``'s search space (``SEARCH_SPACE`` beside its control law)."""
    return importlib.import_module(f'quad_psmc.controllers.{mode}').SEARCH_SPACE


def has_structure(space: dict) -> bool:
    """Whether the space searches a structure (the MPCs: solver, step, horizon, integrator)."""
    return any(isinstance(r, Choice) for r in space.values())


@dataclass
class TuneConfig:
    """One study: mode, budget, sampler seed, batch, training set, effort weight, left-out scenario."""
    mode: str
    trials: int
    seed: int = 0
    batch: int = DEFAULT_BATCH
    training: tuple = TRAINING
    workers: int | None = None
    scheduler: str | None = None
    tls: TLSFiles | None = None          # the client's TLS files for a tls:// scheduler
    insecure: bool = False               # allow a plain tcp:// scheduler on another machine
    w_effort: float = O.W_EFFORT
    leave_out: str | None = None       # the scenario left out of training (leave-one-out validation)
    compute_cap_ms: float = COMPUTE_CAP_MS

    @property
    def name(self) -> str:
        """The study's name and its storage file's stem: ``MODE[-loo-SCENARIO][-wW]-sSEED``."""
        loo = f'-loo-{self.leave_out}' if self.leave_out else ''
        w = f'-w{self.w_effort:g}' if self.w_effort != O.W_EFFORT else ''
        return f'{self.mode}{loo}{w}-s{self.seed}'

    def provenance(self) -> dict:
        """What must not change between the sessions of one study (checked on resume)."""
        return {'protocol': PROTOCOL, 'mode': self.mode, 'objective': O.objective_text(self.w_effort),
                'w_effort': self.w_effort, 'batch': self.batch, 'seed': self.seed, 'leave_out': self.leave_out,
                'compute_cap_ms': self.compute_cap_ms if has_structure(search_space(self.mode)) else None,
                **({'compute_measure': COMPUTE_MEASURE} if has_structure(search_space(self.mode)) else {}),
                'training': [{'scenario': t.name, 'duration_s': t.duration_s, 'seeds': list(t.seeds),
                              'overrides': dict(t.overrides), 'why': t.why} for t in self.training],
                'sampler': {'name': 'optuna TPESampler', 'seed': self.seed, 'n_startup_trials': STARTUP_TRIALS,
                            'multivariate': True, 'constant_liar': True, 'reseeded': 'per batch',
                            'enqueued': list(SEEDED_SETS)},
                'space': {k: ([str(o) for o in r.options] if isinstance(r, Choice) else [r.low, r.high])
                          for k, r in search_space(self.mode).items()}}

    def options(self, **kw) -> Options:
        """The campaign engine's options of every batch: the cluster and the local worker count."""
        return Options(workers=self.workers, scheduler=self.scheduler, tls=self.tls, insecure=self.insecure, **kw)


@dataclass
class TuneResult:
    """One ``tune`` call's outcome: the study's best so far and this call's wall time."""
    mode: str
    best_value: float
    best_trial: int
    best_gains: dict
    trials: list = field(default_factory=list)      # dicts: number, value, params, per-scenario, source
    wall_s: float = 0.0                             # this session's wall time
    interrupted: bool = False


def storage_url(path: Path) -> str:
    """The SQLAlchemy URL of the SQLite file ``path``."""
    return f'sqlite:///{Path(path).resolve()}'


def storage(path: Path):
    """The Optuna RDB storage in the SQLite file ``path``."""
    import optuna
    # a generous lock timeout: a figure or record being read while a batch is told must not fail it
    return optuna.storages.RDBStorage(storage_url(path), engine_kwargs={'connect_args': {'timeout': 60}})


def _sampler(seed: int, first_number: int):
    import optuna
    return optuna.samplers.TPESampler(seed=(seed * 1_000_003 + first_number) % 2**32,
                                      n_startup_trials=STARTUP_TRIALS, multivariate=True, constant_liar=True)


def distributions(space: dict) -> dict:
    """Optuna's distributions of a search space (log floats, categorical choices)."""
    import optuna
    d = optuna.distributions
    return {k: d.CategoricalDistribution(list(r.options)) if isinstance(r, Choice)
            else d.FloatDistribution(r.low, r.high, log=r.log) for k, r in space.items()}


def _clip_into(space: dict, values: dict) -> dict:
    return {k: v if isinstance(space[k], Choice) else min(max(v, space[k].low), space[k].high)
            for k, v in values.items()}


def open_study(cfg: TuneConfig, path: Path, create: bool = True):
    """The study in the SQLite file ``path``: created with its provenance and the two enqueued sets,
    or loaded after checking its provenance is ``cfg``'s (CampaignError otherwise: one study never
    mixes objectives, training sets or batch sizes)."""
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    logging.getLogger('optuna').setLevel(logging.WARNING)
    path = Path(path)
    exists = path.is_file() and cfg.name in [s.study_name for s in optuna.get_all_study_summaries(storage(path))]
    if not exists and not create:
        raise CampaignError(f'{path}: no study {cfg.name}')
    if exists:
        study = optuna.load_study(study_name=cfg.name, storage=storage(path))
        have, want = study.user_attrs.get('provenance'), cfg.provenance()
        if have != want:
            diff = sorted(k for k in set(have or {}) | set(want) if (have or {}).get(k) != want.get(k))
            raise CampaignError(f"{path} holds study {cfg.name} with other settings ({', '.join(diff)}); "
                                f'use another --storage')
        return study
    path.parent.mkdir(parents=True, exist_ok=True)
    study = optuna.create_study(study_name=cfg.name, storage=storage(path), direction='minimize')
    study.set_user_attr('provenance', cfg.provenance())
    study.set_user_attr('sessions', [])
    space = search_space(cfg.mode)
    for s in SEEDED_SETS[:cfg.trials]:
        study.enqueue_trial(_clip_into(space, values_of(gain_set(s, cfg.mode), space)), user_attrs={'source': s})
    return study


def _write_gains(path: Path, mode: str, gains: dict) -> None:
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {mode: gains}}}, sort_keys=False))


def trial_gains(mode: str, params: dict, source: str) -> dict:
    """The gains a trial flies: an enqueued set as itself (the paper's MPC with its own structure),
    a TPE proposal on the hand set's gains outside the space."""
    if source in SEEDED_SETS:
        return {k: v for k, v in gain_set(source, mode).items() if k != 'fallback_dsmc'}
    base = {k: v for k, v in gain_set(BASE_SET, mode).items() if k != 'fallback_dsmc'}
    return apply_values(base, search_space(mode), params)


def structure_key(gains: dict) -> str | None:
    """An MPC structure as text (solver, step, horizon, integrator); None for the other laws."""
    if 'prediction_step' not in gains:
        return None
    return f"{gains['solver']}-h{1e3 * float(gains['prediction_step']):g}ms-N{gains['horizon']}-{gains['integrator']}"


def _p99(rows) -> float:
    vals = [float(r.get('compute_time_ms.p99', math.nan)) for r in rows if r.get('status') == 'finished']
    vals = [v for v in vals if math.isfinite(v)]
    return float(sorted(vals)[len(vals) // 2]) if vals else math.nan


def run_batch(cfg: TuneConfig, out: Path, trials, client=None) -> list[dict]:
    """Fly one batch of (trial number, gains) through the campaign engine (its folder resumed if a
    stopped session left it); per trial its objective, per-scenario costs, mean parts and p99 compute."""
    bdir = out / 'trials'
    bdir.mkdir(parents=True, exist_ok=True)
    files = []
    for number, gains in trials:
        f = bdir / f'trial_{number:04d}.yaml'
        _write_gains(f, cfg.mode, gains)
        files.append(str(f))
    plan = training_plan(cfg.mode, files, cfg.training)
    folder = out / 'batches' / f'batch_{trials[0][0]:04d}'
    camp = Campaign(plan, folder, cfg.options(resume=True))
    counts = camp.run(client=client)
    if counts.interrupted:
        raise KeyboardInterrupt
    rows = list(camp.table.rows.values())
    res = []
    for f in files:
        mine = [r for r in rows if r['gain_set'] == Path(f).stem]
        j, per = O.objective(mine, durations(cfg.training), w_effort=cfg.w_effort)
        costs = [O.run_cost(r, durations(cfg.training)[r['scenario']], w_effort=cfg.w_effort) for r in mine]
        parts = {k: float(sum(c[k] for c in costs) / max(len(costs), 1)) for k in ('prmse', 'effort', 'bound',
                                                                                  'diverged')}
        res.append({'value': j, 'per_scenario': per, 'parts': parts, 'p99_ms': _p99(mine),
                    'run_wall_s': float(sum(float(r.get('wall_time_s') or 0.0) for r in mine))})
    return res


def _handle(study, frozen, space: dict):
    """A Trial handle on a stored trial (a RUNNING one left by a stopped session), its parameters
    completed by ``study``'s sampler where the session was stopped while it was being asked."""
    import optuna
    t = optuna.trial.Trial(study, frozen._trial_id)
    for name, r in space.items():
        if name not in frozen.params:
            if isinstance(r, Choice):
                t.suggest_categorical(name, list(r.options))
            else:
                t.suggest_float(name, r.low, r.high, log=r.log)
    return t


def _next_batch(cfg: TuneConfig, path: Path, study, dists) -> list:
    """The trials to fly next: the RUNNING ones a stopped session left, else newly asked ones."""
    import optuna
    from optuna.trial import TrialState
    left = sorted(study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)), key=lambda t: t.number)
    if left:
        asking = optuna.load_study(study_name=cfg.name, storage=storage(path),
                                   sampler=_sampler(cfg.seed, left[0].number))
        return [_handle(asking, t, search_space(cfg.mode)) for t in left]
    done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    first = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.RUNNING,
                                                          TrialState.FAIL, TrialState.PRUNED)))
    asking = optuna.load_study(study_name=cfg.name, storage=storage(path), sampler=_sampler(cfg.seed, first))
    return [asking.ask(dists) for _ in range(min(cfg.batch, cfg.trials - done))]


def capped(value: float, key: str | None, p99_ms: float, structures: dict, cap_ms: float) -> float:
    """A trial's value under the compute cap: ``P_OVER_CAP`` when its structure's p99 per-step compute
    time exceeds ``cap_ms`` (or is unknown). A structure is measured once: what ``structures``
    (structure -> ms) holds is used; else ``p99_ms`` is stored there and used."""
    if key is None:
        return value
    p99 = structures.setdefault(key, p99_ms)
    return value if p99 <= cap_ms else P_OVER_CAP


def _tell(study, cfg: TuneConfig, t, gains: dict, r: dict, batch_wall: float, structures: dict) -> float:
    key = structure_key(gains)
    value = capped(r['value'], key, r['p99_ms'], structures, cfg.compute_cap_ms)
    for k, v in (('gains', gains), ('per_scenario', r['per_scenario']), ('parts', r['parts']),
                 ('p99_ms', r['p99_ms']), ('batch_wall_s', round(batch_wall, 2)), ('run_wall_s', r['run_wall_s']),
                 ('structure', key)):
        t.set_user_attr(k, v if not isinstance(v, float) or math.isfinite(v) else None)
    study.tell(t, value)
    return value


def tune(cfg: TuneConfig, path: Path, out: Path, log=print, session: dict | None = None) -> TuneResult:
    """Run the study in ``path`` until it holds ``cfg.trials`` complete trials (resuming it)."""
    from optuna.trial import TrialState
    study = open_study(cfg, path)
    space = search_space(cfg.mode)
    dists = distributions(space)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result = TuneResult(cfg.mode, math.inf, -1, {})
    t0 = time.monotonic()
    sessions = list(study.user_attrs.get('sessions', []))
    # stored at once and after every batch: a session killed with -9 keeps its wall time to its last batch
    # (a call that finds the budget already reached flies nothing and records no session)
    sessions.append(dict(session or {}, trials_target=cfg.trials, started=time.strftime('%Y-%m-%dT%H:%M:%S'),
                         wall_s=0.0, interrupted=None))
    if len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))) < cfg.trials:
        study.set_user_attr('sessions', sessions)
    client, cluster = None, None
    try:
        while len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))) < cfg.trials:
            if client is None:
                client, cluster = connect(cfg.options())
            batch = _next_batch(cfg, path, study, dists)
            tb = time.monotonic()
            gains = [trial_gains(cfg.mode, t.params, t.user_attrs.get('source', 'tpe')) for t in batch]
            results = run_batch(cfg, out, [(t.number, g) for t, g in zip(batch, gains)], client)
            structures = dict(study.user_attrs.get('structure_p99_ms', {}))
            for g in gains:      # each MPC structure's CPU time per step, measured once per study
                key = structure_key(g)
                if key is not None and key not in structures:
                    structures[key] = step_cpu_ms(cfg.mode, g)
            wall = time.monotonic() - tb
            for t, g, r in zip(batch, gains, results):
                _tell(study, cfg, t, g, r, wall, structures)
            if structures:
                study.set_user_attr('structure_p99_ms', structures)
            sessions[-1]['wall_s'] = round(time.monotonic() - t0, 1)
            study.set_user_attr('sessions', sessions)
            done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
            best = study.best_trial
            log(f'tune {cfg.name}: {done}/{cfg.trials} trials, best {best.value:.4g} (trial {best.number}) '
                f'after {time.monotonic() - t0:.0f} s')
    except KeyboardInterrupt:
        result.interrupted = True
    finally:
        if client is not None:
            close(client, cluster)
        result.wall_s = time.monotonic() - t0
        sessions[-1]['wall_s'] = round(result.wall_s, 1)
        sessions[-1]['interrupted'] = result.interrupted
        if client is not None:
            study.set_user_attr('sessions', sessions)
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if complete:
        best = min(complete, key=lambda t: (t.value, t.number))
        result.best_value, result.best_trial, result.best_gains = best.value, best.number, best.user_attrs['gains']
    result.trials = [{'number': t.number, 'value': t.value, 'source': t.user_attrs.get('source', 'tpe'),
                      'params': dict(t.params), 'per_scenario': t.user_attrs.get('per_scenario')}
                     for t in sorted(complete, key=lambda t: t.number)]
    (out / 'trials.json').write_text(json.dumps(result.trials, indent=1) + '\n')
    return result


def check_space(mode: str) -> list[str]:
    """Why the paper's or the hand set is not a point of ``mode``'s space (empty: both are)."""
    space = search_space(mode)
    return [f'{s}: {b}' for s in SEEDED_SETS for b in outside(gain_set(s, mode), space)]
