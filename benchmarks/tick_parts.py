"""What each node's own work costs per control tick of the paper's flight, without rclpy and DDS.

Usage: python -m benchmarks.tick_parts [TICKS] [ROUNDS]. Each node's per-tick calls, as its
callbacks make them in a lockstep tick (decode, the kernel and its bookkeeping, encode; the
recorder's 13 messages with their /tf), run on one tick's messages of the paper's flight (AFSMC),
TICKS ticks a round; the nodes alternate round by round so that a drift of the machine's speed
touches each alike. Prints each node's median us per tick. The sum is what the graph's tick costs
above its floor (``_pattern`` of :mod:`benchmarks.bench`: the same messages, callbacks that only
read a stamp and publish) before the callbacks' own glue: rclpy's dispatch and DDS are the floor's.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from heli_bag_recorder.recording import QueuedRecording
from heli_bag_recorder.writer import McapBagWriter
from heli_common.params import NOMINAL
from heli_common.ros import cdr, messages, topics
from heli_common.ros.messages import VALIDATORS, pack_reference, pack_state
from heli_common.scenario import Scenario
from heli_common.signals import ATTITUDE, BODY_RATES, POSITION, REFERENCE_SIZE, STATE_SIZE, VELOCITY
from heli_controller_node.config import ControllerConfig
from heli_controller_node.law import ADAPT, APPROX, CONTROL, OUT_FORCE, OUT_U
from heli_controller_node.registry import make_controller
from heli_controller_node.ticks import TickAssembly
from heli_inverter_node.inverter import ClampTally, Inverter
from heli_sim_node.lockstep import FlightTiming, PlantFlight
from heli_sim_node.simulator import Simulator
from trajectory_node.commanded import TickReference, commanded_reference

INPUT_KINDS = (("pose", "pose"), ("twist", "twist"), ("ref_pose", "pose"), ("ref_twist", "twist"), ("ref_accel", "accel"))
TIMING = FlightTiming(start_settle_s=0.0, start_timeout_s=1e9, retry_s=1e9, lockstep_timeout_s=1e9, stall_timeout_s=1e9,
                      stale_hold_s=0.1, stale_trim_s=0.5, max_command_age_s=0.1)


def _parts(ticks: int, out: Path):
    """One callable per node, each running its node's work of one tick ``k`` (the tick's number),
    in a lockstep tick's order; the bag they write and the plant they fly."""
    scenario = Scenario(duration_s=ticks / 500.0 + 1.0)
    rates, period = scenario.rates, scenario.rates.control_period_ns
    reference = TickReference(commanded_reference(scenario.trajectory, None, (), period), period)
    sim = Simulator(scenario)
    flight = PlantFlight(sim, scenario.duration_s, 0.0, TIMING, 0.0)
    flight.try_start(True, 0.0)
    law = make_controller(ControllerConfig.from_file(), "afsmc")
    assembly, meas, ref = TickAssembly(rates), np.empty(STATE_SIZE), np.empty(REFERENCE_SIZE)
    inverter, clamps = Inverter(NOMINAL), ClampTally()
    bag = McapBagWriter(out / "parts.mcap")
    for topic, type_name in topics.TYPES.items():
        bag.add_topic(topic, type_name)
    bag.add_scene_topics()
    recording = QueuedRecording(bag, 1_000_000_000, [], threaded=False)
    wire: dict[str, bytes] = {}

    def publish_state() -> None:
        ns, s = flight.stamp_ns(), sim.sensed_state()
        wire["clock"] = messages.clock(ns)
        wire["pose"], wire["twist"] = messages.pose(ns, s[POSITION], s[ATTITUDE]), messages.twist(ns, s[VELOCITY], s[BODY_RATES])
        wire["wind"] = messages.vector(ns, sim.wind(ns / 1e9))
        flight.published(time.monotonic_ns())

    def plant(k: int) -> None:
        ns, ua = messages.joint_values(wire["actuators"])
        flight.command(ns, ua, time.monotonic_ns())
        flight.may_step(time.monotonic_ns() / 1e9)
        wire["applied"] = messages.joint(flight.stamp_ns(), sim.applied())
        flight.advance()
        publish_state()

    def trajectory(k: int) -> None:
        ns = messages.clock_ns(wire["clock"])
        position, velocity, acceleration, yaw = reference.at(ns // period)
        wire["ref_pose"] = messages.pose(ns, position, (0.0, 0.0, yaw))
        wire["ref_twist"] = messages.twist(ns, velocity, (0.0, 0.0, 0.0))
        wire["ref_accel"] = messages.accel(ns, acceleration)

    def controller(k: int) -> None:
        due = None
        for name, kind in INPUT_KINDS:
            ns, values = VALIDATORS[kind](wire[name])
            due = assembly.input(name, ns // period, values) or due
        tick = ns // period
        for loop, every in (("control", 1), ("approximation", rates.approximation_every), ("adaptation", rates.adaptation_every)):
            if tick % every == 0:  # the loop's timer fires at this tick
                due = assembly.timer(loop, tick) or due
        inputs = due.inputs
        pack_state(inputs["pose"], inputs["twist"], meas)
        pack_reference(inputs["ref_pose"], inputs["ref_twist"], inputs["ref_accel"], ref)
        result = law.checked_step_vector(meas, ref, CONTROL | (APPROX if due.approximation else 0) | (ADAPT if due.adaptation else 0), due.k)
        wire["force"] = messages.vector(due.k * period, result[OUT_FORCE])
        wire["u"] = messages.wrench(due.k * period, result[OUT_U])
        assembly.done(due.k)

    def inverter_node(k: int) -> None:
        ns, u = messages.wrench_values(wire["u"])
        ua, clamped = inverter.command(u, ns)
        clamps.add(clamped, ns)
        wire["actuators"] = messages.joint(ns, ua)

    recorded = (("pose", topics.POSE), ("twist", topics.TWIST), ("pose", topics.GROUND_TRUTH_POSE), ("twist", topics.GROUND_TRUTH_TWIST),
                ("wind", topics.WIND), ("applied", topics.ACTUATORS_APPLIED), ("ref_pose", topics.REF_POSE), ("ref_twist", topics.REF_TWIST),
                ("ref_accel", topics.REF_ACCEL), ("u", topics.VIRTUAL_CONTROL), ("force", topics.DEMANDED_FORCE),
                ("actuators", topics.ACTUATORS), ("clock", topics.CLOCK))  # every per-tick topic of topics.RECORDED

    writers = [(key, recording.writer(topic)) for key, topic in recorded]

    def recorder(k: int) -> None:
        for key, write in writers:
            data = wire[key]
            write(data, cdr.stamp_ns(data))

    publish_state()  # the first state, as the plant sends it when the flight starts
    # A lockstep tick's order: the reference of the state's tick, U, Ua, the plant's step (the next state), the recorder.
    return {"trajectory": trajectory, "controller": controller, "inverter": inverter_node, "plant": plant, "recorder": recorder}, bag, sim


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        ticks, rounds = (int(a) for a in (list(argv) + ["5000", "3"][len(argv):])[:2])
        if ticks < 1 or rounds < 1 or len(argv) > 2:
            raise ValueError
    except ValueError:
        print(f"usage: python -m benchmarks.tick_parts [TICKS] [ROUNDS] (whole numbers >= 1), got {' '.join(argv)!r}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as d:
        parts, bag, _sim = _parts(ticks * (rounds + 1), Path(d))
        chain = list(parts.values())
        spent = {name: [] for name in parts}
        k = 0
        for round_ in range(rounds + 1):  # round 0 warms the compiled code and the bag up
            times = dict.fromkeys(parts, 0)
            for _ in range(ticks):
                for name, part in zip(parts, chain):
                    t0 = time.perf_counter_ns()
                    part(k)
                    times[name] += time.perf_counter_ns() - t0
                k += 1
            if round_:
                for name in parts:
                    spent[name].append(times[name] / ticks / 1e3)
        bag.close()
    print(f"each node's own work per lockstep tick (AFSMC, the paper's flight, {ticks} ticks a round, median of {rounds} rounds), us")
    total = 0.0
    for name, runs in spent.items():
        m = statistics.median(runs)
        total += m
        print(f"  {name:11s} {m:6.1f}  (rounds: {', '.join(f'{x:.1f}' for x in runs)})")
    print(f"  {'sum':11s} {total:6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
