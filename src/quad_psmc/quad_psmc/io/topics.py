"""Topic names and types of the ROS interface contract (docs/model.md §8). No ROS import: the analyser
and the scenario tools use these names too."""

#: nanoseconds per second (every stamp and log time is in ns)
NS_PER_S = 1_000_000_000

# Names fixed by docs/model.md §8; the last group is this project's design.
CLOCK = '/clock'
POSE = '/quad/pose'
TWIST = '/quad/twist'
REF_POSE = '/quad/reference/pose'
CMD = '/quad/cmd'
WIND = '/quad/wind'
ATT_REF = '/quad/controller/attitude_ref'
PREVIEW = '/quad/reference/preview'          # std_msgs/Float64MultiArray, rows of PREVIEW_FIELDS
APPLIED = '/quad/applied_wrench'             # geometry_msgs/WrenchStamped, after rotor clipping
CTRL_STATUS = '/quad/controller/status'      # diagnostic_msgs/DiagnosticArray, one per step (full or compact)
RUN_STATUS = '/sil/run_status'               # diagnostic_msgs/DiagnosticArray, latched: run end/fault
READY = '/sil/ready'                         # std_msgs/String (JSON), latched: node is matched
RECORDER_PROGRESS = '/sil/recorder/progress'  # std_msgs/String (JSON): last complete step written
# a realism profile's (docs/realism.md): what the sensors report, and the estimator's state
SENSOR_POSE = '/quad/sensors/pose'           # geometry_msgs/PoseStamped: motion capture (noisy, biased, late)
SENSOR_TWIST = '/quad/sensors/twist'         # geometry_msgs/TwistStamped: mocap velocity (world), gyro (body)
ODOM = '/quad/odom'                          # nav_msgs/Odometry: the EKF's estimate and covariance

#: message of a compact /quad/controller/status: it carries only the per-step keys (mode, compute
#: time, iterations); every other key, and the message, are those of the last full status before it
CTRL_STATUS_UNCHANGED = 'unchanged'

PREVIEW_FIELDS = ('t', 'x', 'y', 'z', 'vx', 'vy', 'vz', 'ax', 'ay', 'az', 'yaw', 'yaw_rate')

#: Topics a run's bag holds, with their types.
BAG_TOPICS = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    POSE: 'geometry_msgs/msg/PoseStamped',
    TWIST: 'geometry_msgs/msg/TwistStamped',
    REF_POSE: 'geometry_msgs/msg/PoseStamped',
    CMD: 'geometry_msgs/msg/WrenchStamped',
    WIND: 'geometry_msgs/msg/TwistStamped',
    ATT_REF: 'geometry_msgs/msg/Vector3Stamped',
    APPLIED: 'geometry_msgs/msg/WrenchStamped',
    CTRL_STATUS: 'diagnostic_msgs/msg/DiagnosticArray',
    RUN_STATUS: 'diagnostic_msgs/msg/DiagnosticArray',
}
#: the topics only a realism profile's sensors (and estimator) publish, with their types: a run's
#: bag holds them when its profile has sensors (docs/realism.md)
REALISM_TOPICS = {
    SENSOR_POSE: 'geometry_msgs/msg/PoseStamped',
    SENSOR_TWIST: 'geometry_msgs/msg/TwistStamped',
    ODOM: 'nav_msgs/msg/Odometry',
}
#: every topic a bag of this project may hold, with its type
TOPIC_TYPES = {**BAG_TOPICS, **REALISM_TOPICS}

#: The QoS every contract publisher offers (ros_interface.STEP_QOS / LATCHED_QOS), as plain data:
#: what a bag records as ``offered_qos_profiles`` where DDS discovery cannot tell (history, depth).
STEP_QOS_DEPTH = 500
LATCHED_QOS_DEPTH = 20
LATCHED_TOPICS = (RUN_STATUS, READY)


def contract_qos(topic: str) -> dict:
    """history, depth, reliability, durability of the contract's publisher of ``topic``."""
    depth = LATCHED_QOS_DEPTH if topic in LATCHED_TOPICS else STEP_QOS_DEPTH
    return {'history': 'keep_last', 'depth': depth, 'reliability': 'reliable', 'durability': 'transient_local'}
