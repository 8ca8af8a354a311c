"""trajectory_node: publishes the reference at every control tick of ``/clock``.

The reference is the scenario's trajectory (``scenario.trajectory``; ``waypoints``: the file
``scenario.waypoints``) with its scripted setpoints (``scenario.setpoints``); a
``geometry_msgs/PoseStamped`` on ``/heli/setpoint`` (world position, yaw from its orientation)
makes it leave that reference at the next control tick for a smooth, feasible transition to the
point, and hold it (:mod:`trajectory_node.commanded`).

``/trajectory/pose`` (desired position and yaw), ``/trajectory/twist`` (desired velocity) and
``/trajectory/accel`` (desired acceleration), all stamped with the tick's sim time; and once, latched, ``/trajectory/path`` (nav_msgs/Path: the
whole reference over ``scenario.duration_s``, for a 3D view; :mod:`heli_common.ros.scene`).
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from heli_common.commands import Setpoint
from heli_common.rates import RATE_SPECS, Rates
from heli_common.ros import messages, qos, topics
from heli_common.ros.diagnostics import ThrottledLog
from heli_common.ros.domain_guard import DomainGuard
from heli_common.ros.matching import MatchReporter
from heli_common.ros.node_main import spin_node
from heli_common.ros.ros_params import declare
from heli_common.ros.scene import reference_path
from heli_common.scenario import commands_from_parameters, scenario_specs
from heli_common.validation import BadMessageError
from trajectory_node.commanded import TickReference, commanded_reference

NODE_NAME = "trajectory_node"
# The plant's specs of the same names: /trajectory/path spans scenario.duration_s.
TRAJECTORY_SPECS = list(RATE_SPECS) + [s for s in scenario_specs() if s.name in ("scenario.trajectory", "scenario.duration_s",
                                                                                  "scenario.waypoints", "scenario.setpoints")]


class TrajectoryNode(Node):
    def __init__(self, **kwargs) -> None:
        # Read-only parameters only: no parameter services (fewer wait-set entities per spin).
        kwargs.setdefault("start_parameter_services", False)
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare(self, TRAJECTORY_SPECS)
        self.rates = Rates.from_parameters(self.params)
        commands = commands_from_parameters(self.params)
        self.trajectory = commanded_reference(commands["trajectory"], commands["waypoints"], commands["setpoints"], self.rates.control_period_ns)
        self.at_tick = TickReference(self.trajectory, self.rates.control_period_ns)
        self.pending: Setpoint | None = None
        self.pub_pose = self.create_publisher(PoseStamped, topics.REF_POSE, qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
        self.pub_twist = self.create_publisher(TwistStamped, topics.REF_TWIST, qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
        self.pub_accel = self.create_publisher(AccelStamped, topics.REF_ACCEL, qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
        self.pub_path = self.create_publisher(PathMsg, topics.PATH, qos.REFERENCE_PATH, event_callbacks=qos.publisher_events())
        self.pub_path.publish(reference_path(self.trajectory, self.params["scenario.duration_s"]))
        self.create_subscription(ClockMsg, topics.CLOCK, self._on_clock, qos.CLOCK, raw=True, event_callbacks=qos.subscription_events())
        self.create_subscription(PoseStamped, topics.SETPOINT, self._on_setpoint, qos.SETPOINT, raw=True,
                                 event_callbacks=qos.subscription_events())
        messages.load_compiled()
        self.log = ThrottledLog(self)
        self.matches = MatchReporter(self)
        self.domain_guard = DomainGuard(self)

    def _on_clock(self, data: bytes) -> None:
        try:
            ns = messages.clock_ns(data)
        except BadMessageError as exc:
            self.log(topics.CLOCK, f"{topics.CLOCK}: refused: {exc}")
            return
        k, off_tick = divmod(ns, self.rates.control_period_ns)
        if off_tick:
            return  # not a control tick
        if self.pending is not None:
            tr = self.at_tick.command(ns / 1e9, self.pending)
            self.get_logger().info(f"setpoint {list(self.pending.position)} m, yaw {self.pending.yaw:g} rad: "
                                   f"transition from t = {tr.t0:.3f} s over {tr.duration:.2f} s")
            self.pending = None
        position, velocity, acceleration, yaw = self.at_tick.at(k)
        self.pub_pose.publish(messages.pose(ns, position, (0.0, 0.0, yaw)))
        self.pub_twist.publish(messages.twist(ns, velocity, (0.0, 0.0, 0.0)))
        self.pub_accel.publish(messages.accel(ns, acceleration))


    def _on_setpoint(self, data: bytes) -> None:
        try:
            _ns, (position, euler) = messages.pose_values(data)
        except BadMessageError as exc:
            self.log(topics.SETPOINT, f"{topics.SETPOINT}: refused: {exc}")
            return
        self.pending = Setpoint(0.0, tuple(float(v) for v in position), float(euler[2]))  # the newest one wins, from the next control tick


def main(args=None) -> int:
    return spin_node(TrajectoryNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
