"""Topic names and types of the ROS interface contract (SPEC 8). No ROS import: the analyser
and the scenario tools use these names too."""

# Names fixed by SPEC 8; the last group is this project's design.
CLOCK = '/clock'
POSE = '/quad/pose'
TWIST = '/quad/twist'
REF_POSE = '/quad/reference/pose'
CMD = '/quad/cmd'
WIND = '/quad/wind'
ATT_REF = '/quad/controller/attitude_ref'
PREVIEW = '/quad/reference/preview'          # std_msgs/Float64MultiArray, rows of PREVIEW_FIELDS
APPLIED = '/quad/applied_wrench'             # geometry_msgs/WrenchStamped, after rotor clipping
CTRL_STATUS = '/quad/controller/status'      # diagnostic_msgs/DiagnosticArray, one per step
RUN_STATUS = '/sil/run_status'               # diagnostic_msgs/DiagnosticArray, latched: run end/fault
READY = '/sil/ready'                         # std_msgs/String (JSON), latched: node is matched
RECORDER_PROGRESS = '/sil/recorder/progress'  # std_msgs/String (JSON): last complete step written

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
