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
DEMANDED_FORCE = "/heli/demanded_force"  # world frame, N: the controller's position-loop force before the tilt limiter
# A sensor suite's topics (scenario ``sensors: {suite: ...}``): the plant's sensors, the estimator's output.
IMU = "/heli/imu"
MOCAP_POSE = "/heli/mocap/pose"
GNSS_ODOMETRY = "/heli/gnss/odometry"
MAGNETIC_FIELD = "/heli/magnetic_field"
PRESSURE = "/heli/pressure"
ESTIMATE_POSE = "/heli/estimate/pose"
ESTIMATE_TWIST = "/heli/estimate/twist"
ODOMETRY = "/heli/odometry"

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
    DEMANDED_FORCE: "geometry_msgs/msg/Vector3Stamped",
}
SUITE_TYPES = {
    IMU: "sensor_msgs/msg/Imu",
    MOCAP_POSE: "geometry_msgs/msg/PoseWithCovarianceStamped",
    GNSS_ODOMETRY: "nav_msgs/msg/Odometry",
    MAGNETIC_FIELD: "sensor_msgs/msg/MagneticField",
    PRESSURE: "sensor_msgs/msg/FluidPressure",
    ESTIMATE_POSE: "geometry_msgs/msg/PoseWithCovarianceStamped",
    ESTIMATE_TWIST: "geometry_msgs/msg/TwistWithCovarianceStamped",
    ODOMETRY: "nav_msgs/msg/Odometry",
}
"""The topics of a flight with a sensor suite, recorded beside :data:`TYPES` (a flight without one has none of them)."""
AIDING_TOPICS = {"mocap": MOCAP_POSE, "gnss": GNSS_ODOMETRY, "magnetometer": MAGNETIC_FIELD, "barometer": PRESSURE}
"""Each aiding sensor of a suite (:data:`heli_common.scenario.SensorSuite.AIDING`) -> its topic."""
ESTIMATE_TOPICS = (ESTIMATE_POSE, ESTIMATE_TWIST, ODOMETRY)


def suite_topics(aiding) -> tuple[str, ...]:
    """The recorded topics a suite adds: the IMU's, those of the aiding sensors named in ``aiding``
    (in :data:`AIDING_TOPICS`' order), and the estimator's."""
    return (IMU,) + tuple(t for k, t in AIDING_TOPICS.items() if k in aiding) + ESTIMATE_TOPICS


RECORDED = tuple(TYPES)
FLIGHT_TOPICS = tuple(t for t in RECORDED if t not in (DIAGNOSTICS, NODE_CONFIG))
"""The recorded topics a lockstep flight determines bit for bit (/diagnostics carries wall-clock figures,
/heli/node_config the flight's own paths and arrives when the nodes start)."""
UNSTAMPED = (NODE_CONFIG,)
"""Recorded topics without a header: the recorder logs them at the newest sim time it has seen."""
COMMANDS = (VIRTUAL_CONTROL, DEMANDED_FORCE, ACTUATORS, ACTUATORS_APPLIED)
"""The command chain's topics, one message per stepped tick: a flight of n ticks records them for
ticks 0..n-1 (the plant's and the reference's topics for 0..n: the final state is answered, not stepped)."""
PER_STATE_TOPICS = (CLOCK, POSE, TWIST, WIND, GROUND_TRUTH_POSE, GROUND_TRUTH_TWIST, REF_POSE, REF_TWIST, REF_ACCEL)
"""One message per state of the flight: the plant's and the reference's, ticks 0..n."""
TICK_TOPICS = PER_STATE_TOPICS + COMMANDS
"""The topics with one message per control tick: what a reader of the whole flight reports its progress through."""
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
BAG_TYPES = TYPES | SCENE_TYPES  # every topic of a bag without a sensor suite (and of the live view)
ANY_BAG_TYPES = BAG_TYPES | SUITE_TYPES  # every topic a bag may hold
RECORDER_READY = "/heli/recorder/ready"  # std_msgs/msg/Bool, latched: every recorded topic is matched
# diagnostic_msgs/msg/DiagnosticStatus, latched, one per node: its writers' matched readers and its
# readers' matched writers (heli_common.ros.matching); not recorded.
PUBLISHER_MATCHES = "/heli/publisher_matches"
# std_msgs/msg/Header, latched, one per reader of the whole flight (the recorder, a live view's bridge):
# stamp = the sim time through which it has taken every per-tick topic, frame_id = its node name.
# A lockstep plant stays within a window of the slowest (heli_sim_node.lockstep.ReaderWindow); not recorded.
READER_PROGRESS = "/heli/reader_progress"
SETPOINT = "/heli/setpoint"  # geometry_msgs/msg/PoseStamped, in: a point (and yaw) trajectory_node moves the reference to; not recorded
# diagnostic_msgs/msg/DiagnosticStatus, twice a second from every flight node: its name and a random
# instance id (heli_common.ros.domain_guard: a second graph in the domain stops the flight); not recorded.
INSTANCES = "/heli/instances"
TIMEKEEPING = "timekeeping"  # /diagnostics status "<node>: timekeeping": the plant's timekeeping figures (JSON values)
TIMEKEEPING_STATUS = f"heli_sim_node: {TIMEKEEPING}"
FLIGHT_END = "flight_end"  # its key for how the flight ended: "" while it flies, "complete", or why the plant stopped it
WORLD_FRAME = "world"
BODY_FRAME = "base_link"
ODOM_FRAME = "odom"  # REP-105's frame of /heli/odometry: the world frame, named for ROS tools

OTHER_TYPES = {
    RECORDER_READY: "std_msgs/msg/Bool",
    PUBLISHER_MATCHES: "diagnostic_msgs/msg/DiagnosticStatus",
    SETPOINT: "geometry_msgs/msg/PoseStamped",
    INSTANCES: "diagnostic_msgs/msg/DiagnosticStatus",
    READER_PROGRESS: "std_msgs/msg/Header",
}
"""The graph's topics that are neither recorded nor derived for the scene."""

CONTENT = {
    CLOCK: "sim time, published by the plant at every control tick",
    POSE: "measured position (world frame `world`, z up) and attitude (the true state without `sensors`)",
    TWIST: "measured; linear: world-frame velocity; angular: body rates",
    GROUND_TRUTH_POSE: "true position and attitude (what the metrics use)",
    GROUND_TRUTH_TWIST: "true velocity and body rates",
    WIND: "total disturbance acceleration (eq 5.50 plus turbulence), m/s^2",
    REF_POSE: "desired position and yaw",
    REF_TWIST: "desired velocity (linear)",
    REF_ACCEL: "desired acceleration (linear)",
    VIRTUAL_CONTROL: "U: force.z = Tm (N), torque = Q (N m), body frame",
    ACTUATORS: "Ua: names theta_m, theta_t, a_s, b_s, positions in rad",
    ACTUATORS_APPLIED: "the plant's actuator positions, same names and units (with the servo profile: delayed, lagged, "
                       "rate limited; ideal actuators: the command)",
    DEMANDED_FORCE: "the controller's position-loop force m (a + g e3) before the tilt limiter, world frame, N "
                    "(what the saturation figures read)",
    DIAGNOSTICS: "each node's dropped-input counts and events, 1 Hz (wall), stamped in sim time; the plant adds its "
                 "timekeeping and `flight_end` (\"\" while flying, then `complete` or why it stopped), and once more at the "
                 "end of the flight",
    NODE_CONFIG: "latched: each node's parameters as JSON, at start and after every accepted change",
    IMU: "with a sensor suite: one per IMU sample, stamped at its end, body frame `base_link`: the mean body rate (rad/s) and specific "
         "force (m/s^2) over the period, with bias and noise; orientation not measured (covariance[0] = -1)",
    MOCAP_POSE: "with a suite that has motion capture: position and attitude, stamped when sampled and published when they arrive "
                "(the latency later)",
    GNSS_ODOMETRY: "with a suite that has GNSS: the fix in the local ENU frame `world`, position and velocity (twist in `world`: "
                   "child_frame_id `world`), stamped when sampled, published when it arrives; orientation and angular velocity "
                   "not measured (variance -1)",
    MAGNETIC_FIELD: "with a suite that has a magnetometer: the body-frame field, T, stamped when sampled, published when it arrives",
    PRESSURE: "with a suite that has a barometer: static pressure, Pa (ISA troposphere of the altitude), stamped when sampled, "
              "published when it arrives",
    ESTIMATE_POSE: "with a suite: the estimator's position and attitude at the newest IMU sample, every control tick (what the "
                   "controller reads); covariance (world axes) at the filter's fusion horizon",
    ESTIMATE_TWIST: "with a suite: linear: world-frame velocity; angular: body rates (the bias-corrected gyro), as /heli/twist",
    ODOMETRY: "with a suite: the same estimate as nav_msgs/Odometry for ROS tools, `odom` -> `base_link` (REP-105: twist in "
              "`base_link`)",
    TF: "world -> base_link, one per /heli/pose (bag and live view only: derived from the pose)",
    MARKERS: "the helicopter in base_link (fuselage, tail boom, rotor discs), every 0.2 s of sim time (bag and live view only)",
    PATH: "the whole reference, every 0.05 s, once per flight, latched (transient local), from trajectory_node",
    RECORDER_READY: "latched: true once the recorder has matched every recorded topic (not recorded)",
    PUBLISHER_MATCHES: "latched, one per node: its writers' matched readers and its readers' matched writers (not recorded)",
    SETPOINT: "in: a point and yaw for trajectory_node to move the reference to, from the next control tick, "
              "smoothly (not recorded; the reference it makes is)",
    INSTANCES: "every flight node's name, a random instance id and its pid, twice a second (steady clock): one graph per "
               "domain (not recorded)",
    READER_PROGRESS: "latched, one per reader of the whole flight (recorder, live view bridge), every 20 ms (steady clock) when it has moved: "
                     "stamp = the sim time through which it has taken every per-tick topic, frame_id = its node name; a lockstep "
                     "plant waits for the slowest to stay within half a writer's history of it (not recorded)",
}
"""What each topic carries: the README's topic table is generated from this and the types
(``python -m heli_afsmc.readme_tables --update``)."""
