"""heli_inverter_node: the Dynamic Inverter, ``/heli/virtual_control`` (U) -> ``/heli/actuators`` (Ua)."""

from __future__ import annotations

import sys

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from heli_common import qos, topics
from heli_common.messages import from_time, joint_msg, wrench_values
from heli_common.node_main import spin_node
from heli_inverter_node.inverter import InverterError, invert

NODE_NAME = "heli_inverter_node"


class HeliInverterNode(Node):
    def __init__(self, **kwargs) -> None:
        # Read-only parameters only: no parameter services (fewer wait-set entities per spin).
        kwargs.setdefault("start_parameter_services", False)
        super().__init__(NODE_NAME, **kwargs)
        self.pub = self.create_publisher(JointState, topics.ACTUATORS, qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
        self.create_subscription(WrenchStamped, topics.VIRTUAL_CONTROL, self._on_u, qos.FLIGHT_DATA, event_callbacks=qos.subscription_events())
        self.dropped = 0

    def _on_u(self, msg: WrenchStamped) -> None:
        u = wrench_values(msg)
        if u is None:
            self.dropped += 1
            self.get_logger().warning("dropped /heli/virtual_control message with a non-finite field", throttle_duration_sec=1.0)
            return
        try:
            ua = invert(u)
        except InverterError as exc:
            self.dropped += 1
            self.get_logger().warning(f"dropped /heli/virtual_control: {exc}", throttle_duration_sec=1.0)
            return
        self.pub.publish(joint_msg(from_time(msg.header.stamp), ua))


def main(args=None) -> int:
    return spin_node(HeliInverterNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
