"""Controllers reused from run to run in one process (docs/mpc.md, "Reuse in a campaign").

A campaign worker flies many runs with few distinct controllers: the same mode, control period,
Table 1 parameters and gains for every seed and scenario. ``ControllerPool.get`` builds each such
controller once per process and hands it out reset, so a run no longer pays for building its
MPC (the problem, the compiled solver, the reference function) before its first step. The MPC
laws also share their compiled solvers between gain sets of the same problem
(``ocp.controller.solver_for``), so a new gain set of a known structure costs one workspace.

A handed-out controller must not be in use elsewhere: the pool is for one run at a time per process
(a Dask worker with one thread). Reset must restore everything a fresh controller starts with;
``test_mpc_native.test_a_reused_controller_flies_bit_identically_to_a_fresh_one`` checks it for
every mode.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import astuple

import numpy as np

from quad_psmc.controllers import make_controller, rescue_law
from quad_psmc.controllers.base import Controller
from quad_psmc.core.model import QuadParams


def frozen(value):
    """``value`` as a hashable key: mappings by sorted key, sequences and arrays as tuples, numbers as
    floats (so 1 and 1.0 are one key, as they are one gain)."""
    if isinstance(value, dict):
        return tuple(sorted((str(k), frozen(v)) for k, v in value.items()))
    if isinstance(value, np.ndarray):
        return tuple(frozen(v) for v in value.tolist())
    if isinstance(value, (list, tuple)):
        return tuple(frozen(v) for v in value)
    if isinstance(value, (bool, np.bool_, str)) or value is None:
        return value
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    raise TypeError(f'cannot key a controller on {type(value).__name__} {value!r}')


class ControllerPool:
    """At most ``size`` controllers, least recently used first out, keyed by
    ``(mode, dt, params, gains)``."""

    def __init__(self, size: int = 16):
        if size < 1:
            raise ValueError(f'a controller pool needs size >= 1, got {size}')
        self.size = size
        self._items: OrderedDict = OrderedDict()
        self.built = 0        # controllers built (pool misses)
        self.reused = 0       # controllers handed out again (hits)

    @staticmethod
    def key(mode: str, params: QuadParams, dt: float, gains: dict) -> tuple:
        return (mode, float(dt), astuple(params), frozen(gains))

    def get(self, mode: str, params: QuadParams, dt: float, gains: dict, build=None) -> Controller:
        """The controller ``make_controller(mode, params, dt, gains)`` would build (or ``build(params,
        dt, gains)``, keyed as ``mode``), reset."""
        key = self.key(mode, params, dt, gains)
        ctrl = self._items.get(key)
        if ctrl is None:
            ctrl = (build or (lambda p, d, g: make_controller(mode, p, d, g)))(params, dt, dict(gains))
            self._items[key] = ctrl
            self.built += 1
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        else:
            self._items.move_to_end(key)
            self.reused += 1
            ctrl.reset()
        return ctrl

    def __len__(self) -> int:
        return len(self._items)

    def clear(self) -> None:
        self._items.clear()


#: the pool of this process (a campaign worker's)
POOL = ControllerPool()


def pooled_controller(mode: str, params: QuadParams, dt: float, gains: dict) -> Controller:
    """``make_controller``'s controller from this process's pool (built once, handed out reset)."""
    return POOL.get(mode, params, dt, gains)


def pooled_rescue(params: QuadParams, dt: float, dsmc_gains: dict) -> Controller:
    """``rescue_law``'s controller from this process's pool (built once, handed out reset)."""
    return POOL.get('rescue', params, dt, dsmc_gains, build=rescue_law)
