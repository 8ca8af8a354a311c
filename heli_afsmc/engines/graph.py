"""Graph engines: the four nodes and the recorder, in one process or as OS processes.

In-process, every node is added to one executor in one ``Context``, spun with
``spin_until_future_complete`` a sim second at a time (the plant's :meth:`future_at_tick`)
until the plant reports the end of the flight and the recorder has the last state.

Executor: ``rclpy.experimental.EventsExecutor`` by default (three times as fast as
``SingleThreadedExecutor`` here), in this process and in every node process
(:data:`heli_common.ros.rosenv.EXECUTOR_ENV`). ROS_NOTES records that its ``spin()`` is
broken and that it fires sim-time timers wrongly: we never call ``spin()``; in lockstep the clock
waits for every step (tests: exactly the due timer fires on a hand-driven clock, and flights are
bit-identical to the offline engine and to ``SingleThreadedExecutor``); paced, a timer fire read
at a later tick still opens the ticks before it (:mod:`heli_controller_node.ticks`).
MultiThreadedExecutor stalls here and is not offered. The processes engine starts every node through its console script with
``--ros-args --params-file``, waits for the plant to exit, then stops the rest with SIGINT.
"""

from __future__ import annotations

import copy
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import psutil
import yaml

from heli_afsmc.analysis.metrics import FlightRecord
from heli_afsmc.stopping import raise_if_pending
from heli_common.flightwatch import STALLED_EXIT, ProgressBoard, Stall, StallWatch, demote
from heli_common.paramspec import DEFAULT_PARAMS_FILE, ESTIMATOR_NODE, FLIGHT_NODES, load_node_parameters
from heli_common.ros import rosenv, topics
from heli_common.ros.rosenv import SUPERVISOR_ENV, apply_network_defaults
from heli_common.scenario import Scenario, scenario_to_parameters
from heli_common.scheduling import DEFAULT_FIFO_PRIORITY, FIFO_ENV, fifo_refused, hasten_start, parse_priority, set_fifo

# Every consumer of every topic (recorder included) must be there before the first step: the
# readers of each topic besides the recorder, which reads them all.
CONSUMERS = ((topics.CLOCK, 2), (topics.POSE, 1), (topics.TWIST, 1), (topics.WIND, 0), (topics.GROUND_TRUTH_POSE, 0),
             (topics.GROUND_TRUTH_TWIST, 0), (topics.REF_POSE, 1), (topics.REF_TWIST, 1), (topics.REF_ACCEL, 1),
             (topics.VIRTUAL_CONTROL, 1), (topics.ACTUATORS, 1), (topics.DIAGNOSTICS, 0), (topics.ACTUATORS_APPLIED, 0))
REQUIRED = ",".join(f"{t}={n + 1}" for t, n in CONSUMERS)
NODES = FLIGHT_NODES
# Paced, the nodes of a tick's chain run on SCHED_FIFO, and the recorder one level below them: it
# runs whenever the chain waits. On the default scheduler, behind a loaded machine's other jobs, it
# fell seconds behind, the writers' shared-memory buffers it still held filled up, and the writers'
# deliveries went to Fast DDS's sender thread, whose retries then held the writers' locks
# (heli_common/config/fastdds.xml). A live view stays on the default scheduler.
FIFO_NODES = NODES[:4] + (ESTIMATOR_NODE,)
RECORDER = NODES[4]


def flight_nodes(scenario: Scenario) -> tuple[str, ...]:
    """The nodes that fly ``scenario``, the plant first and the recorder last: with a sensor suite
    the estimator after the plant."""
    return NODES[:1] + ((ESTIMATOR_NODE,) if scenario.suite is not None else ()) + NODES[1:]


def required_subscribers(scenario: Scenario, recorder: bool) -> str:
    """The plant's start condition (``require_subscribers``): every consumer of every topic.

    Without a suite and a recorder, none (the plant waits for the controller and the inverter
    only, ``min_state_subscribers``). With a suite the controller reads the estimate instead of
    ``/heli/pose`` and ``/heli/twist``, the estimator reads ``/clock`` and the sensors."""
    suite = scenario.suite
    if suite is None:
        return REQUIRED if recorder else ""
    counts = dict(CONSUMERS)
    counts[topics.CLOCK] += 1
    counts[topics.POSE] = counts[topics.TWIST] = 0
    counts |= {t: 0 if t == topics.ODOMETRY else 1 for t in topics.suite_topics(aiding_sensors(scenario))}
    return ",".join(f"{t}={n + recorder}" for t, n in counts.items() if n + recorder > 0)


def aiding_sensors(scenario: Scenario) -> list[str]:
    """The aiding sensors the scenario's suite carries (none without one)."""
    suite = scenario.suite
    return [] if suite is None else [k for k in suite.AIDING if getattr(suite, k) is not None]


PROGRESS_FILE = "flight.progress"  # the plant's progress board in a flight's directory (heli_common.flightwatch)
RECORDER_DONE_FILE = "recorder.done"  # the recorder says here it has the flight's last messages (the processes engine)
RECORDER_DONE_TIMEOUT_S = 30.0
"""Wall time the processes engine gives the recorder, once the plant has ended, to take the
flight's last messages: a recorder starved of the CPU that long is a failed flight, said as one."""
GUARD_PRIORITY_ABOVE = 1  # the starvation guard runs this many SCHED_FIFO levels above the flight's nodes


class FlightStalledError(RuntimeError):
    """A paced flight stopped stepping (:class:`heli_common.flightwatch.Stall`); its nodes were stopped."""

    def __init__(self, stall: Stall) -> None:
        super().__init__(stall.message())
        self.stall = stall


class PacedWatch:
    """A supervisor's watch over a flight: the stall watch on the plant's progress board (paced
    flights) and the starvation guard process beside SCHED_FIFO nodes (:mod:`heli_common.flightwatch`).

    ``poll()`` between supervision steps raises :class:`FlightStalledError` after putting ``fifo_pids()``
    back on the default scheduler; ``close()`` ends the guard."""

    def __init__(self, board: Path, pace: float, control_hz: int, stall_s: float, fifo_priority: int) -> None:
        self.board_path, self.pace, self.control_hz = board, pace, control_hz
        self.watch = StallWatch(stall_s, control_hz)
        self.fifo_priority = fifo_priority
        self._board: ProgressBoard | None = None
        self._guard: subprocess.Popen | None = None
        self.fifo_pids: list[int] = []
        self._window_s = stall_s

    def guard(self, pids: list[int], window_s: float) -> None:
        """The starvation guard over ``pids`` (if they run on SCHED_FIFO), from the flight's first
        step on: start-up (imports, discovery) is work that ends, not a spin, and the stall watch
        has nothing to watch before the first step either."""
        self.fifo_pids, self._window_s = list(pids), window_s

    def _start_guard(self) -> None:
        if not self.fifo_priority or not self.fifo_pids or self._guard is not None:
            return
        priority = min(99, self.fifo_priority + GUARD_PRIORITY_ABOVE)
        self._guard = subprocess.Popen([sys.executable, "-m", "heli_common.flightwatch", "--priority", str(priority),
                                        "--window", str(self._window_s), *map(str, self.fifo_pids)], stdin=subprocess.DEVNULL)

    def read(self) -> tuple[int, int, int, bool] | None:
        if self._board is None:
            if not self.board_path.exists() or self.board_path.stat().st_size == 0:
                return None
            self._board = ProgressBoard(self.board_path)
        return self._board.read()

    def poll(self) -> None:
        board = self.read()
        if self.pace <= 0.0 or board is None:
            return
        tick, first, _last, finished = board
        if first:
            self._start_guard()
        stall = self.watch.poll(tick, first != 0, finished, time.monotonic_ns())
        if stall is not None:
            demote(self.fifo_pids)
            raise FlightStalledError(stall)

    def plant_stalled(self) -> None:
        """The plant ended its flight as stalled (it found no step for its stall time itself): raise :class:`FlightStalledError`."""
        board = self.read()
        tick = board[0] if board else 0
        for_s = self._board.stalled_ns() / 1e9 if self._board is not None else self.watch.stall_s
        raise FlightStalledError(Stall(tick / self.control_hz, for_s, self.watch.stall_s))

    def close(self) -> None:
        if self._guard is not None and self._guard.poll() is None:
            self._guard.terminate()
            self._guard.wait()
        if self._board is not None:
            self._board.close()


def stall_timeout(params_file: Path, overrides: dict | None) -> float:
    """The plant's ``stall_timeout_s`` for a flight: its parameter file's, or the override's, or the default."""
    from heli_sim_node.config import SIM_SPECS

    value = {s.name: s.default for s in SIM_SPECS}["stall_timeout_s"]
    value = load_node_parameters("heli_sim_node", params_file).get("stall_timeout_s", value)
    return float(((overrides or {}).get("heli_sim_node") or {}).get("stall_timeout_s", value))


@dataclass
class GraphResult:
    record: FlightRecord
    wall_time_s: float
    bag_path: Path
    memory: dict | None = None  # in-process: RSS in MB after set-up, at the end, and the peak


def write_flight_params(out: Path, scenario: Scenario, controller: str, pace: float, bag: Path, recorder: bool = True,
                        processes: bool = False, overrides: dict | None = None) -> Path:
    """The flight's own params file (scenario, controller, pacing, bag), layered over the main one.

    ``overrides`` maps node names to extra parameters (tests use it for short timeouts)."""
    doc = flight_params(scenario, controller, pace, bag, recorder, processes, overrides, progress_file=out / PROGRESS_FILE,
                        done_file=out / RECORDER_DONE_FILE if processes else None)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "flight_params.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def flight_params(scenario: Scenario, controller: str, pace: float, bag: Path | None, recorder: bool = True,
                  processes: bool = False, overrides: dict | None = None, engine: str | None = None,
                  progress_file: Path | None = None, done_file: Path | None = None) -> dict:
    """:func:`write_flight_params`' document (``engine`` names the flight in the recorder's info:
    default ``graph`` or ``processes``; ``progress_file``: where the plant tells its supervisor how
    it steps, none for a flight without one; ``done_file``: where the recorder says it has taken the
    flight's last messages, none for an in-process flight, which asks it directly)."""
    common = scenario_to_parameters(scenario)
    suite = scenario.suite is not None  # the controller reads the estimator, which the state topics no longer feed
    doc = {
        "/**": {"ros__parameters": {k: v for k, v in common.items() if k.startswith("rates.")} | {"use_sim_time": True}},
        "heli_sim_node": {"ros__parameters": common | {"pace": float(pace), "progress_file": str(progress_file or ""),
                                                       "min_state_subscribers": int(recorder) + (0 if suite else 1),
                                                       "require_subscribers": required_subscribers(scenario, recorder),
                                                       "wait_for_recorder": recorder, "use_sim_time": False}},
        "trajectory_node": {"ros__parameters": {k: common[k] for k in ("scenario.trajectory", "scenario.duration_s", "scenario.waypoints",
                                                                       "scenario.setpoints")}},
        "heli_controller_node": {"ros__parameters": {"controller": controller} | ({"state_input": "estimate"} if suite else {})},
        "heli_bag_recorder": {"ros__parameters": {"output": str(bag or ""),
                                                "end_s": float(scenario.duration_s), "done_file": str(done_file or ""),
                                                "flight_info": yaml.safe_dump(
            {"controller": controller, "engine": engine or ("processes" if processes else "graph"), "pace": float(pace),
             "scenario": scenario.to_dict()}, sort_keys=False)}},
    }
    if suite:
        doc[ESTIMATOR_NODE] = {"ros__parameters": {k: copy.deepcopy(common[k]) for k in (  # copies: a YAML alias is refused by rcl
            "scenario.sensor_suite", "scenario.initial_position", "scenario.initial_yaw")} | {"use_sim_time": False}}
        doc["heli_bag_recorder"]["ros__parameters"]["sensor_topics"] = ",".join(topics.suite_topics(aiding_sensors(scenario)))
    for node, params in (overrides or {}).items():
        doc.setdefault(node, {"ros__parameters": {}})["ros__parameters"].update(params)
    return doc


def _node_classes():
    from heli_bag_recorder.node import HeliBagRecorder
    from heli_controller_node.node import HeliControllerNode
    from heli_estimator_node.node import HeliEstimatorNode
    from heli_inverter_node.node import HeliInverterNode
    from heli_sim_node.node import HeliSimNode
    from trajectory_node.node import TrajectoryNode

    return {"heli_sim_node": HeliSimNode, "trajectory_node": TrajectoryNode, "heli_controller_node": HeliControllerNode,
            "heli_inverter_node": HeliInverterNode, "heli_bag_recorder": HeliBagRecorder, ESTIMATOR_NODE: HeliEstimatorNode}


def fly_graph(scenario: Scenario, controller: str, out: Path, params_file: Path | None = None, pace: float = 0.0,
              processes: bool = False, progress=None, domain_id: int | None = None, overrides: dict | None = None,
              fault=None, executor: str | None = None, live_port: int | None = None, on_live=None,
              fifo_priority: int = DEFAULT_FIFO_PRIORITY) -> GraphResult:
    """Fly through the ROS 2 graph; the record is read back from the bag.

    ``fifo_priority`` (paced flights): the SCHED_FIFO priority of the flight's node processes but
    the recorder's, or of this process in-process, during the flight (:mod:`heli_common.scheduling`;
    0: the default scheduler). Where the OS refuses it, one line on stderr and the default scheduler.

    ``live_port``: serve the flight on a Foxglove WebSocket server at ws://127.0.0.1:PORT (0: a
    free port). In-process, the recorder hands every message it writes to the server (no extra
    subscription on the graph); the processes engine starts the ``heli_foxglove_bridge`` node.
    ``on_live(view)`` (in-process) is called with the running
    :class:`~heli_foxglove_bridge.live.LiveView` before the flight starts.

    ``executor`` (in-process only): ``"events"`` (default) or ``"single"`` (see the module docstring).

    ``fault`` (tests): called on every supervision step, in-process with ``(nodes, executor)``,
    for processes with ``(procs, respawn)`` where ``respawn(name)`` starts that node again.
    """
    from heli_afsmc.bag import read_record

    executor = resolve_executor(executor)
    if processes and live_port == 0:
        raise ValueError("--live: the processes engine needs a port number (0 picks one only in-process)")
    apply_network_defaults()
    out = Path(out)
    bag = out / "flight.mcap"
    if bag.exists():
        bag.unlink()
    base = Path(params_file) if params_file else DEFAULT_PARAMS_FILE
    flight = write_flight_params(out, scenario, controller, pace, bag, processes=processes, overrides=overrides)
    fifo = paced_fifo_priority(fifo_priority, pace)
    (out / PROGRESS_FILE).unlink(missing_ok=True)
    (out / RECORDER_DONE_FILE).unlink(missing_ok=True)
    watch = PacedWatch(out / PROGRESS_FILE, pace, scenario.rates.control_hz, stall_timeout(base, overrides), fifo)
    start = time.perf_counter()
    memory = None
    try:
        if processes:
            _run_processes(base, flight, scenario, progress, domain_id, fault, pace, live_port, fifo, watch)
        else:
            set_fifo(fifo)
            try:
                watch.guard([os.getpid()] if fifo else [], watch.watch.stall_s)
                memory = _run_in_process(base, flight, scenario, progress, domain_id, fault, executor, live_port, on_live, watch)
            finally:
                if fifo:
                    demote([os.getpid()])
    finally:
        watch.close()
    wall = time.perf_counter() - start
    return GraphResult(read_record(bag, scenario.duration_s), wall, bag, memory)


def paced_fifo_priority(priority: int, pace: float) -> int:
    """The SCHED_FIFO priority a flight's tick chain gets: ``priority`` when paced and the OS grants
    it (tried on this process, then undone), else 0, with one warning line where the OS refuses."""
    fifo = parse_priority(priority) if pace > 0.0 else 0
    refused = fifo_refused(fifo)
    if refused:
        print(f"heli-afsmc: warning: {refused}", file=sys.stderr)
        return 0
    return fifo


def node_process_env(env: dict, name: str, fifo_priority: int) -> dict:
    """A node process's environment: ``fifo_priority`` for the nodes of the tick's chain, one
    level less for the recorder (0 stays 0: the default scheduler)."""
    return env | {FIFO_ENV: str(node_fifo_priority(name, fifo_priority)), SUPERVISOR_ENV: str(os.getpid())}


def node_fifo_priority(name: str, fifo_priority: int) -> int:
    """The SCHED_FIFO priority of node ``name`` in a flight at ``fifo_priority`` (0: the default scheduler)."""
    if not fifo_priority:
        return 0
    if name == RECORDER:
        return max(1, fifo_priority - 1)
    return fifo_priority if name in FIFO_NODES else 0


def resolve_executor(executor: str | None) -> str:
    """The in-process executor for a flight: the default, or the one asked for."""
    if executor is None:
        return "events"
    if executor not in rosenv.EXECUTORS:
        raise ValueError(f"executor: unknown {executor!r}; choose one of {', '.join(rosenv.EXECUTORS)}")
    return executor


@contextmanager
def _signals_between_spins():
    """Note SIGINT and SIGTERM during an in-process flight, to act on them between spins, in Python.

    Left to the default handlers, the exception can be raised while rclpy's C++ executor is
    converting a message for a callback; it then surfaces as a pybind11 conversion error
    ("Unable to convert call argument ...") instead of KeyboardInterrupt (seen with the
    EventsExecutor). Yields ``(pending, before)``: the signals received, and the handlers that
    were installed before (restored on exit), for :func:`_deliver`.
    """
    if threading.current_thread() is not threading.main_thread():
        yield [], {}
        return
    pending: list[int] = []
    before = {s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield pending, before
    finally:
        for s, h in before.items():
            signal.signal(s, h)
    for signum in pending:  # one that came after the last spin
        _deliver(signum, before)


def _deliver(signum: int, before: dict) -> None:
    """Act on ``signum`` as the handler in ``before`` would have: raise its exception, or ignore it."""
    handler = before.get(signum, signal.SIG_DFL)
    if handler is signal.SIG_IGN:
        return
    if callable(handler):
        handler(signum, None)  # default_int_handler raises KeyboardInterrupt; the CLI's SIGTERM handler, Terminated
        return
    raise KeyboardInterrupt if signum == signal.SIGINT else SystemExit(128 + signum)


def _run_in_process(base: Path, flight: Path, scenario: Scenario, progress, domain_id: int | None, fault=None,
                    executor: str = "events", live_port: int | None = None, on_live=None, watch: PacedWatch | None = None) -> dict:
    import rclpy
    from rclpy.context import Context

    from heli_common.ros.domain_guard import raise_if_foreign
    from heli_common.ros.node_main import load_logging, make_executor, share_sim_clock

    ctx = Context()
    dom = rosenv.domain_id() if domain_id is None else domain_id
    rclpy.init(context=ctx, domain_id=dom)
    nodes = []
    live = ex = None
    # Installed after rclpy.init, so that rclpy's own handler does not shut the context down under the flight.
    with _signals_between_spins() as (pending, before):
        try:
            cli = ["--ros-args", "--params-file", str(base), "--params-file", str(flight)]
            classes = _node_classes()
            names = flight_nodes(scenario)
            for name in names:
                nodes.append(classes[name](context=ctx, cli_args=cli))
            share_sim_clock(nodes)  # one /clock subscription in this process, not one per node
            sim, recorder = nodes[0], nodes[-1]
            plant_flight = sim.flight  # the plant's ticks, start and end
            if live_port is not None:
                from heli_foxglove_bridge.live import LiveView

                live = _start_live(LiveView, live_port)
                recorder.listeners.append(live.log)
                if on_live is not None:
                    on_live(live)
            load_logging()
            ex = make_executor(executor, ctx)
            for n in nodes:
                ex.add_node(n)
            final_ns = plant_flight.n_ticks * plant_flight.period_ns
            wall0 = time.perf_counter()
            last_report = 0
            proc = psutil.Process()
            rss = [proc.memory_info().rss]
            by_name = dict(zip(names, nodes))
            milestone = None  # one pending future at a time (a paced second takes several 0.1 s spins)
            last_topics = (topics.POSE, topics.GROUND_TRUTH_POSE, topics.REF_POSE, topics.REF_TWIST, topics.REF_ACCEL, topics.DIAGNOSTICS) \
                + (topics.ESTIMATE_TOPICS if scenario.suite is not None else ())
            while ctx.ok():
                if plant_flight.finished:
                    ex.spin_once(timeout_sec=0.1)  # the recorder takes the last step's messages
                else:  # spin without returning to Python until the next sim second (or 0.1 s of wall time)
                    if milestone is None or milestone.done():
                        milestone = sim.future_at_tick(min(plant_flight.tick + scenario.rates.control_hz, plant_flight.n_ticks))
                    ex.spin_until_future_complete(milestone, timeout_sec=0.1)
                while pending:
                    _deliver(pending.pop(0), before)
                if watch is not None:
                    watch.poll()
                for n in nodes:
                    raise_if_foreign(n)
                if fault is not None:
                    fault(by_name, ex)
                last = {t: final_ns for t in last_topics} | sim.sensor_stamps  # the sensors' last readings were stamped earlier
                if plant_flight.finished and (plant_flight.error or all(recorder.last_stamp.get(t) == ns for t, ns in last.items())):
                    break
                if plant_flight.tick - last_report >= scenario.rates.control_hz:  # once a sim second
                    last_report = plant_flight.tick
                    rss.append(proc.memory_info().rss)
                    if progress is not None:
                        progress(plant_flight.tick / scenario.rates.control_hz, time.perf_counter() - wall0)
            for n in nodes:
                raise_if_foreign(n, ended=True)
            if plant_flight.stalled and watch is not None:
                watch.plant_stalled()
            if plant_flight.error:
                raise RuntimeError(f"flight stopped: {plant_flight.error}")
            if not plant_flight.finished:
                raise RuntimeError("flight stopped: the ROS context was shut down before the end of the flight")
            if recorder.error:
                raise RuntimeError(recorder.error)
            rss.append(proc.memory_info().rss)
            mb = [r / 2**20 for r in rss]
            # Start (after set-up), end, peak, and ten samples across the flight: enough to tell a plateau from a leak.
            deciles = [round(mb[min(len(mb) - 1, round(i * (len(mb) - 1) / 10))], 1) for i in range(1, 11)]
            return {"rss_start_mb": round(mb[0], 1), "rss_end_mb": round(mb[-1], 1), "rss_peak_mb": round(max(mb), 1),
                    "rss_tenths_mb": deciles}
        finally:
            if ex is not None and not plant_flight.finished and ctx.ok():
                _record_the_interruption(sim, recorder, ex)
            for n in reversed(nodes):
                n.destroy_node()
            if live is not None:
                live.stop()
            rclpy.try_shutdown(context=ctx)


def _record_the_interruption(sim, recorder, ex, timeout_s: float = 1.0) -> None:
    """A flight stopped before its end (Ctrl-C, SIGTERM, a failure): the plant's report, still
    flying (``flight_end`` empty), goes out and the recorder takes it before the nodes go, so that
    the bag says the flight was interrupted however early it stopped (its 1 Hz wall-clock report
    may not have come yet: a fast flight's first sim seconds take under a wall second)."""
    before, plant = recorder.last_data.get(topics.DIAGNOSTICS), sim.get_name().encode()

    def taken() -> bool:
        data = recorder.last_data.get(topics.DIAGNOSTICS)
        return data is not before and plant in data

    sim.guard.publish()
    deadline = time.monotonic() + timeout_s  # the engine's own wall time, not the flight's
    while not taken() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)


def _start_live(view_class, port: int):
    try:
        view = view_class(port)
    except Exception as exc:  # the SDK's own error types (port in use, ...)
        raise RuntimeError(f"cannot start the live view on port {port}: {exc}") from exc
    print(f"live view: {view.url} (Foxglove: Open connection -> Foxglove WebSocket)", file=sys.stderr, flush=True)
    return view


def console_script(name: str) -> list[str]:
    exe = Path(sys.executable).parent / name
    if exe.exists():
        return [str(exe)]
    found = shutil.which(name)
    if found:
        return [found]
    raise RuntimeError(f"console script {name} not found; install the package (make venv)")


def _run_processes(base: Path, flight: Path, scenario: Scenario, progress, domain_id: int | None, fault=None, pace: float = 0.0,
                   live_port: int | None = None, fifo_priority: int = 0, watch: PacedWatch | None = None) -> None:
    env = apply_network_defaults(dict(os.environ))
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)  # let each child set up its own library path
    args = ["--ros-args", "--params-file", str(base), "--params-file", str(flight)]
    procs: dict[str, subprocess.Popen] = {}
    logs = {}
    def spawn(name: str) -> None:
        if name not in logs:
            logs[name] = open(flight.parent / f"{name}.log", "ab")
        extra = ["-p", f"port:={live_port}"] if name == "heli_foxglove_bridge" else []
        procs[name] = subprocess.Popen(console_script(name) + args + extra, env=node_process_env(env, name, fifo_priority),
                                       stdout=logs[name], stderr=subprocess.STDOUT, **NODE_PROCESS_GROUP)
        if node_fifo_priority(name, fifo_priority):
            hasten_start(procs[name].pid)

    try:
        if live_port is not None:  # first, so that it sees the latched path and the whole flight
            spawn("heli_foxglove_bridge")
            print(f"live view: ws://127.0.0.1:{live_port} (Foxglove: Open connection -> Foxglove WebSocket)", file=sys.stderr, flush=True)
        for name in flight_nodes(scenario):
            spawn(name)
        if watch is not None:
            watch.guard([p.pid for n, p in procs.items() if node_fifo_priority(n, fifo_priority)], watch.watch.stall_s)
        sim = procs["heli_sim_node"]
        deadline = time.monotonic() + 3600.0
        while sim.poll() is None:
            raise_if_pending()  # a stop signal a library swallowed (heli_afsmc.stopping)
            if watch is not None:
                watch.poll()
            if fault is not None:
                fault(procs, spawn)
            for name, p in procs.items():
                if name != "heli_sim_node" and p.poll() is not None:
                    raise RuntimeError(f"{name} exited with status {p.returncode}{_last_line(flight.parent / (name + '.log'))}; "
                                       f"see {flight.parent / (name + '.log')}")
            if time.monotonic() > deadline:
                raise RuntimeError("flight did not finish within an hour")
            time.sleep(0.05)  # supervising OS processes (not in the control path)
        if watch is not None and sim.returncode == STALLED_EXIT:
            watch.plant_stalled()
        if sim.returncode != 0:
            raise RuntimeError(f"heli_sim_node failed (status {sim.returncode}{_last_line(flight.parent / 'heli_sim_node.log')}); "
                               f"see {flight.parent / 'heli_sim_node.log'}")
        if "heli_bag_recorder" in procs:
            wait_for_recorder(procs["heli_bag_recorder"], flight.parent / RECORDER_DONE_FILE, flight.parent / "heli_bag_recorder.log")
    finally:
        demote(p.pid for p in procs.values())  # off SCHED_FIFO before anything else: a node that spins cannot hold a core while it is stopped
        stop_processes(procs.values())
        for f in logs.values():
            f.close()


def wait_for_recorder(recorder: subprocess.Popen, done_file: Path, log: Path | None, timeout_s: float = RECORDER_DONE_TIMEOUT_S) -> None:
    """Return once the recorder says it has taken the flight's last messages (``done_file``);
    RuntimeError if it exits first or does not say so within ``timeout_s`` of wall time
    (``log``: the recorder's log file, None where its lines went to the terminal)."""
    see = f"; see {log}" if log is not None else " (its log lines above say why)"
    deadline = time.monotonic() + timeout_s
    while not done_file.exists():
        if recorder.poll() is not None:
            raise RuntimeError(f"heli_bag_recorder exited with status {recorder.returncode} before it had the flight's last messages"
                               f"{_last_line(log) if log is not None else ''}{see}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"heli_bag_recorder did not take the flight's last messages within {timeout_s:g} s of the plant's end "
                               f"(a starved or stuck recorder): the bag lacks them{see}")
        time.sleep(0.02)  # supervising OS processes (not in the control path)


# A node process leads a session of its own: the terminal's Ctrl-C reaches the supervisor only,
# which stops every node (stop_processes) whether it has finished starting or not, and a paced
# flight's node can be given its start-up's weight (scheduling.hasten_start). A node whose
# supervisor dies is sent SIGTERM (node_main: PR_SET_PDEATHSIG).
NODE_PROCESS_GROUP = {"start_new_session": True}


def _last_line(log: Path) -> str:
    """``": LINE"``, a node process's reason for exiting: the last error it logged, else the last
    line it wrote (a node logs its latency figures after the error that ended its flight), or ""."""
    try:
        lines = log.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    errors = [line for line in lines if "[ERROR]" in line or "[FATAL]" in line]
    return f": {(errors or lines)[-1].strip()}" if lines else ""


def stop_processes(procs) -> None:
    """SIGTERM every node process still running (each finalises what it owns: the recorder its bag),
    then wait for it; one that does not end within 10 s is killed.

    SIGTERM, not SIGINT: a node still importing has no handler yet, and SIGTERM's default action
    ends it silently where SIGINT's would print a KeyboardInterrupt traceback; once rclpy is
    initialised its handler ends the node as cleanly as on SIGINT (ROS_NOTES)."""
    procs = list(procs)
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
