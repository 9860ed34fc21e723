"""The one main every node uses: init, build, spin, clean shutdown, exit code; signals set a stop
flag so a node can publish its last word and close its files."""
from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
import time
import traceback

import rclpy
from rclpy.node import Node
import rclpy.signals
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.executors import ExternalShutdownException

from quad_psmc.io.config import ConfigError


def make_executor():
    """EventsExecutor where available (several times less overhead per callback), else the default."""
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    except ImportError:  # pragma: no cover - older rclpy
        return rclpy.executors.SingleThreadedExecutor()


class FatalNodeError(RuntimeError):
    """Stops a node with a one-line message and a non-zero exit code."""

    def __init__(self, message: str, code: int = 1):
        super().__init__(message)
        self.code = code


_STOP = {'signal': None}


def _terminate(signum, frame):
    _STOP['signal'] = signal.Signals(signum).name


_PARENT_CHECK_S = 0.1            # the parent is looked up at most this often (a syscall per call)
_PARENT = {'pid': None, 'checked_at': -1.0}   # set when the node starts (a forked node too)


def _watch_parent() -> None:
    _PARENT['pid'] = os.getppid() if os.environ.get('QUAD_PSMC_EXIT_WITH_PARENT') else None


def stop_requested():
    """Why this node should stop: the signal (SIGINT/SIGTERM) that asked it to, or, under
    run_scenario.sh (QUAD_PSMC_EXIT_WITH_PARENT=1), 'parent exited' when the script that started
    it is gone (e.g. SIGKILLed: its clean-up never ran; noticed within 0.1 s); else None."""
    if _STOP['signal'] is None and _PARENT['pid'] is not None:
        now = time.monotonic()
        if now - _PARENT['checked_at'] >= _PARENT_CHECK_S:
            _PARENT['checked_at'] = now
            if os.getppid() != _PARENT['pid']:
                _STOP['signal'] = 'parent exited'
    return _STOP['signal']


def process_start_unix_s() -> float:
    """When this process started (unix s; a forked node: when it was forked), from /proc; where
    there is none, now."""
    try:
        with open('/proc/self/stat') as f:
            ticks = int(f.read().rsplit(')', 1)[1].split()[19])
        with open('/proc/uptime') as f:
            uptime = float(f.read().split()[0])
        return time.time() - uptime + ticks / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return time.time()


def report_fault(line: str) -> None:
    """Also write a node's last word to ``$QUAD_PSMC_FAULT_FILE`` (run_scenario.sh keeps it off
    the run folder, so the reason survives a full disk under the logs); best effort."""
    path = os.environ.get('QUAD_PSMC_FAULT_FILE')
    if path:
        try:
            with open(path, 'w') as f:
                f.write(line + '\n')
        except OSError:
            pass


def _say(line: str) -> None:
    report_fault(line)
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:   # stderr on a full disk
        pass


#: seconds rclpy's clean-up may take once a node has closed its files
CLEANUP_LIMIT_S = 10.0
#: seconds a node waits at exit for its readers to acknowledge what it published last
ACK_LIMIT_S = 3.0


def await_acks(node, limit_s: float = ACK_LIMIT_S) -> bool:
    """Until every matched reader has acknowledged every message the node published (RELIABLE
    topics), at most ``limit_s`` in all; True if all were. A DDS writer destroyed with samples
    not yet delivered loses them: a controller that exits on the run status as soon as it has
    sent the last command left that command out of the bag whenever the recorder was a moment
    behind (seen once the plant and the controller ran on SCHED_FIFO)."""
    deadline = time.monotonic() + limit_s
    ok = True
    for pub in list(node.publishers):
        rest = deadline - time.monotonic()
        try:
            ok = pub.wait_for_all_acked(Duration(nanoseconds=int(max(0.0, rest) * 1e9))) and ok
        except Exception:  # noqa: BLE001 - a publisher already gone has nothing left to deliver
            continue
    return ok


class SilNode(Node):
    """What ``run_node`` expects of a node (every node of the project is one).

    Attributes: ``done`` (True: the node has finished and ``run`` returns), ``exit_code`` (the
    process's exit status), ``delivered`` (True: the node knows its readers have its last
    messages, e.g. from the recorder's end-of-run word, so it need not wait for their
    acknowledgements). Methods: ``run(executor)`` spins until done or stopped (a node with a
    loop of its own overrides it); ``close()`` writes the node's files and last words at exit.
    """

    done = False
    exit_code = 0
    delivered = False

    def run(self, executor) -> None:
        while rclpy.ok() and not self.done and not stop_requested():
            executor.spin_once(timeout_sec=0.1)

    def close(self) -> None:
        """Nothing to close by default."""


class FinishingNode(SilNode):
    """A node that leaves when the run is over (its ``exit_on_finish`` parameter) and knows from the
    recorder's end-of-run word (``self.run_end``, a ``ros.graph.RunEnd``) that its messages are in
    the bag."""

    @property
    def done(self) -> bool:
        """The node main's loop ends here (``exit_on_finish``)."""
        return self.run_end.over and self.get_parameter('exit_on_finish').value

    @property
    def delivered(self) -> bool:
        """Everything published is recorded: the node main skips the acknowledgement wait."""
        return self.run_end.recorded


def _exit_after_hung_cleanup(prog: str, code: int) -> None:
    print(f'{prog}: note: rclpy clean-up hung for {CLEANUP_LIMIT_S:.0f} s after the node closed its files; '
          f'exiting with status {code}', file=sys.stderr, flush=True)
    os._exit(code)


def run_node(factory, prog: str, args=None) -> int:
    """The five-line main of every node: init, build, spin, clean shutdown, exit code.

    Configuration errors (bad parameters, files, modes) become one line on stderr and exit
    code 2; faults during the run (FatalNodeError) exit with their code; anything else is a bug:
    one line (the traceback with QUAD_PSMC_DEBUG=1) and exit code 70. SIGINT and SIGTERM raise
    KeyboardInterrupt in the node's own code (rclpy's handler would shut the context down first),
    so a node can still publish its last word and close its files.
    """
    profile_dir = os.environ.get('QUAD_PSMC_PROFILE_DIR')
    if profile_dir:   # a cProfile of the whole node, written at exit (tools/benchmark.py --profile)
        import cProfile
        # the main thread's CPU time, not the wall clock: on a shared machine a profile in wall
        # time charges a call for every moment its process waited for a core
        profiler = cProfile.Profile(time.thread_time)
        profiler.enable()
        try:
            return _run_node(factory, prog, args)
        finally:
            profiler.disable()
            os.makedirs(profile_dir, exist_ok=True)
            profiler.dump_stats(os.path.join(profile_dir, f'{prog}.prof'))
    return _run_node(factory, prog, args)


def _run_node(factory, prog: str, args=None) -> int:
    # SIGUSR1 prints every thread's Python stack to stderr (run_scenario.sh's watchdog sends it to
    # a node it finds unresponsive before stopping the run, so the node's log shows where it hung)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    _watch_parent()
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    # explicitly: a node started in the background of a script inherits SIGINT ignored
    signal.signal(signal.SIGINT, _terminate)
    signal.signal(signal.SIGTERM, _terminate)
    node = executor = None
    code = 0
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        node.run(executor)
        code = node.exit_code
    except (ConfigError, ValueError, ParameterException, InvalidParameterTypeException) as exc:
        _say(f'{prog}: error: {exc}')
        code = 2
    except FatalNodeError as exc:
        _say(f'{prog}: error: {exc}')
        code = exc.code
    except (KeyboardInterrupt, ExternalShutdownException):
        code = node.exit_code if node is not None else 0
    except Exception as exc:  # a bug: one line by default, the traceback with QUAD_PSMC_DEBUG=1
        if os.environ.get('QUAD_PSMC_DEBUG'):
            traceback.print_exc()
        _say(f'{prog}: internal error: {type(exc).__name__}: {exc} (QUAD_PSMC_DEBUG=1 shows the traceback)')
        code = 70
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # a second Ctrl-C must not cut the clean-up short
        t0 = time.monotonic()
        if executor is not None:   # explicitly: left to the interpreter's exit, its teardown can stall
            if node is not None:
                try:
                    executor.remove_node(node)
                except Exception:  # noqa: BLE001 - already gone: nothing to release
                    pass
            executor.shutdown(timeout_sec=2.0)
        if node is not None:
            node.close()      # the node's files and last words first: nothing below may lose them
            if not node.delivered:
                await_acks(node)  # and its last messages delivered before its writers go
            # rclpy's destroy_node was seen to spin for ever (destroy_when_not_in_use) after the
            # recorder had closed its bag. Past CLEANUP_LIMIT_S a timer ends the process with its
            # code; that timer needs the GIL, which the spinning call was seen to hold, so the
            # faulthandler's watchdog (a C thread, no GIL) prints every stack and exits with
            # status 1 two seconds later
            guard = threading.Timer(CLEANUP_LIMIT_S, _exit_after_hung_cleanup, args=(prog, code))
            guard.daemon = True
            guard.start()
            faulthandler.dump_traceback_later(CLEANUP_LIMIT_S + 2.0, exit=True)
            try:
                node.destroy_node()
            finally:
                faulthandler.cancel_dump_traceback_later()
                guard.cancel()
        rclpy.try_shutdown()
        if node is not None and time.monotonic() - t0 > 1.0:   # diagnosing a slow exit (watchdog)
            print(f'{prog}: note: clean-up (close, destroy, rclpy shutdown) took {time.monotonic() - t0:.1f} s',
                  file=sys.stderr)
    return code
