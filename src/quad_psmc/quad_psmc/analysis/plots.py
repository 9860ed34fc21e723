"""Figures like the paper's (Figs. 3-6) from analysed bags: several runs overlaid, one colour per
run, disturbance windows shaded. Matplotlib's Agg canvas only (no display, no pyplot state).

``plot_runs(runs, outdir)`` writes (PNG, 1000 x 700 px at 100 dpi):

- ``tracking.png``  x, y, z and psi against their references (Figs. 3(a)-(d), 5(a)-(d))
- ``inputs.png``    T, tau_x, tau_y, tau_z commanded, with the eq. 28 bounds (Figs. 3(e)-(h), 5(e)-(h), 6(e)-(h))
- ``path3d.png``    the 3-D path against the reference (Figs. 3(i), 5(i))
- ``error.png``     position and attitude error against time (Fig. 6(a)-(d))
- ``wind.png``      gust velocities and rates (Fig. 4), when a run has /quad/wind

A run whose values leave the reference's range by far (a diverged run) is clipped to a readable
scale and marked "off scale" in the legend.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from quad_psmc.analysis.metrics import intersect_windows
from quad_psmc.core.model import QuadParams
from quad_psmc.io import topics as T
from quad_psmc.io.record import RunArrays
from quad_psmc.io.run_folder import run_name
from quad_psmc.io.scenario import disturbance_windows

FIGSIZE = (10.0, 7.0)
DPI = 100
#: fixed colours and styles per controller (the paper draws DSMC with saturation dash-dotted)
CONTROLLER_STYLE = {'dsmc': ('tab:red', '-'), 'dsmc-sat': ('tab:blue', '-.'), 'nmpc': ('tab:green', '-'),
                    'psmc': ('tab:purple', '-')}
PHASE_STYLE = {'wind': ('tab:cyan', 'wind gusts'), 'mass_variation': ('tab:orange', 'mass/inertia variation'),
               'input_disturbance': ('tab:red', 'input disturbance du')}
PALETTE = ('tab:red', 'tab:blue', 'tab:green', 'tab:purple', 'tab:orange', 'tab:brown', 'tab:pink', 'tab:olive',
           'tab:cyan', 'tab:gray')


def _figure(rows, cols, **kw):
    from matplotlib.figure import Figure
    fig = Figure(figsize=FIGSIZE, dpi=DPI, layout='constrained')
    axes = fig.subplots(rows, cols, squeeze=False, **kw) if rows * cols > 0 else None
    return fig, axes


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, metadata={'Software': None})
    return path


def labels_and_styles(runs) -> list[tuple[str, str, str]]:
    """(legend label, colour, line style) per run: the controller when all runs share a scenario,
    ``scenario/controller`` otherwise; gain set and seed are added where they tell runs apart."""
    ms = [r.metrics for r in runs]
    same_scen = len({m.get('scenario') for m in ms}) == 1
    same_gain = len({m.get('gain_set') for m in ms}) == 1
    labels = []
    for r, m in zip(runs, ms):
        lab = r.label if r.metrics.get('mode') else _short(r)
        if not same_scen:
            lab = f"{m.get('scenario') or _short(r)}/{lab}"
        if not same_gain and m.get('gain_set'):
            lab += f" ({m['gain_set']})"
        labels.append(lab)
    for i, lab in enumerate(labels):
        if labels.count(lab) > 1:
            seed = ms[i].get('seed')
            labels[i] = f'{lab} seed {seed}' if seed is not None and \
                len({ms[j].get('seed') for j, x in enumerate(labels) if x == lab}) > 1 else f'{lab} [{_short(runs[i])}]'
    bylabel = [r.label for r in runs]
    use_fixed = len(set(bylabel)) == len(bylabel) and all(b in CONTROLLER_STYLE for b in bylabel)
    out = []
    for i, lab in enumerate(labels):
        colour, style = CONTROLLER_STYLE[bylabel[i]] if use_fixed else (PALETTE[i % len(PALETTE)], '-')
        out.append((lab, colour, style))
    return out


def _short(run) -> str:
    return run_name(run.bag)


def _limits(base, series, min_span):
    """y limits around ``base`` (lo, hi), widened to the series but never beyond 2 spans of the
    base; True if a series was clipped."""
    lo, hi = base
    if not (math.isfinite(lo) and math.isfinite(hi)):
        finite = [s[np.isfinite(s)] for s in series]
        finite = [s for s in finite if len(s)]
        if not finite:
            return (-1.0, 1.0), False
        lo, hi = min(float(np.percentile(s, 1)) for s in finite), max(float(np.percentile(s, 99)) for s in finite)
    span = max(hi - lo, min_span)
    cap = (lo - 2 * span, hi + 2 * span)
    a, b = lo - 0.08 * span, hi + 0.08 * span
    clipped = False
    for s in series:
        s = s[np.isfinite(s)]
        if not len(s):
            continue
        a, b = max(min(a, float(s.min())), cap[0]), min(max(b, float(s.max())), cap[1])
        clipped |= bool(s.min() < cap[0] or s.max() > cap[1])
    pad = 0.03 * (b - a)
    return (a - pad, b + pad), clipped


class _RunSeries:
    """The time series of one run that the figures need, inside ``window``."""

    def __init__(self, run, window=None):
        d = run.record.arrays if run.record is not None else RunArrays.from_data(run.data)
        self.t, a = d.steps([T.POSE], window)
        self.t = self.t / 1e9
        self.pos, self.eul = a[T.POSE][:, :3], a[T.POSE][:, 3:6]
        self.ref_t = self.ref = None
        if d.has(T.REF_POSE):
            t, a = d.steps([T.POSE, T.REF_POSE], window)
            self.ref_t, self.ref = t / 1e9, a[T.REF_POSE]
            self.err_pos = np.linalg.norm(a[T.REF_POSE][:, :3] - a[T.POSE][:, :3], axis=1)
        self.att_t = self.att_err = None
        if d.has(T.ATT_REF):
            t, a = d.steps([T.POSE, T.ATT_REF], window)
            e = (a[T.ATT_REF] - a[T.POSE][:, 3:6] + math.pi) % (2 * math.pi) - math.pi
            self.att_t, self.att_err = t / 1e9, np.degrees(np.linalg.norm(e, axis=1))
        self.u_t = self.u = None
        if d.has(T.CMD):
            t, a = d.steps([T.CMD], window)
            self.u_t, self.u = t / 1e9, a[T.CMD]
        self.w_t = self.w = None
        if d.has(T.WIND):
            t, a = d.steps([T.WIND], window)
            self.w_t, self.w = t / 1e9, a[T.WIND]


def _phases(runs, window):
    seen = {}
    for r in runs:
        for name, w in disturbance_windows(r.scenario).items():
            w = intersect_windows(w, window)
            if w is not None:
                seen.setdefault((name, w), None)
    return list(seen)


def _shade(ax, phases):
    for name, (a, b) in phases:
        colour, _text = PHASE_STYLE.get(name, ('tab:gray', name))
        ax.axvspan(a, b, color=colour, alpha=0.12, lw=0)


def _title(runs, what, window):
    scen = sorted({str(r.metrics.get('scenario')) for r in runs if r.metrics.get('scenario')})
    gains = sorted({str(r.metrics.get('gain_set')) for r in runs if r.metrics.get('gain_set')})
    parts = [what]
    if scen:
        parts.append(', '.join(scen))
    if gains:
        parts.append('gains: ' + ', '.join(gains))
    if window is not None:
        parts.append(f'window {window[0]:g}-{window[1]:g} s')
    return ' — '.join(parts)


def _legend(fig, handles, ncol=None):
    if handles:
        fig.legend(handles=handles, loc='outside lower center', ncol=ncol or min(len(handles), 6), fontsize=8,
                   frameon=False)


def _line_handles(styles, clipped):
    from matplotlib.lines import Line2D
    return [Line2D([], [], color=c, ls=s, lw=1.4, label=lab + (' (off scale)' if off else ''))
            for (lab, c, s), off in zip(styles, clipped)]


def plot_tracking(runs, series, styles, phases, path: Path, window=None) -> Path:
    from matplotlib.lines import Line2D
    fig, axes = _figure(2, 2, sharex=True)
    names = ('x [m]', 'y [m]', 'z [m]', 'psi [deg]')
    clipped = [False] * len(runs)
    one_ref = len({r.metrics.get('scenario') for r in runs}) == 1
    for j, ax in enumerate(axes.flat):
        vals, refs = [], []
        for s in series:
            v = s.pos[:, j] if j < 3 else np.degrees(np.unwrap(s.eul[:, 2]))
            vals.append(v)
            if s.ref is not None:
                refs.append(s.ref[:, j] if j < 3 else np.degrees(np.unwrap(s.ref[:, 5])))
        base = (min(float(np.nanmin(r)) for r in refs if len(r)), max(float(np.nanmax(r)) for r in refs if len(r))) \
            if any(len(r) for r in refs) else (math.nan, math.nan)
        lim, _ = _limits(base, vals, 0.5 if j < 3 else 20.0)
        _shade(ax, phases)
        drawn_ref = False
        for i, (s, v) in enumerate(zip(series, vals)):
            lab, c, ls = styles[i]
            ax.plot(s.t, v, color=c, ls=ls, lw=1.2)
            if s.ref is not None and (not one_ref or not drawn_ref):
                rv = s.ref[:, j] if j < 3 else np.degrees(np.unwrap(s.ref[:, 5]))
                ax.plot(s.ref_t, rv, color='k' if one_ref else c, ls='--' if one_ref else ':', lw=1.0)
                drawn_ref = True
            fin = v[np.isfinite(v)]
            if len(fin) and (fin.min() < lim[0] or fin.max() > lim[1]) and j < 3:
                clipped[i] = True
        ax.set_ylim(*lim)
        ax.set_ylabel(names[j])
        ax.grid(True, lw=0.3)
        if j >= 2:
            ax.set_xlabel('t [s]')
    handles = _line_handles(styles, clipped) + [Line2D([], [], color='k', ls='--', lw=1.0, label='reference')]
    _add_phase_handles(handles, phases)
    fig.suptitle(_title(runs, 'tracking', window), fontsize=10)
    _legend(fig, handles)
    return _save(fig, path)


def _add_phase_handles(handles, phases):
    from matplotlib.patches import Patch
    done = set()
    for name, _w in phases:
        colour, text = PHASE_STYLE.get(name, ('tab:gray', name))
        if text not in done:
            handles.append(Patch(color=colour, alpha=0.25, label=text))
            done.add(text)


def plot_inputs(runs, series, styles, phases, path: Path, params: QuadParams, window=None) -> Path:
    from matplotlib.lines import Line2D
    fig, axes = _figure(2, 2, sharex=True)
    names = ('T [N]', 'tau_x [N m]', 'tau_y [N m]', 'tau_z [N m]')
    lo_b, hi_b = np.asarray(params.u_min, float), np.asarray(params.u_max, float)
    clipped = [False] * len(runs)
    for j, ax in enumerate(axes.flat):
        vals = [s.u[:, j] if s.u is not None else np.zeros(0) for s in series]
        fin = [v[np.isfinite(v)] for v in vals if len(v)]
        if fin and any(len(v) for v in fin):
            dlo = min(float(v.min()) for v in fin if len(v))
            dhi = max(float(v.max()) for v in fin if len(v))
        else:
            dlo, dhi = lo_b[j], hi_b[j]
        # show the bounds when the inputs come near them (else the signal would be a flat line)
        span_b = hi_b[j] - lo_b[j]
        near = dhi > hi_b[j] - 0.35 * span_b / 2 or dlo < lo_b[j] + 0.35 * span_b / 2
        base = (min(dlo, lo_b[j]) if near else dlo, max(dhi, hi_b[j]) if near else dhi)
        base = (max(base[0], lo_b[j] - 1.0 * span_b), min(base[1], hi_b[j] + 1.0 * span_b))
        lim, _ = _limits(base, vals, 1e-3 * span_b)
        _shade(ax, phases)
        for i, (s, v) in enumerate(zip(series, vals)):
            if not len(v):
                continue
            lab, c, ls = styles[i]
            ax.plot(s.u_t, v, color=c, ls=ls, lw=1.0)
            f = v[np.isfinite(v)]
            if len(f) and (f.min() < lim[0] or f.max() > lim[1]):
                clipped[i] = True
        for b in (lo_b[j], hi_b[j]):
            ax.axhline(b, color='k', ls=(0, (4, 2)), lw=0.9)
        ax.set_ylim(*lim)
        if not near:
            ax.text(0.01, 0.97, f'bounds [{lo_b[j]:.4g}, {hi_b[j]:.4g}] out of view', transform=ax.transAxes,
                    fontsize=7, va='top', color='0.35')
        ax.set_ylabel(names[j])
        ax.grid(True, lw=0.3)
        if j >= 2:
            ax.set_xlabel('t [s]')
    handles = _line_handles(styles, clipped) + [Line2D([], [], color='k', ls=(0, (4, 2)), lw=0.9,
                                                       label='eq. 28 bounds')]
    _add_phase_handles(handles, phases)
    fig.suptitle(_title(runs, 'control inputs (commanded)', window), fontsize=10)
    _legend(fig, handles)
    return _save(fig, path)


def plot_path3d(runs, series, styles, path: Path, window=None) -> Path:
    from matplotlib.lines import Line2D
    fig, _ = _figure(0, 0)
    ax = fig.add_subplot(projection='3d')
    one_ref = len({r.metrics.get('scenario') for r in runs}) == 1
    refs = [s.ref[:, :3] for s in series if s.ref is not None and len(s.ref)]
    base = np.concatenate(refs) if refs else np.concatenate([s.pos for s in series])
    base = base[np.all(np.isfinite(base), axis=1)]
    lo, hi = (base.min(axis=0), base.max(axis=0)) if len(base) else (np.full(3, -1.0), np.full(3, 1.0))
    span = np.maximum(hi - lo, 0.5)
    cap_lo, cap_hi = lo - 1.0 * span, hi + 1.0 * span
    clipped = [False] * len(runs)
    drawn_ref = False
    for i, s in enumerate(series):
        lab, c, ls = styles[i]
        p = s.pos.copy()
        out = np.any((p < cap_lo) | (p > cap_hi) | ~np.isfinite(p), axis=1)
        if out.any():
            clipped[i] = True
            p[out] = np.nan   # a diverged run: drawn until it leaves the box
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=c, ls=ls, lw=1.1)
        if s.ref is not None and (not one_ref or not drawn_ref):
            ax.plot(s.ref[:, 0], s.ref[:, 1], s.ref[:, 2], color='k' if one_ref else c, ls='--' if one_ref else ':',
                    lw=1.0)
            drawn_ref = True
    allp = np.concatenate([s.pos for s in series])
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    if len(allp):
        lo = np.maximum(np.minimum(lo, allp.min(axis=0)), cap_lo)
        hi = np.minimum(np.maximum(hi, allp.max(axis=0)), cap_hi)
    pad = 0.05 * np.maximum(hi - lo, 0.5)
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    ax.set_zlim(lo[2] - pad[2], hi[2] + pad[2])
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    handles = _line_handles(styles, clipped) + [Line2D([], [], color='k', ls='--', lw=1.0, label='reference')]
    fig.suptitle(_title(runs, '3-D path', window), fontsize=10)
    _legend(fig, handles)
    return _save(fig, path)


def plot_error(runs, series, styles, phases, path: Path, window=None) -> Path:
    fig, axes = _figure(2, 1, sharex=True)
    clipped = [False] * len(runs)
    for j, ax in enumerate(axes.flat):
        _shade(ax, phases)
        vals = []
        for i, s in enumerate(series):
            t, v = (s.ref_t, getattr(s, 'err_pos', None)) if j == 0 else (s.att_t, s.att_err)
            if t is None or v is None:
                vals.append(np.zeros(0))
                continue
            vals.append(v)
            lab, c, ls = styles[i]
            ax.plot(t, v, color=c, ls=ls, lw=1.0)
        fin = [v[np.isfinite(v)] for v in vals if len(v)]
        fin = [v for v in fin if len(v)]
        if fin:
            # a readable scale: up to 3 times the largest 90th percentile of the runs
            top = max(float(np.percentile(v, 90)) for v in fin)
            top = max(3 * top, max(float(np.median(v)) for v in fin) * 1.2, 1e-3)
            ymax = max(min(max(float(v.max()) for v in fin) * 1.05, top), 1e-3)
            for i, v in enumerate(vals):
                f = v[np.isfinite(v)]
                if len(f) and f.max() > ymax * 1.0001:
                    clipped[i] = True
            ax.set_ylim(0, ymax)
        ax.set_ylabel('|position error| [m]' if j == 0 else '|attitude error| [deg]')
        ax.grid(True, lw=0.3)
    axes[-1, 0].set_xlabel('t [s]')
    handles = _line_handles(styles, clipped)
    _add_phase_handles(handles, phases)
    fig.suptitle(_title(runs, 'tracking error', window), fontsize=10)
    _legend(fig, handles)
    return _save(fig, path)


def plot_wind(runs, series, styles, phases, path: Path, window=None) -> Path | None:
    from matplotlib.lines import Line2D
    with_wind = [(r, s, st) for r, s, st in zip(runs, series, styles) if s.w is not None and len(s.w)]
    if not with_wind:
        return None
    # runs with the same gusts (same scenario and seed) are drawn once
    distinct = []
    for r, s, st in with_wind:
        if not any(len(s.w) == len(d[1].w) and np.array_equal(s.w, d[1].w) for d in distinct):
            distinct.append((r, s, st))
    fig, axes = _figure(2, 1, sharex=True)
    comp = (('u', 'v', 'w'), ('p', 'q', 'r'))
    comp_colours = ('tab:blue', 'tab:orange', 'tab:green')
    styles_ls = ('-', '--', ':', '-.')
    handles = []
    for j, ax in enumerate(axes.flat):
        _shade(ax, phases)
        for k, (_r, s, _st) in enumerate(distinct):
            for c in range(3):
                ax.plot(s.w_t, s.w[:, 3 * j + c], color=comp_colours[c], ls=styles_ls[k % 4], lw=0.9)
        ax.set_ylabel('gust velocity [m/s]' if j == 0 else 'gust rate [rad/s]')
        ax.grid(True, lw=0.3)
    axes[-1, 0].set_xlabel('t [s]')
    for c in range(3):
        handles.append(Line2D([], [], color=comp_colours[c], lw=1.2, label=f'{comp[0][c]} / {comp[1][c]}'))
    if len(distinct) > 1:
        for k, (_r, _s, st) in enumerate(distinct):
            handles.append(Line2D([], [], color='k', ls=styles_ls[k % 4], lw=1.0, label=st[0]))
    _add_phase_handles(handles, phases)
    who = '' if len(distinct) > 1 else f' (run: {distinct[0][2][0]})'
    fig.suptitle(_title(runs, 'Dryden wind' + who, window), fontsize=10)
    _legend(fig, handles)
    return _save(fig, path)


def plot_runs(runs, outdir, prefix: str = '', window=None, params: QuadParams | None = None) -> list[Path]:
    """Write the figures of ``runs`` (analyze.Run objects) into ``outdir``; returns the files."""
    import matplotlib
    matplotlib.use('Agg', force=True)
    params = params or QuadParams()
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    series = [_RunSeries(r, window) for r in runs]
    styles = labels_and_styles(runs)
    phases = _phases(runs, window)
    files = [plot_tracking(runs, series, styles, phases, outdir / f'{prefix}tracking.png', window),
             plot_inputs(runs, series, styles, phases, outdir / f'{prefix}inputs.png', params, window),
             plot_path3d(runs, series, styles, outdir / f'{prefix}path3d.png', window),
             plot_error(runs, series, styles, phases, outdir / f'{prefix}error.png', window)]
    w = plot_wind(runs, series, styles, phases, outdir / f'{prefix}wind.png', window)
    if w is not None:
        files.append(w)
    return files


# --- one figure per run: where it went, how far off, how hard it pushed ----------------------------------
OVERVIEW_SIZE = (12.0, 8.0)


def _bound_share(v: np.ndarray, lo: float, hi: float) -> float:
    """The largest share of its eq. 28 bound an input reaches (1 = at the bound)."""
    v = v[np.isfinite(v)]
    if not len(v):
        return math.nan
    shares = [float(v.max()) / hi if hi > 0 else -math.inf, float(v.min()) / lo if lo < 0 else -math.inf]
    return max(shares)


def _overview_inputs(axes, s, colour, phases, params):
    lo_b, hi_b = np.asarray(params.u_min, float), np.asarray(params.u_max, float)
    names = ('T [N]', 'tau_x [N m]', 'tau_y [N m]', 'tau_z [N m]')
    for j, ax in enumerate(axes):
        _shade(ax, phases)
        ax.set_title(names[j], fontsize=9)
        ax.set_xlabel('t [s]', fontsize=8)
        ax.grid(True, lw=0.3)
        ax.tick_params(labelsize=7)
        if s.u is None or not len(s.u):
            continue
        v = s.u[:, j]
        fin = v[np.isfinite(v)]
        span_b = hi_b[j] - lo_b[j]
        dlo, dhi = (float(fin.min()), float(fin.max())) if len(fin) else (lo_b[j], hi_b[j])
        near = dhi > hi_b[j] - 0.35 * span_b / 2 or dlo < lo_b[j] + 0.35 * span_b / 2
        base = (min(dlo, lo_b[j]) if near else dlo, max(dhi, hi_b[j]) if near else dhi)
        base = (max(base[0], lo_b[j] - span_b), min(base[1], hi_b[j] + span_b))
        lim, _ = _limits(base, [v], 1e-3 * span_b)
        ax.plot(s.u_t, v, color=colour, lw=0.8)
        for b in (lo_b[j], hi_b[j]):
            ax.axhline(b, color='k', ls=(0, (4, 2)), lw=0.9)
        ax.set_ylim(lim[0], lim[1] + 0.15 * (lim[1] - lim[0]))   # room for the note
        share = _bound_share(v, lo_b[j], hi_b[j])
        bounds = f'{lo_b[j]:.3g} to {hi_b[j]:.3g}' if lo_b[j] != -hi_b[j] else f'±{hi_b[j]:.3g}'
        where = '' if near else f' ({bounds}, out of view)'
        ax.text(0.02, 0.96, f'peak {100 * share:.0f} % of the bound{where}', transform=ax.transAxes, fontsize=7,
                va='top', color='0.25', bbox={'facecolor': 'white', 'alpha': 0.7, 'lw': 0, 'pad': 1})


def _overview_errors(ax_p, ax_a, s, colour, phases):
    for ax, t, v, label in ((ax_p, s.ref_t, getattr(s, 'err_pos', None), '|position error| [m]'),
                            (ax_a, s.att_t, s.att_err, '|attitude error| [deg]')):
        _shade(ax, phases)
        if t is not None and v is not None and len(v):
            ax.plot(t, v, color=colour, lw=1.0)
            fin = v[np.isfinite(v)]
            if len(fin):
                top = max(3 * float(np.percentile(fin, 90)), 1e-3)
                ymax = min(float(fin.max()) * 1.05, top) if fin.max() > 0 else 1e-3
                ax.set_ylim(0, max(ymax, 1e-3))
                if fin.max() > ymax * 1.0001:
                    ax.text(0.99, 0.96, f'peak {fin.max():.3g} off scale', transform=ax.transAxes, ha='right',
                            va='top', fontsize=7, color='0.25')
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, lw=0.3)
        ax.tick_params(labelsize=7)
    ax_a.set_xlabel('t [s]', fontsize=8)


def _overview_path(ax, s, colour):
    p = s.pos.copy()
    if s.ref is not None and len(s.ref):
        ref = s.ref[:, :3]
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], color='k', ls='--', lw=1.0)
        base = ref[np.all(np.isfinite(ref), axis=1)]
    else:
        base = p[np.all(np.isfinite(p), axis=1)]
    lo, hi = (base.min(axis=0), base.max(axis=0)) if len(base) else (np.full(3, -1.0), np.full(3, 1.0))
    span = np.maximum(hi - lo, 0.5)
    out = np.any((p < lo - span) | (p > hi + span) | ~np.isfinite(p), axis=1)
    p[out] = np.nan     # a diverged run: drawn until it leaves the box
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color=colour, lw=1.1)
    fin = p[np.all(np.isfinite(p), axis=1)]
    if len(fin):
        lo, hi = np.minimum(lo, fin.min(axis=0)), np.maximum(hi, fin.max(axis=0))
    pad = 0.05 * np.maximum(hi - lo, 0.5)
    for setter, a, b in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), lo - pad, hi + pad):
        setter(a, b)
    for setter, name in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), ('x [m]', 'y [m]', 'z [m]')):
        setter(name, fontsize=8)
    ax.tick_params(labelsize=7)
    return bool(out.any())


def _overview_title(run, label) -> str:
    m = run.metrics
    parts = [f"{m.get('scenario') or _short(run)} — {label}"]
    if m.get('gain_set'):
        parts[0] += f" (gains {m['gain_set']})"
    nums = []
    if m.get('prmse_cm') is not None:
        nums.append(f"PRMSE {m['prmse_cm']:.3g} cm")
    if m.get('max_position_error_m') is not None:
        nums.append(f"max error {m['max_position_error_m']:.3g} m")
    for name, ph in (m.get('phases') or {}).items():
        if ph.get('max_position_error_m') is not None:
            nums.append(f"{PHASE_STYLE.get(name, ('', name))[1]}: {ph['max_position_error_m']:.3g} m")
    if m.get('run_status') not in (None, 'finished'):
        nums.append(f"run ended: {m['run_status']}"[:80])
    return parts[0] + ('\n' + ', '.join(nums) if nums else '')


def plot_overview(run, s, style, phases, path: Path, params: QuadParams) -> Path:
    """One run on one page: 3-D path against the reference, position and attitude error against
    time with the disturbance windows shaded, and the four inputs against the eq. 28 bounds."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    label, colour, _ls = style
    fig = Figure(figsize=OVERVIEW_SIZE, dpi=DPI, layout='constrained')
    gs = fig.add_gridspec(3, 4, height_ratios=(1, 1, 1.05))
    off = _overview_path(fig.add_subplot(gs[0:2, 0:2], projection='3d'), s, colour)
    ax_p = fig.add_subplot(gs[0, 2:4])
    ax_a = fig.add_subplot(gs[1, 2:4], sharex=ax_p)
    _overview_errors(ax_p, ax_a, s, colour, phases)
    _overview_inputs([fig.add_subplot(gs[2, j]) for j in range(4)], s, colour, phases, params)
    handles = [Line2D([], [], color=colour, lw=1.4, label=label + (' (off scale)' if off else '')),
               Line2D([], [], color='k', ls='--', lw=1.0, label='reference'),
               Line2D([], [], color='k', ls=(0, (4, 2)), lw=0.9, label='eq. 28 bounds')]
    _add_phase_handles(handles, phases)
    fig.suptitle(_overview_title(run, label), fontsize=10)
    _legend(fig, handles)
    return _save(fig, path)


def plot_overviews(runs, outdir, window=None, params: QuadParams | None = None, prefix: str = '',
                   names: list[str] | None = None) -> list[Path]:
    """``PREFIXoverview-NAME.png`` per run (analyze.Run objects) in ``outdir``; NAME from ``names``,
    else the controller (``dsmc-sat`` for DSMC with saturation) where that tells the runs apart, else the run's
    folder. Returns the files."""
    import matplotlib
    matplotlib.use('Agg', force=True)
    params = params or QuadParams()
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    styles = labels_and_styles(runs)
    if names is None:
        labels = [re.sub(r'[^\w.+-]+', '_', r.label) for r in runs]
        names = labels if len(set(labels)) == len(labels) else [_short(r) for r in runs]
    files, used = [], set()
    for k, (run, style) in enumerate(zip(runs, styles)):
        name = names[k]
        stem, i = f'{prefix}overview-{name}', 2
        while stem in used:
            stem, i = f'{prefix}overview-{name}-{i}', i + 1
        used.add(stem)
        files.append(plot_overview(run, _RunSeries(run, window), style, _phases([run], window),
                                   outdir / f'{stem}.png', params))
    return files
