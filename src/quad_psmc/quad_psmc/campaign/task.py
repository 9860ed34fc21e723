"""What one campaign run needs, as one typed object handed to a Dask worker (no ROS)."""
from __future__ import annotations

from dataclasses import dataclass

from quad_psmc.analysis.metrics import DIVERGENCE_LIMIT_M
from quad_psmc.core.model import QuadParams


@dataclass(frozen=True)
class Task:
    """One run of a campaign. Everything the run depends on is here: nothing global is read.

    Attributes
    ----------
    run_id : str
        ``<scenario>-<mode>-<gain set>-<seed>``, the run's folder name.
    engine : str
        ``inproc`` (the in-process loop) or ``graph`` (the ROS 2 node graph).
    mode, gain_set : str
        The controller and the gain set's name in the rows.
    gain_set_source : str
        The gain set as given (a registered name or a YAML path): what the graph run loads.
    scenario : dict
        The resolved scenario (``io.scenario.load_scenario``), overrides applied, seed set.
    gains, rescue_gains : dict
        The law's whole gain dict and the rescue DSMC's.
    params : QuadParams
        The truth model's parameters (Table 1).
    limit_m : float
        Divergence limit on the position error (m).
    run_dir, scenario_file : str or None
        Graph engine only: where the run's bag goes, and the scenario file it flies.
    """

    run_id: str
    engine: str
    mode: str
    gain_set: str
    gain_set_source: str
    scenario: dict
    gains: dict
    rescue_gains: dict
    params: QuadParams
    limit_m: float = DIVERGENCE_LIMIT_M
    run_dir: str | None = None
    scenario_file: str | None = None
