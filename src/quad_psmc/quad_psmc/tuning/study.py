"""Optuna ask/tell in batches; each batch of trials is one campaign (campaign.engine) on one Dask
cluster. Deterministic: a seeded TPE sampler, batches of a fixed size told in trial order, and
runs that are pure functions of (scenario, gains, seed), so the same seed and budget give the
same trials and the same best set whatever the number of workers.

Every mode gets the same budget: ``trials`` trials, of which the first two are the hand-tuned
and the paper's (Table 2) values (so the search starts from both and the tuned set is never worse
on the training objective than either), then TPE proposals.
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

from quad_psmc.campaign.engine import Campaign, Options, connect, _close
from quad_psmc.campaign.security import TLSFiles
from quad_psmc.controllers.search import apply_values, outside, values_of
from quad_psmc.io.config import gain_set
from quad_psmc.tuning.objective import objective
from quad_psmc.tuning.training import TRAINING, durations, training_plan

STARTUP_TRIALS = 8          # TPE's random start-up trials (after the two enqueued ones)
DEFAULT_BATCH = 4
BASE_SET = 'hand'           # gains outside the search space come from here
SEEDED_SETS = ('hand', 'paper')


def search_space(mode: str) -> dict:
    return importlib.import_module(f'quad_psmc.controllers.{mode}').SEARCH_SPACE


@dataclass
class TuneConfig:
    mode: str
    trials: int
    seed: int = 0
    batch: int = DEFAULT_BATCH
    training: tuple = TRAINING
    workers: int | None = None
    scheduler: str | None = None
    tls: TLSFiles | None = None
    insecure: bool = False

    def options(self) -> Options:
        """The campaign engine's options of every batch (the cluster and the local worker count)."""
        return Options(workers=self.workers, scheduler=self.scheduler, tls=self.tls, insecure=self.insecure)


@dataclass
class TuneResult:
    mode: str
    best_value: float
    best_trial: int
    best_gains: dict
    trials: list = field(default_factory=list)      # dicts: number, value, params, per-scenario, source
    wall_s: float = 0.0


def _write_gains(path: Path, mode: str, gains: dict) -> None:
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {mode: gains}}}, sort_keys=False))


def _clip_into(space: dict, values: dict) -> dict:
    return {k: min(max(v, space[k].low), space[k].high) for k, v in values.items()}


def _sampler(seed: int):
    import optuna
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=STARTUP_TRIALS, multivariate=True,
                                      constant_liar=True)


def _distributions(space):
    import optuna
    return {k: optuna.distributions.FloatDistribution(r.low, r.high, log=r.log) for k, r in space.items()}


def run_batch(cfg: TuneConfig, out: Path, k: int, trials, client) -> list[tuple[float, dict]]:
    """Run one batch of (trial number, gains) through the campaign engine; (J, per-scenario) each."""
    bdir = out / 'trials'
    bdir.mkdir(parents=True, exist_ok=True)
    files = []
    for number, gains in trials:
        f = bdir / f'trial_{number:04d}.yaml'
        _write_gains(f, cfg.mode, gains)
        files.append(str(f))
    plan = training_plan(cfg.mode, files, cfg.training)
    camp = Campaign(plan, out / 'batches' / f'batch_{k:03d}', cfg.options())
    camp.run(client=client)
    rows = list(camp.table.rows.values())
    res = []
    for f in files:
        name = Path(f).stem
        mine = [r for r in rows if r['gain_set'] == name]
        res.append(objective(mine, durations(cfg.training)))
    return res


def tune(cfg: TuneConfig, out: Path, log=print) -> TuneResult:
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    logging.getLogger('optuna').setLevel(logging.WARNING)
    space = search_space(cfg.mode)
    base = {k: v for k, v in gain_set(BASE_SET, cfg.mode).items() if k != 'fallback_dsmc'}
    study = optuna.create_study(direction='minimize', sampler=_sampler(cfg.seed))
    for s in SEEDED_SETS[:cfg.trials]:
        g = gain_set(s, cfg.mode)
        study.enqueue_trial(_clip_into(space, values_of(g, space)), user_attrs={'source': s})
    dists = _distributions(space)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    client, cluster = connect(cfg.options())
    result = TuneResult(cfg.mode, math.inf, -1, {})
    t0 = time.monotonic()
    try:
        done, k = 0, 0
        while done < cfg.trials:
            n = min(cfg.batch, cfg.trials - done)
            asked = [study.ask(dists) for _ in range(n)]
            gains = [apply_values(base, space, t.params) for t in asked]
            values = run_batch(cfg, out, k, [(t.number, g) for t, g in zip(asked, gains)], client)
            for t, g, (j, per) in zip(asked, gains, values):
                study.tell(t, j)
                src = t.user_attrs.get('source', 'tpe')
                result.trials.append({'number': t.number, 'value': j, 'source': src, 'params': dict(t.params),
                                      'per_scenario': per})
                if j < result.best_value:
                    result.best_value, result.best_trial, result.best_gains = j, t.number, g
            done += n
            k += 1
            log(f'tune {cfg.mode}: {done}/{cfg.trials} trials, best {result.best_value:.4g} '
                f'(trial {result.best_trial}) after {time.monotonic() - t0:.0f} s')
    finally:
        _close(client, cluster)
    result.wall_s = time.monotonic() - t0
    (out / 'trials.json').write_text(json.dumps(result.trials, indent=1) + '\n')
    return result


def check_space(mode: str) -> list[str]:
    """Why the paper's or the hand set is not a point of ``mode``'s space (empty: both are)."""
    space = search_space(mode)
    return [f'{s}: {b}' for s in SEEDED_SETS for b in outside(gain_set(s, mode), space)]
