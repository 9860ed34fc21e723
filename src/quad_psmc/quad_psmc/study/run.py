"""A study from its campaigns to its report: fly what is missing (resumable: finished runs are
never flown again), decide every claim, draw one seed's figures, write REPORT.md, verdicts.json,
the campaigns' run tables (``runs-<folder>.csv.gz``) and ``study.json``.

A report can be regenerated from its own folder alone (``report_only``): the run tables it keeps
hold every metric the claims read.
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from quad_psmc.analysis.analyze import Run, load_run, metrics_from_record
from quad_psmc.analysis.claims import CONTROLLERS, SCENARIOS, controller_of
from quad_psmc.analysis.evaluation import evaluate, records
from quad_psmc.analysis.formatting import seed_ranges
from quad_psmc.analysis.instances import INSTANCE_PREFIX, instance_claims, instance_lines, instance_records
from quad_psmc.analysis.plots import plot_overviews, plot_runs
from quad_psmc.campaign.results import atomic_write, code_revision
from quad_psmc.campaign.engine import ROOT, Campaign, Options, close, connect
from quad_psmc.campaign.runner import inproc_record
from quad_psmc.campaign.security import TLSFiles
from quad_psmc.controllers import MODES
from quad_psmc.io.realism import resolve_realism
from quad_psmc.study import plan as P
from quad_psmc.study.companions import companion_lines
from quad_psmc.study.effort import effort_lines
from quad_psmc.study import realism as RE
from quad_psmc.study import report as R
from quad_psmc.study.runs import load_folder, load_table, report_table, seed_folder, write_table

OVERVIEW_SCENARIOS = ('case2_square_wind',)
#: what a scenario's figure files are named after (analysis.plots)
FIGURE_KINDS = ('tracking', 'inputs', 'path3d', 'error', 'wind', 'overview')


@dataclass
class StudyConfig:
    """What a study flies and where it writes (see ``ros2 run quad_psmc study --help``)."""

    out: Path
    runs: Path
    engine: str = 'inproc'
    seeds: list = field(default_factory=lambda: list(range(20)))
    gain_sets: list = field(default_factory=lambda: ['tuned', 'hand', 'paper'])
    wind_gains: list = field(default_factory=lambda: [0.05, 0.1, 0.4])
    modes: list = field(default_factory=lambda: list(MODES))
    workers: int | None = None
    scheduler: str | None = None
    security: object = None
    tls: TLSFiles | None = None          # the client's TLS files for a tls:// scheduler
    insecure: bool = False               # allow a plain tcp:// scheduler on another machine
    report_only: bool = False
    reuse_tables: bool = False          # a campaign first takes the report table's runs of unchanged gains
    figures: bool = True
    title: str = 'The study: every claim of the paper, decided on the runs'
    notes: list = field(default_factory=list)
    command: str = ''
    realism: str | None = None          # a realism profile every run flies under (docs/realism.md)
    ideal: list = field(default_factory=list)   # where the ideal study's runs are, for the comparison


def fly(cfg: StudyConfig, folders, events=None, log=print) -> int:
    """Run every folder's campaign (resuming what is there) on one Dask client; returns the
    faults recorded. ``events(folder)`` gives the campaign's ``on_event`` callback for that folder
    (None: quiet). An interrupted campaign raises KeyboardInterrupt: no report is written from
    part of the runs (the same command resumes)."""
    faults = 0
    opts = Options(engine=cfg.engine, workers=cfg.workers, scheduler=cfg.scheduler, tls=cfg.tls, insecure=cfg.insecure,
                   resume=True)
    client, cluster = connect(opts)
    try:
        for f in folders:
            d = cfg.runs / f.name
            camp = Campaign(f.plan, d, opts, events(d) if events else None)
            table = report_table(cfg.out, f.name)
            if cfg.reuse_tables and table.is_file():
                taken, left = seed_folder(table, d, f.plan.specs, camp.gains_hash, cfg.engine)
                log(f'study: {f.name}: {taken} runs taken from {table} (the same gains); {left} to fly')
            c = camp.run(client=client)
            log(f'study: {f.name}: {c.before + c.done}/{c.total} runs ({c.diverged} diverged, {c.faults} faults) '
                f'in {c.elapsed:.0f} s')
            if c.interrupted:
                raise KeyboardInterrupt
            faults += c.faults
    finally:
        close(client, cluster)
    return faults


def collect(cfg: StudyConfig, folders) -> tuple[list[dict], list[str]]:
    """(every run of the study with the aliases' copies, the sources read)."""
    runs, sources = [], []
    for f in folders:
        camp, table = cfg.runs / f.name, report_table(cfg.out, f.name)
        if (camp / 'runs').is_dir():
            got, src = load_folder(camp), str(camp)
        elif table.is_file():
            got, src = load_table(table), str(table)
        else:
            continue
        runs += P.with_aliases(got, f.aliases)
        sources.append(src)
    return runs, sources


def _figure_runs(cfg: StudyConfig, folders, gain_set: str, scenario: str) -> list[Run]:
    """One seed's run of every controller in ``scenario``: from its bag (graph engine), or flown
    again in process (the loop is deterministic: the same run as the campaign's)."""
    out = []
    for f in folders:
        if f.name not in ('main', 'sat'):
            continue
        specs = [s for s in f.plan.specs if s.scenario == scenario and s.seed == min(x.seed for x in f.plan.specs)
                 and (s.gain_set == gain_set or f.aliases.get(s.mode, {}).get(gain_set) == s.gain_set)]
        for s in specs:
            bag = cfg.runs / f.name / 'runs' / s.run_id / 'bag'
            if cfg.engine == 'graph' and bag.is_dir():
                out.append(load_run(bag))
                continue
            with tempfile.TemporaryDirectory() as tmp:
                task = Campaign(f.plan, Path(tmp), Options()).task(s)
            rec, _, _ = inproc_record(task)
            rec.meta['gain_set'] = gain_set
            out.append(Run(Path(s.run_id), metrics_from_record(rec, params=task.params), None, task.scenario, rec))
    order = {c: i for i, c in enumerate(CONTROLLERS)}
    return sorted(out, key=lambda r: order.get(controller_of(r.metrics), 99))


def draw(cfg: StudyConfig, folders, log=print) -> dict:
    """The figures of every scenario and gain set: {(scenario, gain set): [paths relative to out]}."""
    figs, out = {}, cfg.out / 'figures'
    for g in cfg.gain_sets:
        for scen in SCENARIOS:
            runs = _figure_runs(cfg, folders, g, scen)
            if not runs:
                continue
            files = plot_runs(runs, out, prefix=f'{scen}-{g}-')
            if scen in OVERVIEW_SCENARIOS:
                names = [controller_of(r.metrics) for r in runs]
                files += plot_overviews(runs, out, prefix=f'{scen}-{g}-', names=names)
            figs[(scen, g)] = [p.relative_to(cfg.out).as_posix() for p in files]
            log(f'study: figures {scen} ({g}): {len(files)} files')
    return figs


def existing_figures(cfg: StudyConfig) -> dict:
    """The figures already in ``out/figures`` (a report written again without drawing them)."""
    figs = {}
    for g in cfg.gain_sets:
        for scen in SCENARIOS:
            files = [f for f in sorted((cfg.out / 'figures').glob(f'{scen}-{g}-*.png'))
                     if f.stem[len(f'{scen}-{g}-'):].split('-')[0] in FIGURE_KINDS]
            if files:
                figs[(scen, g)] = [p.relative_to(cfg.out).as_posix() for p in files]
    return figs


def _meta(cfg: StudyConfig, runs, sources) -> dict:
    revs = sorted({str((m.get('campaign') or {}).get('code_revision') or '?') for m in runs})
    seeds = sorted({int(m.get('seed') or 0) for m in runs})
    summary = (f'Generated by `ros2 run quad_psmc study` ({cfg.command or "see study.json"}) from {len(runs)} '
               f'runs ({cfg.engine} engine): gain sets {", ".join(cfg.gain_sets)}; seeds '
               f'{seed_ranges(seeds)}; code {", ".join(revs)}. Sources: {", ".join(sources)}.')
    return {'title': cfg.title, 'summary': summary, 'notes': cfg.notes}


def _versus(cfg: StudyConfig, table: dict, runs) -> list[tuple[str, list[str]]]:
    """Under a realism profile: the section comparing this study with the ideal one (the first of
    ``cfg.ideal`` that holds its runs), every claim decided on both by the same code."""
    if not cfg.realism:
        return []
    profile = resolve_realism(cfg.realism, '--realism')
    title = f"The ideal study against `{profile['name']}`"
    folders = P.folders(cfg.modes, cfg.gain_sets, cfg.seeds, cfg.wind_gains)
    for src in cfg.ideal:
        ideal = RE.ideal_runs(Path(src), folders)
        if ideal:
            ideal_table = {g: evaluate(ideal, g, cfg.seeds) for g in cfg.gain_sets}
            return [(title, RE.section(profile, ideal_table, table, ideal, runs, str(src)))]
    return [(title, [f"No ideal study's runs in {', '.join(map(str, cfg.ideal)) or '(none given)'}: run "
                     '`study` without `--realism` first (or give `--ideal DIR`).'])]


def _same_gains(folders, inst) -> list[str]:
    """A caveat naming the modes whose tuning instances fly the same gains (not independent)."""
    main = next((f for f in folders if f.name == 'main'), None)
    same = {mode: sorted(a for a in al if a in inst) for mode, al in (main.aliases if main else {}).items()}
    parts = [f"{mode}: {', '.join(names)}" for mode, names in same.items() if names]
    if not parts:
        return []
    return ['', 'Not independent instances (the same gains as another instance: their studies are not tuned yet, '
            'or found the same set): ' + '; '.join(parts) + '.']


def write(cfg: StudyConfig, folders, runs, sources, figure_files, extra=(), tuning=()) -> dict:
    """Decide, and write the report folder. Returns ``{gain set: [ClaimVerdict]}``."""
    cfg.out.mkdir(parents=True, exist_ok=True)
    table = {g: evaluate(runs, g, cfg.seeds) for g in cfg.gain_sets}
    extra = _versus(cfg, table, runs) + list(extra)
    vfile = cfg.out / 'verdicts.json'
    previous = json.loads(vfile.read_text()) if vfile.is_file() else None
    if isinstance(previous, dict) and isinstance(previous.get('verdicts'), dict):
        previous = previous['verdicts']
    # the tuned instances (tuned-s0 ... tuned-s4, one per sampler seed of the tuner): every claim over them
    inst = [g for g in cfg.gain_sets if g.startswith(INSTANCE_PREFIX)]
    decided = instance_claims(runs, inst, cfg.seeds) if len(inst) >= 2 else []
    if decided:
        lines = instance_lines(decided, inst) + _same_gains(folders, inst)
        extra = list(extra) + [('Verdicts over tuning instances', lines)]
    effort = effort_lines(table)
    if effort:
        extra = list(extra) + [('Effort-weight sensitivity', effort)]
    others = companion_lines(cfg.out, table, code_revision(ROOT))
    if others:
        extra = list(extra) + [('Other studies beside this one', others)]
    text = R.document(_meta(cfg, runs, sources), runs, table, previous, figure_files, list(tuning), extra)
    atomic_write(cfg.out / 'REPORT.md', text)
    atomic_write(vfile, json.dumps({'generated': time.strftime('%Y-%m-%d'), 'seeds': cfg.seeds,
                                    'verdicts': records(table), 'instances': instance_records(decided, inst)},
                                   indent=1) + '\n')
    for f in folders:
        src = cfg.runs / f.name / 'runs.csv'
        if src.is_file():
            write_table(src, cfg.out, f.name)
    conf = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items() if k not in ('security', 'tls')}
    atomic_write(cfg.out / 'study.json', json.dumps({'config': conf, 'folders': [f.name for f in folders],
                                                     'aliases': {f.name: f.aliases for f in folders},
                                                     'runs': len(runs), 'code_revision': code_revision(ROOT)},
                                                    indent=1) + '\n')
    return table


def run(cfg: StudyConfig, events=None, log=None, extra=(), tuning=()) -> tuple[dict, int]:
    """The whole study (see the module docstring); ``events`` as in :func:`fly`. Returns the
    verdicts and the number of faults the campaigns recorded this session."""
    log = log or (lambda text: print(text, file=sys.stderr, flush=True))
    folders = P.folders(cfg.modes, cfg.gain_sets, cfg.seeds, cfg.wind_gains,
                        overrides={'realism': cfg.realism} if cfg.realism else None)
    faults = 0 if cfg.report_only else fly(cfg, folders, events, log)
    runs, sources = collect(cfg, folders)
    if not runs:
        raise FileNotFoundError(f'no runs: neither campaign folders under {cfg.runs} nor run tables in {cfg.out}')
    figs = draw(cfg, folders, log) if cfg.figures else existing_figures(cfg)
    table = write(cfg, folders, runs, sources, figs, extra, tuning)
    log(f'study: {len(runs)} runs -> {cfg.out / "REPORT.md"} ({os.cpu_count()} cores)')
    return table, faults
