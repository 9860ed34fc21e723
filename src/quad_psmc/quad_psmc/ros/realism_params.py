"""A realism profile (docs/realism.md) as node parameters: the plant's actuators and sensors, the
estimator's copy of them and its process noise (``io.realism.node_parameters`` writes them)."""
from __future__ import annotations

import math
from dataclasses import fields

from quad_psmc.core.actuators import ActuatorParams
from quad_psmc.core.estimator import EstimatorParams
from quad_psmc.core.realism import RealismProfile
from quad_psmc.core.sensors import CHANNEL_UNITS, CHANNELS, Channel, SensorParams
from quad_psmc.ros.graph import describe


def declare_realism_parameters(node, estimator: bool = False) -> RealismProfile:
    """Declare (read-only) and read the actuator and sensor parameters, and with ``estimator`` the
    EKF's process noise; the profile they make (``state_source`` is the controller's: 'truth')."""
    d = node.declare_parameter
    d('actuators.motor_tau_s', 0.0, describe('rotor speed time constant (s), 0: instant', 0.0, 10.0, read_only=True))
    d('actuators.motor_slew_rps2', 0.0, describe('largest rotor acceleration (rad/s^2), 0: no limit', 0.0, 1e9,
                                                 read_only=True))
    d('actuators.cmd_delay_steps', 0, describe('control periods between a command and the mixer', 0, 100,
                                               integer=True, read_only=True))
    d('sensors.enabled', False, describe('publish what a motion capture and a gyro report', read_only=True))
    for c in CHANNELS:
        unit = CHANNEL_UNITS[c]
        for f, text in (('std', f'white noise std ({unit})'), ('bias_std', f'bias at start, std ({unit})'),
                        ('bias_walk', f'bias random walk ({unit}/sqrt(s))')):
            d(f'sensors.{c}.{f}', 0.0, describe(f'{c}: {text}', 0.0, 1e6, read_only=True))
    d('sensors.latency_steps', 0, describe('control periods between a measurement and its message', 0, 100,
                                           integer=True, read_only=True))

    def value(name):
        return node.get_parameter(name).value
    slew = float(value('actuators.motor_slew_rps2'))
    act = ActuatorParams(float(value('actuators.motor_tau_s')), slew if slew > 0 else math.inf,
                         int(value('actuators.cmd_delay_steps')))
    sensors = None
    if value('sensors.enabled'):
        chans = {c: Channel(**{f.name: float(value(f'sensors.{c}.{f.name}')) for f in fields(Channel)})
                 for c in CHANNELS}
        sensors = SensorParams(**chans, latency_steps=int(value('sensors.latency_steps')))
    est = None
    if estimator:
        default = EstimatorParams()
        d('estimator.accel_std', default.accel_std, describe('random acceleration per period (m/s^2)', 1e-9, 1e6,
                                                             read_only=True))
        d('estimator.ang_accel_std', default.ang_accel_std,
          describe('random angular acceleration per period (rad/s^2)', 1e-9, 1e6, read_only=True))
        est = EstimatorParams(float(value('estimator.accel_std')), float(value('estimator.ang_accel_std')))
    return RealismProfile(name='node', actuators=act, sensors=sensors, estimator=est)
