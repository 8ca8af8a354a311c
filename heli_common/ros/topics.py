"""Topic names of the graph (pure: no ROS imports), with their message types."""

CLOCK = "/clock"
POSE = "/heli/pose"
TWIST = "/heli/twist"
WIND = "/heli/wind"
GROUND_TRUTH_POSE = "/heli/ground_truth/pose"  # the true state; POSE and TWIST carry what the sensors measure
GROUND_TRUTH_TWIST = "/heli/ground_truth/twist"
REF_POSE = "/trajectory/pose"
REF_TWIST = "/trajectory/twist"
REF_ACCEL = "/trajectory/accel"
VIRTUAL_CONTROL = "/heli/virtual_control"
ACTUATORS = "/heli/actuators"
DIAGNOSTICS = "/diagnostics"
NODE_CONFIG = "/heli/node_config"
ACTUATORS_APPLIED = "/heli/actuators_applied"  # the plant's actuator positions (servo profile: delayed, lagged)

TYPES = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    POSE: "geometry_msgs/msg/PoseStamped",
    TWIST: "geometry_msgs/msg/TwistStamped",
    WIND: "geometry_msgs/msg/Vector3Stamped",
    GROUND_TRUTH_POSE: "geometry_msgs/msg/PoseStamped",
    GROUND_TRUTH_TWIST: "geometry_msgs/msg/TwistStamped",
    REF_POSE: "geometry_msgs/msg/PoseStamped",
    REF_TWIST: "geometry_msgs/msg/TwistStamped",
    REF_ACCEL: "geometry_msgs/msg/AccelStamped",
    VIRTUAL_CONTROL: "geometry_msgs/msg/WrenchStamped",
    ACTUATORS: "sensor_msgs/msg/JointState",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    NODE_CONFIG: "std_msgs/msg/String",
    ACTUATORS_APPLIED: "sensor_msgs/msg/JointState",
}
RECORDED = tuple(TYPES)
FLIGHT_TOPICS = tuple(t for t in RECORDED if t not in (DIAGNOSTICS, NODE_CONFIG))
"""The recorded topics a lockstep flight determines bit for bit (/diagnostics carries wall-clock figures,
/heli/node_config the flight's own paths and arrives when the nodes start)."""
UNSTAMPED = (NODE_CONFIG,)
"""Recorded topics without a header: the recorder logs them at the newest sim time it has seen."""
# The 3D scene (heli_common.ros.scene): /tf and the markers are derived from /heli/pose by whoever
# records or shows the flight; the path is published once, latched, by trajectory_node.
TF = "/tf"
MARKERS = "/heli/markers"
PATH = "/trajectory/path"
SCENE_TYPES = {
    TF: "tf2_msgs/msg/TFMessage",
    MARKERS: "visualization_msgs/msg/MarkerArray",
    PATH: "nav_msgs/msg/Path",
}
BAG_TYPES = TYPES | SCENE_TYPES  # every topic of a bag (and of the live view)
RECORDER_READY = "/heli/recorder/ready"  # std_msgs/msg/Bool, latched: every recorded topic is matched
# diagnostic_msgs/msg/DiagnosticStatus, latched, one per node: its writers' matched readers and its
# readers' matched writers (heli_common.ros.matching); not recorded.
PUBLISHER_MATCHES = "/heli/publisher_matches"
# diagnostic_msgs/msg/DiagnosticStatus, twice a second from every flight node: its name and a random
# instance id (heli_common.ros.domain_guard: a second graph in the domain stops the flight); not recorded.
INSTANCES = "/heli/instances"
TIMEKEEPING = "timekeeping"  # /diagnostics status "<node>: timekeeping": the plant's timekeeping figures (JSON values)
TIMEKEEPING_STATUS = f"heli_sim_node: {TIMEKEEPING}"
FLIGHT_END = "flight_end"  # its key for how the flight ended: "" while it flies, "complete", or why the plant stopped it
WORLD_FRAME = "world"
BODY_FRAME = "base_link"
