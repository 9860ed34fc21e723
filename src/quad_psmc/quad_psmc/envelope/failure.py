"""What failing means, defined once (docs/envelope.md; written into ``DIR/envelope.json``). Pure.

A run **fails** if it diverged (the campaign engine's stop: position error above
``divergence_limit_m`` or a non-finite state) or if it finished with a PRMSE above
``prmse_cap_cm``, or if the state estimator of its realism profile diverged (the campaign engine
records that as a ``fault`` whose reason names ``EstimatorDiverged``: the loop lost the vehicle,
which is a failure of the flight, not of the run). A run **survives** otherwise. Separately, and
not a failure, a run's command **leaves eq. 28** if any step's command is outside the paper's
input bounds (``bound_violations_cmd.any_steps > 0``). Any other ``fault`` (the run itself broke:
a Python error, a dead worker) is neither: it is left out of every survival count and reported.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from quad_psmc.campaign.runner import DIVERGENCE_LIMIT_M
from quad_psmc.core.estimator import EstimatorDiverged

#: the default PRMSE cap (cm): half the side of case 2's 2 m square, a vehicle that far off the
#: path does not fly it; above the tuned sets' nominal PRMSE on case 2 (the envelope report
#: prints it), which a tighter cap (30 cm) cut through
DEFAULT_PRMSE_CAP_CM = 100.0
OUTCOMES = ('survived', 'diverged', 'prmse_cap', 'estimator', 'fault')
#: how the campaign engine's one-line reason of a fault starts when the estimator diverged
ESTIMATOR_REASON = f'{EstimatorDiverged.__name__}:'
CMD_COLUMN = 'bound_violations_cmd.any_steps'


def _number(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


@dataclass(frozen=True)
class FailureRule:
    prmse_cap_cm: float = DEFAULT_PRMSE_CAP_CM
    divergence_limit_m: float = DIVERGENCE_LIMIT_M

    def __post_init__(self):
        if not (math.isfinite(self.prmse_cap_cm) and self.prmse_cap_cm > 0):
            raise ValueError(f'the PRMSE cap must be a positive number of cm, got {self.prmse_cap_cm}')

    def outcome(self, row: dict) -> str:
        """``survived``, ``diverged``, ``prmse_cap``, ``estimator`` or ``fault`` of one campaign row."""
        status = row.get('status')
        if status == 'diverged':
            return 'diverged'
        if status == 'fault' and str(row.get('reason') or '').startswith(ESTIMATOR_REASON):
            return 'estimator'
        if status != 'finished':
            return 'fault'
        prmse = _number(row.get('prmse_cm'))
        return 'survived' if prmse <= self.prmse_cap_cm else 'prmse_cap'    # NaN fails too

    def failed(self, row: dict) -> bool | None:
        """True (failed), False (survived), None (a fault: not counted)."""
        o = self.outcome(row)
        return None if o == 'fault' else o != 'survived'

    @staticmethod
    def cmd_outside(row: dict) -> bool | None:
        """Whether the run's command left eq. 28's bounds at any step (None: not recorded)."""
        v = _number(row.get(CMD_COLUMN))
        return None if math.isnan(v) else v > 0

    def as_dict(self) -> dict:
        return dict(asdict(self), definition=[
            f'fails: status diverged (position error > {self.divergence_limit_m:g} m or a non-finite state; '
            'the run stops there)',
            f'fails: finished with PRMSE > {self.prmse_cap_cm:g} cm',
            'fails: the realism profile\'s state estimator diverged (a fault row whose reason starts with '
            f'{ESTIMATOR_REASON!r})',
            'survives: finished with PRMSE <= the cap',
            f'separate outcome, not a failure: the command leaves eq. 28 ({CMD_COLUMN} > 0)',
            'any other fault (a broken run): counted in neither'])

    @classmethod
    def from_dict(cls, d: dict) -> FailureRule:
        return cls(float(d['prmse_cap_cm']), float(d['divergence_limit_m']))
