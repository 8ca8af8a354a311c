"""Node-level behaviour, each test with its own Context and domain, one executor, no sleeps."""

import time

import pytest
import rclpy
import rclpy.executors
from rclpy.context import Context
from rclpy.parameter import Parameter

from heli_common.paramspec import DEFAULT_PARAMS_FILE

CLI = ["--ros-args", "--params-file", str(DEFAULT_PARAMS_FILE)]


@pytest.fixture
def ctx(domain_id):
    c = Context()
    rclpy.init(context=c, domain_id=domain_id)
    yield c
    rclpy.try_shutdown(context=c)


def test_controller_rejects_invalid_parameters_and_keeps_the_old_ones(ctx):
    from heli_controller_node.node import HeliControllerNode

    node = HeliControllerNode(context=ctx, cli_args=CLI)
    try:
        before = node.get_parameter("smc.eta_position").value
        for name, value, why in [
            ("smc.eta_position", [-1.0, 1.0, 1.0], "outside"),
            ("controller", "lqr", "not one of"),
            ("shared.c_position", [1.0, 1.0], "3 values"),
            ("afsmc.gain_position", -5.0, ""),
        ]:
            res = node.set_parameters([Parameter(name, value=value)])[0]
            assert not res.successful, name
            assert why in res.reason
        assert list(node.get_parameter("smc.eta_position").value) == list(before)
        # Rates are read-only: a rate that would break the control grid cannot be set at run time.
        res = node.set_parameters([Parameter("rates.adaptation_hz", value=300)])[0]
        assert not res.successful
        ok = node.set_parameters([Parameter("afsmc.eta_attitude", value=[0.2, 0.2, 0.2])])[0]
        assert ok.successful and list(node.controller.eta[3:]) == [0.2, 0.2, 0.2]
        ok = node.set_parameters([Parameter("controller", value="smc")])[0]
        assert ok.successful and node.controller.name == "smc"
    finally:
        node.destroy_node()


def test_invalid_start_up_parameter_is_refused(ctx):
    from heli_controller_node.node import HeliControllerNode

    with pytest.raises(Exception, match="tilt_max_deg"):
        # The params file names the node, which beats a plain -p: address the node in the override too.
        HeliControllerNode(context=ctx, cli_args=CLI + ["-p", "heli_controller_node:shared.tilt_max_deg:=95.0"])


def test_every_parameter_has_a_description_and_range(ctx):
    from heli_controller_node.node import HeliControllerNode

    node = HeliControllerNode(context=ctx, cli_args=CLI)
    try:
        for name in ("shared.tilt_max_deg", "rates.control_hz", "afsmc.gain_position"):
            d = node.describe_parameter(name)
            assert d.description
            assert d.floating_point_range or d.integer_range
    finally:
        node.destroy_node()


@pytest.mark.parametrize("executor", ["single", "events"])
def test_controller_timers_fire_at_their_rates_on_sim_time(ctx, executor):
    """Drive /clock by hand over 0.1 s of sim time, lockstep-style (each tick once its timers ran):
    50 control, 25 approximation, 10 adaptation fires, on either executor."""
    from rosgraph_msgs.msg import Clock as ClockMsg

    from heli_common.ros.messages import to_time
    from heli_controller_node.node import HeliControllerNode

    node = HeliControllerNode(context=ctx, cli_args=CLI)
    clock_node = rclpy.create_node("test_clock", context=ctx)
    from heli_common.ros.node_main import make_executor

    ex = make_executor(executor, ctx)
    ex.add_node(node)
    ex.add_node(clock_node)
    counts = {"control": 0, "approximation": 0, "adaptation": 0}
    orig = node._on_timer

    def counting(name):
        counts[name] += 1
        orig(name)

    node._on_timer = counting
    for name, tmr in node.loop_timers.items():
        tmr.callback = lambda n=name: node._on_timer(n)
    pub = clock_node.create_publisher(ClockMsg, "/clock", 10)
    try:
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        for k in range(1, 51):
            target = k * 2_000_000
            pub.publish(ClockMsg(clock=to_time(target)))
            # Spin until the controller's clock has this tick and its due timers have run.
            due = sum(1 for n, e in (("control", 1), ("approximation", 2), ("adaptation", 5)) if k % e == 0)
            fired_before = sum(counts.values())
            deadline = time.monotonic() + 5
            while (node.get_clock().now().nanoseconds < target or sum(counts.values()) - fired_before < due) and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
        assert counts == {"control": 50, "approximation": 25, "adaptation": 10}
    finally:
        node.destroy_node()
        clock_node.destroy_node()


def test_malformed_cdr_is_refused_by_every_node_and_the_recorder_keeps_going(ctx, tmp_path):
    # The nodes take raw CDR: a truncated or garbage buffer from a foreign publisher must be a
    # counted refusal, never an exception in a callback.
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from heli_bag_recorder.node import HeliBagRecorder
    from heli_common.ros import messages, qos, topics
    from heli_controller_node.node import HeliControllerNode
    from heli_inverter_node.node import HeliInverterNode
    from heli_sim_node.node import HeliSimNode

    bag = tmp_path / "r.mcap"
    nodes = [HeliControllerNode(context=ctx, cli_args=CLI), HeliInverterNode(context=ctx, cli_args=CLI),
             HeliSimNode(context=ctx, cli_args=CLI), HeliBagRecorder(context=ctx, cli_args=CLI + ["-p", f"heli_bag_recorder:output:={bag}"])]
    ctrl, inv, sim, rec = nodes
    intruder = rclpy.create_node("intruder", context=ctx)
    pubs = {t: intruder.create_publisher(c, t, qos.FLIGHT_DATA) for t, c in
            ((topics.POSE, PoseStamped), (topics.VIRTUAL_CONTROL, WrenchStamped), (topics.ACTUATORS, JointState))}
    ex = SingleThreadedExecutor(context=ctx)
    for n in nodes + [intruder]:
        ex.add_node(n)
    try:
        deadline = time.monotonic() + 10
        while min(p.get_subscription_count() for p in pubs.values()) < 2 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        # Stamped at a tick the plant (which may start its own flight here) has not reached.
        t_good = 2_000_000_000
        good = messages.pose(t_good, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0))
        for p in pubs.values():
            p.publish(good[:-5])  # truncated
            p.publish(b"\x00\x01\x00\x00" + b"\xff" * 3)  # a header that is not there
        pubs[topics.POSE].publish(good)
        deadline = time.monotonic() + 10
        k_good = t_good // ctrl.period_ns
        while (rec.last_data.get(topics.POSE) != good or ctrl.guard.counts.get("/heli/pose: cdr", 0) < 2
               or "pose" not in ctrl.ticks.pending(k_good)):
            assert time.monotonic() < deadline, (dict(ctrl.guard.counts), rec.last_stamp)
            ex.spin_once(timeout_sec=0.05)
        def refused(node, topic):  # a truncated pose read as a JointState may fail on a field, not on the layout
            return sum(v for k, v in node.guard.counts.items() if k.startswith(topic + ":"))

        while refused(inv, topics.VIRTUAL_CONTROL) < 2 or refused(sim, topics.ACTUATORS) < 2:
            assert time.monotonic() < deadline, (dict(inv.guard.counts), dict(sim.guard.counts))
            ex.spin_once(timeout_sec=0.05)
        assert list(ctrl.ticks.pending(k_good)["pose"][0]) == [1.0, 2.0, 3.0]  # the good one after the bad ones is taken
    finally:
        for n in nodes + [intruder]:
            n.destroy_node()
    from mcap.reader import make_reader

    with open(bag, "rb") as f:
        datas = [m.data for _, c, m in make_reader(f).iter_messages() if c.topic == topics.POSE and m.log_time == t_good]
    # What was on the wire with a stamp is kept (the bag reader drops it as the nodes did); the
    # buffer too short to hold a stamp cannot be logged at a time and is not.
    assert datas == [good[:-5], good]


def test_match_table_takes_the_fewest_matched_readers_and_every_reader():
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    from heli_common.ros.matching import READER, WRITER, MatchTable

    table = MatchTable()
    assert table.readers_matched("/a") == 0 and table.every_reader_matched()  # nobody reported yet
    table.update(DiagnosticStatus(name="/n1", values=[KeyValue(key=WRITER + "/a", value="2"), KeyValue(key=READER + "/b", value="1")]))
    table.update(DiagnosticStatus(name="/n2", values=[KeyValue(key=WRITER + "/a", value="1"), KeyValue(key=READER + "/c", value="0")]))
    assert table.readers_matched("/a") == 1  # the slowest writer decides: its samples are the ones lost
    assert not table.every_reader_matched()
    table.update(DiagnosticStatus(name="/n2", values=[KeyValue(key=WRITER + "/a", value="3"), KeyValue(key=READER + "/c", value="1")]))
    assert table.readers_matched("/a") == 2 and table.every_reader_matched()  # a node's newest report replaces its last
    table.update(DiagnosticStatus(name="/n3", values=[KeyValue(key=WRITER + "/a", value="many")]))  # not a count: ignored
    assert table.readers_matched("/a") == 2
    assert table.satisfied({"/a": 2}, own={}) and not table.satisfied({"/a": 3}, own={})
    assert table.satisfied({"/a": 3}, own={"/a": 3})  # the asking node's own writer is asked, not the reports
    assert not table.satisfied({"/d": 1}, own={})  # a topic nobody reported has no readers yet


@pytest.mark.parametrize("text, required", [("", {}), (" /a=2, /b ,", {"/a": 2, "/b": 1}), ("/clock=3", {"/clock": 3})])
def test_require_subscribers_parses_topic_counts(text, required):
    from heli_common.ros.matching import parse_required

    assert parse_required(text) == required


@pytest.mark.parametrize("text", ["/a=two", "a=1", "/a=-1", "/a=1.5"])
def test_require_subscribers_refuses_what_is_not_a_topic_count(text):
    from heli_common.ros.matching import parse_required

    with pytest.raises(ValueError, match="require_subscribers: .* is not /topic=count"):
        parse_required(text)


def test_match_reporter_announces_both_sides_of_each_match_and_stops_with_sim_time(ctx):
    """A node's writers' matched readers and readers' matched writers, announced latched as they
    change; the poll stops once the node's sim time has started."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock as ClockMsg

    from heli_common.ros import qos, topics
    from heli_common.ros.matching import MatchReporter, MatchTable
    from heli_common.ros.messages import to_time

    probe = rclpy.create_node("probe", context=ctx, parameter_overrides=[Parameter("use_sim_time", value=True)])
    probe.create_publisher(PoseStamped, topics.POSE, qos.FLIGHT_DATA)
    probe.create_subscription(PoseStamped, topics.REF_POSE, lambda _m: None, qos.FLIGHT_DATA)
    reporter = MatchReporter(probe)
    listener = rclpy.create_node("listener", context=ctx)
    table = MatchTable()
    reports = []
    listener.create_subscription(DiagnosticStatus, topics.PUBLISHER_MATCHES, lambda m: (reports.append(m), table.update(m)),
                                 qos.LATCHED_HISTORY)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    for n in (probe, listener):
        ex.add_node(n)

    def spin_until(cond, seconds=10.0):
        deadline = time.monotonic() + seconds
        while not cond() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        return cond()

    peer = None
    try:
        assert spin_until(lambda: bool(reports))
        assert table.readers_matched(topics.POSE) == 0 and not table.every_reader_matched()  # nobody on the other side yet
        peer = rclpy.create_node("peer", context=ctx)
        peer.create_subscription(PoseStamped, topics.POSE, lambda _m: None, qos.FLIGHT_DATA)
        peer.create_publisher(PoseStamped, topics.REF_POSE, qos.FLIGHT_DATA)
        clock = peer.create_publisher(ClockMsg, topics.CLOCK, qos.CLOCK)
        ex.add_node(peer)
        assert spin_until(lambda: table.readers_matched(topics.POSE) == 1 and table.every_reader_matched())
        assert not reporter.timer.is_canceled()
        clock.publish(ClockMsg(clock=to_time(2_000_000)))  # sim time starts
        assert spin_until(reporter.timer.is_canceled)
    finally:
        for n in (probe, listener, peer):
            if n is not None:
                n.destroy_node()


def test_throttled_log_writes_once_per_period_per_key_at_either_level(ctx, monkeypatch):
    from heli_common.ros.diagnostics import ThrottledLog

    node = rclpy.create_node("throttled", context=ctx)
    try:
        log = ThrottledLog(node, period_s=3600.0)  # nothing repeats within the test
        log("w", "a warning")
        log("e", "an error", "error")  # rclpy raises if one call site changes level: the real logger, both levels
        written = []

        class Recording:
            def warning(self, m):
                written.append(("warning", m))

            def error(self, m):
                written.append(("error", m))

        monkeypatch.setattr(node, "get_logger", Recording)
        for _ in range(3):
            log("a", "first a")
            log("b", "first b", "error")
            log("w", "again")  # within the period of the first "w"
        assert written == [("warning", "first a"), ("error", "first b")]
    finally:
        node.destroy_node()


def test_trajectory_node_follows_a_setpoint_from_the_next_tick(ctx):
    """A PoseStamped on /heli/setpoint: the reference leaves its trajectory at the next control tick,
    exactly as :class:`Commanded` computes it."""
    import numpy as np
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from heli_common.commands import Setpoint
    from heli_common.ros import messages, qos, topics
    from trajectory_node.commanded import Commanded
    from trajectory_node.node import TrajectoryNode
    from trajectory_node.reference import Figure8

    PERIOD_NS = 2_000_000  # 500 Hz

    node = TrajectoryNode(context=ctx, cli_args=CLI)
    driver = rclpy.create_node("driver", context=ctx)
    clock = driver.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
    setpoint = driver.create_publisher(PoseStamped, topics.SETPOINT, qos.SETPOINT)
    got = {}
    driver.create_subscription(PoseStamped, topics.REF_POSE, lambda d: got.__setitem__(messages.pose_values(d)[0], messages.pose_values(d)[1]),
                               qos.FLIGHT_DATA, raw=True)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(driver)

    def spin_until(cond, seconds=10.0):
        deadline = time.monotonic() + seconds
        while not cond():
            assert time.monotonic() < deadline
            ex.spin_once(timeout_sec=0.05)

    try:
        spin_until(lambda: clock.get_subscription_count() >= 1 and setpoint.get_subscription_count() >= 1
                   and node.pub_pose.get_subscription_count() >= 1)
        k = 5000  # 10 s at 500 Hz: the figure-8 is about to start
        clock.publish(messages.clock(k * PERIOD_NS))
        spin_until(lambda: k * PERIOD_NS in got)
        setpoint.publish(messages.pose(0, (1.0, 2.0, 12.0), (0.0, 0.0, 0.7)))
        spin_until(lambda: node.pending is not None)
        for j in (1, 2, 500):
            clock.publish(messages.clock((k + j) * PERIOD_NS))
            spin_until(lambda ns=(k + j) * PERIOD_NS: ns in got)
    finally:
        node.destroy_node()
        driver.destroy_node()
    expected = Commanded(Figure8(), PERIOD_NS)
    expected.command((k + 1) * PERIOD_NS / 1e9, Setpoint(0.0, (1.0, 2.0, 12.0), 0.7))
    for j in (0, 1, 2, 500):
        pos, euler = got[(k + j) * PERIOD_NS]
        want = expected((k + j) * PERIOD_NS / 1e9)
        np.testing.assert_allclose(pos, want.position, atol=1e-12)
        assert euler[2] == pytest.approx(float(want.yaw), abs=1e-6)  # through a float64 quaternion
    assert len(node.trajectory.transitions) == 1 and node.trajectory.transitions[0].t0 == (k + 1) * PERIOD_NS / 1e9
