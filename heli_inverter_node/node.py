"""heli_inverter_node: the Dynamic Inverter, ``/heli/virtual_control`` (U) -> ``/heli/actuators`` (Ua).

With ``lead.enabled`` the command leads through the modelled servo and flapping lags
(:mod:`heli_inverter_node.lead`, its model from ``lead.*``, its range the limits). Bad input
(non-finite or absurd U, or a U the inverter cannot map) is dropped, counted on
``/diagnostics`` and warned about; no Ua is sent for it. Commands beyond the actuator limits
(``limits.*``) are clamped and counted on ``/diagnostics``; when the node stops it logs one line
per clamped actuator (how many commands, from when to when).
"""

from __future__ import annotations

import sys

import rclpy.logging
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from heli_common.params import NOMINAL
from heli_common.ros import qos, topics
from heli_common.ros.diagnostics import InputGuard
from heli_common.ros.domain_guard import DomainGuard
from heli_common.ros.matching import MatchReporter
from heli_common.ros.messages import joint, wrench_values
from heli_common.ros.node_main import spin_node
from heli_common.ros.ros_params import declare
from heli_common.validation import BadMessageError
from heli_inverter_node.config import INVERTER_SPECS, NODE_NAME, check_parameters, lead_from_parameters, limits_from_parameters
from heli_inverter_node.inverter import ClampTally, Inverter, InverterError, clamped_names


class HeliInverterNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare(self, INVERTER_SPECS, on_change=self._set_limits, check=check_parameters)
        self.lead = lead_from_parameters(self.params)  # read-only: the actuators' model does not change in flight
        self.inverter = Inverter(NOMINAL, limits_from_parameters(self.params), self.lead)
        self.guard = InputGuard(self)
        self.pub = self.create_publisher(JointState, topics.ACTUATORS, qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
        self.create_subscription(WrenchStamped, topics.VIRTUAL_CONTROL, self._on_u, qos.FLIGHT_DATA, raw=True,
                                 event_callbacks=qos.subscription_events())
        self.matches = MatchReporter(self)
        self.clamps = ClampTally()
        self.domain_guard = DomainGuard(self)

    def _set_limits(self, values: dict) -> None:
        inverter = Inverter(NOMINAL, limits_from_parameters(values), self.lead)
        inverter.carry_lead(self.inverter)  # the servos did not move because their limits did
        self.inverter = inverter

    def _on_u(self, data: bytes) -> None:
        try:
            ns, u = wrench_values(data)
            ua, clamped = self.inverter.command(u, ns)
        except BadMessageError as exc:
            self.guard.refused(topics.VIRTUAL_CONTROL, exc)
            return
        except InverterError as exc:
            self.guard.refused(topics.VIRTUAL_CONTROL, BadMessageError("wrench", None, str(exc)))
            return
        self.clamps.add(clamped, ns)
        if clamped:  # a mask of 0, the usual command, names nothing
            for name in clamped_names(clamped):
                self.guard.event(f"clamped {name}")
        self.pub.publish(joint(ns, ua))

    def destroy_node(self) -> None:
        # A logger of its own (not the node's): by now Ctrl-C may have shut the context down, and
        # the node's logger would also try, and fail, to publish the line on /rosout.
        log = rclpy.logging.get_logger(f"{self.get_name()}.clamps")
        for line in self.clamps.lines(self.inverter.limits):
            log.warning(line)
        super().destroy_node()


def main(args=None) -> int:
    return spin_node(HeliInverterNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
