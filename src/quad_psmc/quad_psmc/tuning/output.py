"""The tuner's output, all generated from the studies' storage: the per-study record
(``config/controllers/tuning/NAME.json``), the gain sets ``tuned-s0`` ... ``tuned-s4`` (each seed's
best sets) and ``tuned`` (per mode the seed whose best set does best on validation), with their
provenance headers, and the convergence figures.

A gain-set file is always rendered whole: a mode with a record gets its best gains, a mode with
only an older single-study record (``tuning/legacy/MODE.json``, the protocol before the storage)
gets that one's, a mode with neither the hand set's values (said so in the header).
"""
from __future__ import annotations

import json
import math
from importlib import metadata
from pathlib import Path

import yaml

from quad_psmc.analysis.formatting import fmt_sig
from quad_psmc.controllers import MODES
from quad_psmc.controllers.search import Choice, apply_values, values_of
from quad_psmc.io.config import EFFORT_WEIGHT_SETS, TUNING_SEEDS, gain_set
from quad_psmc.tuning import objective as O
from quad_psmc.tuning.study import BASE_SET, PROTOCOL, search_space, storage

LIBRARIES = ('optuna', 'sqlalchemy', 'numpy', 'casadi', 'dask', 'distributed')
#: the convergence rule: the best improved by less than this share over the last quarter of the trials
CONVERGED_IMPROVEMENT = 0.02
#: studies shorter than this are not judged converged or not
MIN_TRIALS_JUDGED = 100
#: a searched value within this share of its range (log scale where searched so) sits on the bound
ON_BOUND = 0.02


def versions() -> dict:
    """The versions of the libraries a record names."""
    out = {}
    for lib in LIBRARIES:
        try:
            out[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            out[lib] = 'absent'
    return out


def best_so_far(values) -> list[float]:
    """The running minimum of ``values``."""
    out, b = [], math.inf
    for v in values:
        b = min(b, v)
        out.append(b)
    return out


def convergence(values, share: float = CONVERGED_IMPROVEMENT, min_trials: int = MIN_TRIALS_JUDGED) -> dict:
    """The budget rule on one study's trial values (in trial order): the best after the first three
    quarters of the trials against the final best; converged when it improved by less than ``share``.
    A study shorter than ``min_trials`` is not judged (converged False, ``judged`` False): early on
    TPE's random start-up can leave the best unchanged for a quarter of the trials by chance."""
    n = len(values)
    if n < 4:
        return {'trials': n, 'best_at_3q': None, 'best': min(values) if n else None, 'improvement': None,
                'converged': False, 'judged': False}
    best = best_so_far(values)
    at = best[(3 * n) // 4 - 1]
    imp = (at - best[-1]) / at if at > 0 else 0.0
    judged = n >= min_trials
    return {'trials': n, 'best_at_3q': at, 'best': best[-1], 'improvement': imp, 'converged': judged and imp < share,
            'judged': judged}


def on_bound(params: dict, space: dict, tol: float = ON_BOUND) -> list[str]:
    """The searched values of ``params`` that sit on their range's bound (within ``tol`` of the range)."""
    out = []
    for k, r in space.items():
        if isinstance(r, Choice) or k not in params:
            continue
        f = (lambda v: math.log(v)) if r.log else (lambda v: v)
        x = (f(params[k]) - f(r.low)) / (f(r.high) - f(r.low))
        if x <= tol or x >= 1 - tol:
            out.append(f"{k} {fmt_sig(params[k], 3, strip=True)} at {'low' if x <= tol else 'high'} bound "
                       f"{fmt_sig(r.low if x <= tol else r.high, 3, strip=True)}")
    return out


def record_from_study(study) -> dict:
    """The record of one stored study: provenance, sessions, best set, every trial, convergence."""
    from optuna.trial import TrialState
    prov = dict(study.user_attrs['provenance'])
    sessions = list(study.user_attrs.get('sessions', []))
    trials = sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)), key=lambda t: t.number)
    values = [t.value for t in trials]
    best = min(trials, key=lambda t: (t.value, t.number)) if trials else None
    batches = {t.user_attrs.get('batch_wall_s') for t in trials}
    space = search_space(prov['mode'])
    return {**prov, 'name': study.study_name, 'trials': len(trials),
            'sessions': sessions, 'versions': (sessions[-1].get('versions') if sessions else None) or versions(),
            'code_revision': sessions[-1].get('code_revision', '?') if sessions else '?',
            'wall_s': round(sum(s.get('wall_s', 0.0) for s in sessions), 1),
            'trials_wall_s': round(sum(b for b in batches if b), 1),
            # the runs' own wall times summed (one worker each): a batch resumed from its campaign
            # folder costs its session little, its runs were flown earlier
            'runs_wall_s': round(sum(t.user_attrs.get('run_wall_s') or 0.0 for t in trials), 1),
            'best_objective': best.value if best else None, 'best_trial': best.number if best else None,
            'best_parts': best.user_attrs.get('parts') if best else None,
            'objective_of': {t.user_attrs['source']: t.value for t in trials if t.user_attrs.get('source')},
            'gains': best.user_attrs['gains'] if best else None,
            'on_bound': on_bound(best.params, space) if best else [],
            'convergence': convergence(values),
            'structure_p99_ms': study.user_attrs.get('structure_p99_ms', {}),
            'bound_term_nonzero_trials': sum((t.user_attrs.get('parts') or {}).get('bound', 0) > 0 for t in trials),
            'history': [[t.number, t.value, t.user_attrs.get('source', 'tpe'), t.user_attrs.get('structure')]
                        for t in trials]}


def records_from_storage(folder: Path) -> dict:
    """Every study stored in ``folder/*.sqlite3``: name -> record."""
    import optuna
    out = {}
    for f in sorted(Path(folder).glob('*.sqlite3')):
        st = storage(f)
        for s in optuna.get_all_study_summaries(st):
            out[s.study_name] = record_from_study(optuna.load_study(study_name=s.study_name, storage=st))
    return out


def is_main(r: dict) -> bool:
    """A study of the main protocol (no scenario left out, the default effort weight)."""
    return r.get('protocol') == PROTOCOL and not r.get('leave_out') and r.get('w_effort') == O.W_EFFORT


def load_all_records(folder: Path) -> dict:
    """name -> record of every ``NAME.json`` in ``folder`` (the storage's generated records)."""
    return {r['name']: r for r in (json.loads(f.read_text()) for f in sorted(Path(folder).glob('*.json')))
            if r.get('protocol') == PROTOCOL}


def load_validation(folder: Path) -> dict:
    """mode -> the validation record (``folder/validation/MODE.json``), if any."""
    d = Path(folder) / 'validation'
    return {f.stem: json.loads(f.read_text()) for f in sorted(d.glob('*.json'))} if d.is_dir() else {}


def choose_tuned(records: dict, validation: dict) -> dict:
    """mode -> (record, why) for the gain set ``tuned``: among the mode's main studies, the seed whose
    best set has the lowest objective on the validation set (full-length scenarios, validation seeds)
    when every seed was validated, else the lowest training objective (said so)."""
    out = {}
    for mode in MODES:
        mine = {r['seed']: r for r in records.values() if r['mode'] == mode and is_main(r) and r['trials']}
        if not mine:
            continue
        val = (validation.get(mode) or {}).get('by_seed', {})
        if all(str(s) in val and val[str(s)].get('value') is not None for s in mine):
            s = min(mine, key=lambda k: (val[str(k)]['value'], k))
            out[mode] = (mine[s], f"seed {s}: lowest validation objective {_g(val[str(s)]['value'])} of seeds "
                                  f"{', '.join(map(str, sorted(mine)))}")
        else:
            s = min(mine, key=lambda k: (mine[k]['best_objective'], k))
            out[mode] = (mine[s], f'seed {s}: lowest TRAINING objective of seeds {", ".join(map(str, sorted(mine)))} '
                                  '(not every seed validated yet)')
    return out


def tuned_choice(folder: Path) -> dict:
    """mode -> (record, why) behind the gain set ``tuned``: the validated choice of ``choose_tuned``
    once every seed's study of the mode is converged (the budget rule) and validated; until then a
    mode keeps its older single-study record where it has one (so ``tuned``, the default gain set,
    never becomes a set of an unfinished study), else the training choice."""
    folder = Path(folder)
    records = load_all_records(folder)
    chosen = choose_tuned(records, load_validation(folder))
    out = {}
    for m, r in load_legacy(folder).items():
        out[m] = (r, 'the older single-study record, kept until every seed\'s study is converged and validated')
    for m, (r, why) in chosen.items():
        done = all((x.get('convergence') or {}).get('converged') for x in records.values()
                   if x['mode'] == m and is_main(x) and x['trials'])
        if m not in out or ('TRAINING' not in why and done):
            out[m] = (r, why)
    return out


def load_records(folder: Path) -> dict:
    """mode -> the record behind the gain set ``tuned`` (``tuned_choice``)."""
    return {m: r for m, (r, _) in tuned_choice(folder).items()}


def load_legacy(folder: Path) -> dict:
    """mode -> the older single-study record (``folder/legacy/MODE.json``)."""
    d = Path(folder) / 'legacy'
    return {r['mode']: r for r in (json.loads(f.read_text()) for f in sorted(d.glob('*.json')))} if d.is_dir() else {}


def _g(v) -> str:
    return fmt_sig(v, 4, strip=True, none='None')


def _training_text(r: dict) -> str:
    return ', '.join(f"{t['scenario']} [0, {t['duration_s']:g}] s"
                     + ''.join(f' {k}={v}' for k, v in (t.get('overrides') or {}).items())
                     + f" seeds {','.join(map(str, t['seeds']))}" for t in r['training'])


def header_lines(name: str, chosen: dict, w_effort: float = O.W_EFFORT) -> list[str]:
    """The provenance header of gain set ``name``; ``chosen``: mode -> (record, why or None)."""
    lines = [f'# Gain set `{name}`: GENERATED by `ros2 run quad_psmc tune` from the studies in',
             '# config/controllers/tuning/ (docs/tuning.md). Do not edit by hand: the hand-tuned values are `hand`.',
             '# Gains outside the search space (filters, tilt limits, R) are the hand set\'s as it is now.',
             f'# Objective (the same for every mode): {O.objective_text(w_effort)}.']
    for mode in MODES:
        r, why = chosen.get(mode, (None, None))
        if r is None:
            lines.append(f'# {mode}: not tuned by `tune` yet: the hand set\'s values.')
            continue
        vs = ', '.join(f'{k} {v}' for k, v in r['versions'].items())
        src = ', '.join(f'{k} {_g(v)}' for k, v in r['objective_of'].items())
        conv = r.get('convergence') or {}
        lines += [f"# {mode}: {r.get('name', mode)}: {r['trials']} trials (batches of {r['batch']}), "
                  f"TPE seed {r['sampler']['seed']}, best objective {_g(r['best_objective'])} "
                  f"(trial {r['best_trial']}; {src}),",
                  f'#   training: {_training_text(r)};', f"#   {vs}; code {r['code_revision']}; {r['wall_s']} s."]
        if r.get('protocol') != PROTOCOL:
            lines.append('#   (an older single-study record: in-memory study, objective on the applied input)')
        elif not conv.get('converged'):
            imp = conv.get('improvement')
            lines.append('#   NOT converged: the best improved by '
                         + (f'{100 * imp:.1f} %' if imp is not None else 'an unknown share')
                         + ' over the last quarter of the trials'
                         + ('' if conv.get('judged') else f' (and under {MIN_TRIALS_JUDGED} trials: not judged)'))
        if why:
            lines.append(f'#   chosen: {why}')
    return lines


def file_gains(g: dict) -> dict:
    """A gain dict as a gain-set file holds it (``fallback_dsmc`` is added by io.config.gain_set)."""
    return {k: v for k, v in g.items() if k != 'fallback_dsmc'}


def render(chosen: dict, name: str = 'tuned', w_effort: float = O.W_EFFORT) -> str:
    """Every mode: the chosen record's searched values on the hand set as it is now, or the hand set."""
    params = {}
    for mode in MODES:
        r = (chosen.get(mode) or (None, None))[0]
        base = file_gains(gain_set(BASE_SET, mode))
        space = search_space(mode)
        params[mode] = apply_values(base, space, values_of(r['gains'], space)) if r else base
    body = yaml.safe_dump({'/**': {'ros__parameters': params}}, sort_keys=False, default_flow_style=None, width=110)
    return '\n'.join(header_lines(name, chosen, w_effort)) + '\n' + body


def effort_study(r: dict, w_effort: float) -> bool:
    """A study of the effort-weight sensitivity at ``w_effort``: seed 0, no scenario left out."""
    return (r.get('protocol') == PROTOCOL and not r.get('leave_out') and r.get('w_effort') == w_effort
            and r.get('seed') == 0 and bool(r.get('trials')))


def gain_set_texts(folder: Path) -> dict:
    """file name -> text of ``tuned.yaml``, ``tuned-s0.yaml`` ... and, once every mode has its study at
    that weight, the effort-weight sets ``tuned-w0.yaml`` and ``tuned-w30.yaml``, from the records in
    ``folder``."""
    folder = Path(folder)
    records = load_all_records(folder)
    out = {}
    for s in TUNING_SEEDS:
        chosen = {r['mode']: (r, None) for r in records.values() if is_main(r) and r['seed'] == s and r['trials']}
        out[f'tuned-s{s}.yaml'] = render(chosen, f'tuned-s{s}')
    out['tuned.yaml'] = render(tuned_choice(folder), 'tuned')
    main = {r['mode']: r['trials'] for r in records.values() if is_main(r) and r['seed'] == 0}
    for w, name in EFFORT_WEIGHT_SETS.items():
        chosen = {r['mode']: (r, None if main.get(r['mode']) == r['trials'] else
                              f"a budget unlike the weight-{O.W_EFFORT:g} study's ({main.get(r['mode'])} trials)")
                  for r in records.values() if effort_study(r, w)}
        if set(chosen) == set(MODES):
            out[f'{name}.yaml'] = render(chosen, name, w)
    return out


def _plot_study(ax, r: dict, label: str, marks: bool = True):
    vals = [h[1] for h in r['history']]
    line, = ax.plot(range(len(vals)), best_so_far(vals), '-', label=label)
    if marks:
        ax.plot(range(len(vals)), vals, 'x', color=line.get_color(), alpha=0.35, markersize=3)


def convergence_figure(records: dict, path: Path) -> Path:
    """Best objective so far vs trial, one line per record (log axis)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(6.4, 3.8), dpi=110, layout='constrained')
    ax = fig.subplots()
    for key, r in records.items():
        _plot_study(ax, r, f"{key} (best {_g(r['best_objective'])})")
    ax.set_yscale('log')
    ax.set_title('lines: best so far; x: each trial', fontsize=8)
    ax.set_xlabel('trial (0: hand set, 1: paper set, then TPE)')
    ax.set_ylabel('best training objective so far')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.savefig(path, metadata={'Software': None})
    return path


def mode_figure(records, path: Path) -> Path:
    """One mode: the best so far of each of its seeds' studies (a record or a list of them)."""
    from matplotlib.figure import Figure
    records = [records] if isinstance(records, dict) else list(records)
    fig = Figure(figsize=(4.8, 3.2), dpi=110, layout='constrained')
    ax = fig.subplots()
    for r in records:
        _plot_study(ax, r, f"seed {r['sampler']['seed']}", marks=len(records) == 1)
    ax.set_yscale('log')
    ax.set_title(f"{records[0]['mode']}: {', '.join(str(r['trials']) for r in records)} trials", fontsize=9)
    ax.set_xlabel('trial')
    ax.set_ylabel('best training objective so far')
    ax.legend(fontsize=7)
    fig.savefig(path, metadata={'Software': None})
    return path
