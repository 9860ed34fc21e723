#!/usr/bin/env python3
"""How consistent the realistic profile's EKF stays through the study's disturbances, per process
noise: the numbers docs/realism.md quotes for ``estimator.accel_std`` and the divergence rule.

    tools/realism_consistency.py [--accel-std 1,3,10] [--mode ibc] [--scenarios a,b] [--duration S]

Flies each scenario in process under ``realistic`` with ``accel_std`` = each value (and
``ang_accel_std`` = 3 x it, the profile's ratio), the controller on the estimate, and prints per
run the normalised innovation squared (NIS, 12 degrees of freedom: about 12 for a consistent
filter) over the whole run and its largest value, the longest run of steps above the chi-square
tail of probability 1e-6 (50.8), the estimator's 12-state NEES (mean), the RMS position error of
the estimate and its largest distance from the measured position. The divergence rule
(core/estimator.py: that distance above 0.5 m for 10 steps) must not fire in any of them.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.stats import chi2

from quad_psmc.core.estimator import measurement_vector, state_error
from quad_psmc.core.model import Plant
from quad_psmc.core.simulation import scenario_disturbance
from quad_psmc.core.step import ControlStep
from quad_psmc.core.trajectories import make_trajectory
from quad_psmc.io.config import quad_params
from quad_psmc.io.inproc import build_controller, rescue_controller
from quad_psmc.io.realism import load_profile
from quad_psmc.io.scenario import load_scenario

SCENARIOS = 'hover,case1_figure8,case2_square_wind,case3_helix_mismatch,table3_line_wind'


def fly(scenario: str, mode: str, accel_std: float, duration: float | None) -> dict:
    s = load_scenario(scenario)
    prof = load_profile({'base': 'realistic', 'estimator': {'accel_std': accel_std, 'ang_accel_std': 3 * accel_std}})
    p, dt = quad_params(), s['dt']
    plant = Plant(p, dt, s['substeps'], actuators=prof.make_actuators(p, dt))
    plant.set_paper_state(np.asarray(s['initial_state']))
    sensors, ekf = prof.make_sensors(dt, s['seed']), prof.make_estimator(p, dt, s['substeps'])
    ctrl = build_controller(mode, 'tuned', p, dt)
    step = ControlStep(ctrl, p.hover_thrust, dt, rescue_controller(p, dt))
    traj, dist = make_trajectory(**s['trajectory']), scenario_disturbance(s, p)
    nis, nees, err, inn = [], [], [], []
    for k in range(int(round((duration or s['duration']) / dt))):
        m = sensors.measure(plant.s)
        est = ekf.step(m)
        e = state_error(est.x, plant.s)
        inn.append(float(np.linalg.norm(measurement_vector(m)[:3] - est.x[:3])))
        nis.append(est.nis)
        nees.append(float(e @ np.linalg.solve(est.P[:12, :12], e)))
        err.append(float(np.linalg.norm(e[:3])))
        u = step(est.paper_state(), traj.preview(k * dt, ctrl.horizon + 1, ctrl.preview_step or dt)).u
        ekf.command(u)
        plant.step(u, **dist(k, k * dt))
    nis = np.asarray(nis[1:])
    gate, run, longest = chi2.isf(1e-6, 12), 0, 0
    for x in nis:
        run = run + 1 if x > gate else 0
        longest = max(longest, run)
    return {'nis_mean': nis.mean(), 'nis_p99': np.percentile(nis, 99), 'nis_max': nis.max(), 'over_gate': longest,
            'nees_mean': np.mean(nees), 'err_mm': 1e3 * np.sqrt(np.mean(np.square(err))), 'inn_mm': 1e3 * max(inn)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--accel-std', default='1,3,10', help='comma-separated values of estimator.accel_std (m/s^2)')
    ap.add_argument('--mode', default='ibc', help='the controller (default ibc: the law least hurt by the realism)')
    ap.add_argument('--scenarios', default=SCENARIOS)
    ap.add_argument('--duration', type=float, help="simulated seconds per run (default: the scenario's)")
    args = ap.parse_args()
    print(f'{"scenario":22s} {"accel_std":>9s} {"NIS mean":>8s} {"p99":>7s} {"max":>7s} {"steps>50.8":>10s} '
          f'{"NEES":>6s} {"err mm":>6s} {"max innov. mm":>13s} {"wall s":>6s}')
    for scen in args.scenarios.split(','):
        for a in (float(x) for x in args.accel_std.split(',')):
            t0 = time.perf_counter()
            r = fly(scen, args.mode, a, args.duration)
            print(f"{scen:22s} {a:9g} {r['nis_mean']:8.1f} {r['nis_p99']:7.1f} {r['nis_max']:7.0f} "
                  f"{r['over_gate']:10d} {r['nees_mean']:6.1f} {r['err_mm']:6.2f} {r['inn_mm']:13.1f} "
                  f"{time.perf_counter() - t0:6.1f}",
                  flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
