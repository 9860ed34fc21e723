"""A study under a realism profile beside the ideal study (docs/realism.md; pure but for reading
the ideal study's runs): every claim decided on both by the same code, the verdicts side by side,
and per scenario and controller what reality did to the run: divergences, the chattering measure
(``chatter_share``) in both, and the estimator's consistency (NEES) and errors.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quad_psmc.analysis.claims import CONTROLLERS, controller_of, diverged
from quad_psmc.analysis.evaluation import DEFAULT_GAIN, ClaimVerdict, force_gain, value_text
from quad_psmc.analysis.metrics import CHATTER_HZ, INPUTS, NEES_DOF
from quad_psmc.analysis.verdicts import NOT_TESTED
from quad_psmc.study import plan as P
from quad_psmc.study.runs import load_folder, load_table, report_table


def ideal_runs(source: Path, folders) -> list[dict]:
    """The ideal study's runs of ``folders`` (``plan.Folder``) from ``source``: its campaign
    folders (``source/<folder>/runs``) or a report's run tables (``source/runs-<folder>.csv.gz``)."""
    runs = []
    for f in folders:
        camp, table = Path(source) / f.name, report_table(Path(source), f.name)
        if (camp / 'runs').is_dir():
            runs += P.with_aliases(load_folder(camp), f.aliases)
        elif table.is_file():
            runs += P.with_aliases(load_table(table), f.aliases)
    return runs


def verdict_cell(v: ClaimVerdict | None) -> str:
    """A verdict in bold with its deciding median, or - when the claim was not decided."""
    if v is None:
        return '-'
    d = v.decision
    return f'**{d.verdict}**' + (f' ({value_text(d.median, v.claim.criterion.unit)})' if d.median is not None else '')


def verdict_lines(ideal: dict, real: dict, profile: str) -> list[str]:
    """Every claim's verdict per gain set, ideal and under ``profile``, with the deciding medians;
    the claims whose verdict changes marked, and counted."""
    lines = [f'| # | claim | gains | ideal | {profile} | changes |', '|---|---|---|---|---|---|']
    changed, decided = [], 0
    for g, vs in real.items():
        before = {v.claim.id: v for v in ideal.get(g, [])}
        for v in vs:
            b = before.get(v.claim.id)
            both = b is not None and NOT_TESTED not in (b.verdict, v.verdict)
            decided += both
            moved = both and b.verdict != v.verdict
            if moved:
                changed.append(f'{v.claim.number} (`{g}`)')
            lines.append(f'| {v.claim.number} | {v.claim.text} | `{g}` | {verdict_cell(b)} | {verdict_cell(v)} | '
                         f'{"**yes**" if moved else ("no" if both else "-")} |')
    head = (f'{len(changed)} of the {decided} verdicts decided in both studies change under `{profile}`'
            + (f': claims {", ".join(changed)}.' if changed else '.'))
    return [head, ''] + lines


def _median(ms, get):
    vals = [get(m) for m in ms]
    vals = [float(x) for x in vals if isinstance(x, (int, float)) and math.isfinite(x)]
    return float(np.median(vals)) if vals else None


def _share(m):
    s = m.get('chatter_share')
    return float(np.mean(s)) if isinstance(s, list) and s and all(isinstance(x, (int, float)) for x in s) else None


def _by_run(runs, gain_set):
    out = {}
    for m in runs:
        if m.get('gain_set') == gain_set and force_gain(m) == DEFAULT_GAIN and not m.get('saturate'):
            out.setdefault((m.get('scenario'), controller_of(m)), []).append(m)
    return out


def controller_lines(ideal: list[dict], real: list[dict], gain_set: str, profile: str) -> list[str]:
    """Per scenario and controller (gain set ``gain_set``, the scenarios' wind coupling): runs and
    divergences in both studies, the mean over the inputs of ``chatter_share`` (median over the
    seeds) in both, and under the profile, over its runs that did not diverge (a tumbling
    vehicle's Euler angles say nothing of the estimator), the estimator's mean NEES of its pose and
    its twist (median over the seeds; 6 when consistent), their share of steps inside the 95 %
    interval, and the estimate's RMS position error."""
    a, b = _by_run(ideal, gain_set), _by_run(real, gain_set)
    order = {c: i for i, c in enumerate(CONTROLLERS)}
    lines = [f'| scenario | controller | runs (diverged) ideal | {profile} | chatter share ideal | {profile} '
             f'| NEES pose | NEES twist | in 95 % band (pose, twist) | estimate error mm |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for key in sorted(set(a) | set(b), key=lambda k: (str(k[0]), order.get(k[1], 99))):
        ia, ib = a.get(key, []), b.get(key, [])
        est = [m.get('estimator') or {} for m in ib if not diverged(m)]

        def med(k, est=est):
            return _median(est, lambda e: e.get(k))
        err = med('position_error_rms_m')
        band = f"{value_text(med('pose_in_band'))}, {value_text(med('twist_in_band'))}"
        share = ' | '.join(value_text(_median(ms, _share)) for ms in (ia, ib))
        lines.append(f'| {key[0]} | {key[1]} | {len(ia)} ({sum(map(diverged, ia))}) | {len(ib)} '
                     f"({sum(map(diverged, ib))}) | {share} | {value_text(med('pose_mean'))} "
                     f"| {value_text(med('twist_mean'))} | {band} | {value_text(None if err is None else 1e3 * err)} |")
    return lines


def section(profile: dict, ideal_table: dict, table: dict, ideal: list[dict], real: list[dict],
            source: str) -> list[str]:
    """The report section: the profile, the verdicts side by side, the per-controller table."""
    name = profile.get('name', '?')
    act = profile.get('actuators') or {}
    lines = [f"The same claims decided on the ideal study's runs ({source}) and on this study's, flown under the "
             f"`{name}` profile (docs/realism.md): {profile.get('description', '')}. Rotor time constant "
             f"{act.get('motor_tau_s', 0):g} s, command delay {act.get('cmd_delay_steps', 0)} step(s), the "
             f"controller reads the {'estimate' if profile.get('state_source') == 'estimate' else 'true state'}. "
             'A verdict that changes is one the paper\'s ideal loop does not carry into this one.', '']
    lines += verdict_lines(ideal_table, table, name) + ['']
    for g in table:
        lines += [f'**Per controller, gains `{g}`.** Chatter share: the share of an input\'s power above '
                  f'{CHATTER_HZ:g} Hz, '
                  f'averaged over {", ".join(INPUTS)}. NEES: the estimator\'s normalised error against the truth, '
                  f'{NEES_DOF} for a consistent estimator; it and the estimate\'s error over the runs that did not '
                  'diverge (- when every run did). Medians over the seeds.', '']
        lines += controller_lines(ideal, real, g, name) + ['']
    return lines
