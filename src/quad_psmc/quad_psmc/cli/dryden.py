"""``ros2 run quad_psmc dryden``: write a seeded Dryden gust sample (.npz or .csv) and print its
statistics against the analytic ones."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from quad_psmc.core.wind.dryden import COMPONENTS, DrydenParams, DrydenWind, dryden_scales
from quad_psmc.core.wind.spectra import analytic_variance, std_standard_error


def write_sample(path, params: DrydenParams, duration: float, raw: bool = False) -> Path:
    """Write ``duration`` seconds from t = 0 to ``path`` (.npz or .csv; columns t,u,v,w,p,q,r).

    By default the columns are what step() returns (u = East, v = North, w = Up, enveloped, with
    mean wind); ``raw=True`` writes the stationary gust-axes components instead.
    """
    duration = float(duration)
    if not math.isfinite(duration) or duration <= 0.0:
        raise ValueError(f"duration: must be a finite number > 0 (s), got {duration!r}")
    path = Path(path)
    wind = DrydenWind(params)
    n = int(round(duration / params.dt))
    Y = wind.raw_sample(n) if raw else wind.sample(n)
    t = np.arange(n) * params.dt
    if path.suffix.lower() == '.npz':
        np.savez(path, t=t, **{c: Y[:, i] for i, c in enumerate(COMPONENTS)},
                 raw=np.array(raw), params=np.array(repr(params.to_dict())))
    else:
        np.savetxt(path, np.column_stack([t, Y]), delimiter=',', header='t,u,v,w,p,q,r', comments='',
                   fmt='%.9g')
    return path


def statistics_report(params: DrydenParams, duration: float) -> tuple[str, dict]:
    """Text table of per-component sample std vs analytic std over ``duration`` s (raw gusts)."""
    wind = DrydenWind(params)
    n = int(round(duration / params.dt))
    Y = wind.raw_sample(n)
    k = wind.consts
    lines = [
        f"Dryden MIL-F-8785C: h={dryden_scales(params.altitude_m)['h_ft']:.1f} ft "
        f"(altitude {params.altitude_m:g} m), "
        f"W20={params.w20:.3f} m/s, V={k['V']:.3f} m/s, b={params.span:.3f} m, dt={params.dt:g} s, "
        f"seed={params.seed}, {n} steps ({n * params.dt:g} s)",
        f"L_u=L_v={k['L_u']:.3f} m, L_w={k['L_w']:.3f} m",
        f"{'comp':>4} {'sample std':>12} {'analytic std':>13} {'ratio':>7} {'~1-sigma':>9}",
    ]
    ratios = {}
    for i, c in enumerate(COMPONENTS):
        s = float(np.std(Y[:, i]))
        a = math.sqrt(analytic_variance(c, params))
        ratios[c] = s / a
        unit = 'm/s' if i < 3 else 'rad/s'
        se = std_standard_error(c, params, n * params.dt)
        lines.append(f"{c:>4} {s:12.5f} {a:13.5f} {s / a:7.4f} {se:9.4f}  {unit}")
    return '\n'.join(lines), ratios


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def main(argv=None) -> int:
    ap = _Parser(prog='dryden',
                 description='Generate a seeded Dryden (MIL-F-8785C) gust sample and check its statistics.')
    ap.add_argument('--duration', type=float, default=600.0, help='seconds (default 600)')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--w20', default='light', help="m/s or light|moderate|severe (default light)")
    ap.add_argument('--altitude', type=float, default=DrydenParams.altitude_m, help='m (clipped to >= 10 ft)')
    ap.add_argument('--airspeed', type=float, default=DrydenParams.airspeed, help='m/s')
    ap.add_argument('--v-min', type=float, default=DrydenParams.v_min, help='m/s')
    ap.add_argument('--span', type=float, default=DrydenParams.span, help='m')
    ap.add_argument('--dt', type=float, default=DrydenParams.dt, help='s')
    ap.add_argument('--mean-speed', type=float, default=0.0, help='m/s')
    ap.add_argument('--mean-direction', type=float, default=0.0, help='deg from +x (East), CCW')
    ap.add_argument('--t-on', type=float, default=0.0)
    ap.add_argument('--t-off', type=float, default=math.inf)
    ap.add_argument('--ramp', type=float, default=DrydenParams.ramp_time, help='ramp time (s)')
    ap.add_argument('--raw', action='store_true', help='write stationary gust-axes components')
    ap.add_argument('--out', default=None, help='output .npz or .csv (columns t,u,v,w,p,q,r)')
    try:
        a = ap.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a bad argument (2, message already printed)
        return exc.code if isinstance(exc.code, int) else 2
    prog = ap.prog
    try:
        params = DrydenParams(altitude_m=a.altitude, w20=a.w20, airspeed=a.airspeed, v_min=a.v_min,
                              span=a.span, dt=a.dt, mean_speed=a.mean_speed,
                              mean_direction_deg=a.mean_direction, t_on=a.t_on, t_off=a.t_off,
                              ramp_time=a.ramp, seed=a.seed)
        if not math.isfinite(a.duration) or a.duration < params.dt:
            raise ValueError(f"duration: must be a finite number >= dt ({params.dt:g} s), got {a.duration!r}")
    except ValueError as exc:
        sys.stderr.write(f"{prog}: error: {exc}\n")
        return 2
    text, _ = statistics_report(params, a.duration)
    print(text)
    if a.out:
        try:
            path = write_sample(a.out, params, a.duration, raw=a.raw)
        except OSError as exc:
            sys.stderr.write(f"{prog}: error: cannot write {a.out}: {exc.strerror or exc}\n")
            return 1
        print(f"wrote {path} ({'raw gust axes' if a.raw else 'world ENU, enveloped'})")
    return 0


if __name__ == '__main__':
    sys.exit(main())
