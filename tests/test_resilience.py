"""Faults during flights: dead nodes, stale commands, a controller restart (a foreign publisher: tests/test_domains.py)."""

import re
import signal

import numpy as np
import pytest

from heli_afsmc.analysis.metrics import compute_metrics, error_norm
from heli_afsmc.bag import metrics_from_bag
from heli_afsmc.engines.graph import fly_graph
from heli_common.scenario import Scenario
from heli_sim_node.lockstep import FailsafeMode

FAST = {"heli_sim_node": {"lockstep_timeout_s": 1.0, "retry_s": 0.3}}


def test_lockstep_stops_with_a_clear_error_when_a_node_dies(tmp_path, domain_id):
    def kill_controller(nodes, ex):
        if nodes["heli_sim_node"].flight.tick >= 200 and nodes["heli_controller_node"] in ex.get_nodes():
            ex.remove_node(nodes["heli_controller_node"])  # no longer spun: as dead as a crashed process

    with pytest.raises(RuntimeError, match="missing or dead"):
        fly_graph(Scenario(duration_s=5.0), "afsmc", tmp_path, domain_id=domain_id, overrides=FAST, fault=kill_controller)


def test_paced_failsafe_holds_then_trims_and_recovers(tmp_path, domain_id):
    state = {}

    def outage(nodes, ex):
        sim, ctrl = nodes["heli_sim_node"], nodes["heli_controller_node"]
        if 500 <= sim.flight.tick < 1000 and ctrl in ex.get_nodes():
            ex.remove_node(ctrl)
        elif sim.flight.tick >= 1000 and ctrl not in ex.get_nodes():
            ex.add_node(ctrl)
        state["sim"] = sim

    # A hovering vehicle (the failsafe holds one near hover, not one in a manoeuvre: README), with a
    # settled controller: the outage starts at 1 s, after the start from rest at the hover point.
    hover = Scenario(duration_s=6.0, trajectory="hover", initial_position=(0.0, 0.0, 10.0))
    res = fly_graph(hover, "afsmc", tmp_path, pace=0.5, domain_id=domain_id, fault=outage)
    sim = state["sim"]
    assert sim.guard.events["failsafe hold"] >= 1 and sim.guard.events["failsafe trim"] >= 1
    assert sim.flight.failsafe.mode is FailsafeMode.NONE  # commands came back
    # What the flight reports (from its bag) is what the plant logged: one hold, one trim, and commands for the rest.
    rt = metrics_from_bag(res.bag_path)["realtime"]
    assert rt["failsafe_hold_events"] == sim.guard.events["failsafe hold"]
    assert rt["failsafe_trim_events"] == sim.guard.events["failsafe trim"]
    # The outage (the controller gone from tick 500 to at least 1000, i.e. >= 1 s of sim time) is held for
    # stale_trim_s - stale_hold_s = 0.03 s, then trimmed until commands return: at least the remaining 0.95 s
    # (how much longer depends on how fast the controller catches up; two ticks of tolerance for the edges).
    assert rt["failsafe_hold_s"] == pytest.approx(0.03, abs=2 / 500)
    assert rt["failsafe_trim_s"] >= 0.95 - 2 / 500
    assert rt["ticks_commanded"] <= rt["ticks"] - 0.95 * 500 and rt["pace"] == 0.5
    rec = res.record
    assert len(rec.t) == 6 * 500 + 1 and np.all(np.isfinite(rec.position))
    e = error_norm(rec)
    # A 1 s outage of a hovering vehicle: it drifts open loop, then must be coming back, not drifting away.
    assert e[-1] < e[rec.t <= 3.0].max()


def test_controller_restart_in_a_paced_processes_flight(tmp_path, domain_id):
    import time

    plan = {}
    log = tmp_path / "heli_sim_node.log"

    def restart(procs, respawn):
        now = time.monotonic()
        if "t0" not in plan:
            if log.exists() and "flight started" in log.read_text():
                plan["t0"] = now  # the plant's first step: sim time starts now
            return
        ctrl = procs["heli_controller_node"]
        if "killed" not in plan and now - plan["t0"] > 6.0:  # 3 s of sim time at pace 0.5: settled in hover
            ctrl.send_signal(signal.SIGKILL)
            ctrl.wait()
            plan["killed"] = now
            respawn("heli_controller_node")  # a fresh process: adaptation restarts from theta = 0

    # Pace 0.5: within what five Python processes sustain on 2 cores (see BENCHMARKS.md).
    # Hovering when the controller dies: the failsafe trim is open loop and holds a vehicle near hover.
    hover = Scenario(duration_s=24.0, trajectory="hover", initial_position=(0.0, 0.0, 9.0))
    res = fly_graph(hover, "afsmc", tmp_path, pace=0.5, processes=True, domain_id=domain_id, fault=restart)
    assert "killed" in plan
    rec = res.record
    assert len(rec.t) == 24 * 500 + 1  # the bag is complete across the restart
    e = error_norm(rec)
    log = (tmp_path / "heli_sim_node.log").read_text()
    assert "failsafe trim" in log or "applying hover trim" in log
    assert np.all(np.isfinite(rec.position))
    # The new process's commands end the last trim: when, in sim time, is the plant's own word.
    back = float(re.findall(r"actuator commands are back at t = ([0-9.]+) s: failsafe trim ends", log)[-1])
    # The outage lasts as long as a new Python process takes to start beside the flight: 1.5 s of sim
    # time here with the DDS lease of heli_common/config/fastdds.xml, 6.7 s with Fast DDS's 20 s one
    # (the writers to the dead reader load the machine until it expires). Under 7 s: the kill is at 3 s.
    assert back < 10.0, f"the restarted controller took until t = {back} s"
    # Never lost: the flight must never diverge (metrics' 50 m criterion)...
    assert e.max() < 50.0 and not compute_metrics(rec)["diverged"]
    # ...and it recovers from wherever the open-loop trim took it: within 0.2 m of the hover point over the
    # flight's last 2 s, at least 12 s after the commands are back (back < 10 s). How far the trim takes
    # it grows with the outage, which a loaded machine lengthens: quiet, an outage of 0.78 s (back at
    # 3.78 s, 1.79 m off, 5.35 m at worst while the fresh adaptation learned) was within 5 mm 10 s
    # later; in a full test run one was still 1.11 m off 10 s after, and 1.7 mm off at the end.
    assert e[rec.t >= hover.duration_s - 2.0].max() < 0.2
