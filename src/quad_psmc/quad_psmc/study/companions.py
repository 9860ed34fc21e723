"""The other studies kept inside a report folder (each a folder with its own REPORT.md and
verdicts.json: the study under a realism profile, one seed in the graph, the hand set on seeds it
never saw, the effort weights). For each gain set both studies fly, the claims whose verdict
differs from this report's. Reads their ``verdicts.json`` and ``study.json`` only.
"""
from __future__ import annotations

import json
from pathlib import Path

from quad_psmc.analysis.verdicts import NOT_TESTED


def _seeds(seeds) -> str:
    s = sorted(int(x) for x in seeds or [])
    if s and s == list(range(s[0], s[-1] + 1)) and len(s) > 2:
        return f'{s[0]}-{s[-1]}'
    return ','.join(map(str, s)) or '?'


def _what(conf: dict) -> str:
    parts = [f"seeds {_seeds(conf.get('seeds'))}", f"engine {conf.get('engine', '?')}"]
    if conf.get('realism'):
        parts.append(f"realism `{conf['realism']}`")
    gains = conf.get('wind_gains')
    parts.append('no other wind gains' if gains == [] else f"wind gains {', '.join(f'{g:g}' for g in gains or [])}")
    return '; '.join(parts)


def _differences(mine: list, theirs: list) -> tuple[int, list[str]]:
    here = {v.claim.number: v.verdict for v in mine}
    there = {int(r['number']): r['verdict'] for r in theirs}
    both = sorted(n for n in here if n in there and NOT_TESTED not in (here[n], there[n]))
    return len(both), [f'{n} ({here[n]} here, {there[n]} there)' for n in both if here[n] != there[n]]


def companion_lines(out: Path, table: dict) -> list[str]:
    """The section's lines for the report in ``out`` ({gain set: [ClaimVerdict]} in ``table``);
    empty when ``out`` holds no other study."""
    lines = []
    subs = sorted(p for p in Path(out).iterdir() if (p / 'verdicts.json').is_file()) if Path(out).is_dir() else []
    for d in subs:
        try:
            theirs = json.loads((d / 'verdicts.json').read_text()).get('verdicts') or {}
            conf = json.loads((d / 'study.json').read_text()).get('config', {}) if (d / 'study.json').is_file() else {}
        except (OSError, ValueError, AttributeError) as exc:
            lines.append(f'- [`{d.name}/`]({d.name}/REPORT.md): its verdicts could not be read ({exc}).')
            continue
        lines.append(f"- [`{d.name}/`]({d.name}/REPORT.md): gain sets {', '.join(f'`{g}`' for g in theirs)}; "
                     f'{_what(conf)}.')
        for g in (g for g in table if g in theirs):
            n, diff = _differences(table[g], theirs[g])
            lines.append(f'  - `{g}`: {len(diff)} of the {n} claims decided in both differ'
                         + (f": {'; '.join(diff)}." if diff else '.'))
    if not lines:
        return []
    return ['The other studies kept in this folder, each with its own report. For each gain set both '
            'fly, the claims whose verdict differs from this report\'s (decided by the same code on '
            'other runs: other seeds, another engine or profile, or other wind gains).', ''] + lines
