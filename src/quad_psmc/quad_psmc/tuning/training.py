"""The training set: the five study scenarios on shortened windows with training seeds from
1000-1003 (disjoint from the evaluation seeds 0-19), as campaign plans. See docs/tuning.md.

A scenario whose run does not depend on the seed (no gusts, no random mass phase) is flown with
one training seed only: the other seeds would repeat the same run.
"""
from __future__ import annotations

from dataclasses import dataclass

from quad_psmc.campaign.spec import Plan, build_plan, merge_plans

TRAINING_SEEDS = (1000, 1001, 1002, 1003)
EVALUATION_SEEDS = tuple(range(20))


@dataclass(frozen=True)
class TrainingScenario:
    name: str
    duration_s: float        # shortened window [0, duration]
    seeds: tuple
    why: str
    overrides: tuple = ()    # (("wind.t_on", 4.0), ...): the disturbance windows moved earlier


#: Shortened training windows: the machine has 2 cores shared by several agents and an MPC step
#: costs tens of ms there, so a trial must cost seconds of simulated flight, not minutes. Each
#: window keeps its scenario's signal: the transient from case 1's off-equilibrium start, a gust
#: window, case 3's mass/inertia variation AND its input disturbance (both moved earlier and
#: shortened), the line's ramp. Only case 2 uses two gust realisations.
TRAINING = (
    TrainingScenario('case1_figure8', 8.0, TRAINING_SEEDS[:1],
                     'the off-equilibrium start (40 deg) and 5 s of figure-8 after the 3 s ramp; no random element'),
    TrainingScenario('case2_square_wind', 9.0, TRAINING_SEEDS[:2],
                     'gusts moved to 2-8 s (1 s after), two gust realisations',
                     (('wind.t_on', 2.0), ('wind.t_off', 8.0))),
    TrainingScenario('case3_helix_mismatch', 11.0, TRAINING_SEEDS[:1],
                     'mass/inertia variation moved to 2-6 s and the input disturbance to 7-10 s; one random phase',
                     (('uncertainty.mass_window', [2.0, 6.0]), ('uncertainty.du_window', [7.0, 10.0]))),
    TrainingScenario('table3_line', 4.0, TRAINING_SEEDS[:1], 'the 2 s ramp and 2 s of line; no random element'),
    TrainingScenario('table3_line_wind', 6.0, TRAINING_SEEDS[:1],
                     'gusts moved to 1-5 s (1 s after), one realisation',
                     (('wind.t_on', 1.0), ('wind.t_off', 5.0))),
)


def quick_training(duration_s: float = 0.5, seeds=(1000, 1001)) -> tuple:
    """Very short windows of two scenarios (tests only)."""
    return (TrainingScenario('table3_line', duration_s, tuple(seeds), 'test'),
            TrainingScenario('case1_figure8', duration_s, tuple(seeds[:1]), 'test'))


def training_plan(mode: str, gain_files: list[str], training=TRAINING) -> Plan:
    """One plan for every (training scenario, its seeds, gain file) of ``mode``, merged."""
    return merge_plans(build_plan([ts.name], [mode], gain_files, list(ts.seeds),
                                  {'duration': ts.duration_s, **dict(ts.overrides)}) for ts in training)


def durations(training=TRAINING) -> dict:
    return {ts.name: ts.duration_s for ts in training}
