"""Validation of the tuned instances on held-out runs, as resumable campaigns.

- ``validate``: every main study's best set of a mode (one per sampler seed) flown on the
  validation set (the five scenarios at full length, validation seeds 2000-2001: neither training
  nor evaluation seeds) and scored with the training objective; the seed with the lowest
  validation objective becomes the gain set ``tuned`` (tuning.output.choose_tuned).
- ``leave_one_out``: for each scenario, the best set of the study trained without it
  (``tune MODE --leave-out SCENARIO``) against the main study of the same seed, both flown on
  that scenario at full length: how a set tuned without a case does on it.

Records: ``config/controllers/tuning/validation/MODE.json`` and ``MODE-loo.json``.
"""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import yaml

from quad_psmc.campaign.engine import Campaign, Options
from quad_psmc.campaign.spec import CampaignError
from quad_psmc.tuning import objective as O
from quad_psmc.tuning.output import file_gains, is_main, load_all_records
from quad_psmc.tuning.training import VALIDATION_SEEDS, durations, training_plan, validation_set

RULE = ('the seed whose best set has the lowest objective (the training objective, default effort weight) on '
        'the five scenarios at full length with validation seeds ' + ', '.join(map(str, VALIDATION_SEEDS)))


def _fly(mode: str, sets: dict, training: tuple, out: Path, opts: Options, w_effort: float) -> dict:
    """name -> (J, per-scenario) of each gain dict in ``sets`` on ``training``, one resumable campaign."""
    gdir = out / 'sets'
    gdir.mkdir(parents=True, exist_ok=True)
    files = []
    for name, gains in sets.items():
        f = gdir / f'{name}.yaml'
        f.write_text(yaml.safe_dump({'/**': {'ros__parameters': {mode: file_gains(gains)}}}, sort_keys=False))
        files.append(str(f))
    camp = Campaign(training_plan(mode, files, training), out / 'campaign', replace(opts, resume=True))
    counts = camp.run()
    if counts.interrupted:
        raise KeyboardInterrupt
    rows = list(camp.table.rows.values())
    return {n: O.objective([r for r in rows if r['gain_set'] == n], durations(training), w_effort=w_effort)
            for n in sets}


def validate(mode: str, folder: Path, out: Path, opts: Options, vset: tuple | None = None) -> dict:
    """The validation record of ``mode``: every main study's best set on the validation set
    (``vset``: another set of runs, tests only)."""
    recs = {r['seed']: r for r in load_all_records(folder).values() if r['mode'] == mode and is_main(r)
            and r['trials']}
    if not recs:
        raise CampaignError(f'no stored study of {mode} to validate in {folder}')
    t0 = time.monotonic()
    vset = vset or validation_set()
    res = _fly(mode, {f'{mode}-s{s}': r['gains'] for s, r in sorted(recs.items())}, vset, Path(out), opts,
               O.W_EFFORT)
    return {'mode': mode, 'rule': RULE, 'wall_s': round(time.monotonic() - t0, 1),
            'validation': [{'scenario': t.name, 'duration_s': t.duration_s, 'seeds': list(t.seeds)} for t in vset],
            'by_seed': {str(s): {'study': r['name'], 'trials': r['trials'], 'training_objective': r['best_objective'],
                                 'value': res[f'{mode}-s{s}'][0], 'per_scenario': res[f'{mode}-s{s}'][1]}
                        for s, r in sorted(recs.items())}}


def leave_one_out(mode: str, folder: Path, out: Path, opts: Options, window_s: float | None = None) -> dict:
    """The leave-one-out record of ``mode``: per left-out scenario (where its study exists), the set
    tuned without it and the main set of the same seed, on that scenario at full length (or on
    [0, ``window_s``], tests only)."""
    allr = load_all_records(folder)
    rows, plan = [], []
    for r in allr.values():
        if r['mode'] != mode or not r.get('leave_out') or not r['trials']:
            continue
        main = next((m for m in allr.values() if is_main(m) and m['mode'] == mode and m['seed'] == r['seed']), None)
        if main is None:
            continue
        plan.append((r, main))
    if not plan:
        raise CampaignError(f'no leave-one-out study of {mode} (tune {mode} --leave-out SCENARIO) in {folder}')
    t0 = time.monotonic()
    for r, main in plan:
        sub = Path(out) / r['name']
        held = validation_set((r['leave_out'],))
        if window_s:
            held = (replace(held[0], duration_s=window_s),)
        res = _fly(mode, {'without': r['gains'], 'with': main['gains']}, held, sub, opts, O.W_EFFORT)
        rows.append({'left_out': r['leave_out'], 'seed': r['seed'], 'study': r['name'], 'trials': r['trials'],
                     'main_study': main['name'], 'main_trials': main['trials'],
                     'without': res['without'][0], 'with': res['with'][0]})
    return {'mode': mode, 'wall_s': round(time.monotonic() - t0, 1), 'rows': rows,
            'what': 'objective on the left-out scenario at full length, validation seeds '
                    + ', '.join(map(str, VALIDATION_SEEDS)) + ': the set tuned without it vs the main set'}
