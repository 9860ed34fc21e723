"""Running an envelope on the campaign engine: rounds of campaigns in one folder, on one Dask
cluster. No ROS.

Round 0 flies the nominal probe, every slice and Sobol point and the first probe of every search;
each later round flies the next probe of every search still open, chosen from the survival
recorded so far (``design.EnvelopeConfig.flights``). Every round is one ``campaign.engine.Campaign``
over that round's probes in ``DIR`` with ``resume`` on, so the campaign engine's guarantees hold
as they are: one row per run written the moment it finishes (``DIR/runs/<run>/row.json``,
``DIR/runs.csv``), deterministic per seed, divergence stops the run, a fault is retried once. A
resumed envelope (after ``kill -9`` too) walks the same probes from the recorded survival and
flies only what is missing. Each probe is a scenario file, ``DIR/scenarios/<probe>.yaml``;
``campaign --scenarios DIR/scenarios/<probe>.yaml`` flies the same runs.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from quad_psmc.campaign.engine import ROOT, Campaign, Options, connect
from quad_psmc.campaign.results import ResultsTable, atomic_write, code_revision
from quad_psmc.campaign.runner import run_task
from quad_psmc.campaign.security import TLSFiles
from quad_psmc.campaign.spec import CampaignError, build_plan, merge_plans
from quad_psmc.envelope.design import EnvelopeConfig, Probe
from quad_psmc.envelope.table import EnvelopeTable, envelope_row

META_NAME = 'envelope.json'



@dataclass
class EnvOptions:
    workers: int | None = None
    scheduler: str | None = None
    resume: bool = False
    tls: TLSFiles | None = None         # the client's TLS files for a tls:// scheduler
    insecure: bool = False              # allow a plain tcp:// scheduler on another machine

    def campaign_options(self, **kw) -> Options:
        """The campaign engine's options: this cluster and worker count, plus ``kw``."""
        return Options(workers=self.workers, scheduler=self.scheduler, tls=self.tls, insecure=self.insecure, **kw)


@dataclass
class RoundInfo:
    number: int
    probes: int
    runs: int


def recorded_survival(cfg: EnvelopeConfig, rows: dict):
    """``survival(probe name, mode)`` over the campaign rows ``rows`` (keyed as the campaign
    engine keys them): None while a seed is missing, NaN when every run was a fault."""
    def survival(name: str, mode: str, seeds=None) -> float | None:
        seeds = seeds or cfg.seeds
        fails = []
        for seed in seeds:
            row = rows.get((name, mode, cfg.gain_set, int(seed)))
            if row is None:
                return None
            fails.append(cfg.failure.failed(row))
        counted = [f for f in fails if f is not None]
        return math.nan if not counted else sum(not f for f in counted) / len(counted)
    return survival


class Envelope:
    def __init__(self, cfg: EnvelopeConfig, out: Path, opts: EnvOptions, on_event=None):
        self.cfg, self.out, self.opts = cfg, Path(out), opts
        self.on_event = on_event or (lambda kind, counts, row=None: None)
        self.table = EnvelopeTable(self.out, cfg.axes)
        self.names: dict[str, Probe] = {}
        self.interrupted = False
        self.rounds: list[RoundInfo] = []

    # -- the folder -------------------------------------------------------------------------------
    def prepare(self) -> None:
        meta = self.out / META_NAME
        recorded = meta.exists() or (self.out / 'runs').is_dir()
        if recorded and not self.opts.resume:
            raise CampaignError(f'{self.out} already holds an envelope; --resume continues it (or use another --out)')
        if recorded and meta.exists():
            try:
                old = EnvelopeConfig.from_dict(json.loads(meta.read_text())).identity()
            except (OSError, ValueError, KeyError, TypeError):
                raise CampaignError(f'{meta}: unreadable; use another --out') from None
            new = self.cfg.identity()
            diff = next((k for k in new if old.get(k) != new[k]), None)
            if diff:
                raise CampaignError(f"{self.out} holds an envelope with another '{diff}'; use another --out")
        elif recorded:
            raise CampaignError(f'{self.out} holds runs but no {META_NAME}; use another --out')
        self.out.mkdir(parents=True, exist_ok=True)
        doc = dict(self.cfg.as_dict(), code_revision=code_revision(ROOT), files={
            'runs': 'envelope.csv (one row per run), runs.csv and runs/ (the campaign engine records)',
            'scenarios': 'scenarios/<probe>.yaml (each probe as a scenario file)'})
        atomic_write(meta, json.dumps(doc, indent=1) + '\n')

    def scenario_file(self, probe: Probe) -> Path:
        d = self.out / 'scenarios'
        d.mkdir(exist_ok=True)
        f = d / f'{probe.name(self.cfg.base)}.yaml'
        text = yaml.safe_dump(self.cfg.probe_scenario(probe), sort_keys=False)
        if not f.exists() or f.read_text() != text:
            atomic_write(f, text)
        return f

    def plan(self, flights):
        """One campaign plan flying ``flights`` ([(probe, modes)])."""
        plans = []
        for probe, modes in flights:
            f = self.scenario_file(probe)
            plans.append(build_plan([str(f)], [m for m in self.cfg.modes if m in modes], [self.cfg.gain_set],
                                    list(probe.seeds or self.cfg.seeds)))
        plan = merge_plans(plans)
        plan.overrides = {}
        return plan

    # -- running ----------------------------------------------------------------------------------
    def run(self, client=None) -> list[RoundInfo]:
        self.prepare()
        own = client is None
        client, cluster = connect(self.opts.campaign_options()) if own \
            else (client, None)
        rows = ResultsTable(self.out).load() if (self.out / 'runs').is_dir() else {}
        planned: set = set()
        try:
            while not self.interrupted:
                flights = self.cfg.flights(recorded_survival(self.cfg, rows))
                self.names.update({n: p for n, (p, _) in flights.items()})
                todo = [(p, modes - {m for m in modes if (n, m) in planned}) for n, (p, modes) in flights.items()]
                todo = [(p, modes) for p, modes in todo if modes]
                if not todo:
                    break
                planned |= {(p.name(self.cfg.base), m) for p, modes in todo for m in modes}
                rows = self._round(client, todo)
        finally:
            if own:
                for obj in (client, cluster):
                    if obj is not None:
                        obj.close()
            self.write_csv(rows)
        return self.rounds

    def _round(self, client, todo) -> dict:
        plan = self.plan(todo)
        info = RoundInfo(len(self.rounds), len(todo), len(plan.specs))
        self.rounds.append(info)
        self.on_event('round', info)
        camp = Campaign(plan, self.out, self.opts.campaign_options(resume=True),
                        self._forward)
        counts = camp.run(client=client)
        self.interrupted = counts.interrupted
        self.write_csv(camp.table.rows)
        return camp.table.rows

    def _forward(self, kind, counts, row=None):
        if kind == 'row' and row is not None and row['scenario'] in self.names:
            self.table.append(envelope_row(row, self.names[row['scenario']], self.cfg.axes, self.cfg.failure))
        self.on_event(kind, counts, row)

    def write_csv(self, rows: dict) -> None:
        """envelope.csv from the campaign rows, in the order of the probes as the recorded survival
        lists them (then mode and seed): the same file however the rounds were interrupted."""
        flights = self.cfg.flights(recorded_survival(self.cfg, rows))
        self.names.update({n: p for n, (p, _) in flights.items()})
        order = {n: i for i, n in enumerate(list(flights) + [n for n in self.names if n not in flights])}
        modes = {m: i for i, m in enumerate(self.cfg.modes)}
        keys = sorted((k for k in rows if k[0] in order), key=lambda k: (order[k[0]], modes.get(k[1], 99), k[3]))
        self.table.rewrite([envelope_row(rows[k], self.names[k[0]], self.cfg.axes, self.cfg.failure) for k in keys])


# --- size and time -------------------------------------------------------------------------------
def calibrate(cfg: EnvelopeConfig, seconds: float | None = None) -> dict[str, float]:
    """CPU seconds per simulated second of each mode, measured here on the nominal probe: a short
    flight first (the solvers are built or loaded), then the timed one, the whole scenario (or
    ``seconds`` of it; its first seconds, the climb, cost the MPCs more than the rest). CPU time,
    not wall time: on a busy machine it still gives what a run costs on a quiet one (a campaign
    worker runs one single-threaded run at a time)."""
    import tempfile
    seconds = float(seconds or cfg.raw['duration'])
    out = {}
    with tempfile.TemporaryDirectory(prefix='quad_psmc-envelope-cal-') as tmp:
        tasks = {}
        for length in (0.5, seconds):
            f = Path(tmp) / f'{cfg.base}.yaml'
            f.write_text(yaml.safe_dump(dict(cfg.raw, duration=length), sort_keys=False))
            plan = build_plan([str(f)], list(cfg.modes), [cfg.gain_set], [cfg.seeds[0]])
            camp = Campaign(plan, Path(tmp) / 'c', Options())
            tasks[length] = {s.mode: camp.task(s) for s in plan.specs}
        for mode in cfg.modes:
            run_task(tasks[0.5][mode])
            t0 = time.process_time()
            run_task(tasks[seconds][mode])
            out[mode] = (time.process_time() - t0) / seconds
    return out


def estimate(cfg: EnvelopeConfig, cost: dict[str, float], workers: int) -> dict:
    """The plan's size and an upper bound of its time on ``workers`` cores: every search flying all
    its probes, every run flying its whole duration (failing runs stop early, so less)."""
    runs = cfg.max_runs()
    per_mode = runs // len(cfg.modes)
    core_s = sum(per_mode * cfg.raw['duration'] * cost[m] for m in cfg.modes)
    n_fixed = sum(len(p.seeds) if p.seeds else len(cfg.seeds) for p in cfg.fixed_probes()) * len(cfg.modes)
    first = n_fixed + len(cfg.searches()) * len(cfg.seeds) * len(cfg.modes)
    return {'max_runs': runs, 'round0_runs': first, 'searches': len(cfg.searches()),
            'max_rounds': cfg.depth + 1, 'core_s': core_s, 'wall_s': core_s / max(workers, 1),
            'cost_s_per_sim_s': cost, 'workers': workers}
