"""The campaign engine: the Dask client, task submission, retries, resume. No ROS.

Default cluster: a ``distributed.LocalCluster`` on 127.0.0.1 with one single-threaded worker
process per core, no dashboard, ``allowed-failures`` 1 (a task whose worker dies is run once
more elsewhere; if that worker dies too, the run is recorded as ``fault``), ``worker-saturation``
1.0. ``scheduler=ADDRESS`` sends the same tasks to an existing Dask cluster (start its scheduler
with ``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=1`` and
``DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION=1.0`` for the same retry rule).

Progress is reported through ``on_event(kind, counts, row)`` (kinds ``start``, ``row``,
``tick`` about once a second, ``end``); the display lives with the command-line mains.

Seed twins (in-process engine): a scenario that does not use its seed (``io.scenario.uses_seed``:
no Dryden gusts, no drawn mass offset) flies the same run at every seed, since the in-process
loop is deterministic. Per (scenario, mode, gain set) only the plan's lowest seed flies; the
other seeds are recorded as its copies (``same_as_seed``, ``wall_s`` 0) when it ends.
``Options.every_seed`` (``--every-seed``) flies them all; the graph engine always does (each
run leaves its own bag).
"""
from __future__ import annotations

import copy
import hashlib
import json
import logging
import math
import os
import time
from collections import defaultdict, deque
from dataclasses import dataclass, field
from pathlib import Path

from quad_psmc.campaign.results import DONE, ResultsTable, atomic_write, code_revision, make_row
from quad_psmc.campaign.runner import run_task
from quad_psmc.campaign.security import TLSFiles, client_security, scheduler_address
from quad_psmc.campaign.spec import CampaignError, Plan, RunSpec, overrides_text, write_scenario_files
from quad_psmc.campaign.task import DIVERGENCE_LIMIT_M, Task
from quad_psmc.io.config import quad_params
from quad_psmc.io.scenario import uses_seed

ENGINES = ('inproc', 'graph')
CONNECT_TIMEOUT_S = 5
#: the graph engine never runs more ROS graphs at once on the local machine than this
GRAPH_MAX_PARALLEL = 2
#: the source checkout this module runs from, for the code revision only ('unknown' outside git)
ROOT = Path(__file__).resolve().parents[4]


@dataclass
class Options:
    engine: str = 'inproc'
    workers: int | None = None          # LocalCluster worker processes (default: one per core)
    scheduler: str | None = None        # tls://HOST:PORT of an existing Dask scheduler (tcp:// on loopback)
    tls: TLSFiles | None = None         # the client's CA, certificate and key for a tls:// scheduler
    insecure: bool = False              # allow a plain tcp:// scheduler on another machine
    resume: bool = False
    limit_m: float = DIVERGENCE_LIMIT_M
    every_seed: bool = False            # fly seed twins too (see the module docstring)


@dataclass
class Counts:
    total: int = 0
    before: int = 0                     # rows already recorded when the campaign (re)started
    to_run: int = 0
    done: int = 0                       # runs recorded in this session
    finished: int = 0
    diverged: int = 0
    faults: int = 0
    workers: int = 0
    started: float = field(default_factory=time.monotonic)
    interrupted: bool = False

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.started


def connect(opts: Options):
    """(client, cluster or None); CampaignError when the scheduler cannot be reached."""
    import dask
    from distributed import Client, LocalCluster
    logging.getLogger('distributed').setLevel(logging.CRITICAL)
    if opts.scheduler:
        addr = scheduler_address(opts.scheduler)
        security = client_security(addr, opts.tls, opts.insecure)   # an open cluster is refused here
        try:
            return Client(addr, timeout=CONNECT_TIMEOUT_S, security=security), None
        except (OSError, TimeoutError) as exc:
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise CampaignError(f'cannot reach the Dask scheduler at {addr}: {text}') from None
    n = opts.workers or os.cpu_count() or 1
    if opts.engine == 'graph':
        n = min(n, GRAPH_MAX_PARALLEL)
    # one task per worker thread at a time: a worker that dies takes only the run it was running
    # with it (with the default 1.1, a run merely queued there would count as a failure too)
    with dask.config.set({'distributed.scheduler.allowed-failures': 1,
                          'distributed.scheduler.worker-saturation': 1.0}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host='127.0.0.1',
                               dashboard_address=None, silence_logs=logging.CRITICAL)
    return Client(cluster), cluster


def _cost(spec: RunSpec, plan: Plan) -> float:
    """A rough relative cost, to start the longest runs first (shorter tail, same results)."""
    s = plan.scenarios[spec.scenario].resolved
    return s['duration'] * (10.0 if spec.mode in ('nmpc', 'psmc') else 1.0)


class Campaign:
    def __init__(self, plan: Plan, out: Path, opts: Options, on_event=None):
        if opts.engine not in ENGINES:
            raise CampaignError(f"unknown engine '{opts.engine}'; valid: {', '.join(ENGINES)}")
        if opts.workers is not None and opts.workers < 1:
            raise CampaignError('--workers must be at least 1')
        self.plan, self.out, self.opts = plan, Path(out), opts
        self.on_event = on_event or (lambda kind, counts, row=None: None)
        self.table = ResultsTable(self.out)
        self.counts = Counts(total=len(plan.specs))
        self.params = quad_params()
        self.revision = code_revision(ROOT)
        self.scenario_files: dict[str, Path] = {}

    # -- the run folder -------------------------------------------------------------------------
    def prepare(self) -> list[RunSpec]:
        """Check DIR against --resume, load what is recorded, return the runs still to do."""
        meta_file = self.out / 'campaign.json'
        if self.table.exists() and not self.opts.resume:
            raise CampaignError(f'{self.out} already holds a campaign; --resume continues it (or use another --out)')
        if self.opts.resume and meta_file.exists():
            try:
                meta = json.loads(meta_file.read_text())
            except (OSError, ValueError):
                meta = {}
            for k, v in self._meta().items():
                if k in ('overrides', 'engine') and k in meta and meta[k] != v:
                    raise CampaignError(f"{self.out} was run with {k} '{meta[k]}', not '{v}'; use another --out")
        rows = self.table.load() if self.opts.resume else {}
        stale = [s for s in self.plan.specs
                 if rows.get(s.key, {}).get('gains_hash') not in (None, '', self.gains_hash(s))]
        if stale:
            raise CampaignError(f'{self.out}: {len(stale)} recorded runs flew other gains than their gain set has now '
                                f'(e.g. {stale[0].run_id}); use another --out')
        todo = [s for s in self.plan.specs if rows.get(s.key, {}).get('status') not in DONE]
        self.counts.before = len(self.plan.specs) - len(todo)
        self.counts.to_run = len(todo)
        return todo

    def _meta(self) -> dict:
        return {'overrides': overrides_text(self.plan.overrides), 'engine': self.opts.engine,
                'code_revision': self.revision, 'grid': {
                    'scenarios': list(self.plan.scenarios), 'modes': sorted({s.mode for s in self.plan.specs}),
                    'gain_sets': list(self.plan.gain_sets), 'seeds': sorted({s.seed for s in self.plan.specs})}}

    def gains_hash(self, spec: RunSpec) -> str:
        """A digest of the gains a run flies: a resumed campaign never keeps a run flown with other
        gains under the same gain set's name (a gain set regenerated since)."""
        text = json.dumps(self.plan.gains_for(spec), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def _write_folder(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        atomic_write(self.out / 'campaign.json', json.dumps(self._meta(), indent=2) + '\n')
        if self.opts.engine == 'graph':
            self.scenario_files = write_scenario_files(self.plan, self.out / 'scenarios')

    def task(self, spec: RunSpec) -> Task:
        graph = self.opts.engine == 'graph'
        return Task(spec.run_id, self.opts.engine, spec.mode, spec.gain_set, self.plan.gain_sets[spec.gain_set],
                    self.plan.scenario_for(spec), self.plan.gains_for(spec), self.plan.rescue_gains(), self.params,
                    self.opts.limit_m, str(self.table.runs_dir / spec.run_id) if graph else None,
                    str(self.scenario_files[spec.scenario]) if graph else None)

    # -- running ----------------------------------------------------------------------------------
    def run(self, client=None) -> Counts:
        """Run what is still to do. ``client``: an already connected Dask client to reuse (the
        tuner runs one campaign per batch of trials on one cluster); it is left open."""
        todo = self.prepare()
        if not todo:
            self._write_folder()
            self.table.rewrite(order=[s.key for s in self.plan.specs])
            self.on_event('start', self.counts)
            self.on_event('end', self.counts)
            return self.counts
        own = client is None
        client, cluster = connect(self.opts) if own else (client, None)
        try:
            self._write_folder()
            self.counts.workers = sum(client.nthreads().values())
            self.counts.started = time.monotonic()
            self.on_event('start', self.counts)
            self._loop(client, todo)
        except KeyboardInterrupt:
            self.counts.interrupted = True
        finally:
            self.table.rewrite(order=[s.key for s in self.plan.specs])
            if own:
                close(client, cluster)
        self.on_event('end', self.counts)
        return self.counts

    def _in_flight(self) -> int:
        if self.opts.engine == 'graph':
            return min(self.opts.workers or GRAPH_MAX_PARALLEL, GRAPH_MAX_PARALLEL) if not self.opts.scheduler \
                else (self.opts.workers or GRAPH_MAX_PARALLEL)
        return max(4, 4 * max(self.counts.workers, 1))

    # -- seed twins ---------------------------------------------------------------------------------
    def _split_twins(self, todo: list[RunSpec]) -> tuple[list[RunSpec], dict]:
        """(the runs to fly, {representative key: [its twins still to record]})."""
        if self.opts.every_seed or self.opts.engine != 'inproc':
            return todo, {}
        reps: dict[tuple, RunSpec] = {}
        eligible: dict[tuple, bool] = {}   # neither the scenario nor the gains depend on the seed
        for s in self.plan.specs:
            k = (s.scenario, s.mode, s.gain_set)
            if k not in eligible:
                eligible[k] = not uses_seed(self.plan.scenario_for(s)) and not _timing_dependent(self.plan.gains_for(s))
            if eligible[k] and (k not in reps or s.seed < reps[k].seed):
                reps[k] = s
        fly, twins = [], defaultdict(list)
        for s in todo:
            rep = reps.get((s.scenario, s.mode, s.gain_set))
            if rep is None or rep.key == s.key:
                fly.append(s)
            else:
                twins[rep.key].append(s)
        # a representative recorded by an earlier session: its twins are copied from its files now
        flown = {s.key for s in fly}
        for rep in [r for r in reps.values() if r.key in twins and r.key not in flown]:
            result = self.table.recorded_result(rep, self.revision)
            if result is None:   # not there in full, or computed by other code: the twins fly
                fly.extend(twins.pop(rep.key))
            else:
                for t in twins.pop(rep.key):
                    self._record(t, _twin_result(result, rep, t))
        return fly, twins

    def _loop(self, client, todo: list[RunSpec]) -> None:
        from distributed import wait
        todo, twins = self._split_twins(todo)
        pending = deque(sorted(todo, key=lambda s: -_cost(s, self.plan)))
        running = {}
        limit = self._in_flight()
        while pending or running:
            while pending and len(running) < limit:
                spec = pending.popleft()
                fut = client.submit(run_task, self.task(spec), key=f'quad_psmc-{spec.run_id}-{time.time_ns()}',
                                    pure=False)
                running[fut] = spec
            try:
                done, _ = wait(list(running), timeout=1.0, return_when='FIRST_COMPLETED')
            except TimeoutError:
                done = ()
            for fut in done:
                spec, result = running.pop(fut), _result(fut)
                self._record(spec, result)
                for t in twins.pop(spec.key, []):
                    if result['status'] in DONE:
                        self._record(t, _twin_result(result, spec, t))
                    else:   # the representative faulted: its twins fly on their own
                        pending.append(t)
            self.on_event('tick', self.counts)

    def _record(self, spec: RunSpec, result: dict) -> None:
        row = make_row(spec, result, self.opts.engine, self.revision)
        row['gains_hash'] = self.gains_hash(spec)
        metrics = result.get('metrics') or None
        if metrics is not None:
            metrics = dict(metrics, campaign={k: row[k] for k in ('status', 'reason', 'diverged_at_s', 'wall_s',
                                                                  'overrides', 'code_revision', 'engine')})
        self.table.record(row, metrics)
        c = self.counts
        c.done += 1
        c.finished += row['status'] == 'finished'
        c.diverged += row['status'] == 'diverged'
        c.faults += row['status'] == 'fault'
        self.on_event('row', c, row)


def _timing_dependent(gains: dict) -> bool:
    """Gains under which a run depends on the machine's timing (an MPC time budget, RTI
    iterations while time allows): such runs are never twins."""
    return float(gains.get('budget_ms', 0) or 0) > 0 or float(gains.get('rti_time_ms', 0) or 0) > 0


#: what a twin does not inherit: the representative's timings measure its machine, not the twin
TWIN_UNMEASURED = ('compute_time_ms', 'wall_time_s', 'speed_x_realtime')


def _twin_result(result: dict, rep: RunSpec, twin: RunSpec) -> dict:
    """The representative's result as the twin's: the same run, recorded under the twin's seed,
    without the representative's timings (nothing was timed for the twin)."""
    out = copy.deepcopy(result)
    out['wall_s'] = 0.0
    m = out.get('metrics') or {}
    for k in TWIN_UNMEASURED:
        m.pop(k, None)
    for d in (m, m.get('run') if isinstance(m.get('run'), dict) else None):
        if d is not None and 'seed' in d:
            d['seed'] = int(twin.seed)
    if m:
        m['same_as_seed'] = int(rep.seed)
    return out


def _result(fut) -> dict:
    """The task's result, or a ``fault`` for a task Dask gave up on (KilledWorker, lost cluster)."""
    from distributed import KilledWorker
    try:
        return fut.result()
    except KilledWorker:
        reason = 'worker process died while running it, twice (KilledWorker)'
    except Exception as exc:  # noqa: BLE001 - recorded as a fault row
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
        reason = f'{type(exc).__name__}: {text}' if text else type(exc).__name__
    return {'status': 'fault', 'reason': reason, 'diverged_at_s': None, 'metrics': {}, 'wall_s': math.nan}


def close(client, cluster) -> None:
    """Close a client and its cluster (either may be None or already dead)."""
    for obj in (client, cluster):
        if obj is None:
            continue
        try:
            obj.close()
        except Exception:  # noqa: BLE001 - closing a dead cluster must not hide the result
            pass


__all__ = ['Campaign', 'Counts', 'ENGINES', 'Options', 'close', 'connect', 'scheduler_address']
