"""heli_sim_node: the plant, and the owner of simulated time.

At every control tick it publishes ``/clock``, the measured state (``/heli/pose``,
``/heli/twist``: the scenario's sensor model, the true state without one), the true state
(``/heli/ground_truth/...``) and the total disturbance (``/heli/wind``); it takes Ua on
``/heli/actuators`` (held between ticks) and publishes what its actuators apply of it on
``/heli/actuators_applied``. Lockstep (``pace`` = 0): tick ``k`` is integrated once the command
stamped ``t_k`` has arrived, so a flight is deterministic and as fast as the graph. Paced
(``pace`` > 0): a steady-clock timer steps the plant with the latest command.
"""

from __future__ import annotations

import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from heli_common.ros import messages, qos, topics
from heli_common.ros.diagnostics import InputGuard
from heli_common.ros.matching import MatchTable, parse_required
from heli_common.ros.node_main import spin_node
from heli_common.ros.ros_params import declare
from heli_common.scenario import scenario_from_parameters
from heli_common.signals import ATTITUDE, BODY_RATES, POSITION, VELOCITY
from heli_common.validation import BadMessageError
from heli_sim_node.config import NODE_NAME, SIM_SPECS
from heli_sim_node.lockstep import (
    FailsafeMode,
    LatencyLog,
    LockstepWatchdog,
    PacedFailsafe,
    StartDecision,
    StartGate,
    WatchdogDecision,
    behind,
    timekeeping,
)
from heli_sim_node.simulator import Simulator


class HeliSimNode(Node):
    """The full nonlinear plant (:mod:`heli_sim_node.dynamics`) behind ROS topics; the decisions of
    :mod:`heli_sim_node.lockstep` (start, retry, failsafe, latency) carried out on them."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare(self, SIM_SPECS)
        self.scenario = scenario_from_parameters(self.params)
        self.sim = Simulator(self.scenario)
        rates = self.scenario.rates
        self.period_ns = rates.control_period_ns
        self.n_ticks = int(round(self.scenario.duration_s * rates.control_hz))
        self.tick = 0
        self.started = False
        self.finished = False
        self.error: str | None = None
        self._waiting: list[tuple[int, Future]] = []
        def publisher(msg_type, topic, profile=qos.FLIGHT_DATA):
            return self.create_publisher(msg_type, topic, profile, event_callbacks=qos.publisher_events())

        self.pub_clock = publisher(ClockMsg, topics.CLOCK, qos.CLOCK)
        self.pub_pose, self.pub_truth_pose = (publisher(PoseStamped, t) for t in (topics.POSE, topics.GROUND_TRUTH_POSE))
        self.pub_twist, self.pub_truth_twist = (publisher(TwistStamped, t) for t in (topics.TWIST, topics.GROUND_TRUTH_TWIST))
        self.pub_wind = publisher(Vector3Stamped, topics.WIND)
        self.pub_applied = publisher(JointState, topics.ACTUATORS_APPLIED)
        self.matches = MatchTable()
        self.required = parse_required(self.params["require_subscribers"])
        self.recorder_ready = False
        if self.required:
            self.create_subscription(DiagnosticStatus, topics.PUBLISHER_MATCHES, self.matches.update, qos.LATCHED_HISTORY)
        if self.params["wait_for_recorder"]:
            self.create_subscription(Bool, topics.RECORDER_READY, self._on_recorder_ready, qos.LATCHED)
        self.sub_actuators = self.create_subscription(JointState, topics.ACTUATORS, self._on_actuators, qos.FLIGHT_DATA, raw=True,
                                                      event_callbacks=qos.subscription_events())
        messages.load_compiled()
        self.guard = InputGuard(self, stamp_ns=self.stamp_ns, extra=self.timekeeping)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        now = self._wall()
        self.gate = StartGate(self.params["start_settle_s"], self.params["start_timeout_s"], now)
        self.watchdog = LockstepWatchdog(self.params["retry_s"], self.params["lockstep_timeout_s"], now)
        self.failsafe = PacedFailsafe(rates.control_hz, self.params["stale_hold_s"], self.params["stale_trim_s"],
                                      self.params["max_command_age_s"])
        self.latency = LatencyLog(self.n_ticks)
        self._wall_span: list[float] = []  # wall time of the first step, and of the last once the flight ends
        self.pace = self.params["pace"]
        if self.pace > 0.0:
            self.create_timer(1.0 / (rates.control_hz * self.pace), self._paced_step, clock=self.steady)
        else:
            self.create_timer(min(0.05, self.params["retry_s"]), self._watchdog, clock=self.steady)

    def _wall(self) -> float:
        return self.steady.now().nanoseconds / 1e9

    # -- publishing -------------------------------------------------------------------------

    def stamp_ns(self) -> int:
        return self.tick * self.period_ns

    def _publish_state(self) -> None:
        ns = self.stamp_ns()
        s = self.sim.state
        m = self.sim.sensed_state()
        self.pub_clock.publish(messages.clock(ns))
        self.pub_pose.publish(messages.pose(ns, m[POSITION], m[ATTITUDE]))
        self.pub_twist.publish(messages.twist(ns, m[VELOCITY], m[BODY_RATES]))
        self.pub_truth_pose.publish(messages.pose(ns, s[POSITION], s[ATTITUDE]))
        self.pub_truth_twist.publish(messages.twist(ns, s[VELOCITY], s[BODY_RATES]))
        self.pub_wind.publish(messages.vector(ns, self.sim.wind(ns / 1e9)))
        wall_ns = self.steady.now().nanoseconds
        self.watchdog.published(wall_ns / 1e9)
        self.latency.sent(self.tick, wall_ns)

    def _on_recorder_ready(self, msg: Bool) -> None:
        self.recorder_ready = bool(msg.data)

    def _graph_ready(self) -> bool:
        if self.params["wait_for_recorder"] and not self.recorder_ready:
            return False
        if self.pub_pose.get_subscription_count() < self.params["min_state_subscribers"] or self.sub_actuators.get_publisher_count() < 1:
            return False
        # Writer-side counts (what delivery needs): the plant's own publishers asked directly, the others as their nodes announce them.
        own = {pub.topic_name: pub.get_subscription_count() for pub in self.publishers}
        return not self.required or self.matches.satisfied(self.required, own)

    def _advance(self) -> None:
        self.pub_applied.publish(messages.joint(self.stamp_ns(), self.sim.applied()))
        self.sim.advance(self.scenario.rates.substeps)
        self.tick += 1
        if self.sim.diverged():
            self._fail("the plant state became non-finite")
            return
        self._publish_state()
        if self.tick >= self.n_ticks:
            self._finish()
        self._notify()

    def future_at_tick(self, tick: int) -> Future:
        """A future that is done once the plant has reached ``tick`` or the flight has ended (an
        in-process engine spins its executor until it: ``spin_until_future_complete``)."""
        f = Future()
        self._waiting.append((tick, f))
        self._notify()
        return f

    def _notify(self) -> None:
        if self._waiting:
            done = [(t, f) for t, f in self._waiting if self.finished or self.tick >= t]
            for item in done:
                self._waiting.remove(item)
                item[1].set_result(self.tick)

    def flush_outputs(self, timeout_s: float = 2.0) -> None:
        """Before exiting: wait until subscribers acknowledged the last step (reliable QoS)."""
        for pub in (self.pub_clock, self.pub_pose, self.pub_twist, self.pub_truth_pose, self.pub_truth_twist, self.pub_wind,
                    self.pub_applied, self.guard.pub):
            pub.wait_for_all_acked(Duration(seconds=timeout_s))

    def timekeeping(self) -> dict:
        """How the flight keeps (kept) time so far: :func:`heli_sim_node.lockstep.timekeeping`."""
        span = self._wall_span
        wall_s = 0.0 if not span else (span[1] if len(span) > 1 else self._wall()) - span[0]
        return timekeeping(self.pace, self.tick, self.scenario.rates.control_hz, wall_s, self.latency, self.failsafe.counts)

    def _finish(self) -> None:
        """The flight ends: its timekeeping goes out on /diagnostics (the recorder keeps it) and to the log."""
        self.finished = True
        if len(self._wall_span) == 1:
            self._wall_span.append(self._wall())
        self.guard.publish()
        figures = self.timekeeping()
        rate = f"{figures['realtime_factor'] or 0:.2f}x real time"
        self.get_logger().info(behind(figures) or (f"kept time: {rate} at pace {self.pace:g}" if self.pace else f"lockstep: {rate}"))

    def _fail(self, reason: str) -> None:
        self.error = reason
        self.get_logger().error(reason)
        self._finish()
        self._notify()

    # -- start and lockstep -------------------------------------------------------------------

    def _try_start(self) -> None:
        decision = self.gate.poll(self._graph_ready(), self._wall())
        if decision is StartDecision.START:
            self.started = True
            self._wall_span = [self._wall()]
            self.watchdog.progressed(self._wall())
            self.get_logger().info(f"flight started: {self.n_ticks} ticks, pace {self.pace:g}")
            self._publish_state()
        elif decision is StartDecision.TIMEOUT:
            self._fail(f"no controller/inverter appeared within {self.params['start_timeout_s']} s; is the graph running?")

    def _watchdog(self) -> None:
        if self.finished:
            return
        if not self.started:
            self._try_start()
            return
        decision = self.watchdog.poll(self._wall())
        if decision is WatchdogDecision.DEAD:
            self._fail(f"lockstep: no actuator command for t = {self.stamp_ns() / 1e9:.3f} s within "
                       f"{self.params['lockstep_timeout_s']} s; a node of the graph is missing or dead")
        elif decision is WatchdogDecision.RETRY:
            self._publish_state()

    def _on_actuators(self, data: bytes) -> None:
        try:
            ns, ua = messages.joint_values(data)
        except BadMessageError as exc:
            self.guard.refused(topics.ACTUATORS, exc)
            return
        if ns % self.period_ns == 0:
            self.latency.received(ns // self.period_ns, self.steady.now().nanoseconds)
        if self.pace > 0.0:
            was = self.failsafe.mode
            if not self.failsafe.accept(ns, self.stamp_ns(), self.tick):
                self.guard.event("stale command dropped")  # out of order, or older than max_command_age_s
                return
            if was is not FailsafeMode.NONE:
                self.get_logger().info(f"actuator commands are back at t = {self.stamp_ns() / 1e9:.3f} s: failsafe {was.value} ends")
            self.sim.set_command(ua)
            return
        if self.finished or not self.started or ns != self.stamp_ns():
            return  # a duplicate or a stale command: lockstep already moved on
        self.sim.set_command(ua)
        self.watchdog.progressed(self._wall())
        self._advance()

    # -- paced ------------------------------------------------------------------------------

    def _paced_step(self) -> None:
        if self.finished:
            return
        if not self.started:
            self._try_start()
            self.failsafe.restart(self.tick)
            return
        began = self.failsafe.step(self.tick)
        if began is FailsafeMode.TRIM:
            self.sim.set_command(self.sim.trim)
            self.guard.event("failsafe trim", f"no actuator command for {self.failsafe.age_s(self.tick):.2f} s of sim time: "
                             "applying hover trim", "error")
        elif began is FailsafeMode.HOLD:
            self.guard.event("failsafe hold", f"no actuator command for {self.failsafe.age_s(self.tick):.2f} s of sim time: "
                             "holding the last one")
        self._advance()


def _fly(node: HeliSimNode, executor) -> int:
    """Spin until the flight ends, make sure its last step went out, report the latency."""
    while rclpy.ok() and not node.finished:
        executor.spin_once(timeout_sec=0.1)
    node.flush_outputs()
    node.get_logger().info(node.latency.summary())
    return 1 if node.error else 0


def main(args=None) -> int:
    return spin_node(HeliSimNode, NODE_NAME, args, run=_fly)


if __name__ == "__main__":
    sys.exit(main())
