"""The envelope's axes: each one scalar of a scenario file, its unit, its value in the scenario as
given (the nominal value) and how a probe sets it. No ROS, no Dask.

A probe is the scenario with some axes moved off their nominal values. ``apply_values`` edits the
scenario's YAML content (before validation by ``io.scenario``), so a probe is an ordinary scenario
file that ``campaign --scenarios FILE`` flies the same way.

Axes on ``uncertainty`` add the section when the scenario has none, with every other effect off:
the mass/inertia window covers the whole flight (``[0, duration]``) with no sinusoid
(``amplitude: 0``), and the input disturbance acts over the whole flight in the direction of the
paper's case 3 (``du = [2, 0.5, 0.5, 0.05]``, scaled by ``du_scale``). Axes on ``wind`` need the
scenario's Dryden gusts (a calm scenario has no gust to scale).

Axes on ``realism`` (docs/realism.md) write the scenario's whole resolved profile (the paper's
``ideal`` when it names none) with the one value changed, named ``<profile>+envelope``. The
sensor-noise axis needs a profile with sensors (e.g. ``--realism realistic``): it scales every
channel's noise, turn-on bias and bias walk together.
"""
from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass
from collections.abc import Callable

from quad_psmc.core.disturbances import DEFAULT_FORCE_GAIN, DEFAULT_TORQUE_GAIN
from quad_psmc.core.wind.dryden import W20_PRESETS
from quad_psmc.io.config import ConfigError
from quad_psmc.io.realism import resolve_realism

#: case 3's input disturbance (N, N m, N m, N m): the direction the input-disturbance axis scales
CASE3_DU = (2.0, 0.5, 0.5, 0.05)
#: significant digits of a probe's value (its name and its scenario file hold the same number)
DIGITS = 6


class AxisError(ValueError):
    """A bad axis argument or an axis that does not fit the scenario (one line)."""


def round_sig(v: float, digits: int = DIGITS) -> float:
    """``v`` to ``digits`` significant digits (0 stays 0)."""
    return float(f'{float(v):.{digits - 1}e}') if v else 0.0


def fmt_value(v: float) -> str:
    """A probe value as it appears in names and tables (``%.6g``: ``0.2``, ``-0.125``, ``1e-05``)."""
    return f'{round_sig(v):.{DIGITS}g}'


def _section(raw: dict, name: str, axis: str) -> dict:
    sec = raw.get(name)
    if not isinstance(sec, dict):
        raise AxisError(f"axis {axis}: the scenario has no '{name}' section (it needs Dryden gusts)")
    if 'from_bag' in sec:
        raise AxisError(f'axis {axis}: the scenario replays recorded gusts (wind.from_bag); it needs Dryden gusts')
    return sec


def _uncertainty(raw: dict, window: str) -> dict:
    """The scenario's ``uncertainty`` section, added (nothing active) when absent; ``window``
    (``mass_window`` or ``du_window``) is set to the whole flight when the scenario has none, and a
    mass window so added carries no sinusoid."""
    sec = raw.setdefault('uncertainty', {})
    if not isinstance(sec, dict):
        raise AxisError("the scenario's 'uncertainty' is not a mapping")
    w = sec.get(window)
    if not (isinstance(w, list) and len(w) == 2 and w[1] > w[0]):
        sec[window] = [0.0, float(raw['duration'])]
        if window == 'mass_window':
            sec['amplitude'] = 0.0
        else:
            sec.setdefault('du', list(CASE3_DU))
    return sec


def _equal_gains(values, axis: str) -> float:
    vals = [float(v) for v in (values if isinstance(values, (list, tuple)) else [values] * 3)]
    if len(set(vals)) != 1:
        raise AxisError(f'axis {axis}: the scenario has unequal gains {vals}; the axis sets all three to one value')
    return vals[0]


# --- nominal values and setters ------------------------------------------------------------------
def _wind_force_nominal(raw):
    return _equal_gains(_section(raw, 'wind', 'wind_force').get('force_gain', DEFAULT_FORCE_GAIN), 'wind_force')


def _wind_force_set(raw, v):
    _section(raw, 'wind', 'wind_force')['force_gain'] = [v, v, v]


def _wind_torque_set(raw, v):
    w = _section(raw, 'wind', 'wind_torque')
    w['torque_gain'] = [round_sig(v * float(g)) for g in w.get('torque_gain', DEFAULT_TORQUE_GAIN)]


def _wind_torque_nominal(raw):
    _section(raw, 'wind', 'wind_torque')
    return 1.0


def _gust_nominal(raw):
    w20 = _section(raw, 'wind', 'gust').get('w20', 'moderate')
    if isinstance(w20, str):
        if w20.strip().lower() not in W20_PRESETS:
            raise AxisError(f"axis gust: the scenario's w20 '{w20}' is not a preset or a number")
        return round_sig(W20_PRESETS[w20.strip().lower()])
    return float(w20)


def _gust_set(raw, v):
    _section(raw, 'wind', 'gust')['w20'] = v


def _unc_value(raw, window, key, default_on, default_off):
    sec = raw.get('uncertainty')
    if not isinstance(sec, dict):
        return default_off
    w = sec.get(window)
    active = isinstance(w, list) and len(w) == 2 and w[1] > w[0]
    return float(sec.get(key, default_on)) if active else default_off


def _setter(window: str, key: str) -> Callable:
    def set_value(raw, v):
        _uncertainty(raw, window)[key] = v
    return set_value


# --- realism --------------------------------------------------------------------------------------
SENSOR_CHANNELS = ('position', 'attitude', 'velocity', 'rate')


def _profile(raw, axis: str) -> dict:
    try:
        return resolve_realism(raw.get('realism') or 'ideal')
    except ConfigError as exc:
        raise AxisError(f'axis {axis}: {exc}') from None


def _actuator(key: str, axis: str):
    def nominal(raw):
        return float(_profile(raw, axis)['actuators'][key])

    def set_value(raw, v):
        prof = _profile(raw, axis)
        prof['actuators'][key] = int(round(v)) if key == 'cmd_delay_steps' else v
        prof['name'] = f"{prof['name'].split('+')[0]}+envelope"
        raw['realism'] = prof
    return nominal, set_value


def _sensor_nominal(raw):
    if not _profile(raw, 'sensor_noise').get('sensors'):
        raise AxisError("axis sensor_noise: the scenario's realism profile has no sensors (e.g. --realism realistic)")
    return 1.0


def _sensor_set(raw, v):
    _sensor_nominal(raw)
    prof = _profile(raw, 'sensor_noise')
    for c in SENSOR_CHANNELS:
        prof['sensors'][c] = {k: round_sig(v * x) for k, x in prof['sensors'][c].items()}
    prof['name'] = f"{prof['name'].split('+')[0]}+envelope"
    raw['realism'] = prof


@dataclass(frozen=True)
class Axis:
    name: str
    key: str                       # the scenario key it sets (as --param would name it)
    unit: str
    doc: str
    default_range: tuple[float, float]
    limits: tuple[float, float]    # what the scenario schema accepts
    nominal: Callable[[dict], float]
    setter: Callable[[dict, float], None]
    integer: bool = False

    def snap(self, v: float) -> float:
        """A probe's value of this axis: six digits, or a whole number for a count."""
        return float(round(v)) if self.integer else round_sig(v)

    def check_range(self, lo: float, hi: float, nominal: float) -> None:
        if not lo < hi:
            raise AxisError(f'axis {self.name}: LO must be below HI, got {lo}:{hi}')
        if lo < self.limits[0] or hi > self.limits[1]:
            raise AxisError(f'axis {self.name}: {lo}:{hi} outside what the scenario accepts '
                            f'({self.limits[0]}:{self.limits[1]} {self.unit})')
        if not lo <= nominal <= hi:
            raise AxisError(f"axis {self.name}: {lo}:{hi} does not contain the scenario's value {fmt_value(nominal)}")


AXES: dict[str, Axis] = {a.name: a for a in (
    Axis('wind_force', 'wind.force_gain', 'N s/m', 'gust force per m/s of gust velocity, all three axes (K_f)',
         (0.2, 1.4), (0.0, 100.0), _wind_force_nominal, _wind_force_set),
    Axis('wind_torque', 'wind.torque_gain', 'x nominal', "factor on the scenario's gust torque gains K_t",
         (1.0, 13.0), (0.0, 1000.0), _wind_torque_nominal, _wind_torque_set),
    Axis('gust', 'wind.w20', 'm/s', 'Dryden intensity W20 (every gust sigma is proportional to it)',
         (15.4333, 63.4333), (0.0, 200.0), _gust_nominal, _gust_set),
    Axis('mass_error', 'uncertainty.gamma', '1', 'mass step: m~ = m (1 + gamma), both signs',
         (-0.5, 0.5), (-0.5, 0.5), lambda raw: _unc_value(raw, 'mass_window', 'gamma', 0.0, 0.0),
         _setter('mass_window', 'gamma')),
    Axis('mass_sine', 'uncertainty.amplitude', '1', 'sinusoid a: m~, I~ = (1 + a sin(f t)) m, I (one sign: '
         '-a is the same sinusoid half a period later)', (0.0, 0.95), (0.0, 0.99),
         lambda raw: _unc_value(raw, 'mass_window', 'amplitude', 0.4, 0.0), _setter('mass_window', 'amplitude')),
    Axis('inertia_error', 'uncertainty.inertia_error', '1', 'inertia step: I~ = (1 + e) I, both signs',
         (0.0, 8.0), (-0.9, 10.0), lambda raw: _unc_value(raw, 'mass_window', 'inertia_error', 0.0, 0.0),
         _setter('mass_window', 'inertia_error')),
    Axis('input_dist', 'uncertainty.du_scale', 'x case 3', "factor s: u~ = u + s du, du the scenario's "
         '(or case 3\'s [2, 0.5, 0.5, 0.05])', (0.0, 1.6), (-100.0, 100.0),
         lambda raw: _unc_value(raw, 'du_window', 'du_scale', 1.0, 0.0), _setter('du_window', 'du_scale')),
    Axis('cmd_delay', 'realism.actuators.cmd_delay_steps', 'steps', 'whole control periods between a command and '
         'the mixer', (0.0, 8.0), (0.0, 100.0), *_actuator('cmd_delay_steps', 'cmd_delay'), integer=True),
    Axis('motor_tau', 'realism.actuators.motor_tau_s', 's', "first-order time constant of each rotor's speed",
         (0.0, 0.2), (0.0, 10.0), *_actuator('motor_tau_s', 'motor_tau')),
    Axis('sensor_noise', 'realism.sensors', 'x profile', "factor on every sensor channel's noise, bias and bias "
         'walk (needs a profile with sensors)', (1.0, 30.0), (0.0, 1e4), _sensor_nominal, _sensor_set),
)}
#: the default envelope's axes (the realism axes cmd_delay, motor_tau, sensor_noise are chosen by --axis)
DEFAULT_AXES = ('wind_force', 'wind_torque', 'gust', 'mass_error', 'inertia_error', 'input_dist')


@dataclass(frozen=True)
class AxisRange:
    name: str
    lo: float
    hi: float
    nominal: float

    @property
    def axis(self) -> Axis:
        return AXES[self.name]

    def as_dict(self) -> dict:
        return {'name': self.name, 'lo': self.lo, 'hi': self.hi, 'nominal': self.nominal, 'unit': self.axis.unit,
                'key': self.axis.key, 'doc': self.axis.doc}


def parse_axis(text: str) -> tuple[str, float | None, float | None]:
    """``NAME=LO:HI`` -> (name, lo, hi); ``NAME`` alone -> (name, None, None) (the default range)."""
    m = re.fullmatch(r'\s*([a-z_]+)\s*(?:=\s*([^:]+):(.+))?\s*', str(text))
    if not m:
        raise AxisError(f"--axis '{text}': expected NAME=LO:HI, e.g. wind_force=0.2:2")
    name = m.group(1)
    if name not in AXES:
        raise AxisError(f"--axis '{text}': unknown axis '{name}'; valid: {', '.join(AXES)}")
    if m.group(2) is None:
        return name, None, None
    try:
        lo, hi = float(m.group(2)), float(m.group(3))
    except ValueError:
        raise AxisError(f"--axis '{text}': LO and HI must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise AxisError(f"--axis '{text}': LO and HI must be finite")
    return name, lo, hi


def resolve_axes(specs, raw: dict) -> list[AxisRange]:
    """The axes of ``specs`` ((name, lo, hi), None for the default range) on the scenario ``raw``,
    checked: a known axis, once, fitting the scenario, its range holding the nominal value."""
    out, seen = [], set()
    for name, lo, hi in specs:
        if name in seen:
            raise AxisError(f'--axis {name}: given twice')
        seen.add(name)
        axis = AXES[name]
        nominal = axis.snap(axis.nominal(copy.deepcopy(raw)))
        if lo is None:
            lo, hi = axis.default_range
            lo, hi = min(lo, nominal), max(hi, nominal)
        axis.check_range(lo, hi, nominal)
        out.append(AxisRange(name, axis.snap(lo), axis.snap(hi), nominal))
    return out


def apply_values(raw: dict, values: dict) -> dict:
    """A copy of the scenario ``raw`` with each axis of ``values`` (name -> value) set."""
    out = copy.deepcopy(raw)
    for name, v in values.items():
        AXES[name].setter(out, AXES[name].snap(v))
    return out
