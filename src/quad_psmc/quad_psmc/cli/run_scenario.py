"""``python -m quad_psmc.cli.run_scenario SCENARIO MODE [...]`` (``ros2 run quad_psmc run-scenario``,
``scripts/run_scenario.sh``): one scenario in the ROS 2 node graph, then its bag analysed.

One process does it all: it writes the nodes' parameter files, claims a ROS_DOMAIN_ID, forks the
nodes (``cli/graph_run.py``), follows the run with a progress line, stops every node, and
analyses the bag in process (``analyze BAG --json DIR/metrics.json``). ``--help`` lists the
modes, scenarios and gain sets of this build.
"""
from __future__ import annotations

import json
import os
import signal
import sys
import textwrap
import threading
import time
from pathlib import Path

from quad_psmc.cli.graph_run import Graph, GraphError, Interrupted, ProgressLine, preload
from quad_psmc.cli.registry import gain_sets, modes
from quad_psmc.io.config import ConfigError, config_dir, load_params_file
from quad_psmc.io.realism import profile_names
from quad_psmc.io.scenario import load_scenario, prepare, scenario_names
from quad_psmc.ros.scheduling import DEFAULT_PRIORITY, SchedulingError, choose_priority

PROG = 'run_scenario'
#: the nodes a run may have (``--param NODE:...``; ``live`` only with ``--live``)
GRAPH_NODES = ('plant', 'trajectory', 'controller', 'recorder', 'wind', 'estimator', 'live')
LIVE_PORT = 8765


def _wrap(words: list[str], indent: str) -> str:
    return textwrap.fill(', '.join(words), 96, initial_indent=indent, subsequent_indent=indent)


def _gain_line(gains: list[str]) -> str:
    text = f"{', '.join(gains)}, or a path to a gain-set YAML (default: tuned)"
    return textwrap.fill(text, 96, initial_indent='  --gain-set SET    ', subsequent_indent=' ' * 20)


def usage() -> str:
    """The help text, with the modes, scenarios and gain sets read from the registries."""
    try:
        scen, gains, profiles = scenario_names(), gain_sets(), profile_names()
    except ConfigError as exc:
        scen = gains = profiles = [f'(cannot list: {exc})']
    return f"""Run one scenario in the ROS 2 node graph (no launch files) and analyse its bag.

usage: scripts/run_scenario.sh SCENARIO MODE [--seed N] [--out DIR] [--realtime] [--rt-priority N]
                               [--gain-set SET] [--realism PROFILE] [--param NODE:NAME:=VALUE ...]
                               [--bags DIR] [--live [PORT]]

  SCENARIO          a name from config/scenarios/ or a path to a .yaml; shipped:
{_wrap(scen, ' ' * 22)}
  MODE              the controller: {', '.join(modes())}
  --seed N          the seed of the wind, the uncertainty and the sensor noise (default: the
                    scenario's)
  --out DIR         where the run goes (default: BAGS/<scenario>-<mode>-<seed>)
  --bags DIR        BAGS above (default: ./bags; run_scenario.sh: the workspace's bags/)
  --realtime        the plant on a 100 Hz wall clock instead of lockstep
  --rt-priority N   SCHED_FIFO priority of the plant and the controller, 0: the normal scheduler
                    (default: {DEFAULT_PRIORITY} where the system allows it (root, CAP_SYS_NICE,
                    ulimit -r), else 0, with a note in real time; lockstep results never depend
                    on it, only their speed)
{_gain_line(gains)}
  --realism PROFILE actuators, sensors and estimator (docs/realism.md): {', '.join(profiles)},
                    or a path to a profile YAML (default: the scenario's, else ideal)
  --param NODE:NAME:=VALUE
                    one ROS parameter of one node, e.g. --param controller:dsmc.saturate:=true
                    (NODE: {', '.join(GRAPH_NODES)})
  --live [PORT]     also serve the run to Foxglove on ws://127.0.0.1:PORT (default {LIVE_PORT}) from a
                    node that only reads what is published (layout: config/foxglove/quad_psmc.json)
  -h, --help        this text

Leaves DIR/bag/ (rosbag2, MCAP), DIR/metrics.json, DIR/params/ (the exact node parameters),
DIR/logs/ (one log and pid file per node) and DIR/scenario.yaml. Every process started here is
stopped on exit, Ctrl-C (exit 130) or a failing node (exit 1, naming it). Progress (simulated
time, real-time factor, ETA) is one live line on a terminal, else a line every 10 s
(QUAD_PSMC_PROGRESS=0: none).
"""


class UsageError(ValueError):
    """A bad command line: one line on stderr, exit status 2."""


def _value(argv: list[str], i: int) -> str:
    if i + 1 >= len(argv):
        raise UsageError(f'{argv[i]} needs a value')
    return argv[i + 1]


def parse_args(argv: list[str]) -> dict:
    """The options of a command line (as run_scenario.sh always took them); UsageError if bad."""
    opts = {'scenario': None, 'mode': None, 'seed': None, 'out': None, 'bags': 'bags', 'realtime': False,
            'rt_priority': None, 'gain_set': None, 'params': [], 'help': False, 'live': None, 'realism': None}
    flags = {'--seed': 'seed', '--out': 'out', '--bags': 'bags', '--rt-priority': 'rt_priority',
             '--gain-set': 'gain_set', '--realism': 'realism'}
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in flags:
            opts[flags[a]] = _value(argv, i)
            i += 2
            continue
        if a == '--param':
            p = _value(argv, i)
            node, _, rest = p.partition(':')
            if node not in GRAPH_NODES or ':=' not in rest:
                raise UsageError(f"--param needs NODE:NAME:=VALUE with NODE one of {', '.join(GRAPH_NODES)}")
            opts['params'].append(p)
            i += 2
            continue
        if a == '--live':     # an optional port: the next argument when it is a number
            port = argv[i + 1] if i + 1 < len(argv) and argv[i + 1].isdigit() else None
            opts['live'] = int(port) if port is not None else LIVE_PORT
            if opts['live'] > 65535:
                raise UsageError('--live PORT must be 0..65535')
            i += 2 if port is not None else 1
            continue
        if a in ('-h', '--help'):
            opts['help'] = True
        elif a == '--realtime':
            opts['realtime'] = True
        elif a.startswith('-'):
            raise UsageError(f"unknown option '{a}'")
        elif opts['scenario'] is None:
            opts['scenario'] = a
        elif opts['mode'] is None:
            opts['mode'] = a
        else:
            raise UsageError(f"unexpected argument '{a}'")
        i += 1
    for key, what in (('seed', 'a non-negative integer'), ('rt_priority', 'an integer 0..98')):
        if opts[key] is not None:
            if not opts[key].isdigit():
                raise UsageError(f"--{key.replace('_', '-')} must be {what}")
            opts[key] = int(opts[key])
    if not opts['help'] and (opts['scenario'] is None or opts['mode'] is None):
        raise UsageError('SCENARIO and MODE are needed')
    return opts


def _prepare(opts: dict) -> tuple[Path, str, list[str]]:
    """The run folder, its label and the nodes to start, with their parameter files written."""
    name = Path(opts['scenario']).name.removesuffix('.yaml')
    out = Path(opts['out'] or Path(opts['bags']) / f"{name}-{opts['mode']}-{opts['seed'] or 0}")
    (out / 'logs').mkdir(parents=True, exist_ok=True)
    out = out.resolve()
    for f in [*(out / 'logs').iterdir(), out / 'metrics.json']:   # a previous run's logs and metrics
        if f.is_file():
            f.unlink()
    s = load_scenario(opts['scenario'])
    prio, note = choose_priority(opts['rt_priority'], opts['realtime'])
    if note:
        print(f'note: {note}', file=sys.stderr)
    nodes = prepare(s, opts['mode'], out, opts['seed'], opts['realtime'], gain_set=opts['gain_set'],
                    sched_priority=prio, realism=opts['realism'])
    if opts['live'] is not None:    # the live view: a reader beside the recorder, never waited for
        (out / 'params' / 'live.yaml').write_text(f"/**:\n  ros__parameters:\n    port: {opts['live']}\n")
        nodes = [*nodes, 'live']
    return out, f"{name}/{opts['mode']}", nodes


def _config_files(out: Path) -> list[Path]:
    """The YAML files the nodes read at start: Table 1 and every shipped gain set, and a gain-set
    file the controller's parameters name."""
    files = [config_dir() / 'quadrotor.yaml', *sorted((config_dir() / 'controllers').glob('*.yaml'))]
    try:
        gs = str(load_params_file(out / 'params' / 'controller.yaml').get('gain_set', ''))
    except ConfigError:
        gs = ''
    if gs.endswith(('.yaml', '.yml')):
        files.append(Path(gs))
    return files


def fly(out: Path, label: str, nodes: list[str], params: list[str], progress: bool = True,
        times: dict | None = None) -> int:
    """Start the graph, follow it to its end, analyse the bag of a run that ended well (while the
    nodes not yet gone leave) and stop every node: 0 when all went well, 1 when a node failed or
    the bag cannot be analysed, 130 when interrupted (SIGINT, SIGTERM). ``times`` gets when the
    run's phases ended."""
    times = {} if times is None else times
    line = None

    def say(text):
        if line is not None:
            line.close()
        print(text, file=sys.stderr, flush=True)

    graph = Graph(out, params, say)
    status = 1
    signal.signal(signal.SIGINT, _raise_interrupted)
    signal.signal(signal.SIGTERM, _raise_interrupted)
    try:
        graph.start(nodes)
        if progress:
            line = ProgressLine(out / 'logs' / 'plant.heartbeat', label)
        analysis = BagAnalysis(out)
        analysis.prepare()       # the analyser's imports, while the nodes start
        status = graph.wait(on_bag_closed=analysis.start)   # analysed while the nodes leave
        times['stopped'] = time.time()    # the plant and the recorder are gone
        if status == 0:
            if line is not None:
                line.close()
            status = analysis.finish()
            times['analysed'] = time.time()
    except Interrupted:
        say('run_scenario: interrupted; stopping the graph')
        status = 130
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)    # the clean-up runs to its end
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if line is not None:
            line.close()
        graph.stop()
    return status


def _raise_interrupted(signum, frame):
    raise Interrupted(signal.Signals(signum).name)


class BagAnalysis:
    """The run's metrics from its bag, in a thread of this process started (``start``) as soon as
    the recorder has closed the bag, while the nodes leave; ``finish`` waits for it (starting it
    if it was not), writes ``OUT/metrics.json`` and returns the analyser's status (0, or 1 with
    its one-line error printed): what ``analyze BAG --json OUT/metrics.json`` does."""

    def __init__(self, out: Path):
        self.out = out
        self.runs, self.failed = [], 0
        self.thread: threading.Thread | None = None
        self._imported: threading.Thread | None = None

    @staticmethod
    def _import() -> None:
        # the nodes never need the analyser: its imports (about 0.1 s) overlap their start
        import quad_psmc.cli.analyze  # noqa: F401 - only when the nodes are forked

    def prepare(self) -> None:
        """Import the analyser in a thread (called once the nodes are forked)."""
        if self._imported is None:
            self._imported = threading.Thread(target=self._import, daemon=True)
            self._imported.start()

    def _run(self) -> None:
        self.prepare()
        self._imported.join()
        from quad_psmc.cli import analyze  # only when the run is over (imported by prepare)
        self.runs, self.failed = analyze.load([self.out / 'bag'], None)

    def start(self) -> None:
        if self.thread is None:
            self.thread = threading.Thread(target=self._run, daemon=True)
            self.thread.start()

    def finish(self) -> int:
        self.start()
        self.thread.join()
        if self.failed or not self.runs:
            return 1
        try:
            from quad_psmc.analysis.analyze import json_text  # only when the run is over (imported by then)
            (self.out / 'metrics.json').write_text(json_text([r.metrics for r in self.runs]))
        except OSError as exc:
            print(f'analyze: error: cannot write output: {exc}', file=sys.stderr)
            return 1
        return 0


def main(argv=None) -> int:
    times = {'start': time.time()}
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        opts = parse_args(argv)
    except UsageError as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        print(usage(), file=sys.stderr)
        return 2
    if opts['help']:
        print(usage())
        return 0
    try:
        out, label, nodes = _prepare(opts)
        preload(nodes, opts['mode'], _config_files(out))
    except (ConfigError, SchedulingError, OSError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    times['forking'] = time.time()
    try:
        status = fly(out, label, nodes, opts['params'], os.environ.get('QUAD_PSMC_PROGRESS', '1') != '0', times)
    except GraphError as exc:
        print(f'{PROG}: {exc}', file=sys.stderr)
        return 1
    times['exiting'] = time.time()
    _write_times(out, times)
    return status


def cli() -> None:
    """``main`` as a command: its exit status without the interpreter's teardown of every module
    loaded for the nodes (rclpy, SciPy, CasADi), which took longer than the analysis."""
    status = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)


def _write_times(out: Path, times: dict) -> None:
    """``OUT/logs/phases.json``: when (unix s) this run started, forked its nodes, had its plant and
    recorder gone, had its bag analysed and had every node stopped (the plant's metrics add the
    first and last step)."""
    try:
        (out / 'logs' / 'phases.json').write_text(json.dumps(times) + '\n')
    except OSError:
        pass


if __name__ == '__main__':
    cli()
