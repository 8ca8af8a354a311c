"""``make bench``: speed and memory of the engines, the messaging floor, controller step times.

Prints the figures and writes ``out/bench/BENCHMARKS.md`` and ``out/bench/bench.json``; the tracked
BENCHMARKS.md is updated by hand from it (a run on a loaded machine should not replace the last
good one by itself). Each measurement runs in a fresh subprocess so its
peak RSS is its own. Nothing here asserts a time: these are measurements, not tests.
"""

from __future__ import annotations

import collections
import json
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from heli_common.ros import topics
from heli_common.ros.rosenv import apply_network_defaults, domain_id
from heli_controller_node import BUILTIN_LAWS

ROOT = Path(__file__).resolve().parent.parent


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _offline(controller: str, duration: float) -> dict:
    from heli_afsmc.engines.offline import fly_scenario
    from heli_common.scenario import Scenario
    from heli_controller_node.config import ControllerConfig

    cfg = ControllerConfig.from_file()
    fly_scenario(Scenario(duration_s=0.1), cfg, controller)  # load the compiled kernel from its cache
    res = fly_scenario(Scenario(duration_s=duration), cfg, controller)
    from heli_afsmc.analysis.metrics import compute_metrics

    return {"wall_s": res.wall_time_s, "rtf": duration / res.wall_time_s, "maxrss_mb": _maxrss_mb(),
            "mae_after_15s_m": compute_metrics(res.record)["mae_after_15s_m"]}


def _controller_steps(controller: str) -> dict:
    """Time every control-loop call (all three loops included when due) along a 20 s offline flight:
    the flight's own measured states and references replayed through a fresh controller's
    ``step_vector``, the call every node makes per tick."""
    import numpy as np

    from heli_afsmc.engines.offline import fly_scenario
    from heli_common.scenario import Scenario
    from heli_common.signals import measure, pack_references
    from heli_controller_node.config import ControllerConfig
    from heli_controller_node.law import ADAPT, APPROX, CONTROL
    from heli_controller_node.registry import make_controller
    from trajectory_node.reference import make_trajectory

    scenario, config = Scenario(duration_s=20.0), ControllerConfig.from_file()
    rec = fly_scenario(scenario, config, controller).record
    rates, n = scenario.rates, len(rec.t_command)
    refs = pack_references(make_trajectory(scenario.trajectory)(rec.t_command), n)
    ctrl = make_controller(config, controller)
    meas = np.empty(12)
    times = np.empty(n, dtype=np.int64)
    for k in range(n):
        loops = CONTROL | (APPROX if k % rates.approximation_every == 0 else 0) | (ADAPT if k % rates.adaptation_every == 0 else 0)
        measure(rec.measured[k], meas)
        t0 = time.perf_counter_ns()
        ctrl.step_vector(meas, refs[k], loops)
        times[k] = time.perf_counter_ns() - t0
    a = times[500:] / 1e3  # skip the first second (warm-up)
    return {"median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99)), "n": int(a.size)}


def _graph(controller: str, duration: float, split: bool, executor: str = "single") -> dict:
    """In-process graph flight: wall and CPU per tick over sim seconds 1..end (set-up excluded);
    with ``split``, where a tick's CPU time goes, per node and stage (:mod:`benchmarks.tickprofile`)."""
    import threading

    from benchmarks import tickprofile
    from heli_afsmc.engines.graph import fly_graph
    from heli_common.scenario import Scenario

    clock = tickprofile.StageClock()
    if split:
        tickprofile.install(clock)
    me = threading.get_native_id()
    marks = []

    def progress(t, w):
        threads = tickprofile.thread_cpu_ns()
        marks.append((t, time.perf_counter(), time.process_time_ns(), threads.get(me, 0), sum(threads.values()), clock.snapshot()))

    with tempfile.TemporaryDirectory() as d:
        res = fly_graph(Scenario(duration_s=duration), controller, Path(d), executor=executor, progress=progress)
    out = {"wall_s": res.wall_time_s, "rtf": duration / res.wall_time_s, "maxrss_mb": _maxrss_mb(), "memory": res.memory}
    (t1, w1, p1, e1, a1, s1), (t2, w2, p2, e2, a2, s2) = marks[0], marks[-1]
    ticks = round((t2 - t1) * 500)
    out.update(ticks_timed=ticks, us_per_tick=(w2 - w1) * 1e6 / ticks, cpu_us_per_tick=(p2 - p1) / 1e3 / ticks,
               executor_thread_cpu_us_per_tick=(e2 - e1) / 1e3 / ticks, other_threads_cpu_us_per_tick=((a2 - a1) - (e2 - e1)) / 1e3 / ticks,
               us_per_tick_by_second=[(b[1] - a[1]) * 1e6 / round((b[0] - a[0]) * 500) for a, b in zip(marks, marks[1:])])
    if split:
        stages = {f"{node}: {stage}": (s2.get((node, stage), 0) - s1.get((node, stage), 0)) / 1e3 / ticks
                  for node, stage in sorted(set(s2))}
        in_callbacks = sum(stages.values())
        stages["rclpy executor: outside every callback (wake-ups, taking messages, calling callbacks)"] = \
            out["executor_thread_cpu_us_per_tick"] - in_callbacks
        stages["other threads: DDS delivery and discovery"] = out["other_threads_cpu_us_per_tick"]
        stages["executor thread: waiting (wall time not on its CPU: DDS, other processes)"] = \
            out["us_per_tick"] - out["executor_thread_cpu_us_per_tick"]
        out["per_tick_us"] = stages
    return out


def _floor(executor: str, raw: bool, n: int = 3000) -> dict:
    """A bare publish -> callback -> publish -> callback round trip between two nodes on one
    executor (WrenchStamped, the graph's reliable QoS), as CDR bytes (``raw``, what the graph
    sends) or as rclpy message objects."""
    import numpy as np
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.context import Context

    from heli_common.ros import messages, qos
    from heli_common.ros.node_main import make_executor

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    a = rclpy.create_node("bench_ping", context=ctx)
    b = rclpy.create_node("bench_pong", context=ctx)
    pub_a = a.create_publisher(WrenchStamped, "/bench/ping", qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
    pub_b = b.create_publisher(WrenchStamped, "/bench/pong", qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
    b.create_subscription(WrenchStamped, "/bench/ping", pub_b.publish, qos.FLIGHT_DATA, raw=raw,
                          event_callbacks=qos.subscription_events())
    got = []
    a.create_subscription(WrenchStamped, "/bench/pong", lambda m: got.append(time.perf_counter_ns()), qos.FLIGHT_DATA, raw=raw,
                          event_callbacks=qos.subscription_events())
    ex = make_executor(executor, ctx)
    ex.add_node(a)
    ex.add_node(b)
    while pub_a.get_subscription_count() < 1 or pub_b.get_subscription_count() < 1:
        ex.spin_once(timeout_sec=0.05)
    rtt = []
    msg = messages.wrench(0, (1.0, 2.0, 3.0, 4.0)) if raw else WrenchStamped()
    for _ in range(n):
        before = len(got)
        t0 = time.perf_counter_ns()
        pub_a.publish(msg)
        while len(got) == before:
            ex.spin_once(timeout_sec=1.0)
        rtt.append(got[-1] - t0)
    a.destroy_node()
    b.destroy_node()
    rclpy.try_shutdown(context=ctx)
    r = np.array(rtt[200:]) / 1e3
    return {"median_us": float(np.median(r)), "p99_us": float(np.percentile(r, 99))}


PATTERN_PERIOD_NS = 2_000_000  # 500 Hz, the default control rate
PATTERN_CHUNK_TICKS = 500  # the floor's ticks timed apart, as the graph's are per sim second
PATTERN_ROLES = ("trajectory", "controller", "inverter", "recorder")


def _pattern_io(node):
    from heli_common.ros import qos
    from heli_common.ros.msgdefs import message_class

    def pub(topic):
        return node.create_publisher(message_class(topics.TYPES[topic]), topic, qos.for_topic(topic), event_callbacks=qos.publisher_events())

    def sub(topic, cb):
        node.create_subscription(message_class(topics.TYPES[topic]), topic, cb, qos.for_topic(topic), raw=True,
                                 event_callbacks=qos.subscription_events())

    return pub, sub


def _pattern_plant(node, period_ns: int = PATTERN_PERIOD_NS):
    """The plant's side of the empty pattern: its publishers, and ``publish_state(k)``. Every
    per-tick topic the graph sends (:data:`topics.TICK_TOPICS`) is sent here too, and by the node
    that sends it in the graph."""
    from heli_common.ros import messages

    messages.load_compiled()  # as the nodes do: not at the first step
    pub, _sub = _pattern_io(node)
    p_clock, p_pose, p_twist, p_wind = (pub(t) for t in (topics.CLOCK, topics.POSE, topics.TWIST, topics.WIND))
    p_truth_pose, p_truth_twist = (pub(t) for t in (topics.GROUND_TRUTH_POSE, topics.GROUND_TRUTH_TWIST))
    p_applied = pub(topics.ACTUATORS_APPLIED)

    def publish_state(k):
        """What the plant sends when it steps tick k - 1: the actuators it applied (none before the
        first step), then state k."""
        if k > 0:
            p_applied.publish(messages.joint((k - 1) * period_ns, (0.8, 0.0, 0.0, 0.0)))
        ns = k * period_ns
        p_clock.publish(messages.clock(ns))
        p_pose.publish(messages.pose(ns, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)))
        p_twist.publish(messages.twist(ns, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
        p_truth_pose.publish(messages.pose(ns, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)))
        p_truth_twist.publish(messages.twist(ns, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
        p_wind.publish(messages.vector(ns, (0.0, 0.0, 0.0)))

    return [p_clock, p_pose, p_twist, p_wind, p_truth_pose, p_truth_twist, p_applied], publish_state


def _pattern_role(role: str, node, period_ns: int = PATTERN_PERIOD_NS) -> list:
    """Wire one of the other four roles of the empty pattern onto ``node``; its publishers.

    trajectory: three references per /clock; controller: the demanded force and a command once its
    five inputs and its control timer (sim time) are in, two more timers that do nothing; inverter: a command per
    command; recorder: a subscription to every recorded topic."""
    from heli_common.ros import cdr, messages

    messages.load_compiled()
    pub, sub = _pattern_io(node)
    if role == "trajectory":
        r_pose, r_twist, r_accel = (pub(t) for t in (topics.REF_POSE, topics.REF_TWIST, topics.REF_ACCEL))

        def on_clock(data):
            ns = cdr.decode_clock(data)
            r_pose.publish(messages.pose(ns, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)))
            r_twist.publish(messages.twist(ns, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
            r_accel.publish(messages.accel(ns, (0.0, 0.0, 0.0)))

        sub(topics.CLOCK, on_clock)
        return [r_pose, r_twist, r_accel]
    if role == "controller":
        p_u, p_force = pub(topics.VIRTUAL_CONTROL), pub(topics.DEMANDED_FORCE)
        state = {"inputs": {}, "fired": -1}

        def try_control(k):
            if len(state["inputs"].get(k, ())) == 5 and (k == 0 or state["fired"] >= k):
                del state["inputs"][k]
                p_force.publish(messages.vector(k * period_ns, (0.0, 0.0, 60.0)))
                p_u.publish(messages.wrench(k * period_ns, (60.0, 0.0, 0.0, 0.0)))

        def on_input(key, data):
            k = cdr.stamp_ns(data) // period_ns
            state["inputs"].setdefault(k, set()).add(key)
            try_control(k)

        def on_control_timer():
            k = node.get_clock().now().nanoseconds // period_ns
            state["fired"] = k
            for j in [j for j in state["inputs"] if j <= k]:
                try_control(j)

        for t in (topics.POSE, topics.TWIST, topics.REF_POSE, topics.REF_TWIST, topics.REF_ACCEL):
            sub(t, lambda d, t=t: on_input(t, d))
        node.create_timer(period_ns / 1e9, on_control_timer)
        node.create_timer(2 * period_ns / 1e9, lambda: None)
        node.create_timer(5 * period_ns / 1e9, lambda: None)
        return [p_u, p_force]
    if role == "inverter":
        p_ua = pub(topics.ACTUATORS)
        sub(topics.VIRTUAL_CONTROL, lambda d: p_ua.publish(messages.joint(cdr.stamp_ns(d), (0.8, 0.0, 0.0, 0.0))))
        return [p_ua]
    if role == "recorder":
        for t in topics.RECORDED:
            sub(t, lambda d: None)
        return []
    raise ValueError(f"unknown role {role!r}")


def _pattern(executor: str, variant: str = "full", ticks: int = 5000) -> dict:
    """The graph's message pattern with no work in it, in one process, in lockstep: the same five
    nodes, topics, types, QoS, fan-out, ``use_sim_time`` clocks and three sim-time timers, every
    callback reduced to reading a stamp and publishing constant values encoded with it (the
    messages a tick must send), the sim-time clocks driven by one /clock subscription as in the
    graph (node_main.share_sim_clock). What a tick costs in rclpy before any of our work runs.

    ``variant`` takes parts away to show what they cost: ``no_recorder`` (no recorder node),
    ``sim_time_controller_only`` (only the controller, which has timers, uses sim time)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from heli_common.ros import cdr
    from heli_common.ros.node_main import make_executor, share_sim_clock

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    roles = [r for r in PATTERN_ROLES if variant != "no_recorder" or r != "recorder"]
    plant = rclpy.create_node("pattern_plant", context=ctx)
    nodes = {r: rclpy.create_node(f"pattern_{r}", context=ctx, parameter_overrides=[
        Parameter("use_sim_time", value=variant != "sim_time_controller_only" or r == "controller")]) for r in roles}
    share_sim_clock(nodes.values())  # as the in-process graph does: one /clock subscription
    pubs, publish_state = _pattern_plant(plant)
    for role, n in nodes.items():
        pubs += _pattern_role(role, n)
    state = {"tick": 0}
    done = Future()
    chunk_walls = []  # the wall time at every PATTERN_CHUNK_TICKS-th tick

    def on_ua(data):
        k = cdr.stamp_ns(data) // PATTERN_PERIOD_NS
        if k != state["tick"]:
            return
        state["tick"] = k + 1
        if k % PATTERN_CHUNK_TICKS == 0:
            chunk_walls.append(time.perf_counter())
        if k + 1 >= ticks:
            done.set_result(True)
        else:
            publish_state(k + 1)

    _pattern_io(plant)[1](topics.ACTUATORS, on_ua)
    ex = make_executor(executor, ctx)
    for n in [plant, *nodes.values()]:
        ex.add_node(n)
    readers = collections.Counter(s.topic_name for n in [plant, *nodes.values()] for s in n.subscriptions)
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() < readers[p.topic_name] for p in pubs):  # every reader in this process matched
        if time.monotonic() > deadline:
            raise RuntimeError("pattern benchmark: its publishers did not match their readers in 30 s")
        ex.spin_once(timeout_sec=0.05)
    t0 = time.perf_counter()
    publish_state(0)
    ex.spin_until_future_complete(done, timeout_sec=600.0)
    wall = time.perf_counter() - t0
    for n in [plant, *nodes.values()]:
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)
    if not done.done():
        raise RuntimeError("pattern benchmark stalled")
    return {"us_per_tick": wall * 1e6 / ticks, "ticks": ticks,
            "us_per_tick_by_chunk": [(b - a) * 1e6 / PATTERN_CHUNK_TICKS for a, b in zip(chunk_walls, chunk_walls[1:])]}


def _pattern_role_process(role: str, period_ns: int) -> dict:
    """One role of the empty pattern in a process of its own (EventsExecutor), until SIGINT; on
    SCHED_FIFO like a paced flight's nodes (the recorder not)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from heli_common.scheduling import DEFAULT_FIFO_PRIORITY, set_fifo

    if role != "recorder":
        set_fifo(DEFAULT_FIFO_PRIORITY)
    rclpy.init(domain_id=domain_id())
    node = rclpy.create_node(f"pattern_{role}", parameter_overrides=[Parameter("use_sim_time", value=True)])
    _pattern_role(role, node, period_ns)
    ex = EventsExecutor()
    ex.add_node(node)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    return {}


def _pattern_processes(control_hz: float, seconds: float) -> dict:
    """The empty pattern as five processes, paced: the plant publishes state k every period on
    the steady clock whether or not command k-1 came back, as the paced plant does. The floor of
    a real-time flight here, in the figures of a flight's ``realtime``: real-time factor, state ->
    command latency, ticks commanded (a command came back) and late (later than one period)."""
    import signal

    import numpy as np
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.experimental import EventsExecutor

    from heli_common.ros import cdr
    from heli_common.scheduling import DEFAULT_FIFO_PRIORITY, set_fifo

    period_ns = int(round(1e9 / control_hz))
    env = apply_network_defaults(dict(os.environ))
    procs = [subprocess.Popen([sys.executable, "-m", "benchmarks.bench", "_pattern_role", role, str(period_ns)], env=env, cwd=ROOT,
                              stdout=subprocess.DEVNULL)
             for role in PATTERN_ROLES]
    set_fifo(DEFAULT_FIFO_PRIORITY)
    rclpy.init(domain_id=domain_id())
    plant = rclpy.create_node("pattern_plant")
    pubs, publish_state = _pattern_plant(plant, period_ns)
    ticks = int(seconds * control_hz)
    sent = np.zeros(ticks + 1, dtype=np.int64)
    back = np.zeros(ticks + 1, dtype=np.int64)
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    state = {"k": -1}

    def on_ua(data):
        k = cdr.stamp_ns(data) // period_ns
        if 0 <= k <= ticks and not back[k]:
            back[k] = steady.now().nanoseconds

    def step():
        if state["k"] >= ticks:
            return
        state["k"] += 1
        sent[state["k"]] = steady.now().nanoseconds
        publish_state(state["k"])

    sub = _pattern_io(plant)[1]
    sub(topics.ACTUATORS, on_ua)
    ex = EventsExecutor()
    ex.add_node(plant)
    try:
        deadline = time.monotonic() + 60.0
        # Every publisher matched with each reader the graph has discovered, and with one at least (the recorder reads every topic).
        while any(p.get_subscription_count() < max(1, plant.count_subscribers(p.topic_name)) for p in pubs) \
                or plant.count_publishers(topics.ACTUATORS) < 1:
            if time.monotonic() > deadline:
                raise RuntimeError("pattern benchmark: its publishers did not match their readers in 60 s")
            ex.spin_once(timeout_sec=0.05)
        settle = time.monotonic() + 2.0  # both sides of every match (cf. heli_common.ros.matching)
        while time.monotonic() < settle:
            ex.spin_once(timeout_sec=0.05)
        plant.create_timer(period_ns / 1e9, step, clock=steady)
        while state["k"] < ticks:
            ex.spin_once(timeout_sec=0.1)
        end = time.monotonic() + 0.5  # the last commands
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            p.wait(timeout=10)
        plant.destroy_node()
        rclpy.try_shutdown()
    wall_s = (sent[ticks] - sent[0]) / 1e9
    answered = back[:ticks] > 0
    latency_ns = back[:ticks][answered] - sent[:ticks][answered]
    return {"control_hz": control_hz, "ticks": ticks, "rtf": ticks / control_hz / wall_s,
            "commanded_pct": 100.0 * float(answered.mean()), "late_pct": 100.0 * float((latency_ns > period_ns).sum()) / ticks,
            "latency_median_ms": float(np.median(latency_ns)) / 1e6, "latency_p99_ms": float(np.percentile(latency_ns, 99)) / 1e6,
            "step_interval_p99_ms": float(np.percentile(np.diff(sent), 99)) / 1e6, "step_interval_max_ms": float(np.diff(sent).max()) / 1e6}


def _processes(duration: float, pace: float, control_hz: int = 0, in_process: bool = False, fifo_priority: int | None = None) -> dict:
    """A graph flight (processes, or ``in_process``) of the paper's scenario, AFSMC; ``control_hz``
    other than 0 flies that control rate (approximation and adaptation rates divided alike);
    ``fifo_priority`` as :func:`fly_graph`'s (None: its default). With
    the flight's own timekeeping figures (metrics.json ``realtime``, from its bag), and the MAE
    of the same flight in lockstep (the offline engine: bit-identical to it) at the same rates."""
    import dataclasses

    from heli_afsmc.analysis.metrics import compute_metrics
    from heli_afsmc.bag import metrics_from_bag
    from heli_afsmc.engines.graph import fly_graph
    from heli_afsmc.engines.offline import fly_scenario
    from heli_common.rates import Rates
    from heli_common.scenario import Scenario
    from heli_controller_node.config import ControllerConfig

    rates = Rates() if not control_hz else Rates(physics_hz=1000, control_hz=control_hz, approximation_hz=control_hz // 2,
                                                 adaptation_hz=control_hz // 5)
    with tempfile.TemporaryDirectory() as d:
        fifo = {} if fifo_priority is None else {"fifo_priority": fifo_priority}
        res = fly_graph(Scenario(duration_s=duration, rates=rates), "afsmc", Path(d), pace=pace, processes=not in_process, **fifo)
        realtime = metrics_from_bag(res.bag_path)
        log = "" if in_process else (Path(d) / "heli_sim_node.log").read_text()
    lockstep = fly_scenario(Scenario(duration_s=duration, rates=rates), dataclasses.replace(ControllerConfig.from_file(), rates=rates), "afsmc")
    m = re.search(r"median ([\d.]+) ms, p99 ([\d.]+) ms", log)
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    return {"wall_s": res.wall_time_s, "rtf": duration / res.wall_time_s,
            "latency_median_ms": float(m.group(1)) if m else None, "latency_p99_ms": float(m.group(2)) if m else None,
            "largest_node_maxrss_mb": children, "realtime": realtime.get("realtime"), "mae_after_15s_m": realtime.get("mae_after_15s_m"),
            "lockstep_mae_after_15s_m": compute_metrics(lockstep.record)["mae_after_15s_m"], "control_hz": rates.control_hz}


def _sweep(samples: int, duration: float, workers: int, noop_tasks: int = 400) -> dict:
    """Sweep throughput: the same flights one after another in this process, then on a LocalCluster.

    The robustness class of ``config/sweeps/robustness.yaml`` (``samples`` of it, ``duration`` s,
    every law of the SPEC). Serial and parallel rows are compared (all but wall_time_s)."""
    from distributed import as_completed

    from heli_afsmc import sweep as sw

    data = yaml.safe_load((ROOT / "config" / "sweeps" / "robustness.yaml").read_text())
    data.update(samples=samples, scenario=dict(data.get("scenario") or {}, duration_s=duration))
    spec = sw.spec_from_dict(data, ROOT / "config" / "sweeps", "robustness.yaml (bench)")
    tasks = sw.flight_tasks(spec, sw.draw_samples(spec))
    warm_serial = sw.warm_up()
    t0 = time.perf_counter()
    serial = [sw.fly_task(t) for t in tasks]
    serial_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    with sw.dask_client(workers=workers) as client:
        start_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        client.register_plugin(sw._worker_plugin_class()(), name=sw.PLUGIN_NAME)
        register_s = time.perf_counter() - t1
        warm = sw.worker_warm_times(client)
        t1 = time.perf_counter()
        futures = [client.submit(sw.fly_task, t, pure=False) for t in tasks]
        parallel = [f.result() for f in as_completed(futures)]
        parallel_s = time.perf_counter() - t1
        t1 = time.perf_counter()
        noops = [client.submit(abs, -i, pure=False) for i in range(noop_tasks)]
        for f in as_completed(noops):
            f.result()
        noop_s = time.perf_counter() - t1
    key = lambda r: (r["sample"], r["controller"])  # noqa: E731
    drop = lambda rows: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in sorted(rows, key=key)]  # noqa: E731
    return {"flights": len(tasks), "duration_s": duration, "workers": workers,
            "serial_s": serial_s, "serial_flights_per_s": len(tasks) / serial_s, "warm_in_process_s": warm_serial,
            "parallel_s": parallel_s, "parallel_flights_per_s": len(tasks) / parallel_s,
            "efficiency": serial_s / (workers * parallel_s), "cluster_start_s": start_s, "plugin_register_s": register_s,
            "worker_warm_s": sorted(warm.values()), "task_overhead_ms": 1e3 * noop_s / noop_tasks,
            "rows_identical": drop(serial) == drop(parallel)}


def front_tasks(plants: int, scales: int, duration: float) -> list:
    """The flights of a front: every controller at ``scales`` scales on a log grid from 1/32 to 8,
    over ``plants`` plants, ``duration`` s each (heli_afsmc.front's spec, the sweep's tasks)."""
    import numpy as np

    from heli_afsmc import front as fr
    from heli_afsmc import sweep as sw

    spec, _ = fr.front_spec(plants, [float(2.0 ** e) for e in np.linspace(-5.0, 3.0, scales)], duration_s=duration)
    return sw.flight_tasks(spec, sw.draw_samples(spec))


def _front(plants: int, scales: int, duration: float, workers: int) -> dict:
    """Front throughput: the flights of a front (every controller, ``scales`` scales on a log grid from 1/32 to 8,
    ``plants`` plants, ``duration`` s) one after another in this process, then in the batches
    ``run_sweep`` submits (:func:`heli_afsmc.sweep.batches`) on a LocalCluster of ``workers``."""
    from distributed import as_completed

    from heli_afsmc import sweep as sw

    tasks = front_tasks(plants, scales, duration)
    sw.warm_up()
    t0 = time.perf_counter()
    serial = sw.fly_batch(tasks)
    serial_s = time.perf_counter() - t0
    with sw.dask_client(workers=workers) as client:
        client.register_plugin(sw._worker_plugin_class()(), name=sw.PLUGIN_NAME)
        groups = sw.batches(tasks, workers)
        t0 = time.perf_counter()
        futures = [client.submit(sw.fly_batch, b, pure=False) for b in groups]
        parallel = [row for f in as_completed(futures) for row in f.result()]
        parallel_s = time.perf_counter() - t0
    key = lambda r: (r["sample"], r["controller"])  # noqa: E731
    drop = lambda rows: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in sorted(rows, key=key)]  # noqa: E731
    return {"flights": len(tasks), "plants": plants, "scales": scales, "duration_s": duration, "workers": workers, "tasks": len(groups),
            "serial_s": serial_s, "serial_flights_per_s": len(tasks) / serial_s, "parallel_s": parallel_s,
            "parallel_flights_per_s": len(tasks) / parallel_s, "efficiency": serial_s / (workers * parallel_s),
            "load_average": os.getloadavg(), "rows_identical": drop(serial) == drop(parallel)}


LIVE_CLIENT = """
import json, sys, time
from pathlib import Path
from websockets.sync.client import connect
port, ready = int(sys.argv[1]), Path(sys.argv[2])
deadline = time.monotonic() + 60
while True:
    try:
        ws = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])
        break
    except OSError:
        if time.monotonic() > deadline:
            sys.exit("no server")
        time.sleep(0.05)
with ws:
    channels = {}
    while len(channels) < int(sys.argv[3]):
        op = ws.recv(timeout=10)
        if isinstance(op, str) and json.loads(op)["op"] == "advertise":
            channels.update({c["id"]: c for c in json.loads(op)["channels"]})
    ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i + 1, "channelId": c} for i, c in enumerate(channels)]}))
    time.sleep(0.3)
    ready.write_text("1")
    try:
        while True:
            ws.recv(timeout=5)
    except Exception:
        pass
"""


def _live(mode: str, duration: float) -> dict:
    """In-process lockstep flight: wall and process CPU per tick over sim seconds 1..end, with no
    live view (``off``), the live view and no client (``server``), or a client in another process
    subscribed to every channel (``client``)."""
    from heli_afsmc.engines.graph import fly_graph
    from heli_common.scenario import Scenario

    port = 8700 + os.getpid() % 200
    kw: dict = {} if mode == "off" else {"live_port": port}
    client = None
    with tempfile.TemporaryDirectory() as d:
        if mode == "client":
            ready = Path(d) / "ready"
            client = subprocess.Popen([sys.executable, "-c", LIVE_CLIENT, str(port), str(ready), str(len(topics.BAG_TYPES))])

            def hold(nodes, ex):  # the flight waits (lockstep) until the client has subscribed
                while not ready.exists() and client.poll() is None:
                    time.sleep(0.01)

            kw["fault"] = hold
        marks = []
        fly_graph(Scenario(duration_s=duration), "afsmc", Path(d), progress=lambda t, w: marks.append((t, w, time.process_time())), **kw)
        if client is not None:
            client.wait(timeout=30)
    (t1, w1, c1), (t2, w2, c2) = marks[0], marks[-1]
    ticks = (t2 - t1) * 500
    return {"wall_us_per_tick": (w2 - w1) * 1e6 / ticks, "cpu_us_per_tick": (c2 - c1) * 1e6 / ticks}


def _run(kind: str, *args: str) -> dict:
    env = apply_network_defaults(dict(os.environ))
    out = subprocess.run([sys.executable, "-m", "benchmarks.bench", "_" + kind, *args], env=env, capture_output=True, text=True,
                         cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"benchmark {kind} {args} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gib": round(mem, 1), "python": platform.python_version(),
            "commit": commit + (" (with uncommitted changes)" if dirty else ""), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1].startswith("_"):
        kind, args = sys.argv[1][1:], sys.argv[2:]
        funcs = {
            "offline": lambda: _offline(args[0], float(args[1])),
            "steps": lambda: _controller_steps(args[0]),
            "graph": lambda: _graph(args[0], float(args[1]), args[2] == "split", args[3]),
            "floor": lambda: _floor(args[0], args[1] == "raw"),
            "pattern": lambda: _pattern(args[0], args[1] if len(args) > 1 else "full", int(args[2]) if len(args) > 2 else 5000),
            "pattern_role": lambda: _pattern_role_process(args[0], int(args[1])),
            "pattern_processes": lambda: _pattern_processes(float(args[0]), float(args[1])),
            "processes": lambda: _processes(float(args[0]), float(args[1]), int(args[2]) if len(args) > 2 else 0,
                                            len(args) > 3 and args[3] == "in_process", int(args[4]) if len(args) > 4 else None),
            "sweep": lambda: _sweep(int(args[0]), float(args[1]), int(args[2])),
            "front": lambda: _front(int(args[0]), int(args[1]), float(args[2]), int(args[3])),
            "live": lambda: _live(args[0], float(args[1])),
        }
        print(json.dumps(funcs[kind]()))
        return 0
    apply_network_defaults()
    graph_only, realtime_only = sys.argv[1:] == ["--graph"], sys.argv[1:] == ["--realtime"]
    if sys.argv[1:] and not (graph_only or realtime_only):
        print("usage: python -m benchmarks.bench [--graph | --realtime]", file=sys.stderr)
        return 2
    started = time.monotonic()
    results: dict = {"machine": _machine(), "load_before": os.getloadavg()}
    steps = [
        *((f"offline_{law}", "offline", (law, "120")) for law in BUILTIN_LAWS),
        *((f"steps_{law}", "steps", (law,)) for law in BUILTIN_LAWS),
        ("floor_events_raw", "floor", ("events", "raw")), ("floor_events_msg", "floor", ("events", "msg")),
        ("floor_single_raw", "floor", ("single", "raw")),
        ("pattern_single", "pattern", ("single",)),
        ("pattern_events_no_recorder", "pattern", ("events", "no_recorder")),
        ("pattern_events_one_clock", "pattern", ("events", "sim_time_controller_only")),
        ("graph_split", "graph", ("afsmc", "20", "split", "events")),
        # The graph's floor: the empty pattern over as many ticks as the flight, right before it and right after it.
        ("pattern_events_before", "pattern", ("events", "full", str(GRAPH_TICKS))),
        ("graph_afsmc", "graph", ("afsmc", "120", "plain", "events")),
        ("pattern_events_after", "pattern", ("events", "full", str(GRAPH_TICKS))),
        *PAIRED_STEPS,
        ("graph_smc", "graph", ("smc", "120", "plain", "events")),
        ("graph_single_afsmc", "graph", ("afsmc", "120", "plain", "single")),
        ("processes_lockstep", "processes", ("20", "0")), ("processes_paced", "processes", ("20", "0.5")),
        ("realtime_processes_500", "processes", ("120", "1.0")), ("realtime_in_process_500", "processes", ("120", "1.0", "0", "in_process")),
        ("realtime_processes_500_default_scheduler", "processes", ("120", "1.0", "0", "processes", "0")),
        ("realtime_processes_250", "processes", ("120", "1.0", "250")), ("realtime_processes_100", "processes", ("120", "1.0", "100")),
        ("floor_processes_500", "pattern_processes", ("500", "60")), ("floor_processes_250", "pattern_processes", ("250", "60")),
        ("sweep_2_workers", "sweep", ("12", "120", "2")),
        ("front_2_workers", "front", ("10", "4", "120", "2")),
        ("live_off", "live", ("off", "10")), ("live_server", "live", ("server", "10")), ("live_client", "live", ("client", "10")),
    ]
    if graph_only:
        steps = [step for step in steps if step[0] in GUARD_KEYS]
    if realtime_only:
        steps = [step for step in steps if step[0].startswith(("realtime_", "floor_processes_"))]
    for key, kind, args in steps:
        print(f"bench: {key} ...", file=sys.stderr, flush=True)
        results[key] = _run(kind, *args)
        print(f"  {json.dumps(results[key])}", file=sys.stderr, flush=True)
    if "graph_afsmc" in results:
        results["pattern_events"] = bracketed_floor(results["pattern_events_before"], results["pattern_events_after"])
        results["paired"] = paired_rounds([results[k] for k, kind, _ in PAIRED_STEPS if kind == "pattern"],
                                          [results[k] for k, kind, _ in PAIRED_STEPS if kind == "graph"])
    results["machine"]["bench_wall_min"] = round((time.monotonic() - started) / 60, 1)
    results["load_after"] = os.getloadavg()
    out = ROOT / "out" / "bench"
    out.mkdir(parents=True, exist_ok=True)
    if realtime_only:  # the pace-1.0 rows alone: no history row (the graph was not measured)
        m = results["machine"]
        text = "\n".join(["# Real time at pace 1.0 (`python -m benchmarks.bench --realtime`)", "",
                          f"Measured on {m['date']}, commit {m['commit']} (the run took {m['bench_wall_min']} min): {m['cpu']}, "
                          f"{m['cores']} cores, {m['memory_gib']} GiB, Python {m['python']}; load average (1 min) before / after "
                          f"{results['load_before'][0]:.1f} / {results['load_after'][0]:.1f}.", *realtime_report(results), ""])
        print(text)
        (out / "BENCHMARKS-realtime.md").write_text(text)
        (out / "bench-realtime.json").write_text(json.dumps(results, indent=2))
        print(f"bench: wrote {out / 'BENCHMARKS-realtime.md'} (BENCHMARKS.md is unchanged)", file=sys.stderr)
        return 0
    tracked = ROOT / "BENCHMARKS.md"
    history = read_history(tracked)
    row = history_row(results)
    guard = guard_report(results, row, history[-1] if history else None)
    text = guard + "\n" + (tick_report(results) if graph_only else report(results)) + history_report(history + [row])
    print(text)
    # The tracked BENCHMARKS.md is left as it is: this run's file is in out/ (copy it over to keep it).
    name = "BENCHMARKS-graph.md" if graph_only else "BENCHMARKS.md"
    (out / name).write_text(text + ("" if graph_only else _by_hand(tracked)))
    (out / ("bench-graph.json" if graph_only else "bench.json")).write_text(json.dumps(results, indent=2))
    print(f"bench: wrote {out / name} (BENCHMARKS.md is unchanged)", file=sys.stderr)
    return 0


BY_HAND = re.compile(r"(?m)^## .*\(measured by hand")


def _by_hand(path: Path) -> str:
    """The hand-measured sections of the current BENCHMARKS.md, from the first whose title says
    "(measured by hand" to the end (kept: `make bench` does not redo them)."""
    try:
        text = path.read_text()
    except OSError:
        return ""
    m = BY_HAND.search(text)
    return "\n" + text[m.start():] if m else ""


GRAPH_TICKS = 120 * 1_000_000_000 // PATTERN_PERIOD_NS
"""The control ticks of the graph's 120 s flight: the floor it is held against is flown over as many."""

PAIRED_ROUNDS = 5
PAIRED_FLIGHT_S = 20
_PAIRED_FLOOR = ("events", "full", str(PAIRED_FLIGHT_S * 1_000_000_000 // PATTERN_PERIOD_NS))
PAIRED_STEPS = [("paired_floor_0", "pattern", _PAIRED_FLOOR)] + [
    step for i in range(1, PAIRED_ROUNDS + 1)
    for step in ((f"paired_graph_{i}", "graph", ("afsmc", str(PAIRED_FLIGHT_S), "plain", "events")), (f"paired_floor_{i}", "pattern", _PAIRED_FLOOR))]
"""The paired rounds: floor, graph, floor, graph, ... floor, each flight of PAIRED_FLIGHT_S
between two floors of its ticks, flown one right after another (about 15 s a round)."""


QUIET_PERCENTILE = 10
"""The percentile of the paired rounds' per-stretch figures taken as the machine at its quietest.
This machine's speed moves between levels up to about 2x apart and switches within seconds (one
20 s flight's sim seconds, 2026-12-24 evening: 447, 450, ... 398, then 299, 325, 292; the
floor's stretches that night near 135-145, 165, 280 or 320 us per tick). A flight and a floor
timed at different levels are that far off either way, however close in time; the fastest level
is the quiet machine the target speaks of. As ``timeit``'s documentation says of its repeats, the low end of
the figures is the code's own cost and the rest is interference; the 10th percentile rather than
the minimum, so that one lucky stretch does not make the figure."""


def percentile(values: list[float], q: float) -> float:
    """The ``q``-th percentile of ``values`` (linear between the order statistics, numpy's default)."""
    xs = sorted(values)
    pos = (len(xs) - 1) * q / 100.0
    lo = int(pos)
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)


def paired_rounds(floors: list[dict], graphs: list[dict]) -> dict:
    """The graph against its floor over the paired rounds (``floors`` one longer than ``graphs``:
    each floor between two flights serves both).

    ``quiet_x_floor``, the figure the target holds against the floor: the
    :data:`QUIET_PERCENTILE`-th percentile of the flights' sim seconds over that of the floors'
    stretches of as many ticks (``us_per_tick_by_second``, ``us_per_tick_by_chunk``), every round
    pooled. Per round: its flight over the mean of the floors right before and right after it,
    and the median of those ratios (``median_x_floor``), which mixes the machine's speed levels."""
    if len(floors) != len(graphs) + 1 or not graphs:
        raise ValueError(f"paired rounds: {len(graphs)} flights need {len(graphs) + 1} floors, got {len(floors)}")
    rounds = []
    for before, graph, after in zip(floors, graphs, floors[1:]):
        floor = (before["us_per_tick"] + after["us_per_tick"]) / 2.0
        rounds.append({"floor_before_us_per_tick": before["us_per_tick"], "graph_us_per_tick": graph["us_per_tick"],
                       "floor_after_us_per_tick": after["us_per_tick"], "x_floor": graph["us_per_tick"] / floor})
    ratios = sorted(r["x_floor"] for r in rounds)
    quiet_graph = percentile([x for g in graphs for x in g["us_per_tick_by_second"]], QUIET_PERCENTILE)
    quiet_floor = percentile([x for f in floors for x in f["us_per_tick_by_chunk"]], QUIET_PERCENTILE)
    return {"rounds": rounds, "median_x_floor": statistics.median(ratios), "min_x_floor": ratios[0], "max_x_floor": ratios[-1],
            "quiet_graph_us_per_tick": quiet_graph, "quiet_floor_us_per_tick": quiet_floor, "quiet_x_floor": quiet_graph / quiet_floor}


def bracketed_floor(before: dict, after: dict) -> dict:
    """The graph flight's floor: the mean per tick of the empty pattern flown right before the
    flight and right after it, each over as many ticks. The machine's speed moves in spells of
    minutes, and one floor a few minutes from the flight may fall in another spell."""
    return {"us_per_tick": (before["us_per_tick"] + after["us_per_tick"]) / 2.0, "ticks": before["ticks"] + after["ticks"],
            "before_us_per_tick": before["us_per_tick"], "after_us_per_tick": after["us_per_tick"]}


# What `--graph` runs: the in-process graph against the floor, its breakdown, the processes engine in lockstep.
GUARD_KEYS = ("floor_events_raw", "pattern_events_before", "pattern_events_after", "pattern_events_no_recorder", "pattern_events_one_clock", "graph_split",
              "graph_afsmc", *(k for k, _kind, _args in PAIRED_STEPS), "processes_lockstep")
HISTORY = "## History: the in-process graph against the floor"
HISTORY_COLUMNS = ("date", "commit", "load (1 min, before / after)", "floor: empty pattern (us per tick)",
                   "in-process graph, AFSMC 120 s (us per tick)", "sim s per wall s", "x floor",
                   "processes engine, lockstep, AFSMC 20 s (wall s)")
TARGET_US_PER_TICK = 500.0
TARGET_X_FLOOR = 1.75


def history_row(r: dict) -> dict:
    """This run's row of the history: the floor, the graph's tick (sim seconds 1..end of the 120 s flight)."""
    g, floor = r["graph_afsmc"], r["pattern_events"]["us_per_tick"]
    return {"date": r["machine"]["date"], "commit": r["machine"]["commit"],
            "load (1 min, before / after)": f"{r['load_before'][0]:.1f} / {r['load_after'][0]:.1f}",
            "floor: empty pattern (us per tick)": f"{floor:.0f}",
            "in-process graph, AFSMC 120 s (us per tick)": f"{g['us_per_tick']:.0f}",
            "sim s per wall s": f"{1e6 / g['us_per_tick'] / 500:.2f}",
            "x floor": f"{g['us_per_tick'] / floor:.2f}" + (f" (paired rounds, quiet: {r['paired']['quiet_x_floor']:.2f})" if "paired" in r else ""),
            "processes engine, lockstep, AFSMC 20 s (wall s)": f"{r['processes_lockstep']['wall_s']:.2f}"}


def read_history(path: Path) -> list[dict]:
    """The rows of the history table of ``path`` (the tracked BENCHMARKS.md), oldest first."""
    try:
        text = path.read_text()
    except OSError:
        return []
    i = text.find(HISTORY)
    rows = []
    for line in text[i:].splitlines()[1:] if i >= 0 else []:
        if line.startswith("## "):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) == len(HISTORY_COLUMNS) and cells[0] not in ("date", "---"):
            rows.append(dict(zip(HISTORY_COLUMNS, cells)))
    return rows


def history_report(rows: list[dict]) -> str:
    lines = ["", HISTORY + " (one row per `make bench`; the last is this run)", "",
             "Per tick: the wall time of sim seconds 1 to the end over their ticks (set-up excluded) unless the row says "
             "otherwise. The floor is the graph's message pattern with no work in it, measured in the same run: over the "
             "flight's ticks, right before and right after the flight, their mean. "
             "The rows up to 6ff5651 (2026-12-24 17:38 UTC) hold a floor of 5000 ticks taken minutes before the flight, without "
             "the plant's /heli/actuators_applied and the controller's /heli/demanded_force, which the graph sends every tick. "
             "From 4efc055 the x floor cell adds the paired rounds' figure: the median of the rounds at 4efc055, the quiet ratio "
             "since b325859 (the guard's section says how both are taken).", "",
             "| " + " | ".join(HISTORY_COLUMNS) + " |", "|" + "---|" * len(HISTORY_COLUMNS)]
    lines += ["| " + " | ".join(row.get(c, "") for c in HISTORY_COLUMNS) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _number(cell: str) -> float:
    """The figure a history cell starts with (a note may follow it)."""
    return float(re.match(r"[\d.]+", cell).group())


def guard_report(r: dict, row: dict, before: dict | None) -> str:
    """The in-process graph's real-time factor and tick beside the floor's, this run and the row before."""
    g, floor = r["graph_afsmc"], r["pattern_events"]["us_per_tick"]
    tick = g["us_per_tick"]
    lines = ["# Benchmarks", "", "## The in-process graph against the floor (lockstep, EventsExecutor)", "",
             f"Target: the paper's 120 s AFSMC flight at >= {1e6 / TARGET_US_PER_TICK / 500:.0f}x real time "
             f"(<= {TARGET_US_PER_TICK:.0f} us per tick) and within {TARGET_X_FLOOR}x of the floor of the same run. "
             f"Load average (1 min) before / after this run: {row['load (1 min, before / after)']} on {r['machine']['cores']} cores.", "",
             "| | us per tick | CPU us per tick | sim s per wall s | x floor |", "|---|---|---|---|---|",
             f"| floor: the graph's message pattern, no work in it, over the flight's {GRAPH_TICKS} ticks right before the flight "
             f"and right after it ({r['pattern_events']['before_us_per_tick']:.0f} and {r['pattern_events']['after_us_per_tick']:.0f}), "
             f"their mean | {floor:.0f} | | {1e6 / floor / 500:.2f} | 1.00 |",
             f"| in-process graph, AFSMC, 120 s, this run ({row['commit']}) | {tick:.0f} | {g['cpu_us_per_tick']:.0f} | "
             f"{1e6 / tick / 500:.2f} | {tick / floor:.2f} |"]
    if before is not None:
        b_tick, b_floor = (_number(before[c]) for c in ("in-process graph, AFSMC 120 s (us per tick)", "floor: empty pattern (us per tick)"))
        lines.append(f"| the same, the run before ({before['commit']}, {before['date']}, load {before['load (1 min, before / after)']}) | "
                     f"{b_tick:.0f} | | {before['sim s per wall s']} | {before['x floor']} |")
        lines += ["", f"Against the run before: the graph's tick x{tick / b_tick:.2f}, the floor's x{floor / b_floor:.2f}, "
                  f"the graph over its floor {tick / floor:.2f} (was {b_tick / b_floor:.2f}); the processes engine in lockstep "
                  f"{r['processes_lockstep']['wall_s']:.2f} s (was {before['processes engine, lockstep, AFSMC 20 s (wall s)']} s)."]
    paired = r["paired"]
    lines += ["", f"Paired rounds: {len(paired['rounds'])} flights of {PAIRED_FLIGHT_S} s (the same AFSMC flight, sim seconds 1 to the end), "
              f"each between two floors of its ticks flown right before it and right after it, one round after another. This machine's "
              f"speed moves between levels up to about 2x apart and switches within seconds, so a flight and a floor can be timed at "
              f"different levels however close they are; the quiet figures are the {QUIET_PERCENTILE}th percentile of every round's "
              f"flight seconds and of the floors' stretches of as many ticks ({PATTERN_CHUNK_TICKS}), the machine at its fastest.", "",
              "| round | floor before (us per tick) | graph (us per tick) | floor after (us per tick) | x floor |", "|---|---|---|---|---|"]
    lines += [f"| {i} | {x['floor_before_us_per_tick']:.0f} | {x['graph_us_per_tick']:.0f} | {x['floor_after_us_per_tick']:.0f} | "
              f"{x['x_floor']:.2f} |" for i, x in enumerate(paired["rounds"], 1)]
    lines += [f"| quiet ({QUIET_PERCENTILE}th percentile) | {paired['quiet_floor_us_per_tick']:.0f} | {paired['quiet_graph_us_per_tick']:.0f} | "
              f"| {paired['quiet_x_floor']:.2f} |",
              "", f"The graph over its floor: quiet {paired['quiet_x_floor']:.2f}; per round median {paired['median_x_floor']:.2f} "
              f"({paired['min_x_floor']:.2f} to {paired['max_x_floor']:.2f}); the 120 s flight over its two floors {tick / floor:.2f}."]
    verdict = target_verdict(tick, paired["quiet_x_floor"], paired["median_x_floor"])
    lines += ["", f"Target {verdict} in this run: the 120 s flight's tick {tick:.0f} us "
              f"({'<=' if tick <= TARGET_US_PER_TICK else '>'} {TARGET_US_PER_TICK:.0f}); the graph over its floor "
              f"{paired['quiet_x_floor']:.2f} on the quiet machine and {paired['median_x_floor']:.2f} per round "
              f"(both must be <= {TARGET_X_FLOOR} for met, both above for not met).", ""]
    return "\n".join(lines)


def target_verdict(us_per_tick: float, quiet_x_floor: float, median_x_floor: float) -> str:
    """Issue 26's target in one run: ``met`` when the 120 s flight's tick is within
    TARGET_US_PER_TICK and the graph within TARGET_X_FLOOR of its floor by both of the paired
    rounds' figures (:func:`paired_rounds`), ``not met`` when the tick is over or both ratios are,
    ``undecided`` when the two disagree. They disagree when the machine's speeds fell unevenly on
    the flights and the floors: the quiet figure is high when the flights never ran at a speed
    the floors did (2.46 against a median of 1.64 at 2026-12-24 22:43 UTC), the median of the
    rounds is low when most of the run was at a level where the graph's cost over its floor is
    smaller (about 1.59 at the level of floors near 280 us that evening, against 1.73 to 1.87 at
    floors near 165 us and 1.6 to 1.7 at the quickest, near 140 us, BENCHMARKS.md)."""
    if us_per_tick > TARGET_US_PER_TICK:
        return "not met"
    within = (quiet_x_floor <= TARGET_X_FLOOR, median_x_floor <= TARGET_X_FLOOR)
    return "met" if all(within) else "not met" if not any(within) else "undecided"


def tick_report(r: dict) -> str:
    """Where an in-process tick goes (the 20 s flight with the stage clocks), beside the floor."""
    g, floor = r["graph_split"], r["pattern_events"]["us_per_tick"]
    parts = g["per_tick_us"]
    lines = ["## Where an in-process graph tick goes (AFSMC, EventsExecutor, lockstep, 20 s; sim seconds 1-20)", "",
             "CPU time per tick of each node's stages (`benchmarks/tickprofile.py`: exclusive CPU time of the thread "
             "that ran them; the executor thread's CPU outside every callback is rclpy's; other threads' CPU is DDS's). "
             "The stage clocks add their own cost to the flight they measure: this flight's wall tick is "
             f"{g['us_per_tick']:.0f} us (CPU {g['cpu_us_per_tick']:.0f} us), the same flight without them "
             f"{r['graph_afsmc']['us_per_tick']:.0f} us (CPU {r['graph_afsmc']['cpu_us_per_tick']:.0f} us, the 120 s flight). "
             f"The floor (the same nodes, topics and timers, no work): {floor:.0f} us per tick; without the recorder "
             f"{r['pattern_events_no_recorder']['us_per_tick']:.0f} us; with sim time on the controller only "
             f"{r['pattern_events_one_clock']['us_per_tick']:.0f} us.", "",
             "| node | stage | CPU us per tick |", "|---|---|---|"]
    for key, v in parts.items():
        node, _, stage = key.partition(": ")
        if abs(v) >= 0.05:
            lines.append(f"| {node} | {stage} | {v:.1f} |")
    return "\n".join(lines) + "\n"


def front_section(f: dict) -> list[str]:
    """BENCHMARKS.md's lines for one :func:`_front` result."""
    return ["", f"## Front throughput ({f['flights']} flights of {f['duration_s']:.0f} s: every law with switching gains x {f['scales']} scales "
            f"x {f['plants']} plants of `heli-afsmc study front`)", "",
            "| engine | wall (s) | flights per s |", "|---|---|---|",
            f"| one after another in one process | {f['serial_s']:.2f} | {f['serial_flights_per_s']:.2f} |",
            f"| LocalCluster, {f['workers']} workers, {f['tasks']} batched tasks | {f['parallel_s']:.2f} | "
            f"{f['parallel_flights_per_s']:.2f} |", "",
            f"Parallel efficiency (serial / (workers x parallel)): {100 * f['efficiency']:.0f} %; rows identical: "
            f"{f['rows_identical']}; load average at the end of the run {', '.join(f'{v:.1f}' for v in f['load_average'])} "
            "(1, 5, 15 min). Excludes the cluster's start and the kernels' warm-up."]


def realtime_report(r: dict) -> list[str]:
    """The real-time rows (pace 1.0) and their floor, for the keys of ``r`` that were measured."""
    lines: list[str] = []
    rows = [("realtime_processes_500", "processes, pace 1.0, 500 Hz"),
            ("realtime_processes_500_default_scheduler", "processes, pace 1.0, 500 Hz, default scheduler (`--fifo-priority 0`)"),
            ("realtime_in_process_500", "in-process, pace 1.0, 500 Hz"), ("realtime_processes_250", "processes, pace 1.0, 250 Hz"),
            ("realtime_processes_100", "processes, pace 1.0, 100 Hz")]
    if all(k in r for k, _ in rows):
        lines += ["", "## Real time: the paper's 120 s flight (AFSMC) at pace 1.0, each flight's own `realtime` figures", "",
                  "Targets: real-time factor >= 0.99, latency p99 <= one control period, >= 99.9 % of ticks commanded, "
                  "no failsafe event, MAE after 15 s within 1.5x of the same flight in lockstep (the offline flight bit for "
                  "bit, at the same rates). The last column says which targets a row misses. Paced flights run the "
                  "tick's nodes on SCHED_FIFO (priority 10, `heli_common/scheduling.py`) unless the row says otherwise.", "",
                  "| flight | real-time factor | latency median / p99 / max (ms) | ticks commanded | late (> 1 period) | "
                  "failsafe hold / trim | MAE after 15 s, paced / lockstep (mm) | targets missed |",
                  "|---|---|---|---|---|---|---|---|"]
        for key, label in rows:
            x, rt = r[key], r[key]["realtime"] or {}
            pct = 100.0 * rt.get("ticks_commanded", 0) / max(1, rt.get("ticks", 1))
            period_ms = 1000.0 / x["control_hz"]
            mae, mae_lockstep = x["mae_after_15s_m"] or float("nan"), x["lockstep_mae_after_15s_m"]
            missed = [name for name, ok in (
                ("real-time factor", rt.get("realtime_factor", 0) >= 0.99), ("p99", (rt.get("latency_p99_ms") or 1e9) <= period_ms),
                ("commanded", pct >= 99.9), ("failsafe", rt.get("failsafe_hold_events", 1) + rt.get("failsafe_trim_events", 1) == 0),
                ("MAE", mae <= 1.5 * mae_lockstep)) if not ok]
            lines.append(f"| {label} | {rt.get('realtime_factor', 0):.3f} | {rt.get('latency_median_ms') or 0:.2f} / "
                         f"{rt.get('latency_p99_ms') or 0:.2f} / {rt.get('latency_max_ms') or 0:.1f} | {pct:.2f} % | "
                         f"{rt.get('ticks_late')} | {rt.get('failsafe_hold_events')} / {rt.get('failsafe_trim_events')} | "
                         f"{1000 * mae:.2f} / {1000 * mae_lockstep:.2f} | {', '.join(missed) or 'none'} |")
    floors = [k for k in ("floor_processes_500", "floor_processes_250") if k in r]
    if floors:
        lines += ["", "The floor under those rows: the empty message pattern (above) as five processes on the "
                  "EventsExecutor and on SCHED_FIFO as the flights are, paced as the plant is (state k every period on "
                  "the steady clock, whether or not "
                  "command k-1 is back), 60 s each, in the same figures: what rclpy and DDS give before any of our work.", "",
                  "| empty pattern | real-time factor | latency median / p99 (ms) | ticks commanded | late (> 1 period) |",
                  "|---|---|---|---|---|"]
        for key in floors:
            x = r[key]
            lines.append(f"| processes, pace 1.0, {x['control_hz']:.0f} Hz | {x['rtf']:.3f} | {x['latency_median_ms']:.2f} / "
                         f"{x['latency_p99_ms']:.2f} | {x['commanded_pct']:.2f} % | {x['late_pct']:.2f} % of ticks |")
    return lines


def report(r: dict) -> str:
    m = r["machine"]
    floor, pattern = r["floor_events_raw"]["median_us"], r["pattern_events"]["us_per_tick"]
    lines = [
        "## Every engine", "",
        f"Measured by `make bench` on {m['date']}, commit {m['commit']} (the whole run took {m.get('bench_wall_min', '?')} min): "
        f"{m['cpu']}, {m['cores']} cores, "
        f"{m['memory_gib']} GiB, Python {m['python']}. Default rates: physics 1000 Hz, control 500 Hz, "
        "approximation 250 Hz, adaptation 100 Hz. The paper's scenario; each row is one run in a fresh process "
        "(peak RSS is that process's).", "",
        "| what | wall (s) | sim s per wall s | peak RSS (MB) |", "|---|---|---|---|",
    ]
    for key, label in (*((f"offline_{law}", f"offline engine, {law.upper()}, 120 s") for law in BUILTIN_LAWS),
                       ("graph_afsmc", "in-process graph (EventsExecutor, the default), AFSMC, 120 s"),
                       ("graph_smc", "in-process graph (EventsExecutor), SMC, 120 s"),
                       ("graph_single_afsmc", "in-process graph, SingleThreadedExecutor, AFSMC, 120 s"),
                       ("processes_lockstep", "processes engine, lockstep, AFSMC, 20 s"),
                       ("processes_paced", "processes engine, paced 0.5, AFSMC, 20 s")):
        x = r[key]
        rss = x.get("maxrss_mb", x.get("largest_node_maxrss_mb"))
        note = " (largest node process)" if "largest_node_maxrss_mb" in x else ""
        lines.append(f"| {label} | {x['wall_s']:.2f} | {x['rtf']:.2f} | {rss:.0f}{note} |")
    lines += ["", "Offline rows exclude loading the compiled kernels (a warm-up flight first; numba caches them on disk). "
              "Graph rows include the set-up (node creation, DDS discovery: about 1 s in-process, 5-10 s for the "
              "processes engine, whose rows also include shutting the processes down); the paced row is bounded by its "
              "pace (0.5); an in-process graph's peak RSS includes reading its bag back for the metrics. Its RSS during "
              "the flight, ten samples: "
              + ", ".join(f"{v:.0f}" for v in (r["graph_afsmc"].get("memory") or {}).get("rss_tenths_mb", [])) + " MB.",
              "", "## Controller step (one call of the control loop, with the adaptation and approximation loops when due)", "",
              "| controller | median (us) | p99 (us) |", "|---|---|---|"]
    for key, label in ((f"steps_{law}", law.upper()) for law in BUILTIN_LAWS):
        lines.append(f"| {label} | {r[key]['median_us']:.1f} | {r[key]['p99_us']:.1f} |")
    lines += ["", "## Messaging floor (same executor, same run)", "",
              "A bare publish -> callback -> publish -> callback round trip between two nodes (WrenchStamped, the graph's "
              "reliable QoS):", "", "| executor, payload | median (us) | p99 (us) |", "|---|---|---|"]
    for key, label in (("floor_events_raw", "EventsExecutor, CDR bytes (what the graph sends)"),
                       ("floor_events_msg", "EventsExecutor, rclpy message objects"),
                       ("floor_single_raw", "SingleThreadedExecutor, CDR bytes")):
        lines.append(f"| {label} | {r[key]['median_us']:.1f} | {r[key]['p99_us']:.1f} |")
    lines += ["", "The graph's message pattern with no work in it (same five nodes, topics, types, QoS, fan-out, "
              "`use_sim_time` clocks and three sim-time timers; each callback only reads a stamp and publishes constant "
              "values encoded with it): "
              f"{pattern:.0f} us per tick with the EventsExecutor ({1e6 / pattern / 500:.2f} sim s per wall s at most), "
              f"{r['pattern_single']['us_per_tick']:.0f} us with the SingleThreadedExecutor "
              f"({1e6 / r['pattern_single']['us_per_tick'] / 500:.2f}). What its parts cost (EventsExecutor): without "
              f"the recorder {r['pattern_events_no_recorder']['us_per_tick']:.0f} us; with sim time only on the "
              f"controller (the one node with timers; the graph runs it on all five) "
              f"{r['pattern_events_one_clock']['us_per_tick']:.0f} us.", "",
              tick_report(r), f"One tick of the 120 s flight costs {r['graph_afsmc']['us_per_tick']:.0f} us (set-up excluded) = "
              f"{r['graph_afsmc']['us_per_tick'] / floor:.0f} bare round trips = {r['graph_afsmc']['us_per_tick'] / pattern:.1f} x the "
              "empty pattern. A tick carries 12 messages to 30 subscriptions (the recorder takes all 12; four nodes' sim-time "
              "clocks take /clock).", "",
              "## Processes engine, state -> actuator latency (wall clock, from the plant's log)", "",
              "| mode | median (ms) | p99 (ms) |", "|---|---|---|"]
    for key, label in (("processes_lockstep", "lockstep"), ("processes_paced", "paced 0.5")):
        x = r[key]
        lines.append(f"| {label} | {x['latency_median_ms']} | {x['latency_p99_ms']} |")
    lines += realtime_report(r)
    if "sweep_2_workers" in r:
        w = r["sweep_2_workers"]
        lines += ["", f"## Sweep throughput ({w['flights']} flights of {w['duration_s']:.0f} s: the robustness class, every law of its SPEC)", "",
                  "| engine | wall (s) | flights per s |", "|---|---|---|",
                  f"| one after another in one process | {w['serial_s']:.2f} | {w['serial_flights_per_s']:.2f} |",
                  f"| LocalCluster, {w['workers']} workers | {w['parallel_s']:.2f} | {w['parallel_flights_per_s']:.2f} |", "",
                  f"Parallel efficiency (serial / (workers x parallel)): {100 * w['efficiency']:.0f} %; rows identical: "
                  f"{w['rows_identical']}. Dask's per-task overhead (no-op tasks through `as_completed`, {w['workers']} "
                  f"workers): {w['task_overhead_ms']:.2f} ms. Cluster start {w['cluster_start_s']:.1f} s; kernel warm-up "
                  f"per worker {', '.join(f'{v:.2f}' for v in w['worker_warm_s'])} s (in this process "
                  f"{w['warm_in_process_s']:.2f} s), registering the warm-up plugin {w['plugin_register_s']:.1f} s. "
                  "Throughput excludes the start and the warm-up."]
    if "front_2_workers" in r:
        lines += front_section(r["front_2_workers"])
    lines += ["", "## Live view (in-process graph, lockstep, AFSMC, 10 s; ticks of sim seconds 1-10)", "",
              "| configuration | wall us per tick | process CPU us per tick |", "|---|---|---|"]
    for key, label in (("live_off", "no live view"), ("live_server", "`--live`, no client connected"),
                       ("live_client", "`--live`, a client (another process) subscribed to every channel")):
        x = r[key]
        lines.append(f"| {label} | {x['wall_us_per_tick']:.0f} | {x['cpu_us_per_tick']:.0f} |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
