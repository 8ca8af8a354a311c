"""`make bench`'s tick breakdown (benchmarks/tickprofile.py) still wraps what the graph calls.

The breakdown wraps the nodes' functions by name; a renamed function makes `make bench` fail
after its first half hour. This flies the breakdown's own 2 s in-process flight in a fresh
process (the wrapping changes the modules of the process it runs in).
"""

import json
import subprocess
import sys

from tests.conftest import ROOT


def test_the_tick_breakdown_books_every_node_s_stages():
    run = subprocess.run([sys.executable, "-m", "benchmarks.bench", "_graph", "afsmc", "2", "split", "events"], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    stages = out["per_tick_us"]
    # Each node's own callback and its compiled step ran on every tick, and got CPU time.
    for node in ("plant", "trajectory", "controller", "inverter", "recorder"):
        assert stages[f"{node}: callback"] > 0, node
    for node in ("plant", "trajectory", "controller", "inverter"):
        assert stages[f"{node}: kernel"] > 0, node


def test_the_tick_parts_fly_the_graph_s_tick():
    """benchmarks/tick_parts.py times the nodes' own calls outside rclpy: run in a lockstep tick's
    order they are the flight itself, the plant's state after 300 ticks the offline engine's to the bit."""
    import tempfile
    from pathlib import Path

    from benchmarks.tick_parts import _parts
    from heli_afsmc.engines.offline import fly_scenario
    from heli_common.scenario import Scenario
    from heli_controller_node.config import ControllerConfig

    with tempfile.TemporaryDirectory() as d:
        parts, bag, sim = _parts(300, Path(d))
        for k in range(300):
            for part in parts.values():
                part(k)
        bag.close()
    rec = fly_scenario(Scenario(duration_s=300 / 500), ControllerConfig.from_file(), "afsmc").record
    assert rec.t[-1] == 300 / 500 == sim.t  # the record's last state is the plant's after the 300th tick
    assert sim.state[0:3].tolist() == rec.position[-1].tolist() and sim.state[0:3].tolist() != rec.position[0].tolist()


def test_a_bench_run_keeps_every_section_measured_by_hand(tmp_path):
    """`make bench`'s BENCHMARKS.md carries over the tracked file's sections measured by hand (it
    does not redo them), from the first such section on, whatever its title says besides."""
    from benchmarks.bench import _by_hand

    tracked = tmp_path / "BENCHMARKS.md"
    tracked.write_text("# Benchmarks\n\n## Every engine\n\nmade by make bench\n\n"
                       "## The tick's Python (measured by hand, not by `make bench`)\n\none\n\n"
                       "## Bags: size (measured by hand on 2026-12-13)\n\ntwo\n\n## Sensor suites (issue 25)\n\nthree\n")
    kept = _by_hand(tracked)
    assert "made by make bench" not in kept
    assert [line for line in kept.splitlines() if line.startswith("## ")] == [
        "## The tick's Python (measured by hand, not by `make bench`)", "## Bags: size (measured by hand on 2026-12-13)",
        "## Sensor suites (issue 25)"]
    assert _by_hand(tmp_path / "missing.md") == ""


def test_tick_parts_refuses_bad_arguments_with_one_line(capsys):
    from benchmarks.tick_parts import main

    for argv in (["x"], ["0"], ["10", "0"], ["10", "1", "2"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("usage: python -m benchmarks.tick_parts")


def test_the_floor_sends_every_per_tick_topic_the_graph_sends(domain_id):
    """The floor (bench._pattern) is the graph's messages without its work: each per-tick topic of
    a flight (topics.TICK_TOPICS) has a publisher there, on the node that publishes it in the graph."""
    import rclpy
    from rclpy.context import Context

    from benchmarks.bench import PATTERN_ROLES, _pattern_plant, _pattern_role
    from heli_common.ros import topics

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        plant = rclpy.create_node("pattern_plant", context=ctx)
        sent = {"plant": {p.topic_name for p in _pattern_plant(plant)[0]}}
        for role in PATTERN_ROLES:
            sent[role] = {p.topic_name for p in _pattern_role(role, rclpy.create_node(f"pattern_{role}", context=ctx))}
    finally:
        rclpy.try_shutdown(context=ctx)
    assert sent == {
        "plant": {topics.CLOCK, topics.POSE, topics.TWIST, topics.WIND, topics.GROUND_TRUTH_POSE, topics.GROUND_TRUTH_TWIST,
                  topics.ACTUATORS_APPLIED},
        "trajectory": {topics.REF_POSE, topics.REF_TWIST, topics.REF_ACCEL},
        "controller": {topics.VIRTUAL_CONTROL, topics.DEMANDED_FORCE},
        "inverter": {topics.ACTUATORS},
        "recorder": set(),
    }
    assert set().union(*sent.values()) == set(topics.TICK_TOPICS)
