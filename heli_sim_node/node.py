"""heli_sim_node: the plant, and the owner of simulated time.

At every control tick it publishes ``/clock``, the measured state (``/heli/pose``,
``/heli/twist``: the scenario's sensor model, the true state without one), the true state
(``/heli/ground_truth/...``) and the total disturbance (``/heli/wind``); with a sensor suite also
the tick's IMU samples and the readings that arrived during it (:mod:`heli_common.ros.sensor_wire`,
for ``heli_estimator_node``); it takes Ua on
``/heli/actuators`` (held between ticks) and publishes what its actuators apply of it on
``/heli/actuators_applied``. Lockstep (``pace`` = 0): tick ``k`` is integrated once the command
stamped ``t_k`` has arrived, so a flight is deterministic and as fast as the graph. Paced
(``pace`` > 0): a steady-clock timer steps the plant with the latest command.
"""

from __future__ import annotations

import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Header

from heli_common.flightwatch import STALLED_EXIT, ProgressBoard
from heli_common.ros import messages, qos, topics
from heli_common.ros.diagnostics import InputGuard
from heli_common.ros.domain_guard import DomainGuard, raise_if_foreign
from heli_common.ros.matching import MatchTable, parse_required
from heli_common.ros.msgdefs import message_class
from heli_common.ros.node_main import spin_node
from heli_common.ros.ros_params import declare
from heli_common.ros.sensor_wire import SensorWire
from heli_common.ros.topics import FLIGHT_END
from heli_common.scenario import scenario_from_parameters
from heli_common.signals import ATTITUDE, BODY_RATES, POSITION, VELOCITY
from heli_common.validation import BadMessageError
from heli_sim_node.config import NODE_NAME, SIM_SPECS
from heli_sim_node.lockstep import CommandOutcome, FailsafeMode, FlightTiming, PlantFlight, StartDecision, WatchdogDecision
from heli_sim_node.simulator import Simulator

FLUSH_TIMEOUT_S = 20.0
"""Wall time the plant's process waits at its end for every subscriber to acknowledge its last
step; it goes as soon as they have. A reader starved that long (a recorder behind a loaded
machine) loses the flight's end, and the processes engine, which waits 30 s for the recorder's
word (heli_afsmc.engines.graph.RECORDER_DONE_TIMEOUT_S), says so."""


class HeliSimNode(Node):
    """The full nonlinear plant (:mod:`heli_sim_node.dynamics`) behind ROS topics: the events of
    the graph go to a :class:`~heli_sim_node.lockstep.PlantFlight`, its steps go out as messages."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare(self, SIM_SPECS)
        self.scenario = scenario_from_parameters(self.params)
        self.sim = Simulator(self.scenario)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.flight = PlantFlight(self.sim, self.scenario.duration_s, self.params["pace"], FlightTiming.from_parameters(self.params),
                                  self._wall())
        self._waiting: list[tuple[int, Future]] = []
        self._reported = False  # the end of the flight logged and published
        self.board = ProgressBoard(self.params["progress_file"], writer=True) if self.params["progress_file"] else None

        def publisher(msg_type, topic, profile=qos.FLIGHT_DATA):
            return self.create_publisher(msg_type, topic, profile, event_callbacks=qos.publisher_events())

        self.pub_clock = publisher(ClockMsg, topics.CLOCK, qos.CLOCK)
        self.pub_pose, self.pub_truth_pose = (publisher(PoseStamped, t) for t in (topics.POSE, topics.GROUND_TRUTH_POSE))
        self.pub_twist, self.pub_truth_twist = (publisher(TwistStamped, t) for t in (topics.TWIST, topics.GROUND_TRUTH_TWIST))
        self.pub_wind = publisher(Vector3Stamped, topics.WIND)
        self.pub_applied = publisher(JointState, topics.ACTUATORS_APPLIED)
        suite = self.scenario.suite  # a sensor suite: its readings go out as they arrive, for the estimator
        self.wire = None if suite is None else SensorWire(suite)
        self.pub_sensors = {} if suite is None else {t: publisher(message_class(topics.SUITE_TYPES[t]), t)
                                                     for t in (topics.IMU, *self.wire.topics.values())}
        self.sensor_stamps: dict[str, int] = {}  # per sensor topic, the stamp of the last message published
        self.matches = MatchTable()
        self.required = parse_required(self.params["require_subscribers"])
        self.recorder_ready = False
        if self.required:
            self.create_subscription(DiagnosticStatus, topics.PUBLISHER_MATCHES, self.matches.update, qos.LATCHED_HISTORY)
        if self.params["wait_for_recorder"]:
            self.create_subscription(Bool, topics.RECORDER_READY, self._on_recorder_ready, qos.LATCHED)
        self.sub_actuators = self.create_subscription(JointState, topics.ACTUATORS, self._on_actuators, qos.FLIGHT_DATA, raw=True,
                                                      event_callbacks=qos.subscription_events())
        if self.flight.pace == 0.0:  # lockstep keeps within a window of its readers of the whole flight; paced keeps real time
            self.create_subscription(Header, topics.READER_PROGRESS, self._on_reader_progress, qos.LATCHED_HISTORY)
        messages.load_compiled()
        self.guard = InputGuard(self, stamp_ns=self.flight.stamp_ns, extra=self._report)
        self.domain_guard = DomainGuard(self)
        if self.flight.pace > 0.0:
            self.create_timer(1.0 / (self.scenario.rates.control_hz * self.flight.pace), self._paced_step, clock=self.steady)
        else:
            self.create_timer(min(0.05, self.params["retry_s"]), self._lockstep_watch, clock=self.steady)

    def _report(self) -> dict:
        """The timekeeping figures and how the flight ended (``flight_end``: "" while it flies, then
        "complete" or why it stopped), so that a bag tells an interrupted flight from one that ended."""
        end = (self.flight.error or "complete") if self.flight.finished else ""
        return self.flight.timekeeping(self._wall()) | {FLIGHT_END: end}

    def _wall(self) -> float:
        """Steady time, s. Here and wherever the tick reads it, the steady clock is read as
        ``time.monotonic_ns()``: CLOCK_MONOTONIC, the clock of rclpy's STEADY_TIME ``Clock``
        (``rcutils_steady_time_now``) that the node's steady timers run on, at 0.05 us a read
        instead of the 1.7 us of ``Clock.now()`` and its Time object, three times a tick."""
        return time.monotonic_ns() / 1e9

    def _publish_state(self) -> None:
        ns = self.flight.stamp_ns()
        s = self.sim.state
        m = self.sim.sensed_state()
        self.pub_clock.publish(messages.clock(ns))
        pose, twist = messages.pose(ns, m[POSITION], m[ATTITUDE]), messages.twist(ns, m[VELOCITY], m[BODY_RATES])
        self.pub_pose.publish(pose)
        self.pub_twist.publish(twist)
        if m is not s:  # without sensors the sensed state is the true one, and so are its messages
            pose, twist = messages.pose(ns, s[POSITION], s[ATTITUDE]), messages.twist(ns, s[VELOCITY], s[BODY_RATES])
        self.pub_truth_pose.publish(pose)
        self.pub_truth_twist.publish(twist)
        self.pub_wind.publish(messages.vector(ns, self.sim.wind(ns / 1e9)))
        if self.wire is not None:
            self._publish_sensors()
        self.flight.published(time.monotonic_ns())

    def _publish_sensors(self) -> None:
        """The IMU samples of the tick just integrated and the readings that arrived during it."""
        imu = self.pub_sensors[topics.IMU]
        for row in self.sim.imu_samples:
            imu.publish(self.wire.imu_message(row))
            self.sensor_stamps[topics.IMU] = self.wire.stamp_ns(row[0])
        for row in self.sim.arrived:
            topic, data = self.wire.reading_message(row)
            self.pub_sensors[topic].publish(data)
            self.sensor_stamps[topic] = self.wire.stamp_ns(row[1])

    def _on_recorder_ready(self, msg: Bool) -> None:
        self.recorder_ready = bool(msg.data)

    def _on_reader_progress(self, msg: Header) -> None:
        self.flight.readers.report(msg.frame_id, msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec, self.flight.tick)
        if self.flight.readers.held_since is not None:
            self._step()

    def _step(self) -> None:
        """Lockstep, the current tick's command in hand: integrate it, unless the slowest reader of
        the whole flight is a window behind (then its next report steps it)."""
        if not self.flight.finished and self.flight.may_step(self._wall()):
            self._advance()

    def _forget_gone_readers(self) -> None:
        """A step has waited a retry period: readers whose node no longer publishes progress are forgotten."""
        alive = {info.node_name for info in self.get_publishers_info_by_topic(topics.READER_PROGRESS)}
        self.flight.readers.forget_all_but(alive)
        self._step()

    def _graph_ready(self) -> bool:
        if self.params["wait_for_recorder"] and not (self.recorder_ready and (self.flight.pace > 0.0 or self.flight.readers.through)):
            return False
        if self.pub_pose.get_subscription_count() < self.params["min_state_subscribers"] or self.sub_actuators.get_publisher_count() < 1:
            return False
        # Writer-side counts (what delivery needs): the plant's own publishers asked directly, the others as their nodes announce them.
        own = {pub.topic_name: pub.get_subscription_count() for pub in self.publishers}
        return not self.required or self.matches.satisfied(self.required, own)

    def _advance(self) -> None:
        self.pub_applied.publish(messages.joint(self.flight.stamp_ns(), self.sim.applied()))
        self.flight.advance()
        if not self.flight.error:
            self._publish_state()
        self._post_progress()
        self._ended()

    def _post_progress(self) -> None:
        """The tick and step times on the progress board (the supervisor's stall watch reads them)."""
        if self.board is not None and self.flight.started and self.flight.primed:
            first, last = self.flight.wall_span_ns()
            stalled = int(self.flight.stalled["for_s"] * 1e9) if self.flight.stalled else 0
            self.board.write(self.flight.tick, first, last, self.flight.finished, stalled)

    def _ended(self) -> None:
        """Once the flight has ended: its timekeeping goes out on /diagnostics (the recorder keeps
        it) and to the log; whoever waits for a tick is told."""
        if self.flight.finished and not self._reported:
            self._reported = True
            self.flight.close_wall_span(self._wall())
            self._post_progress()
            if self.flight.error:
                self.get_logger().error(self.flight.error)
            self.guard.publish()
            self.get_logger().info(self.flight.summary(self._wall()))
        done = [(t, f) for t, f in self._waiting if self.flight.finished or self.flight.tick >= t]
        for item in done:
            self._waiting.remove(item)
            item[1].set_result(self.flight.tick)

    def future_at_tick(self, tick: int) -> Future:
        """A future that is done once the plant has reached ``tick`` or the flight has ended (an
        in-process engine spins its executor until it: ``spin_until_future_complete``)."""
        f = Future()
        self._waiting.append((tick, f))
        self._ended()
        return f

    def flush_outputs(self, timeout_s: float = FLUSH_TIMEOUT_S) -> None:
        """Before exiting: wait until subscribers acknowledged the last step (reliable QoS): a
        message a writer's process takes with it is lost to a reader that had not yet taken it."""
        for pub in (self.pub_clock, self.pub_pose, self.pub_twist, self.pub_truth_pose, self.pub_truth_twist, self.pub_wind,
                    self.pub_applied, self.guard.pub, *self.pub_sensors.values()):
            pub.wait_for_all_acked(Duration(seconds=timeout_s))

    def _start(self) -> None:
        decision = self.flight.try_start(self._graph_ready(), self._wall())
        if decision is StartDecision.START:
            self.get_logger().info(f"flight started: {self.flight.n_ticks} ticks, pace {self.flight.pace:g}")
            self._publish_state()
            self._post_progress()
        self._ended()

    def _lockstep_watch(self) -> None:
        if self.flight.finished:
            return
        if not self.flight.started:
            self._start()
            return
        if self.flight.readers.held_for(self._wall()) > self.params["retry_s"]:
            self._forget_gone_readers()
        if self.flight.check_lockstep(self._wall()) is WatchdogDecision.RETRY:
            self._publish_state()
        self._ended()

    def _on_actuators(self, data: bytes) -> None:
        try:
            ns, ua = messages.joint_values(data)
        except BadMessageError as exc:
            self.guard.refused(topics.ACTUATORS, exc)
            return
        outcome = self.flight.command(ns, ua, time.monotonic_ns())
        if outcome is CommandOutcome.STEP:
            self._step()
        elif outcome is CommandOutcome.STALE:
            self.guard.event("stale command dropped")  # out of order, or older than max_command_age_s
        elif outcome is CommandOutcome.RESUMED:
            self.get_logger().info(f"actuator commands are back at t = {self.flight.stamp_ns() / 1e9:.3f} s: "
                                   f"failsafe {self.flight.ended_failsafe.value} ends")

    def _paced_step(self) -> None:
        if self.flight.finished:
            return
        if not self.flight.primed:  # the first tick is lockstep: its state again until the first command comes
            self._lockstep_watch()
            return
        if self.flight.check_stall(self._wall()):
            self._post_progress()
            self._ended()
            return
        began = self.flight.paced_failsafe()
        if began is not None:
            age = f"no actuator command for {self.flight.failsafe.age_s(self.flight.tick):.2f} s of sim time"
            if began is FailsafeMode.TRIM:
                self.guard.event("failsafe trim", f"{age}: applying hover trim", "error")
            else:
                self.guard.event("failsafe hold", f"{age}: holding the last one")
        self._advance()


def _fly(node: HeliSimNode, executor) -> int:
    """Spin until the flight ends, make sure its last step went out, report the latency."""
    while rclpy.ok() and not node.flight.finished:
        executor.spin_once(timeout_sec=0.1)
        raise_if_foreign(node)
    raise_if_foreign(node, ended=True)
    node.flush_outputs()
    node.get_logger().info(node.flight.latency.summary())
    if node.flight.stalled:
        return STALLED_EXIT
    return 1 if node.flight.error else 0


def main(args=None) -> int:
    return spin_node(HeliSimNode, NODE_NAME, args, run=_fly)


if __name__ == "__main__":
    sys.exit(main())
