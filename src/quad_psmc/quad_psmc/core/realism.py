"""A realism profile: the actuators, sensors and estimator a run flies with (docs/realism.md). No ROS.

The paper's ideal is the default of everything: ideal actuators, no sensors, no estimator, the
controller reads the true state. ``config/realism/*.yaml`` hold named profiles (read by
``quad_psmc.io.realism``); a scenario names one, or gives its values, under ``realism:``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from quad_psmc.core.actuators import ActuatorParams, make_actuators
from quad_psmc.core.estimator import Ekf, EstimatorParams
from quad_psmc.core.model import QuadParams
from quad_psmc.core.sensors import MotionCaptureGyro, SensorParams

STATE_SOURCES = ('truth', 'estimate')
PROFILE_KEYS = {'name', 'description', 'actuators', 'sensors', 'estimator', 'state_source'}


@dataclass(frozen=True)
class RealismProfile:
    """What stands between the controller and the rigid body.

    Parameters
    ----------
    name : str
        The profile's name (``ideal``, ``realistic``, ... or ``custom``).
    actuators : ActuatorParams
        Command delay, rotor lag and slew limit (the truth model's, and the estimator's model of them).
    sensors : SensorParams or None
        Motion capture and gyro; None: no sensor messages.
    estimator : EstimatorParams or None
        The EKF's process noise; None: no estimator (needs ``sensors``).
    state_source : str
        ``truth``: the controller reads the true state; ``estimate``: the estimator's.
    """

    name: str = 'ideal'
    actuators: ActuatorParams = field(default_factory=ActuatorParams)
    sensors: SensorParams | None = None
    estimator: EstimatorParams | None = None
    state_source: str = 'truth'
    description: str = ''

    def __post_init__(self):
        if self.state_source not in STATE_SOURCES:
            raise ValueError(f"realism.state_source must be one of {', '.join(STATE_SOURCES)}, "
                             f'got {self.state_source!r}')
        if self.estimator is not None and self.sensors is None:
            raise ValueError('realism.estimator needs sensors to estimate from')
        if self.state_source == 'estimate' and self.estimator is None:
            raise ValueError("realism.state_source 'estimate' needs an estimator")
        if self.estimator is not None and not all(getattr(self.sensors, c).std > 0 for c in
                                                  ('position', 'attitude', 'velocity', 'rate')):
            raise ValueError('realism.estimator needs a std > 0 on every sensor channel (position, attitude, '
                             'velocity, rate)')

    @property
    def ideal(self) -> bool:
        """The paper's loop: nothing between the controller and the rigid body."""
        return self.actuators.ideal and self.sensors is None and self.estimator is None

    def as_dict(self) -> dict:
        """The resolved profile as plain data (a scenario's ``realism``; ``from_dict`` reads it back)."""
        return {'name': self.name, 'description': self.description, 'actuators': self.actuators.as_dict(),
                'sensors': None if self.sensors is None else self.sensors.as_dict(),
                'estimator': None if self.estimator is None else self.estimator.as_dict(),
                'state_source': self.state_source}

    @classmethod
    def from_dict(cls, values: dict | None, name: str | None = None) -> RealismProfile:
        """From a profile mapping (ValueError with a one-line reason on a bad key or value)."""
        values = dict(values or {})
        unknown = sorted(set(values) - PROFILE_KEYS)
        if unknown:
            raise ValueError(f"realism: unknown key '{unknown[0]}'; allowed: {', '.join(sorted(PROFILE_KEYS))}")
        sensors = values.get('sensors')
        est = values.get('estimator')
        return cls(name=str(name or values.get('name') or 'custom'), description=str(values.get('description', '')),
                   actuators=ActuatorParams.from_dict(values.get('actuators')),
                   sensors=None if sensors is None else SensorParams.from_dict(sensors),
                   estimator=None if est is None else EstimatorParams.from_dict(est),
                   state_source=str(values.get('state_source', 'truth')))

    # -- the objects a run needs ---------------------------------------------------------------------
    def make_actuators(self, quad: QuadParams, dt: float):
        """The truth model's actuator model (None when ideal: the plant's own mixer)."""
        return make_actuators(quad, dt, self.actuators)

    def make_sensors(self, dt: float, seed: int) -> MotionCaptureGyro | None:
        return None if self.sensors is None else MotionCaptureGyro(self.sensors, dt, seed)

    def make_estimator(self, quad: QuadParams, dt: float, substeps: int) -> Ekf | None:
        if self.estimator is None:
            return None
        return Ekf(quad, dt, substeps, self.sensors, self.estimator, self.actuators)


IDEAL = RealismProfile()
