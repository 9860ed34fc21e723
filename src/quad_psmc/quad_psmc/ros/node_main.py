"""The one main every node uses: init, build, spin, clean shutdown, exit code; signals set a stop
flag so a node can publish its last word and close its files."""
from __future__ import annotations

import os
import signal
import sys
import traceback

import rclpy
import rclpy.signals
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


_PARENT = os.getppid() if os.environ.get('QUAD_PSMC_EXIT_WITH_PARENT') else None


def stop_requested():
    """Why this node should stop: the signal (SIGINT/SIGTERM) that asked it to, or, under
    run_scenario.sh (QUAD_PSMC_EXIT_WITH_PARENT=1), 'parent exited' when the script that started
    it is gone (e.g. SIGKILLed: its clean-up never ran); else None."""
    if _STOP['signal'] is None and _PARENT is not None and os.getppid() != _PARENT:
        _STOP['signal'] = 'parent exited'
    return _STOP['signal']


def run_node(factory, prog: str, args=None) -> int:
    """The five-line main of every node: init, build, spin, clean shutdown, exit code.

    Configuration errors (bad parameters, files, modes) become one line on stderr and exit
    code 2; faults during the run (FatalNodeError) exit with their code; anything else is a bug:
    one line (the traceback with QUAD_PSMC_DEBUG=1) and exit code 70. SIGINT and SIGTERM raise
    KeyboardInterrupt in the node's own code (rclpy's handler would shut the context down first),
    so a node can still publish its last word and close its files.
    """
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    # explicitly: a node started in the background of a script inherits SIGINT ignored
    signal.signal(signal.SIGINT, _terminate)
    signal.signal(signal.SIGTERM, _terminate)
    node = None
    code = 0
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        if hasattr(node, 'run'):
            node.run(executor)
        else:
            while rclpy.ok() and not getattr(node, 'done', False) and not stop_requested():
                executor.spin_once(timeout_sec=0.1)
        code = getattr(node, 'exit_code', 0)
    except (ConfigError, ValueError, ParameterException, InvalidParameterTypeException) as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        code = 2
    except FatalNodeError as exc:
        print(f'{prog}: error: {exc}', file=sys.stderr)
        code = exc.code
    except (KeyboardInterrupt, ExternalShutdownException):
        code = getattr(node, 'exit_code', 0) if node is not None else 0
    except Exception as exc:  # a bug: one line by default, the traceback with QUAD_PSMC_DEBUG=1
        if os.environ.get('QUAD_PSMC_DEBUG'):
            traceback.print_exc()
        print(f'{prog}: internal error: {type(exc).__name__}: {exc} (QUAD_PSMC_DEBUG=1 shows the traceback)',
              file=sys.stderr)
        code = 70
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # a second Ctrl-C must not cut the clean-up short
        if node is not None:
            if hasattr(node, 'close'):
                node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
