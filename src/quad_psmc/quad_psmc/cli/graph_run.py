"""Start, watch and stop the node graph of one run: no launch file, no shell in between.

Each node is its own process, as with ``ros2 run``: forked from this one once it has imported
what the nodes need (rclpy, numpy, the package), so that the interpreter start and the imports
are paid once per run instead of once per node on a machine of few cores. A forked node runs the
same ``main()`` as ``python -m quad_psmc.nodes.<node>_node``; its process name (``comm``) is the
node's, its pid is in ``OUT/logs/<node>.pid`` and its output in ``OUT/logs/<node>.log``.

Every process started here is stopped on exit, on SIGINT/SIGTERM (``Interrupted``) or when a node
fails (the reason names it). The watchdogs: a node stopped (SIGSTOP) for ``GRAPH_WATCHDOG_S``
seconds, a plant whose heartbeat file is older than ``GRAPH_HEARTBEAT_S`` (``GRAPH_EXIT_S`` once
the run has ended). A plant that has closed its files (heartbeat 'closed') and lingers in rclpy's
clean-up for ``GRAPH_CLOSED_S`` once the bag is closed is killed, and the run counts. Each run
claims its own ROS_DOMAIN_ID (1..100) unless one is set.
"""
from __future__ import annotations

import ctypes
import importlib
import inspect
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

from quad_psmc.cli.progress import watch
from quad_psmc.core import native_rk4
from quad_psmc.io.config import ConfigError, read_yaml
from quad_psmc.ros.typesupport import load_type_supports

DOMAIN_DIR = Path(tempfile.gettempdir()) / 'quad_psmc-domains'
WATCHDOG_S = float(os.environ.get('GRAPH_WATCHDOG_S', 2))    # a SIGSTOPped node is found within this
HEARTBEAT_S = float(os.environ.get('GRAPH_HEARTBEAT_S', 5))  # a hung plant is found within this
EXIT_S = float(os.environ.get('GRAPH_EXIT_S', 20))           # a plant whose run has ended may take this
CLOSED_S = float(os.environ.get('GRAPH_CLOSED_S', 2))        # a plant whose files are closed, bag closed
POLL_S = 0.01           # how often the runner looks for exited nodes and the closed bag
WATCH_S = 0.1           # ... and for stopped nodes and the plant's heartbeat


class GraphError(RuntimeError):
    """The graph could not be started (no free domain, a node that cannot be forked)."""


class Interrupted(Exception):
    """SIGINT or SIGTERM reached the runner: the graph is stopped, the exit status is 130."""


def _interrupt(signum, frame):
    raise Interrupted(signal.Signals(signum).name)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False
    except PermissionError:
        return True


def claim_domain() -> tuple[int, Path | None]:
    """A free ROS_DOMAIN_ID in 1..100 and its lock folder (removed by ``release``), or the one
    set in the environment (no lock). A lock whose owner is gone is stale and taken over."""
    if os.environ.get('ROS_DOMAIN_ID'):
        return int(os.environ['ROS_DOMAIN_ID']), None
    DOMAIN_DIR.mkdir(parents=True, exist_ok=True)
    start = os.getpid() % 100
    for i in range(100):
        domain = (start + i) % 100 + 1
        lock = DOMAIN_DIR / str(domain)
        for attempt in range(2):
            try:
                lock.mkdir()
            except FileExistsError:
                if attempt == 0 and _stale(lock):
                    shutil.rmtree(lock, ignore_errors=True)
                    continue
                break
            (lock / 'pid').write_text(f'{os.getpid()}\n')
            return domain, lock
    raise GraphError(f'no free ROS_DOMAIN_ID in 1..100 (see {DOMAIN_DIR})')


def _stale(lock: Path) -> bool:
    try:
        return not _alive(int((lock / 'pid').read_text()))
    except (OSError, ValueError):   # no pid yet: stale only if its owner never wrote one
        try:
            return time.time() - lock.stat().st_mtime > 5.0
        except OSError:
            return True


def _set_process_name(name: str) -> None:
    """``comm`` (ps, top, pgrep) of this process: the node's name (Linux; elsewhere nothing)."""
    try:
        ctypes.CDLL(None).prctl(15, name.encode()[:15], 0, 0, 0)   # PR_SET_NAME
    except (OSError, AttributeError):
        pass


def preload(nodes, mode: str | None = None, gain_files=()) -> None:
    """Import every node's module here, before the nodes are forked (they share the imports), the
    module of the control law ``mode`` (CasADi for an MPC law) and the messages' type supports,
    and parse the YAML files ``gain_files`` (the nodes find them parsed: io/config.py)."""
    for node in nodes:
        importlib.import_module(f'quad_psmc.nodes.{node}_node')
    load_type_supports()
    if 'plant' in nodes:   # its compiled RK4, built or found in the cache once, not in the node
        native_rk4.load()
    if 'wind' in nodes:
        importlib.import_module('scipy.linalg')   # the gust model's (core/wind/dryden.py imports it late)
    if 'recorder' in nodes:   # the bag writer's message definitions and type hashes (io/msgdefs.py)
        from quad_psmc.io import msgdefs   # only when a recorder is in the graph
        msgdefs.shared()
    if mode is not None:
        from quad_psmc.controllers import ModeUnavailable, controller_class   # only when a mode is given
        try:
            controller_class(mode)
        except ModeUnavailable:   # the controller node says why, in its log and the run's status
            pass
    for gains in gain_files:   # parsed here once: the controller reads them once per mode
        try:
            read_yaml(gains)
        except ConfigError:    # the node that reads it says what is wrong
            pass
    # rclpy's logger finds its caller's file with inspect, whose first call maps every loaded
    # module to its file (about 35 ms here): done once here, every node inherits the map
    inspect.getframeinfo(sys._getframe())


def _node_child(node: str, args: list[str], log: Path, fault_file: str | None) -> None:
    """In the forked child: the node's output to its log, its own signals, its main; never returns."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)     # the node main sets its own
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.close(null)
        if fault_file:
            os.environ['QUAD_PSMC_FAULT_FILE'] = fault_file
        _set_process_name(node)
        sys.argv = [node, *args]
        importlib.import_module(f'quad_psmc.nodes.{node}_node').main()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # noqa: BLE001 - whatever happens, the child must not return into the runner
        traceback.print_exc()
        code = 70
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)


class Graph:
    """The processes of one run: ``start``, then ``wait`` (0: the run ended well), always ``stop``.

    ``say`` prints a line for the user (the caller's progress line is closed first)."""

    def __init__(self, out: Path, params: list[str], say=None):
        self.out = Path(out)
        self.params = list(params)           # NODE:NAME:=VALUE overrides
        self.say = say or (lambda line: print(line, file=sys.stderr, flush=True))
        self.pids: dict[str, int] = {}
        self.codes: dict[str, int] = {}      # exit status of the nodes gone (128 + N: signal N)
        self.killed = False                  # a node died by a signal: its DDS shared memory is left
        self.lock: Path | None = None
        self.domain: int | None = None
        self.fault_dir: str | None = None
        self._log_size = -1                  # of the recorder's log, when last read

    # -- start -----------------------------------------------------------------------------------
    def start(self, nodes) -> None:
        """Claim a domain and fork every node with its parameter file (``OUT/params``)."""
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')   # DDS never leaves this machine
        self.domain, self.lock = claim_domain()
        os.environ['ROS_DOMAIN_ID'] = str(self.domain)
        (self.out / 'logs' / 'ros_domain_id').write_text(f'{self.domain}\n')
        os.environ['QUAD_PSMC_EXIT_WITH_PARENT'] = '1'   # nodes stop by themselves if this process dies
        # each node's last word in memory (/dev/shm) if possible: a full disk under the run folder
        # must not hide why it failed
        shm = '/dev/shm' if os.path.isdir('/dev/shm') else None
        try:
            self.fault_dir = tempfile.mkdtemp(prefix='quad_psmc-run.', dir=shm)
        except OSError:
            self.fault_dir = None
        sys.stdout.flush()
        sys.stderr.flush()
        for node in nodes:
            extra = []
            for p in self.params:
                if p.split(':', 1)[0] == node:
                    extra += ['-p', p.split(':', 1)[1]]
            args = ['--ros-args', '--params-file', str(self.out / 'params' / f'{node}.yaml'),
                    '-r', f'__node:={node}', *extra]
            fault = os.path.join(self.fault_dir, f'{node}.fault') if self.fault_dir else None
            pid = os.fork()
            if pid == 0:
                _node_child(node, args, self.out / 'logs' / f'{node}.log', fault)
            self.pids[node] = pid
            try:
                (self.out / 'logs' / f'{node}.pid').write_text(f'{pid}\n')
            except OSError:
                pass

    # -- watch -----------------------------------------------------------------------------------
    def _reap(self) -> list[str]:
        """Collect the nodes that exited since the last call; their names."""
        gone = []
        for node, pid in self.pids.items():
            if node in self.codes:
                continue
            try:
                done, status = os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                done, status = pid, 0
            if done:
                code = os.waitstatus_to_exitcode(status)
                code = 128 - code if code < 0 else code
                self.codes[node] = code
                self.killed = self.killed or code >= 128
                gone.append(node)
        return gone

    def reason(self, node: str, pattern: str | None = None) -> str:
        """Why ``node`` stopped: its fault file (written even when the run folder's disk is full),
        else the first log line containing ``pattern``, else the log's last line."""
        lines = []
        if self.fault_dir:
            try:
                lines = Path(self.fault_dir, f'{node}.fault').read_text().splitlines()
            except OSError:
                pass
        if not lines:
            try:
                log = (self.out / 'logs' / f'{node}.log').read_text(errors='replace').splitlines()
            except OSError:
                log = []
            hits = [ln for ln in log if pattern and pattern in ln]
            lines = hits[:1] or log[-1:]
        return lines[0] if lines else '(no log: is the disk of the run folder full?)'

    def _stopped_node(self, since: dict) -> str | None:
        """A node that has been stopped (state T) for WATCHDOG_S, or None."""
        now = time.monotonic()
        for node, pid in self.pids.items():
            if node in self.codes:
                continue
            try:
                stat = Path(f'/proc/{pid}/stat').read_text()
                state = stat[stat.rindex(')') + 2]
            except (OSError, ValueError, IndexError):
                state = ''
            if state == 'T':
                since.setdefault(node, now)
                if now - since[node] >= WATCHDOG_S:
                    return node
            else:
                since.pop(node, None)
        return None

    def _heartbeat(self) -> tuple[float, float, str]:
        """(seconds since the plant's heartbeat file was written, the limit for it now, the state
        it wrote: 'running', 'ended' once its run is over, 'closed' once its files are closed)."""
        hb = self.out / 'logs' / 'plant.heartbeat'
        try:
            age = time.time() - hb.stat().st_mtime
            fields = hb.read_text().split()
        except OSError:
            return 0.0, HEARTBEAT_S, 'running'
        state = fields[4] if len(fields) > 4 else 'running'
        # once the run has ended the plant only lingers and exits: slow on a loaded machine, not hung
        return age, EXIT_S if state in ('ended', 'closed') else HEARTBEAT_S, state

    def _stop_lingering_plant(self, age: float) -> bool:
        """A plant whose files are closed (heartbeat 'closed'), past ``CLOSED_S``, once the recorder
        has closed the bag (or none runs): all the run holds is on disk, and the plant is only in
        rclpy's clean-up, which was seen to hang. It is killed and the run counts (True)."""
        rec = self.codes.get('recorder')
        if age < CLOSED_S or not (rec == 0 or 'recorder' not in self.pids):
            return False
        self._signal('plant', signal.SIGUSR1)   # its Python stacks into its log: where it was
        time.sleep(0.2)
        self._signal('plant', signal.SIGKILL)
        self._wait_exit('plant', 5.0)
        self.killed = True   # its DDS shared memory is left: stop() cleans it
        self.say(f'run_scenario: note: the plant closed its files and the bag is closed, but its rclpy '
                 f'clean-up did not end in {age:.0f} s; stopped it (the run is complete)')
        return True

    def bag_closed(self) -> bool:
        """Whether the recorder has said that it closed its bag (its log's ``bag closed:`` line,
        written only when the bag was closed without an error)."""
        log = self.out / 'logs' / 'recorder.log'
        try:
            size = log.stat().st_size
            if size == self._log_size:
                return False
            self._log_size = size
            return 'bag closed: ' in log.read_text(errors='replace')
        except OSError:
            return False

    def wait(self, on_bag_closed=None) -> int:
        """Until the plant and the recorder have finished (0); 1 once a node fails first.
        ``on_bag_closed()`` is called once as soon as the recorder has closed its bag."""
        since: dict[str, float] = {}
        self._log_size = -1
        checked = 0.0
        while True:
            if on_bag_closed is not None and self.bag_closed():
                on_bag_closed()
                on_bag_closed = None
            for node in self._reap():
                code = self.codes[node]
                if node not in ('plant', 'recorder') and code != 0 and 'plant' not in self.codes:
                    # a helper node exits 0 only once the run has ended
                    self.say(f"run_scenario: node '{node}' exited with status {code} during the run: "
                             f'{self.reason(node)}')
                    return 1
            plant, rec = self.codes.get('plant'), self.codes.get('recorder')
            if plant not in (None, 0):
                self.say(f"run_scenario: plant failed (status {plant}): {self.reason('plant', 'error')}")
                self._wait_exit('recorder', 5.0)     # the recorder closes the bag with the fault in it
                return 1
            if rec not in (None, 0):
                why = self.reason('recorder', 'error')
                if rec >= 128:
                    why = (f'killed by signal {rec - 128}; the bag is unclosed: its intact chunks are readable, '
                           f'`ros2 run quad_psmc bag-recover {self.out}/bag` closes it')
                self.say(f'run_scenario: recorder failed (status {rec}): {why}')
                return 1
            if plant == 0 and (rec == 0 or 'recorder' not in self.pids):
                return 0
            time.sleep(POLL_S)
            now = time.monotonic()
            if now - checked < WATCH_S:
                continue
            checked = now
            stopped = self._stopped_node(since)
            if stopped:
                self.say(f"run_scenario: node '{stopped}' is stopped (SIGSTOP?) for {WATCHDOG_S:g} s; "
                         'stopping the run')
                return 1
            if plant is None:
                age, limit, state = self._heartbeat()
                if state == 'closed' and self._stop_lingering_plant(age):
                    return 0
                if age >= limit:
                    self.say(f'run_scenario: plant unresponsive (no heartbeat for {age:.0f} s); stopping the run')
                    os.kill(self.pids['plant'], signal.SIGUSR1)   # its Python stacks into its log
                    time.sleep(0.3)
                    return 1

    # -- stop ------------------------------------------------------------------------------------
    def _wait_exit(self, node: str, seconds: float) -> bool:
        """True once ``node`` is gone (or was never started), waiting at most ``seconds``."""
        if node not in self.pids:
            return True
        deadline = time.monotonic() + seconds
        while node not in self.codes and time.monotonic() < deadline:
            self._reap()
            if node not in self.codes:
                time.sleep(POLL_S)
        return node in self.codes

    def _signal(self, node: str, sig: int) -> None:
        if node in self.pids and node not in self.codes:
            try:
                os.kill(self.pids[node], sig)
            except ProcessLookupError:
                pass

    def stop(self) -> None:
        """Stop every node still running (the plant first: it publishes why the run ended and the
        recorder then closes its bag), escalating to SIGTERM and SIGKILL; release the domain."""
        self._reap()
        for node in self.pids:
            self._signal(node, signal.SIGCONT)    # a SIGSTOPped node
        if not self._wait_exit('plant', 0.0):
            self._signal('plant', signal.SIGINT)
            self._wait_exit('plant', 5.0)
        self._wait_exit('recorder', 3.0)
        for node in self.pids:
            self._signal(node, signal.SIGINT)
        for node in self.pids:
            if self._wait_exit(node, 5.0):
                continue
            self._signal(node, signal.SIGTERM)
            if not self._wait_exit(node, 2.0):
                self._signal(node, signal.SIGKILL)
                self._wait_exit(node, 5.0)
                self.killed = True
                self.say(f'run_scenario: {node} did not stop; killed')
        if self.killed and shutil.which('fastdds'):   # a killed participant leaves shared memory behind
            subprocess.run(['fastdds', 'shm', 'clean'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           check=False)
        self.release()

    def release(self) -> None:
        if self.lock is not None:
            shutil.rmtree(self.lock, ignore_errors=True)
            self.lock = None
        if self.fault_dir is not None:
            shutil.rmtree(self.fault_dir, ignore_errors=True)
            self.fault_dir = None


class ProgressLine:
    """The run's progress line on stderr, in a thread that follows the plant's heartbeat
    (``cli.progress.watch``): live on a terminal, a line every 10 s otherwise."""

    def __init__(self, heartbeat: Path, label: str):
        self._stop = threading.Event()
        self._thread = threading.Thread(target=watch, args=(heartbeat,), daemon=True, kwargs={
            'label': label, 'stop': self._stop.is_set, 'sleep': self._stop.wait, 'stream': sys.stderr})
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
