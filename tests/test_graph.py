"""The node graph: same flight as the offline engine, reproducible bags in rosbag2's layout."""

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from heli_afsmc.analysis.metrics import compute_metrics
from heli_afsmc.engines.graph import fly_graph
from heli_afsmc.engines.offline import fly_scenario
from heli_common.ros import topics
from heli_common.scenario import Scenario
from heli_controller_node.config import ControllerConfig

from .scene_checks import check_scene_bag

SHORT = Scenario(duration_s=3.0)


def _raw(bag: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with open(bag, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages():
            out.setdefault(channel.topic, []).append(msg.data)
    return out


@pytest.fixture(scope="module")
def graph_flights(tmp_path_factory):
    import os
    base = int(os.environ["ROS_DOMAIN_ID"])
    a = fly_graph(SHORT, "afsmc", tmp_path_factory.mktemp("g1"), domain_id=(base + 50) % 100 + 1)
    b = fly_graph(SHORT, "afsmc", tmp_path_factory.mktemp("g2"), domain_id=(base + 51) % 100 + 1)
    return a, b


def test_graph_equals_offline(graph_flights):
    g = graph_flights[0]
    off = fly_scenario(SHORT, ControllerConfig.from_file(), "afsmc")
    sub = SHORT.rates.substeps
    # Same core objects, same order, same rates: the same floating-point operations.
    np.testing.assert_array_equal(g.record.position, off.record.position[::sub])
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)
    mg, mo = compute_metrics(g.record), compute_metrics(off.record)
    # Metrics differ only by the sampling (control rate in the bag, physics rate offline).
    for key in ("mse_m2", "mae_m", "iae_m_s", "iae_paper", "rise_time_s"):
        assert mg[key] == pytest.approx(mo[key], rel=0.01), key
    assert not mg["diverged"]


@pytest.mark.parametrize("name, offset", [("smc", 52), ("ismc", 53), ("pid", 54)])
def test_graph_equals_offline_for_every_law(name, offset, tmp_path):
    # AFSMC above; every other built-in law through the same interface, bit for bit.
    import os

    g = fly_graph(SHORT, name, tmp_path, domain_id=(int(os.environ["ROS_DOMAIN_ID"]) + offset) % 100 + 1)
    off = fly_scenario(SHORT, ControllerConfig.from_file(), name)
    np.testing.assert_array_equal(g.record.position, off.record.position[::SHORT.rates.substeps])
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)


def test_two_graph_runs_give_identical_payloads(graph_flights):
    a, b = (_raw(g.bag_path) for g in graph_flights)
    assert set(a) == set(topics.BAG_TYPES)
    for topic in topics.FLIGHT_TOPICS + tuple(topics.SCENE_TYPES):
        assert a[topic] == b[topic], topic
    n = int(SHORT.duration_s * SHORT.rates.control_hz)
    assert len(a[topics.POSE]) == len(a[topics.REF_TWIST]) == n + 1 and len(a[topics.ACTUATORS]) == n  # topics.COMMANDS


def test_every_graph_flight_reports_how_it_kept_time(graph_flights):
    from heli_afsmc.bag import metrics_from_bag

    rt = metrics_from_bag(graph_flights[0].bag_path)["realtime"]
    n = int(SHORT.duration_s * SHORT.rates.control_hz)
    assert rt["pace"] == 0.0 and rt["ticks"] == n and rt["sim_time_s"] == SHORT.duration_s
    # Lockstep: the plant steps only on a command, so every tick stepped got one, and nothing failed safe.
    assert rt["ticks_commanded"] == n and rt["controller_ticks_skipped"] == 0
    assert 0.0 <= rt["latency_median_ms"] <= rt["latency_p99_ms"] <= rt["latency_max_ms"]
    assert 0 <= rt["ticks_late"] <= rt["ticks_commanded"]
    assert rt["wall_time_s"] > 0 and rt["realtime_factor"] == pytest.approx(SHORT.duration_s / rt["wall_time_s"])
    assert rt["failsafe_hold_events"] == rt["failsafe_trim_events"] == 0


def test_bag_is_in_rosbag2_layout_and_reads_with_both_readers(graph_flights):
    bag = graph_flights[0].bag_path
    with open(bag, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["geometry_msgs/msg/PoseStamped"].encoding == "ros2msg"
        assert b"MSG: std_msgs/Header" in schemas["geometry_msgs/msg/PoseStamped"].data
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr" and "offered_qos_profiles" in ch.metadata
        meta = list(reader.iter_metadata())
        assert any(m.name == "rosbag2" and "serialized_metadata" in m.metadata for m in meta)
    from mcap_ros2.reader import read_ros2_messages

    seen = {m.channel.topic for m in read_ros2_messages(str(bag))}
    assert seen == set(topics.BAG_TYPES)
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:
        assert {c.topic for c in r.connections} == set(topics.BAG_TYPES)
        conn = next(c for c in r.connections if c.topic == topics.ACTUATORS)
        _, t, raw = next(r.messages(connections=[conn]))
        msg = r.deserialize(raw, conn.msgtype)
        assert list(msg.name) == ["theta_m", "theta_t", "a_s", "b_s"]
        assert t == 0  # log_time is the sim-time stamp


def test_offline_bag_carries_the_graph_bags_payloads(graph_flights, tmp_path):
    """Same states and commands (bit-identical engines), same encoders: the same bytes on every topic."""
    from heli_afsmc.offline_bag import write_offline_bag

    off = fly_scenario(SHORT, ControllerConfig.from_file(), "afsmc")
    bag = write_offline_bag(tmp_path / "offline.mcap", off.record, SHORT, "afsmc")
    graph, offline = _raw(graph_flights[0].bag_path), _raw(bag)

    # No nodes ran offline: no diagnostics; every flight topic byte for byte.
    assert set(offline) == set(topics.FLIGHT_TOPICS) | set(topics.SCENE_TYPES) | {topics.NODE_CONFIG} == set(graph) - {topics.DIAGNOSTICS}
    for topic in set(offline) - {topics.NODE_CONFIG}:
        assert offline[topic] == graph[topic], topic
    # The node configurations: the controller's and the inverter's parameters are the graph's; the
    # plant's differ only where the graph waits for its recorder to start and where its plant tells
    # its supervisor how it steps (the progress file of the stall watchdog).
    from heli_afsmc.bag import _ros_string

    first = lambda raw: {d["node"]: d for d in map(json.loads, map(_ros_string, raw[topics.NODE_CONFIG])) if d["reason"] == "start"}  # noqa: E731
    g_cfg, o_cfg = first(graph), first(offline)
    assert set(o_cfg) == {"heli_sim_node", "heli_controller_node", "heli_inverter_node"}
    for node in ("heli_controller_node", "heli_inverter_node"):
        assert o_cfg[node]["parameters"] == g_cfg[node]["parameters"], node
        assert o_cfg[node]["parameters_sha256"] == g_cfg[node]["parameters_sha256"], node
    start = {"min_state_subscribers", "require_subscribers", "wait_for_recorder", "progress_file"}
    differ = {k for k in g_cfg["heli_sim_node"]["parameters"] if g_cfg["heli_sim_node"]["parameters"][k] != o_cfg["heli_sim_node"]["parameters"].get(k)}
    assert differ <= start, differ
    # The saturation figures read from either bag are the flight's.
    from heli_afsmc.bag import metrics_from_bag

    assert metrics_from_bag(graph_flights[0].bag_path)["saturation"] == metrics_from_bag(bag)["saturation"] == compute_metrics(off.record)["saturation"]


def _messages(bag: Path) -> dict[str, list[tuple[int, int, int, bytes]]]:
    out: dict[str, list[tuple[int, int, int, bytes]]] = {}
    with open(bag, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((msg.log_time, msg.publish_time, msg.sequence, msg.data))
    return out


def test_graph_bag_holds_the_offline_bags_messages_with_their_stamps(graph_flights, tmp_path):
    """Message by message in file order: the same stamps (log and publish time), sequence numbers and
    bytes as the offline engine's bag, which is written in one loop with no recorder, no queue and no
    writer thread: what the recorder's writer thread writes is what a synchronous writer writes."""
    from heli_afsmc.offline_bag import write_offline_bag

    off = fly_scenario(SHORT, ControllerConfig.from_file(), "afsmc")
    offline = _messages(write_offline_bag(tmp_path / "offline.mcap", off.record, SHORT, "afsmc"))
    for graph in graph_flights:
        messages = _messages(graph.bag_path)
        for topic in set(offline) - {topics.NODE_CONFIG}:  # the plant's configuration differs (the test above)
            assert messages[topic] == offline[topic], topic


def test_graph_bag_opens_as_a_3d_scene(graph_flights):
    check_scene_bag(graph_flights[0].bag_path, SHORT.duration_s, SHORT.rates.control_hz)


def test_processes_engine_flight_completes(tmp_path, domain_id):
    g = fly_graph(Scenario(duration_s=1.0), "smc", tmp_path, processes=True, domain_id=domain_id)
    raw = _raw(g.bag_path)
    assert set(raw) == set(topics.BAG_TYPES)  # the path crossed processes, latched
    assert len(raw[topics.POSE]) == 501
    check_scene_bag(g.bag_path, 1.0, Scenario().rates.control_hz, exact_counts=False)
    off = fly_scenario(Scenario(duration_s=1.0), ControllerConfig.from_file(), "smc")
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)


def test_single_threaded_executor_flies_the_same_flight(tmp_path, domain_id):
    """The other executor (the default ones flew graph_flights): the same states and commands, tick for tick."""
    g = fly_graph(SHORT, "afsmc", tmp_path, domain_id=domain_id, executor="single")
    off = fly_scenario(SHORT, ControllerConfig.from_file(), "afsmc")
    np.testing.assert_array_equal(g.record.position, off.record.position[::SHORT.rates.substeps])
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)


def test_executor_defaults_and_refusals():
    from heli_afsmc.engines.graph import resolve_executor

    assert resolve_executor(None) == "events" and resolve_executor("single") == "single"
    with pytest.raises(ValueError, match="unknown"):
        resolve_executor("multi")


@pytest.mark.parametrize("profile", ["servo", "digital_servo"])
def test_graph_equals_offline_on_a_servo_flight(tmp_path, domain_id, profile):
    """Servo and flapping states (the flapping lagging the body rate) are plant state: the graph
    integrates them exactly as offline, and the bag holds the applied Ua beside the commanded one."""
    from heli_common.scenario import PROFILE_DEFAULTS

    servo = Scenario(duration_s=2.0, actuators=PROFILE_DEFAULTS[profile])
    g = fly_graph(servo, "afsmc", tmp_path, domain_id=domain_id)
    off = fly_scenario(servo, ControllerConfig.from_file(), "afsmc")
    np.testing.assert_array_equal(g.record.position, off.record.position[::servo.rates.substeps])
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)
    np.testing.assert_array_equal(g.record.actuators_applied, off.record.actuators_applied)
    assert not np.array_equal(off.record.actuators_applied, off.record.actuators)


@pytest.mark.parametrize("profile", ["ardupilot_sitl", "digital_servo"])
def test_graph_equals_offline_with_the_actuator_compensation(tmp_path, domain_id, profile):
    """The parameter file `heli-afsmc design` writes for a profile (the controller's predictor and
    rate-damping term, the inverter's lead and limits; digital_servo has servo lags, rate limits and
    ranges) flies the graph as the offline engine flies it: the models' state is the nodes' own,
    from their own commands and stamps."""
    from heli_afsmc.analysis.loop_design import design_loops, parameter_file
    from heli_common.scenario import PROFILE_DEFAULTS
    from heli_inverter_node.config import load_lead, load_limits

    flight = Scenario(duration_s=2.0, actuators=PROFILE_DEFAULTS[profile])
    params = tmp_path / "compensated.yaml"
    params.write_text(parameter_file(design_loops(flight.actuators, flight.rates, ControllerConfig.from_file(), compensation=True), "test"))
    assert load_lead(params).enabled and ControllerConfig.from_file(params).compensation_delay_s == flight.actuators.delay_s
    g = fly_graph(flight, "afsmc", tmp_path / "g", params_file=params, domain_id=domain_id)
    off = fly_scenario(flight, ControllerConfig.from_file(params), "afsmc", limits=load_limits(params), lead=load_lead(params))
    plain = fly_scenario(flight, ControllerConfig.from_file(), "afsmc")
    np.testing.assert_array_equal(g.record.position, off.record.position[::flight.rates.substeps])
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)
    assert not np.array_equal(off.record.actuators, plain.record.actuators)  # the compensation is on


def test_graph_equals_offline_on_waypoints_and_a_scripted_setpoint(tmp_path, domain_id):
    """The waypoint spline and a setpoint's transition are computed by the same code in
    trajectory_node (one tick at a time) and offline (every tick at once): the same flight."""
    route = tmp_path / "route.csv"
    route.write_text("t_s,x_m,y_m,z_m,yaw_rad\n0,0,0,0,0\n1,0,0,2,0.2\n2,1,1,3,0.4\n")
    from heli_common.scenario import scenario_from_dict

    scen = scenario_from_dict({"duration_s": 2.5, "trajectory": {"waypoints": str(route)},
                               "setpoints": [{"t_s": 1.5011, "position": [0.0, 0.5, 2.5], "yaw": -0.3}]})
    g = fly_graph(scen, "afsmc", tmp_path / "g", domain_id=domain_id)
    off = fly_scenario(scen, ControllerConfig.from_file(), "afsmc")
    np.testing.assert_array_equal(g.record.reference, off.record.reference[::scen.rates.substeps])
    np.testing.assert_array_equal(g.record.position, off.record.position[::scen.rates.substeps])
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)
    from heli_afsmc.bag import flight_info

    recorded = flight_info(g.bag_path)["scenario"]
    assert recorded["setpoints"] == [{"t_s": 1.5011, "position": [0.0, 0.5, 2.5], "yaw": -0.3}]
    assert recorded["trajectory"] == {"waypoints": str(route.resolve())}


# -- a sensor suite: the plant's sensors, the estimator node, the controller on the estimate ------

SUITE_FLIGHT_S = 1.0  # long enough for every sensor of every suite to be fused (RTK: 10 Hz, 100 ms late; GNSS 5 Hz, 150 ms)


def _estimates(bag: Path) -> np.ndarray:
    """The position of every /heli/estimate/pose of a bag, in stamp order."""
    from heli_common.ros.messages import mocap_values

    return np.array([mocap_values(d)[1][0:3] for d in _raw(bag)[topics.ESTIMATE_POSE]])


@pytest.mark.parametrize("name, offset", [("mocap", 55), ("rtk_gps_ins", 56), ("gps_ins", 57)])
def test_graph_equals_offline_with_a_sensor_suite(name, offset, tmp_path):
    """The sensors sample the plant node's physics steps, their messages reach the estimator node,
    whose estimate the controller flies on: the offline engine's flight bit for bit, and the bag
    holds every sensor topic of the suite, the estimate and the odometry."""
    import os

    from heli_common.scenario import scenario_from_dict

    scenario = scenario_from_dict({"duration_s": SUITE_FLIGHT_S, "sensors": {"suite": name, "seed": 5}})
    g = fly_graph(scenario, "afsmc", tmp_path, domain_id=(int(os.environ["ROS_DOMAIN_ID"]) + offset) % 100 + 1)
    off = fly_scenario(scenario, ControllerConfig.from_file(), "afsmc")
    np.testing.assert_array_equal(g.record.position, off.record.position[::scenario.rates.substeps])
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)
    n = int(SUITE_FLIGHT_S * scenario.rates.control_hz)
    estimate = _estimates(g.bag_path)
    assert len(estimate) == n + 1  # every tick's, the last state's too
    np.testing.assert_array_equal(estimate[:n], off.record.measured[:, 0:3])  # what the offline controller read
    raw = _raw(g.bag_path)
    aiding = {"mocap": [topics.MOCAP_POSE], "rtk_gps_ins": [topics.GNSS_ODOMETRY, topics.MAGNETIC_FIELD],
              "gps_ins": [topics.GNSS_ODOMETRY, topics.MAGNETIC_FIELD, topics.PRESSURE]}[name]
    assert set(raw) == set(topics.BAG_TYPES) | set(topics.suite_topics([k for k, t in topics.AIDING_TOPICS.items() if t in aiding]))
    imu_hz = scenario.suite.imu.rate_hz
    assert len(raw[topics.IMU]) == int(SUITE_FLIGHT_S * imu_hz) and len(raw[topics.ODOMETRY]) == n + 1
    for topic in aiding:  # every reading sampled whose latency has passed by the end
        sensor = getattr(scenario.suite, next(k for k, t in topics.AIDING_TOPICS.items() if t == topic))
        arrived = (SUITE_FLIGHT_S - sensor.latency_s) * sensor.rate_hz
        assert len(raw[topic]) == int(round(arrived)), topic
    assert not np.array_equal(off.record.measured[:, 0:3], off.record.states[:-1:scenario.rates.substeps, 0:3])  # the estimate, not the truth


def test_the_processes_engine_stops_the_recorder_only_once_it_has_the_flights_end(tmp_path, domain_id, monkeypatch):
    """A recorder that falls behind at the end (stopped for 4 s of wall time from 20 ticks before
    the end: a process starved of the CPU) still writes the whole flight: the plant waits for its
    acknowledgements and the supervisor for its word (heli_bag_recorder's done_file), not a fixed time."""
    import os
    import signal
    import threading

    from heli_afsmc.engines.graph import PROGRESS_FILE
    from heli_common.flightwatch import ProgressBoard
    from heli_common.ros.rosenv import FASTDDS_PROFILE

    # SIGSTOP stops the recorder's DDS threads too: with the profile's 3 s lease the others would
    # drop it as dead (what a lease is for), so this flight's participants keep Fast DDS's 20 s.
    profile = tmp_path / "fastdds_lease20.xml"
    profile.write_text(Path(FASTDDS_PROFILE).read_text().replace("<sec>3</sec>", "<sec>20</sec>"))
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(profile))

    scenario = Scenario(duration_s=1.0)
    n_ticks = 500
    held = {}

    def starve_recorder(procs, _respawn):
        board = tmp_path / PROGRESS_FILE
        if held or not board.exists() or board.stat().st_size == 0:
            return
        reader = ProgressBoard(board)
        tick = reader.read()[0]
        reader.close()
        if tick >= n_ticks - 20:
            pid = procs["heli_bag_recorder"].pid
            os.kill(pid, signal.SIGSTOP)
            held["timer"] = threading.Timer(4.0, os.kill, (pid, signal.SIGCONT))  # longer than the plant's 2 s wait for acks
            held["timer"].start()

    try:
        g = fly_graph(scenario, "smc", tmp_path, processes=True, domain_id=domain_id, fault=starve_recorder)
    finally:
        if "timer" in held:
            held["timer"].join()
    assert held, "the recorder was not stopped before the end"
    raw = _raw(g.bag_path)
    for topic in topics.COMMANDS:
        assert len(raw[topic]) == n_ticks, topic  # ticks 0 .. n-1, none lost at the end
    for topic in (topics.POSE, topics.REF_ACCEL):
        assert len(raw[topic]) == n_ticks + 1, topic  # ticks 0 .. n
    from heli_afsmc.bag import metrics_from_bag

    assert "bag_lost_messages" not in metrics_from_bag(g.bag_path)  # and the bag's own account agrees


def test_a_lockstep_flight_waits_for_a_recorder_that_falls_a_history_behind(tmp_path, domain_id, monkeypatch):
    """A recorder stopped for 3 s of wall time mid-flight (a process starved of the CPU) while the
    chain could step the rest of the flight: the plant waits for its progress reports
    (/heli/reader_progress) instead of running more than a writer's history (500 messages) ahead,
    so the bag has every tick, and the flight's figures say it waited. Without the wait this bag
    had 701 of its 1500 virtual controls (measured with the wait taken out)."""
    import os
    import signal
    import threading

    from heli_afsmc.bag import metrics_from_bag
    from heli_afsmc.engines.graph import PROGRESS_FILE
    from heli_common.flightwatch import ProgressBoard
    from heli_common.ros.rosenv import FASTDDS_PROFILE

    profile = tmp_path / "fastdds_lease20.xml"  # a stopped process keeps its participant (see the test above)
    profile.write_text(Path(FASTDDS_PROFILE).read_text().replace("<sec>3</sec>", "<sec>20</sec>"))
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(profile))
    scenario = Scenario(duration_s=3.0)
    n_ticks = 1500
    held = {}

    def starve_recorder(procs, _respawn):
        board = tmp_path / PROGRESS_FILE
        if held or not board.exists() or board.stat().st_size == 0:
            return
        reader = ProgressBoard(board)
        tick = reader.read()[0]
        reader.close()
        if tick >= 200:  # 1300 ticks left, more than a writer's history of 500
            pid = procs["heli_bag_recorder"].pid
            os.kill(pid, signal.SIGSTOP)
            held["timer"] = threading.Timer(3.0, os.kill, (pid, signal.SIGCONT))
            held["timer"].start()

    try:
        g = fly_graph(scenario, "smc", tmp_path, processes=True, domain_id=domain_id, fault=starve_recorder)
    finally:
        if "timer" in held:
            held["timer"].join()
    assert held, "the recorder was not stopped"
    raw = _raw(g.bag_path)
    for topic in topics.COMMANDS:
        assert len(raw[topic]) == n_ticks, topic
    for topic in topics.PER_STATE_TOPICS:
        assert len(raw[topic]) == n_ticks + 1, topic
    metrics = metrics_from_bag(g.bag_path)
    assert "bag_lost_messages" not in metrics
    # It waited at least once, for about the stop: the stop less the window's 250 ticks the chain still stepped.
    assert metrics["realtime"]["reader_wait_events"] >= 1 and metrics["realtime"]["reader_wait_s"] > 1.0


def test_the_supervisor_waits_for_the_recorders_word_and_says_when_it_does_not_come(tmp_path):
    """wait_for_recorder returns when the done file appears, not before; a recorder that exits
    first or says nothing within the timeout is one line naming it."""
    import subprocess
    import sys
    import threading

    from heli_afsmc.engines.graph import wait_for_recorder

    done = tmp_path / "recorder.done"
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        said = threading.Timer(0.3, done.write_text, ("complete\n",))
        said.start()
        wait_for_recorder(alive, done, None, timeout_s=30.0)
        said.join()
        assert done.exists()
        done.unlink()
        with pytest.raises(RuntimeError, match=r"did not take the flight's last messages within 0.2 s"):
            wait_for_recorder(alive, done, None, timeout_s=0.2)
    finally:
        alive.kill()
        alive.wait()
    log = tmp_path / "heli_bag_recorder.log"
    log.write_text("[ERROR] writing bag failed: disk full\n")
    with pytest.raises(RuntimeError, match=r"exited with status -9 before it had the flight's last messages: .*disk full; see "):
        wait_for_recorder(alive, done, log, timeout_s=30.0)


def test_processes_engine_flies_a_sensor_suite_as_offline(tmp_path, domain_id):
    from heli_common.scenario import scenario_from_dict

    scenario = scenario_from_dict({"duration_s": SUITE_FLIGHT_S, "sensors": {"suite": "mocap", "seed": 2}})
    g = fly_graph(scenario, "smc", tmp_path, processes=True, domain_id=domain_id)
    off = fly_scenario(scenario, ControllerConfig.from_file(), "smc")
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)
    np.testing.assert_array_equal(_estimates(g.bag_path)[:-1], off.record.measured[:, 0:3])


def test_an_in_process_graph_subscribes_to_clock_once(tmp_path, domain_id):
    """Every sim-time node of the in-process graph keeps sim time (use_sim_time, now() follows the
    plant) from the one TimeSource subscription node_main.share_sim_clock leaves: the controller
    and the inverter, which read /clock for nothing else, no longer subscribe to it."""
    seen = []

    def look(nodes, _ex):
        sim = nodes["heli_sim_node"]
        timed = [n for n in nodes.values() if n.get_parameter("use_sim_time").value]
        seen.append(([i.node_name for i in sim.get_subscriptions_info_by_topic("/clock")], len(timed),
                     {n.get_clock().now().nanoseconds for n in timed}))

    fly_graph(Scenario(duration_s=2.0), "smc", tmp_path, domain_id=domain_id, fault=look)
    subscribers, timed, clocks = seen[-1]
    assert timed >= 4 and "heli_controller_node" not in subscribers and "heli_inverter_node" not in subscribers
    assert subscribers.count("trajectory_node") == 2  # the shared TimeSource's, and the node's own (it steps on /clock)
    assert len(clocks) == 1 and clocks.pop() > 0  # every sim-time node's clock at the plant's one sim time
