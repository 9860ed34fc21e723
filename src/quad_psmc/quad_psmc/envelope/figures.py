"""Envelope figures (matplotlib's Agg canvas, no pyplot state, as campaign/figures.py):

- ``survival_<axis>.png``: survival over the seeds against the axis value, every controller
  overlaid, Wilson 95 % bars, the nominal value and each boundary estimate marked;
- ``slice_<a>_<b>.png``: per controller, a survival and a median-PRMSE heat map of the slice;
- ``sobol.png``: total (bar) and first-order (dot) Sobol indices per axis and controller, for
  failure and for the capped PRMSE.
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from quad_psmc.envelope.summary import boundaries, on_axis, probe_stats, slice_grid, sobol_indices

DPI = 110
COLORS = {'dsmc': 'tab:blue', 'nmpc': 'tab:orange', 'psmc': 'tab:green', 'smc': 'tab:purple', 'ibc': 'tab:brown'}


def _figure(rows, cols, w=4.2, h=3.2):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(w * cols, h * rows), dpi=DPI, layout='constrained')
    return fig, fig.subplots(rows, cols, squeeze=False)


def _axis_points(cfg, stats, axis, mode):
    pts = {}
    for direction in ('+', '-'):
        for st in stats.values():
            if st.mode == mode and st.n and on_axis(st, cfg, axis, direction) is not None:
                pts[st.values[axis]] = st
    return [pts[v] for v in sorted(pts)]


def survival_figure(cfg, stats, bounds, axis: str, path: Path) -> Path:
    fig, ax = _figure(1, 1)
    ax = ax[0, 0]
    a = cfg.axis(axis)
    for k, mode in enumerate(cfg.modes):
        pts = _axis_points(cfg, stats, axis, mode)
        if not pts:
            continue
        x = np.array([p.values[axis] for p in pts])
        y = np.array([p.frac for p in pts])
        ci = np.array([p.interval for p in pts])
        off = (k - (len(cfg.modes) - 1) / 2) * 0.006 * (a.hi - a.lo)    # side by side, not on top
        c = COLORS.get(mode)
        err = [np.maximum(y - ci[:, 0], 0), np.maximum(ci[:, 1] - y, 0)]
        ax.errorbar(x + off, y, yerr=err, fmt='o-', ms=4, capsize=2, color=c, label=mode.upper())
        for b in bounds:
            if b.axis == axis and b.mode == mode and b.estimate is not None:
                ax.axvline(b.estimate, color=c, ls=':', lw=1)
    ax.axvline(a.nominal, color='0.5', lw=0.8)
    ax.axhline(0.5, color='0.7', lw=0.6, ls='--')
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(f'{axis} ({a.axis.unit})', fontsize=8)
    ax.set_ylabel(f'survival over {len(cfg.seeds)} seeds', fontsize=8)
    ax.set_title('\n'.join(textwrap.wrap(f'{cfg.base}: {a.axis.doc}', 60)), fontsize=8)
    ax.legend(fontsize=7)
    fig.savefig(path)
    return path


def slice_figure(cfg, stats, a: str, b: str, path: Path) -> Path:
    fig, axes = _figure(2, len(cfg.modes), w=3.4, h=3.0)
    for k, mode in enumerate(cfg.modes):
        g = slice_grid(cfg, stats, a, b, mode)
        prmse = np.where(np.isinf(g['median_prmse']), np.nan, g['median_prmse'])
        for row, (data, label, cmap) in enumerate([(g['survival'], 'survival', 'RdYlGn'),
                                                   (prmse, 'median PRMSE (cm)', 'viridis')]):
            ax = axes[row, k]
            im = ax.imshow(data, origin='lower', aspect='auto', cmap=cmap,
                           vmin=0 if row == 0 else None, vmax=1 if row == 0 else None)
            ax.set_xticks(range(len(g['values_b'])), [f'{v:g}' for v in g['values_b']], fontsize=6)
            ax.set_yticks(range(len(g['values_a'])), [f'{v:g}' for v in g['values_a']], fontsize=6)
            ax.set_xlabel(b, fontsize=7)
            ax.set_ylabel(a, fontsize=7)
            ax.set_title(f'{mode.upper()}: {label}', fontsize=8)
            if row == 1:
                for i, j in zip(*np.nonzero(np.isinf(g['median_prmse']))):
                    ax.text(j, i, 'x', ha='center', va='center', fontsize=7, color='red')
            fig.colorbar(im, ax=ax, shrink=0.8)
    fig.savefig(path)
    return path


def sobol_figure(cfg, rows, path: Path) -> Path | None:
    found = {m: sobol_indices(cfg, rows, m) for m in cfg.modes}
    found = {m: v for m, v in found.items() if v}
    if not found:
        return None
    fig, axes = _figure(1, 2, w=4.6)
    names = [a.name for a in cfg.axes]
    width = 0.8 / len(found)
    for col, out in enumerate(('failure', 'prmse')):
        ax = axes[0, col]
        for k, (mode, idx) in enumerate(found.items()):
            ind = idx[out]
            x = np.arange(len(names)) + (k - (len(found) - 1) / 2) * width
            if not ind.variance > 0:
                continue
            err = np.abs(ind.total_ci.T - ind.total)
            ax.bar(x, ind.total, width, color=COLORS.get(mode), label=f'{mode.upper()} total',
                   yerr=np.nan_to_num(err), capsize=2, alpha=0.8)
            ax.plot(x, ind.first, 'k.', ms=5)
        ax.set_xticks(range(len(names)), names, rotation=30, fontsize=7)
        ax.set_ylabel('Sobol index (bar: total, dot: first order)', fontsize=7)
        ax.set_title('failure (0/1)' if out == 'failure' else f'PRMSE capped at {cfg.failure.prmse_cap_cm:g} cm',
                     fontsize=8)
        ax.legend(fontsize=6)
    fig.savefig(path)
    return path


def plot_all(cfg, rows, folder: Path) -> list[Path]:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stats = probe_stats(cfg, rows)
    bounds = boundaries(cfg, stats)
    files = [survival_figure(cfg, stats, bounds, a.name, folder / f'survival_{a.name}.png') for a in cfg.axes]
    files += [slice_figure(cfg, stats, a, b, folder / f'slice_{a}_{b}.png') for a, b in cfg.slices]
    s = sobol_figure(cfg, rows, folder / 'sobol.png')
    return files + ([s] if s else [])
