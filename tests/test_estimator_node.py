"""heli_estimator_node on its own: a hand-driven flight of sensor messages, bad readings among them."""

import json
import math
import time

import numpy as np
import pytest
import rclpy

from heli_common.params import NOMINAL
from heli_common.paramspec import DEFAULT_PARAMS_FILE
from heli_common.scenario import scenario_from_dict, suite_to_parameter

from .test_nodes import ctx  # noqa: F401  (a Context per test, in its own domain)

G = NOMINAL.g  # the filter's gravity: an IMU at rest reads it as specific force, and the filter holds still


def _cli(suite: str) -> list[str]:
    return ["--ros-args", "--params-file", str(DEFAULT_PARAMS_FILE), "-p", "use_sim_time:=false", "-p", f"scenario.sensor_suite:='{suite}'"]


def test_nan_readings_are_gated_counted_on_diagnostics_and_the_estimate_stays_finite(ctx):  # noqa: F811
    """At rest on the pad: each tick's clock, IMU samples and due motion-capture fixes, one IMU sample
    and one fix NaN, one fix 10 sigma off. Every tick's estimate comes, finite, near the pad; the
    filter's counts of what it refused reach /diagnostics; no callback raises."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped

    from heli_common.ros import messages, qos, topics
    from heli_common.ros.msgdefs import message_class
    from heli_common.ros.node_main import make_executor
    from heli_common.ros.sensor_wire import SensorWire
    from heli_estimator_node.fusion import FusionTicks
    from heli_estimator_node.node import HeliEstimatorNode

    scenario = scenario_from_dict({"sensors": {"suite": "mocap"}})
    suite = scenario.suite
    node = HeliEstimatorNode(context=ctx, cli_args=_cli(suite_to_parameter(suite)))
    feeder = rclpy.create_node("feeder", context=ctx)
    wire, schedule = SensorWire(suite), FusionTicks(suite, scenario.rates, G, np.zeros(12))
    pubs = {t: feeder.create_publisher(message_class(topics.SUITE_TYPES[t]), t, qos.FLIGHT_DATA) for t in (topics.IMU, topics.MOCAP_POSE)}
    pubs[topics.CLOCK] = feeder.create_publisher(message_class(topics.TYPES[topics.CLOCK]), topics.CLOCK, qos.CLOCK)
    estimates, statuses = {}, []
    feeder.create_subscription(PoseWithCovarianceStamped, topics.ESTIMATE_POSE, lambda m: estimates.__setitem__(
        m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, (m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z)),
        qos.FLIGHT_DATA)
    feeder.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, lambda m: statuses.extend(m.status), qos.DIAGNOSTICS)
    ex = make_executor("single", ctx)
    ex.add_node(node)
    ex.add_node(feeder)
    period, per_tick = scenario.rates.control_period_ns, suite.imu.rate_hz // scenario.rates.control_hz
    start = (3.0, -2.0, 0.0)  # the parameter file's start (the node's scenario.initial_position)
    bad_fixes = {20: (math.nan,) * 3, 40: (start[0] + 10 * suite.mocap.position_sigma_m, start[1], start[2])}
    ticks = 60

    def spin_until(done, seconds=10.0):
        deadline = time.monotonic() + seconds
        while not done() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        return done()

    try:
        assert spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()))
        for k in range(ticks):
            for step in range(max(1, (k - 1) * per_tick + 1), k * per_tick + 1):
                gyro = (math.nan, 0.0, 0.0) if step == 31 else (0.0, 0.0, 0.0)
                pubs[topics.IMU].publish(messages.imu(wire.stamp_ns(step), gyro, (0.0, 0.0, G), 1e-8, 1e-6))
            for _kind, stamp in schedule.due_readings(k):
                pos = bad_fixes.get(stamp, start)
                pubs[topics.MOCAP_POSE].publish(messages.pose_with_covariance(wire.stamp_ns(stamp), pos, (0.0, 0.0, 0.0, 1.0), [0.0] * 36))
            pubs[topics.CLOCK].publish(messages.clock(k * period))
            assert spin_until(lambda ns=k * period: ns in estimates), k  # the tick's estimate before the next tick's messages
        values = {}

        def counted():
            mine = [s for s in statuses if s.name == "heli_estimator_node: inputs"]
            values.update({kv.key: int(kv.value) for kv in mine[-1].values} if mine else {})
            return values.get("filter: mocap_nonfinite") == 1

        assert spin_until(counted, 5.0)  # /diagnostics goes out once a second (steady clock)
        assert values["filter: imu_nonfinite"] == 1 and values["filter: mocap_gated"] == 1
        got = np.array([estimates[k * period] for k in range(ticks)])
        assert np.all(np.isfinite(got))
        # At rest with a held IMU sample and two refused fixes, the estimate stays on the pad well
        # within the fixes' own 0.5 mm (the 10-sigma fix would have pulled it by about 1 mm).
        assert np.abs(got - start).max() < suite.mocap.position_sigma_m
    finally:
        node.destroy_node()
        feeder.destroy_node()


def test_the_node_refuses_a_missing_or_bad_suite_in_one_line(ctx):  # noqa: F811
    from heli_estimator_node.node import HeliEstimatorNode

    with pytest.raises(ValueError, match="scenario.sensor_suite") as exc:
        HeliEstimatorNode(context=ctx, cli_args=_cli(""))
    assert "\n" not in str(exc.value)
    bad = json.dumps({"suite": "mocap", "mocap": {"rate_hz": 300}})
    with pytest.raises(ValueError, match="sensors.mocap.rate_hz"):
        HeliEstimatorNode(context=ctx, cli_args=_cli(bad))
