"""Campaign figures (matplotlib's Agg canvas, no pyplot state): box plots over seeds of PRMSE and
max position error per controller and scenario, and of CEE per input.

One box per (mode, gain set) in each scenario's panel, over its ``finished`` runs; the number of
diverged runs is written above a box when there are any. A panel whose values span more than two
decades gets a log axis.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quad_psmc.analysis.metrics import INPUTS
from quad_psmc.campaign.summary import group_rows

DPI = 110


def _figure(rows, cols, w=3.6, h=3.2):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(max(w * cols, 5.0), h * rows), dpi=DPI, layout='constrained')
    return fig, fig.subplots(rows, cols, squeeze=False)


def _values(rs, metric) -> np.ndarray:
    out = []
    for r in rs:
        if r.get('status') != 'finished':
            continue
        try:
            v = float(r.get(metric))
        except (TypeError, ValueError):
            continue
        if math.isfinite(v):
            out.append(v)
    return np.asarray(out)


def _panel(ax, groups: dict, scenario: str, metric: str, ylabel: str) -> None:
    keys = [k for k in groups if k[0] == scenario]
    data = [_values(groups[k], metric) for k in keys]
    labels = [f'{k[1]}\n{k[2]}' for k in keys]
    pos = [i + 1 for i, d in enumerate(data) if len(d)]
    if pos:
        ax.boxplot([d for d in data if len(d)], positions=pos, widths=0.6, showfliers=True)
        allv = np.concatenate([d for d in data if len(d)])
        pos_v = allv[allv > 0]
        if len(pos_v) and pos_v.max() / max(pos_v.min(), 1e-300) > 100:
            ax.set_yscale('log')
    ax.set_xticks(range(1, len(keys) + 1), labels, fontsize=7)
    ax.set_xlim(0.4, len(keys) + 0.6)
    for i, k in enumerate(keys):
        div = sum(r.get('status') == 'diverged' for r in groups[k])
        if div:
            ax.annotate(f'{div} div.', (i + 1, 1.0), xycoords=('data', 'axes fraction'), ha='center', va='bottom',
                        fontsize=7, color='tab:red')
    ax.set_title(scenario, fontsize=9, pad=12)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, axis='y', alpha=0.3)


def plot_metric(rows, metric: str, ylabel: str, path: Path) -> Path:
    groups = group_rows(rows)
    scenarios = list(dict.fromkeys(k[0] for k in groups))
    fig, axes = _figure(1, len(scenarios))
    for ax, s in zip(axes[0], scenarios):
        _panel(ax, groups, s, metric, ylabel)
    fig.suptitle(f'{ylabel} over seeds (finished runs)', fontsize=10)
    fig.savefig(path, dpi=DPI, metadata={'Software': None})
    return path


def plot_cee(rows, path: Path) -> Path:
    groups = group_rows(rows)
    scenarios = list(dict.fromkeys(k[0] for k in groups))
    fig, axes = _figure(len(INPUTS), len(scenarios), h=2.6)
    for i, u in enumerate(INPUTS):
        for ax, s in zip(axes[i], scenarios):
            _panel(ax, groups, s, f'cee.{u}', f'CEE {u}')
    fig.suptitle('control effort energy per input over seeds (finished runs)', fontsize=10)
    fig.savefig(path, dpi=DPI, metadata={'Software': None})
    return path


def plot_all(rows, folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    return [plot_metric(rows, 'prmse_cm', 'PRMSE (cm)', folder / 'prmse_box.png'),
            plot_metric(rows, 'max_position_error_m', 'max position error (m)', folder / 'max_error_box.png'),
            plot_cee(rows, folder / 'cee_box.png')]
