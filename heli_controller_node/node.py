"""heli_controller_node: any registered law (parameter ``controller``) with three sim-time timers.

The control, approximation and adaptation loops each have a timer at their own rate on sim
time (the paper's Fig. 5). The state comes from the plant (``/heli/pose``, ``/heli/twist``) or,
with a sensor suite (``state_input: estimate``), from heli_estimator_node (``/heli/estimate/*``).
Timers and messages arrive in either order: :mod:`.ticks` matches them on stamps and says when
tick k is due; the node then runs the due loops in the fixed order
adaptation, approximation, control (the offline engine's order) and publishes ``U`` stamped t_k
on ``/heli/virtual_control``, and the position loop's force before the tilt limiter on
``/heli/demanded_force`` (what a bag's saturation figures need; every law writes it, the shared
head of :mod:`.law`). A repeated state for a finished tick re-publishes the same U.
A law that raises or gives a non-finite U is refused (one error line naming it and the tick) and
publishes nothing more until it is reconfigured: the plant's failsafe takes over.
"""

from __future__ import annotations

import sys
from functools import partial

import numpy as np
from geometry_msgs.msg import (
    AccelStamped,
    PoseStamped,
    PoseWithCovarianceStamped,
    TwistStamped,
    TwistWithCovarianceStamped,
    Vector3Stamped,
    WrenchStamped,
)
from rclpy.node import Node

from heli_common.ros import qos, topics
from heli_common.ros.diagnostics import InputGuard
from heli_common.ros.domain_guard import DomainGuard
from heli_common.ros.matching import MatchReporter
from heli_common.ros.messages import VALIDATORS, load_compiled, pack_reference, pack_state, vector, wrench
from heli_common.ros.node_main import spin_node
from heli_common.ros.ros_params import declare
from heli_common.signals import REFERENCE_SIZE, STATE_SIZE
from heli_common.validation import BadMessageError
from heli_controller_node.config import ControllerConfig, controller_specs
from heli_controller_node.law import ADAPT, APPROX, CONTROL, OUT_FORCE, OUT_U, LawError
from heli_controller_node.registry import make_controller, reconfigured
from heli_controller_node.ticks import LOOPS, DueTick, Repeat, TickAssembly

NODE_NAME = "heli_controller_node"
STATE_SUBSCRIPTIONS = {  # parameter state_input -> the state's topics: (topic, type, input, validator)
    "plant": ((topics.POSE, PoseStamped, "pose", "pose"), (topics.TWIST, TwistStamped, "twist", "twist")),
    "estimate": ((topics.ESTIMATE_POSE, PoseWithCovarianceStamped, "pose", "pose_covariance"),
                 (topics.ESTIMATE_TWIST, TwistWithCovarianceStamped, "twist", "twist_covariance")),
}
REFERENCE_SUBSCRIPTIONS = ((topics.REF_POSE, PoseStamped, "ref_pose", "pose"), (topics.REF_TWIST, TwistStamped, "ref_twist", "twist"),
                           (topics.REF_ACCEL, AccelStamped, "ref_accel", "accel"))


class HeliControllerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare(self, controller_specs(), on_change=self._reconfigure, check=ControllerConfig.from_parameters)
        self.controller = make_controller(ControllerConfig.from_parameters(self.params))
        rates = self.controller.config.rates
        self.period_ns = rates.control_period_ns
        self.ticks = TickAssembly(rates)
        self._meas, self._ref = np.empty(STATE_SIZE), np.empty(REFERENCE_SIZE)  # the tick's inputs, packed for the law
        self.last_command: bytes | None = None
        self.refused: str | None = None  # the law's refusal: nothing is published until it is reconfigured
        self.pub = self.create_publisher(WrenchStamped, topics.VIRTUAL_CONTROL, qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
        self.pub_force = self.create_publisher(Vector3Stamped, topics.DEMANDED_FORCE, qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
        self.guard = InputGuard(self)
        for topic, typ, name, kind in STATE_SUBSCRIPTIONS[self.params["state_input"]] + REFERENCE_SUBSCRIPTIONS:
            self.create_subscription(typ, topic, partial(self._on_input, name, topic, VALIDATORS[kind]),
                                     qos.FLIGHT_DATA, raw=True, event_callbacks=qos.subscription_events())
        hz = {"control": rates.control_hz, "approximation": rates.approximation_hz, "adaptation": rates.adaptation_hz}
        self.loop_timers = {loop: self.create_timer(1.0 / hz[loop], partial(self._on_timer, loop)) for loop in LOOPS}
        load_compiled()
        self.matches = MatchReporter(self)
        self.domain_guard = DomainGuard(self)

    def _reconfigure(self, values: dict) -> None:
        """Accepted run-time changes take effect at the next tick (:func:`.sliding.reconfigured`)."""
        self.controller = reconfigured(self.controller, ControllerConfig.from_parameters(values))
        self.refused = None

    # -- stamps -------------------------------------------------------------------------------

    def _on_timer(self, loop: str) -> None:
        k, rem = divmod(self.get_clock().now().nanoseconds, self.period_ns)
        if not rem:  # a fire at a sim time off the tick grid opens no tick
            due = self.ticks.timer(loop, k)
            if due is not None:
                self._run(due)

    def _on_input(self, name: str, topic: str, validator, data: bytes) -> None:
        try:
            ns, values = validator(data)  # decoded, validated and converted once, on arrival
        except BadMessageError as exc:
            self.guard.refused(topic, exc)  # dropped: the last good input of this tick stays
            return
        k, rem = divmod(ns, self.period_ns)
        if not rem:  # a stamp off the tick grid belongs to no tick
            due = self.ticks.input(name, k, values)
            if due is not None:  # most inputs complete nothing: the tick waits for its others
                self._run(due)

    def _run(self, due: DueTick | Repeat) -> None:
        if due is Repeat.LAST:
            if self.last_command is not None:
                self.pub.publish(self.last_command)  # the plant repeated a step: answer it again
            return
        if self.refused is not None:
            return
        inputs = due.inputs
        pack_state(inputs["pose"], inputs["twist"], self._meas)
        pack_reference(inputs["ref_pose"], inputs["ref_twist"], inputs["ref_accel"], self._ref)
        loops = CONTROL | (APPROX if due.approximation else 0) | (ADAPT if due.adaptation else 0)
        try:
            out = self.controller.checked_step_vector(self._meas, self._ref, loops, due.k)
        except LawError as exc:
            self.refused = str(exc)
            self.get_logger().error(self.refused)
            return
        self.pub_force.publish(vector(due.k * self.period_ns, out[OUT_FORCE]))
        self.last_command = wrench(due.k * self.period_ns, out[OUT_U])
        self.pub.publish(self.last_command)
        self.ticks.done(due.k)


def main(args=None) -> int:
    return spin_node(HeliControllerNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
