"""Real-time scheduling for the nodes on the real-time loop (plant, controller).

On two cores shared by five processes, the plant and the controller lose their core to the other
nodes for milliseconds at a time: a real-time run at the normal scheduler misses deadlines (the
timing logs, ros/timing_log.py and analysis/deadlines.py, show where), and a lockstep run waits
for a controller that was preempted mid-step. On SCHED_FIFO (every thread of the two processes)
they keep it; what is left in real time is the machine's own wake-up latency
(tools/wakeup_latency.py). Measured by ``tools/benchmark.py`` (docs/performance.md). The
priority is a node parameter (``sched_priority``, 0: the normal scheduler) that
``run_scenario.sh`` sets where the system allows it (root, CAP_SYS_NICE or an ``ulimit -r`` at
least as high); ``--rt-priority 0`` turns it off. Lockstep results do not depend on it (the
bag is the same bit for bit), only the speed does.

No ROS import: the scenario tool decides the priority before any node starts.
"""
from __future__ import annotations

import os
from pathlib import Path

#: what run_scenario.sh asks for when allowed (below the kernel's IRQ threads at 50)
DEFAULT_PRIORITY = 40
MAX_PRIORITY = 98


class SchedulingError(ValueError):
    """A real-time priority that was asked for and cannot be had."""


def _why(exc: OSError, priority: int) -> str:
    return (f'SCHED_FIFO priority {priority} not permitted ({exc.strerror or exc}): it needs root, '
            f'CAP_SYS_NICE or `ulimit -r {priority}`')


def fifo_refused(priority: int) -> str | None:
    """None if this process may use SCHED_FIFO at ``priority``, else why not (one line). Tries it
    on the calling thread and puts the thread back at once."""
    if not hasattr(os, 'sched_setscheduler'):
        return 'SCHED_FIFO is not available on this system'
    before = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return _why(exc, priority)
    os.sched_setscheduler(0, before[0], before[1])
    return None


def use_fifo(priority: int) -> int:
    """Every thread of this process on SCHED_FIFO at ``priority`` (threads started later inherit it
    from the thread that starts them); 0 leaves the scheduler alone. Returns the threads moved;
    raises SchedulingError (one line) when the system refuses."""
    if priority <= 0:
        return 0
    if not 1 <= priority <= MAX_PRIORITY:
        raise SchedulingError(f'sched_priority {priority} outside 1..{MAX_PRIORITY}')
    try:
        tids = [int(t.name) for t in Path('/proc/self/task').iterdir()]
    except OSError:
        tids = [0]
    moved = 0
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            moved += 1
        except ProcessLookupError:   # a thread that has ended meanwhile
            continue
        except OSError as exc:
            raise SchedulingError(_why(exc, priority)) from None
    return moved


def choose_priority(requested: int | None, realtime: bool) -> tuple[int, str | None]:
    """The priority a run's plant and controller get, and a note for the user (or None).

    ``requested`` None (the default) means ``DEFAULT_PRIORITY`` where the system allows it, else
    0; in real time the 0 comes with a note that says why and what it costs (a lockstep run's
    results never depend on scheduling, only its speed does, so it goes without a note). An
    explicit priority the system refuses is an error."""
    if requested is None:
        why = fifo_refused(DEFAULT_PRIORITY)
        if why is None:
            return DEFAULT_PRIORITY, None
        if not realtime:
            return 0, None
        return 0, f'real time at the normal scheduler: {why}; expect deadline misses on a busy machine'
    if requested < 0 or requested > MAX_PRIORITY:
        raise SchedulingError(f'--rt-priority {requested} outside 0..{MAX_PRIORITY}')
    if requested > 0:
        why = fifo_refused(requested)
        if why is not None:
            raise SchedulingError(why)
    return requested, None
