"""The other studies kept inside a report folder (each a folder with its own REPORT.md and
verdicts.json: the study under a realism profile, one seed in the graph, the hand set on seeds it
never saw, the effort weights). For each gain set both studies fly, the claims whose verdict
differs from this report's. Reads their ``verdicts.json`` and ``study.json`` only: the link to a
folder's REPORT.md is not checked.
"""
from __future__ import annotations

import json
from pathlib import Path

from quad_psmc.analysis.formatting import seed_ranges
from quad_psmc.analysis.verdicts import NOT_TESTED


def _what(conf: dict, revision: str) -> str:
    seeds = seed_ranges(sorted(int(x) for x in conf.get('seeds') or []), empty='?')
    parts = [f'seeds {seeds}', f"engine {conf.get('engine', '?')}"]
    if conf.get('realism'):
        parts.append(f"realism `{conf['realism']}`")
    gains = conf.get('wind_gains')
    if gains == []:
        parts.append('no other wind gains')
    elif gains:
        parts.append(f"wind gains {', '.join(f'{float(g):g}' for g in gains)}")
    if conf.get('code_revision') and conf['code_revision'] != revision:
        parts.append(f"decided by code {conf['code_revision']} (this report: {revision})")
    return '; '.join(parts)


def _differences(mine: list, theirs: list) -> tuple[int, list[str]]:
    here = {v.claim.number: v.verdict for v in mine}
    there = {int(r['number']): r['verdict'] for r in theirs}
    both = sorted(n for n in here if n in there and NOT_TESTED not in (here[n], there[n]))
    return len(both), [f'{n} ({here[n]} here, {there[n]} there)' for n in both if here[n] != there[n]]


def _one(d: Path, table: dict, revision: str) -> list[str]:
    """The lines of the study in folder ``d``; raises on anything malformed in its files."""
    theirs = json.loads((d / 'verdicts.json').read_text())['verdicts']
    meta = json.loads((d / 'study.json').read_text()) if (d / 'study.json').is_file() else {}
    conf = dict(meta.get('config') or {}, code_revision=meta.get('code_revision'))
    out = [f"- [`{d.name}/`]({d.name}/REPORT.md): gain sets {', '.join(f'`{g}`' for g in theirs)}; "
           f'{_what(conf, revision)}.']
    for g in (g for g in table if g in theirs):
        n, diff = _differences(table[g], theirs[g])
        out.append(f'  - `{g}`: {len(diff)} of the {n} claims decided in both differ'
                   + (f": {'; '.join(diff)}." if diff else '.'))
    return out


def companion_lines(out: Path, table: dict, revision: str = '') -> list[str]:
    """The section's lines for the report in ``out`` ({gain set: [ClaimVerdict]} in ``table``,
    decided by code ``revision``); empty when ``out`` holds no other study. A folder whose files
    cannot be read gets one line saying so: it never stops the report."""
    lines = []
    subs = sorted(p for p in Path(out).iterdir() if (p / 'verdicts.json').is_file()) if Path(out).is_dir() else []
    for d in subs:
        try:
            lines += _one(d, table, revision)
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            lines.append(f'- [`{d.name}/`]({d.name}/REPORT.md): its verdicts could not be read '
                         f'({type(exc).__name__}: {exc}).')
    if not lines:
        return []
    return ['The other studies kept in this folder, each with its own report. For each gain set both '
            'fly, the claims whose verdict differs from this report\'s (other runs: other seeds, another '
            'engine or profile, or other wind gains; the code that decided them is named where it is not '
            'this report\'s).', ''] + lines
