"""Node-graph helpers every node shares: parameter descriptors and the start-up handshake on
/sil/ready (a node announces itself once its inputs are matched; no guessed sleep)."""
from __future__ import annotations

import json

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from std_msgs.msg import String

from quad_psmc.core.model import QuadParams
from quad_psmc.io.config import config_dir, load_params_file, quad_params
from quad_psmc.io.topics import READY, RECORDER_PROGRESS, RUN_STATUS
from quad_psmc.ros import wire
from quad_psmc.ros.messages import DiagnosticArray
from quad_psmc.ros.qos import LATCHED_QOS, STEP_QOS
from quad_psmc.ros.scheduling import MAX_PRIORITY, use_fifo


def describe(text: str, lo=None, hi=None, integer=False, read_only=False) -> ParameterDescriptor:
    d = ParameterDescriptor(description=text, read_only=read_only)
    if lo is not None and hi is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    return d


def announce_ready(node, role: str, **extra):
    """Publish (latched) that ``role`` has its inputs matched and is ready for step 0."""
    pub = node.create_publisher(String, READY, LATCHED_QOS)
    pub.publish(String(data=json.dumps({'role': role, 'node': node.get_fully_qualified_name(), **extra})))
    return pub


def parse_ready(node, m) -> dict | None:
    """The fields of one /sil/ready announcement (``announce_ready``), or None with a warning on
    ``node``'s log when it is malformed."""
    try:
        info = json.loads(m.data)
        info['role'] = str(info['role'])
        return info
    except (ValueError, KeyError, TypeError):
        node.get_logger().warning(f'ignoring malformed ready message: {m.data!r}')
        return None


class ReadyWhenMatched:
    """Announce ``role`` on /sil/ready once every subscription in ``subscriptions`` has a matched
    publisher (polled every 20 ms); ``extra()`` gives the announcement's other fields then."""

    def __init__(self, node, role: str, subscriptions, extra=dict):
        self.node, self.role, self.subscriptions, self.extra = node, role, list(subscriptions), extra
        self.publisher = None   # kept: the latched announcement lives as long as its publisher
        self.timer = node.create_timer(0.02, self._check)

    def _check(self):
        if all(s.get_publisher_count() > 0 for s in self.subscriptions):
            self.publisher = announce_ready(self.node, self.role, **self.extra())
            self.timer.cancel()


class RunEnd:
    """When a node may leave, without waiting for acknowledgements: once the plant's run status
    is in and the recorder, if the graph has one, has reported its bag closed (its last progress
    message, ``finished``): the recorder then holds every message of the run's last step, so
    nothing this node sent can still be lost. With no recorder matched the run status alone ends
    the run (the node main then waits for its readers' acknowledgements as before)."""

    def __init__(self, node):
        self.status = False
        self.recorded = False   # the recorder said its bag is closed: everything sent is in it
        node.create_subscription(DiagnosticArray, RUN_STATUS, self._on_status, LATCHED_QOS, raw=True)
        self.progress = node.create_subscription(String, RECORDER_PROGRESS, self._on_progress, STEP_QOS, raw=True)

    def _on_status(self, data):
        self.status = True

    def _on_progress(self, data):
        if not self.recorded:
            try:
                self.recorded = bool(json.loads(wire.string(data)).get('finished'))
            except (ValueError, AttributeError, wire.CdrError):
                pass

    @property
    def over(self) -> bool:
        """The run has ended and what this node published is recorded (or there is no recorder)."""
        return self.recorded or (self.status and self.progress.get_publisher_count() == 0)


def declare_model_parameters(node) -> QuadParams:
    """Declare Table 1 (config/quadrotor.yaml, ``quad.*``) as read-only parameters of ``node``
    and return the model they give (the plant's truth and the controllers' model share them)."""
    defaults = load_params_file(config_dir() / 'quadrotor.yaml')
    for key, value in defaults.items():
        node.declare_parameter(key, float(value), describe(f'Table 1 model parameter {key} (SI)', read_only=True))
    return quad_params({k: node.get_parameter(k).value for k in defaults})


def declare_sched_priority(node) -> int:
    """Declare the node's ``sched_priority`` parameter and apply it (ros/scheduling.py): every thread
    of the process on SCHED_FIFO at that priority, 0 for the normal scheduler. Returns it."""
    node.declare_parameter('sched_priority', 0, describe(
        'SCHED_FIFO priority of every thread of this node (0: the normal scheduler); needs root, CAP_SYS_NICE '
        'or an rtprio limit (run_scenario.sh sets it where allowed)', 0, MAX_PRIORITY, integer=True, read_only=True))
    priority = int(node.get_parameter('sched_priority').value)
    use_fifo(priority)
    return priority
