"""Report sections that come from outside the study's own runs: the tuning records."""
from __future__ import annotations

from pathlib import Path

from quad_psmc.analysis.evaluation import value_text
from quad_psmc.tuning.output import load_all_records, load_records, load_validation, tuned_choice
from quad_psmc.tuning.tables import tables_markdown


def tuning_lines(folder: Path) -> list[str]:
    """The tuning table from the tuner's records (``config/controllers/tuning/<mode>.json``)."""
    records = load_records(folder) if Path(folder).is_dir() else {}
    if not records:
        return [f'No tuning record found in {folder}.']
    r0 = next(iter(records.values()))
    train = '; '.join(f"{t['scenario']} [0, {t['duration_s']:g}] s"
                      + ''.join(f' {k}={v}' for k, v in (t.get('overrides') or {}).items())
                      + f" seeds {','.join(map(str, t['seeds']))}" for t in r0['training'])
    lines = [f"Objective (identical for every mode; docs/tuning.md): {r0['objective']}.", '',
             f'Training set: {train}.', '',
             "| mode | trials | sampler seed | best objective (trial) | hand set's | paper set's | wall s | code |",
             '|---|---|---|---|---|---|---|---|']
    for mode, r in records.items():
        o = r.get('objective_of') or {}
        lines.append(f"| {mode} | {r['trials']} | {r['sampler']['seed']} | {value_text(r['best_objective'])} "
                     f"({r['best_trial']}) | {value_text(o.get('hand'))} | {value_text(o.get('paper'))} "
                     f"| {r['wall_s']} | {r['code_revision']} |")
    if len({r['trials'] for r in records.values()}) > 1:
        lines += ['', '**The modes did not get the same budget** (see the table).']
    return lines + [''] + stored_study_lines(folder)


def stored_study_lines(folder: Path) -> list[str]:
    """The stored studies (one per mode and sampler seed, the instances tuned-s0 ... tuned-s4) with
    their convergence, validation, leave-one-out and effort-weight tables (tuning.tables)."""
    folder = Path(folder)
    records = {n: r for n, r in load_all_records(folder).items() if r['trials']} if folder.is_dir() else {}
    if not records:
        return []
    text = tables_markdown(records, load_validation(folder), tuned_choice(folder))
    body = text.split('\n', 2)[2]          # without the file's own title
    return ['### The stored studies (tuned-s0 ... tuned-s4)', ''] + [
        ln.replace('## ', '#### ', 1) if ln.startswith('## ') else ln for ln in body.splitlines()]
