"""The training set: the five study scenarios on training windows with training seeds from
1000-1003 (disjoint from the evaluation seeds 0-39 and the validation seeds 2000-2001), as
campaign plans; which phases of each full scenario the windows cover; the validation set (the
full-length scenarios) and the leave-one-out training sets. See docs/tuning.md.

A scenario whose run does not depend on the seed (no gusts, no random mass phase) is flown with
one training seed only: the other seeds would repeat the same run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from quad_psmc.campaign.spec import Plan, apply_overrides, build_plan, merge_plans
from quad_psmc.io.scenario import load_scenario

TRAINING_SEEDS = (1000, 1001, 1002, 1003)
EVALUATION_SEEDS = tuple(range(20))
#: seeds the hand set's evaluation may use: it was tuned by hand on scenario seeds 1 and 2
HAND_EVALUATION_SEEDS = tuple(range(20, 40))
VALIDATION_SEEDS = (2000, 2001)


@dataclass(frozen=True)
class TrainingScenario:
    """One training scenario: its window, training seeds, why, and the overrides that move its disturbances."""
    name: str
    duration_s: float        # window [0, duration]
    seeds: tuple
    why: str
    overrides: tuple = ()    # (("wind.t_on", 4.0), ...): the disturbance windows moved earlier


#: Training windows: a trial must cost seconds of simulated flight on a shared 2-core machine, so
#: the disturbances are moved earlier, but each window keeps every phase of its full scenario
#: (``coverage`` shows it): case 1's off-equilibrium start and a figure-8 lobe, a gust window,
#: case 3's mass variation through BOTH signs (it starts, as in the evaluation, with a -38 % step
#: to the lighter vehicle) and a 10 s input disturbance after it, the line's ramp.
TRAINING = (
    TrainingScenario('case1_figure8', 13.0, TRAINING_SEEDS[:1],
                     'the off-equilibrium start (40 deg), the 3 s ramp and a 10 s figure-8 lobe; no random element'),
    TrainingScenario('case2_square_wind', 12.0, TRAINING_SEEDS[:2],
                     'gusts moved to 2-11 s (1 s after), two gust realisations',
                     (('wind.t_on', 2.0), ('wind.t_off', 11.0))),
    TrainingScenario('case3_helix_mismatch', 33.0, TRAINING_SEEDS[:1],
                     'mass/inertia variation moved to 9-21 s (starts lighter, both signs), then the 10 s input '
                     'disturbance at 22-32 s; one random mass offset',
                     (('uncertainty.mass_window', [9.0, 21.0]), ('uncertainty.du_window', [22.0, 32.0]))),
    TrainingScenario('table3_line', 4.0, TRAINING_SEEDS[:1], 'the 2 s ramp and 2 s of line; no random element'),
    TrainingScenario('table3_line_wind', 8.0, TRAINING_SEEDS[:1],
                     'gusts moved to 1-7 s (1 s after), one realisation',
                     (('wind.t_on', 1.0), ('wind.t_off', 7.0))),
)
SCENARIOS = tuple(t.name for t in TRAINING)


def leave_out(name: str, training=TRAINING) -> tuple:
    """The training set without scenario ``name`` (leave-one-out validation)."""
    kept = tuple(t for t in training if t.name != name)
    if len(kept) == len(training):
        raise ValueError(f"leave-out: '{name}' is not a training scenario ({', '.join(t.name for t in training)})")
    return kept


def validation_set(names=SCENARIOS, seeds=VALIDATION_SEEDS) -> tuple:
    """The full-length scenarios (their own windows) on the validation seeds."""
    return tuple(TrainingScenario(n, float(load_scenario(n)['duration']), tuple(seeds), 'full length')
                 for n in names)


def quick_training(duration_s: float = 0.5, seeds=(1000, 1001)) -> tuple:
    """Very short windows of two scenarios (tests only)."""
    return (TrainingScenario('table3_line', duration_s, tuple(seeds), 'test'),
            TrainingScenario('case1_figure8', duration_s, tuple(seeds[:1]), 'test'))


def training_plan(mode: str, gain_files: list[str], training=TRAINING) -> Plan:
    """One plan for every (training scenario, its seeds, gain file) of ``mode``, merged."""
    return merge_plans(build_plan([ts.name], [mode], gain_files, list(ts.seeds),
                                  {'duration': ts.duration_s, **dict(ts.overrides)}) for ts in training)


def durations(training=TRAINING) -> dict:
    """scenario -> window length (s)."""
    return {ts.name: ts.duration_s for ts in training}


def simulated_s(training=TRAINING) -> float:
    """Seconds of flight one trial simulates (every scenario x its seeds)."""
    return sum(ts.duration_s * len(ts.seeds) for ts in training)


# --- which phases of the full scenario a window covers ---------------------------------------------
def _intervals(pred, t0: float, t1: float, dt: float = 0.01) -> list[tuple[float, float]]:
    out, start, n = [], None, int(round((t1 - t0) / dt))
    for k in range(n + 1):
        t = t0 + k * dt
        if pred(t) and start is None:
            start = t
        elif not pred(t) and start is not None:
            out.append((start, t))
            start = None
    if start is not None:
        out.append((start, t1))
    return out


def phases(scenario: dict, duration_s: float) -> dict:
    """Seconds spent in each phase of a scenario (after its overrides) within [0, duration].

    Phases: ``off-equilibrium start`` (its first 3 s), ``ramp`` (the reference's ramp) and ``after
    the ramp``, ``gusts``, ``after gusts``, ``heavier`` / ``lighter``
    (case 3: the mass factor 1 + a sin(f t) above 1 + 0.125 or below 1 - 0.125, so whatever the
    random offset gamma), ``mass step`` (the factor's jump at the window's start, %), ``input
    disturbance`` and ``after input disturbance``."""
    out: dict = {}
    if any(float(v) != 0.0 for v in scenario.get('initial_state') or ()):
        out['off-equilibrium start'] = min(3.0, duration_s)
    tr = scenario.get('trajectory') or {}
    if tr.get('t_ramp'):
        out['ramp'] = min(float(tr['t_ramp']), duration_s)
        out['after the ramp'] = max(duration_s - float(tr['t_ramp']), 0.0)
    w = scenario.get('wind') or {}
    if 't_on' in w and 't_off' in w:
        on, off = float(w['t_on']), min(float(w['t_off']), duration_s)
        out['gusts'] = max(off - on, 0.0)
        out['after gusts'] = max(duration_s - max(off, on), 0.0)
    u = scenario.get('uncertainty') or {}
    a, f = float(u.get('amplitude', 0.4)), float(u.get('frequency', 0.5))
    m0, m1 = (float(v) for v in u.get('mass_window', (0.0, 0.0)))
    m1 = min(m1, duration_s)
    if m1 > m0:
        sine = lambda t: a * math.sin(f * t)  # noqa: E731
        out['heavier'] = sum(b - c for c, b in _intervals(lambda t: sine(t) > 0.125, m0, m1))
        out['lighter'] = sum(b - c for c, b in _intervals(lambda t: sine(t) < -0.125, m0, m1))
        out['mass step'] = 100.0 * sine(m0)
    d0, d1 = (float(v) for v in u.get('du_window', (0.0, 0.0)))
    if min(d1, duration_s) > d0:
        out['input disturbance'] = min(d1, duration_s) - d0
        out['after input disturbance'] = max(duration_s - d1, 0.0)
    return out


def coverage(training=TRAINING) -> list[dict]:
    """Per training scenario: its full scenario's phases (s) beside the training window's."""
    rows = []
    for ts in training:
        full = load_scenario(ts.name)
        window, _ = apply_overrides(full, dict(ts.overrides))
        rows.append({'scenario': ts.name, 'full_s': float(full['duration']), 'window_s': ts.duration_s,
                     'seeds': list(ts.seeds), 'full': phases(full, float(full['duration'])),
                     'training': phases(window, ts.duration_s)})
    return rows


def coverage_markdown(training=TRAINING) -> str:
    """``coverage`` as a Markdown table: per scenario and phase, seconds in the full scenario and in training."""
    lines = ['| scenario | phase | full scenario | training window |', '|---|---|---|---|']
    for r in coverage(training):
        lines.append(f"| {r['scenario']} | whole run | {r['full_s']:g} s | {r['window_s']:g} s, "
                     f"seeds {', '.join(map(str, r['seeds']))} |")
        for ph, v in r['full'].items():
            unit = ' %' if ph == 'mass step' else ' s'
            got = r['training'].get(ph)
            lines.append(f"| | {ph} | {v:.3g}{unit} | {'not covered' if not got else f'{got:.3g}{unit}'} |")
    return '\n'.join(lines)
