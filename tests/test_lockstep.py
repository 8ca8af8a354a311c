"""The plant node's pure state machines (heli_sim_node/lockstep.py), without a graph."""

import numpy as np
import pytest

from heli_common.scenario import load_scenario
from heli_sim_node.lockstep import (
    CommandOutcome,
    FailsafeMode,
    FlightTiming,
    LatencyLog,
    LockstepWatchdog,
    PacedFailsafe,
    PlantFlight,
    ReaderWindow,
    StartDecision,
    StartGate,
    WatchdogDecision,
    behind,
)
from heli_sim_node.simulator import Simulator


def test_start_waits_for_the_graph_then_settles():
    gate = StartGate(settle_s=0.3, timeout_s=5.0, now_wall=0.0)
    assert gate.poll(False, 1.0) is StartDecision.WAIT
    assert gate.poll(True, 1.1) is StartDecision.WAIT  # ready: the settle time starts now
    assert gate.poll(False, 1.3) is StartDecision.WAIT  # a flicker does not restart it
    assert gate.poll(True, 1.5) is StartDecision.START


def test_start_times_out_when_the_graph_never_comes():
    gate = StartGate(settle_s=0.3, timeout_s=5.0, now_wall=0.0)
    assert gate.poll(False, 4.9) is StartDecision.WAIT
    assert gate.poll(False, 5.1) is StartDecision.TIMEOUT


def test_watchdog_retries_an_unanswered_step_and_gives_up_after_the_timeout():
    dog = LockstepWatchdog(retry_s=1.0, timeout_s=10.0, now_wall=0.0)
    assert dog.poll(0.5) is WatchdogDecision.OK
    assert dog.poll(1.2) is WatchdogDecision.RETRY
    dog.published(1.2)
    assert dog.poll(1.5) is WatchdogDecision.OK
    dog.progressed(5.0)
    assert dog.poll(14.0) is WatchdogDecision.RETRY
    assert dog.poll(15.1) is WatchdogDecision.DEAD


def test_paced_failsafe_holds_then_trims_and_counts_its_time():
    # 500 Hz: hold at 0.02 s (10 ticks without a command), trim at 0.05 s (25 ticks).
    fs = PacedFailsafe(500, hold_s=0.02, trim_s=0.05, max_age_s=0.1)
    fs.restart(0)
    began = {t: fs.step(t) for t in range(1, 40)}
    assert [t for t, m in began.items() if m is FailsafeMode.HOLD] == [10]
    assert [t for t, m in began.items() if m is FailsafeMode.TRIM] == [25]
    assert fs.mode is FailsafeMode.TRIM
    # Held from tick 10 to 25, trimmed from 25 to 39: one period per tick stepped in the mode.
    assert fs.counts.hold_events == 1 and fs.counts.hold_s == pytest.approx(15 / 500)
    assert fs.counts.trim_events == 1 and fs.counts.trim_s == pytest.approx(14 / 500)
    assert fs.accept(command_ns=39 * 2_000_000, now_ns=39 * 2_000_000, tick=39)
    assert fs.mode is FailsafeMode.NONE and fs.step(40) is None


def test_paced_failsafe_drops_stale_and_out_of_order_commands():
    fs = PacedFailsafe(500, hold_s=0.02, trim_s=0.05, max_age_s=0.1)
    assert fs.accept(10_000_000, 12_000_000, 6)
    assert not fs.accept(8_000_000, 12_000_000, 6)  # older than the last one applied
    assert not fs.accept(20_000_000, 130_000_000, 65)  # 0.11 s old
    assert fs.accept(120_000_000, 130_000_000, 65)


def test_latency_log_counts_each_tick_once_and_keeps_the_first_send():
    log = LatencyLog(ticks=10)
    log.sent(0, 1_000)
    log.sent(0, 5_000)  # a re-publication of the same step
    log.received(0, 3_000)
    log.received(0, 9_000)  # a duplicate answer
    log.received(7, 9_000)  # never sent
    assert log.count == 1 and log.latencies_ns[0] == 2_000
    assert "median 0.002 ms" in log.summary()
    assert np.all(log.latencies_ns[1:] == 0)


# -- PlantFlight: the whole flight's rules on a real (pure) simulator, wall times given by hand --

TIMING = FlightTiming(start_settle_s=0.3, start_timeout_s=5.0, retry_s=1.0, lockstep_timeout_s=10.0, stall_timeout_s=2.0, stale_hold_s=0.02,
                      stale_trim_s=0.05, max_command_age_s=0.1)
UA = (0.9, 2.9, 0.01, -0.01)


def plant_flight(pace: float, duration_s: float = 0.01) -> PlantFlight:
    sim = Simulator(load_scenario(None).with_duration(duration_s))
    flight = PlantFlight(sim, duration_s, pace, TIMING, now_wall=0.0)
    assert flight.try_start(True, 0.0) is StartDecision.WAIT and flight.try_start(True, 0.4) is StartDecision.START
    return flight


def test_lockstep_integrates_a_tick_only_for_its_own_command_and_ends_at_the_last():
    flight = plant_flight(pace=0.0)  # 5 ticks at 500 Hz
    period = flight.period_ns
    assert flight.command(period, UA, 0) is CommandOutcome.IGNORED  # for a later tick
    for k in range(flight.n_ticks):
        assert flight.command(k * period, UA, 0) is CommandOutcome.STEP
        flight.advance()
        assert flight.command(k * period, UA, 0) is CommandOutcome.IGNORED  # a duplicate: lockstep moved on
    assert flight.finished and flight.error is None and flight.tick == 5
    np.testing.assert_array_equal(flight.sim.applied(), UA)
    assert flight.timekeeping(1.0)["wall_time_s"] == pytest.approx(0.6)  # started at 0.4 s, still open
    flight.close_wall_span(2.0)  # the node closes it once the last messages are out
    figures = flight.timekeeping(9.0)
    assert figures["wall_time_s"] == pytest.approx(1.6) and figures["realtime_factor"] == pytest.approx(0.01 / 1.6)


def test_lockstep_fails_the_flight_when_no_command_comes():
    flight = plant_flight(pace=0.0)
    assert flight.check_lockstep(1.5) is WatchdogDecision.RETRY
    assert flight.check_lockstep(10.5) is WatchdogDecision.DEAD
    assert flight.finished and "no actuator command for t = 0.000 s within 10.0 s" in flight.error


def test_reader_window_lets_the_plant_run_window_ticks_past_its_slowest_reader():
    window = ReaderWindow(window_ticks=3, period_ns=2_000_000)
    assert window.allows(10**6)  # no reader known: nothing to wait for
    window.report("recorder", 0, plant_tick=0)  # known before the start
    window.report("recorder", 4_000_000, plant_tick=3)  # through tick 2
    window.report("bridge", 10_000_000, plant_tick=5)  # through tick 5
    window.report("bridge", 2_000_000, plant_tick=5)  # an older report (another writer's latched copy) does not move it back
    assert window.slowest() == ("recorder", 2)
    assert window.allows(5) and not window.allows(6)  # 5 - 2 = 3 ticks ahead at most
    window.forget_all_but({"bridge"})  # the recorder's node is gone
    assert window.slowest() == ("bridge", 5) and window.allows(8) and not window.allows(9)
    window.report("late", 0, plant_tick=7)  # first heard of at tick 7: what came before it matched is not its to take
    assert window.slowest() == ("bridge", 5)
    window.report("bridge", 16_000_000, plant_tick=8)
    assert window.slowest() == ("late", 7)


def test_lockstep_waits_for_a_reader_a_window_behind_then_steps_on_its_report():
    flight = plant_flight(pace=0.0, duration_s=0.02)  # 10 ticks
    flight.readers = ReaderWindow(window_ticks=2, period_ns=flight.period_ns)
    flight.readers.report("heli_bag_recorder", 0, flight.tick)
    period = flight.period_ns
    for k in range(2):
        assert flight.command(k * period, UA, 0) is CommandOutcome.STEP and flight.may_step(0.5)
        flight.advance()
    assert flight.command(2 * period, UA, 0) is CommandOutcome.STEP
    assert not flight.may_step(0.6)  # state 3 would be 3 ticks past the reader's 0
    assert flight.tick == 2
    assert flight.check_lockstep(0.65) is WatchdogDecision.OK
    assert flight.check_lockstep(5.0) is WatchdogDecision.RETRY  # waiting: re-published like an unanswered step, not dead yet
    flight.readers.report("heli_bag_recorder", period, flight.tick)
    assert flight.may_step(5.6)
    flight.advance()
    assert flight.timekeeping(6.0)["reader_wait_events"] == 1 and flight.timekeeping(6.0)["reader_wait_s"] == pytest.approx(5.0)


def test_lockstep_ends_the_flight_when_the_reader_it_waits_for_takes_nothing_for_the_timeout():
    flight = plant_flight(pace=0.0, duration_s=0.02)
    flight.readers = ReaderWindow(window_ticks=0, period_ns=flight.period_ns)
    flight.readers.report("heli_bag_recorder", 0, flight.tick)
    assert flight.command(0, UA, 0) is CommandOutcome.STEP and not flight.may_step(1.0)
    flight.published(10_500_000_000)  # re-published, and answered (the retry)
    assert flight.command(0, UA, 10_500_000_000) is CommandOutcome.STEP and not flight.may_step(10.5)
    assert flight.check_lockstep(11.0) is WatchdogDecision.OK  # 10.0 s of waiting: at the limit
    assert flight.check_lockstep(11.1) is WatchdogDecision.DEAD
    assert flight.finished and flight.error == ("lockstep: heli_bag_recorder took nothing past t = 0.000 s within 10.0 s while the "
                                                "flight waited for it (a reader of the whole flight: starved, stopped or dead)")


def test_the_reader_window_fits_in_the_writers_history():
    """The window plus a report's age must stay inside what a writer keeps for a slow reader."""
    from heli_common.ros import qos
    from heli_common.ros.reader_progress import REPORT_PERIOD_S
    from heli_sim_node.lockstep import READER_WINDOW_TICKS

    # A report is at most REPORT_PERIOD_S old when the plant reads it; over that age a lockstep chain
    # at 4x real time (2000 ticks per wall second, above the fastest graph here) steps 40 ticks more.
    assert READER_WINDOW_TICKS + 2000 * REPORT_PERIOD_S < qos.FLIGHT_DATA.depth


def test_a_flight_that_never_sees_its_graph_fails_at_the_start_timeout():
    flight = PlantFlight(Simulator(load_scenario(None).with_duration(0.01)), 0.01, 0.0, TIMING, now_wall=0.0)
    assert flight.try_start(False, 5.1) is StartDecision.TIMEOUT
    assert flight.finished and not flight.started and "within 5.0 s" in flight.error


def test_paced_commands_are_held_stale_ones_dropped_and_missing_ones_replaced_by_hold_then_trim():
    flight = plant_flight(pace=1.0, duration_s=1.0)
    assert flight.command(0, UA, 0) is CommandOutcome.PRIMED
    for _ in range(10):  # 20 ms without a command: hold
        assert flight.paced_failsafe() is None
        flight.advance()
    assert flight.paced_failsafe() is FailsafeMode.HOLD
    for _ in range(15):
        flight.advance()
        began = flight.paced_failsafe()
    assert began is FailsafeMode.TRIM  # 50 ms: the hover trim replaces the held command
    np.testing.assert_array_equal(flight.sim.applied(), flight.sim.trim)
    now = flight.stamp_ns()
    assert flight.command(now - 101_000_000, UA, 0) is CommandOutcome.STALE  # older than max_command_age_s
    assert flight.command(now, UA, 0) is CommandOutcome.RESUMED and flight.ended_failsafe is FailsafeMode.TRIM
    assert flight.command(now - 2_000_000, UA, 0) is CommandOutcome.STALE  # out of order
    assert flight.command(now, UA, 0) is CommandOutcome.HELD


def test_a_paced_flight_steps_from_its_first_command_on():
    flight = plant_flight(pace=1.0, duration_s=1.0)  # started at 0.4 s of wall time
    assert not flight.primed
    assert flight.command(flight.period_ns, UA, 0) is CommandOutcome.IGNORED  # not tick 0's
    assert flight.check_lockstep(1.5) is WatchdogDecision.RETRY  # tick 0's state again, as in lockstep
    assert flight.command(0, UA, 2_000_000_000) is CommandOutcome.PRIMED and flight.primed
    np.testing.assert_array_equal(flight.sim.applied(), UA)
    assert flight.paced_failsafe() is None  # the failsafe's clock starts at the first command, not at the start
    flight.advance()
    assert flight.command(flight.stamp_ns(), UA, 0) is CommandOutcome.HELD
    assert flight.timekeeping(3.0)["wall_time_s"] == pytest.approx(1.0)  # from the first command (2 s), not the start


def test_a_paced_flight_whose_first_command_never_comes_fails():
    flight = plant_flight(pace=1.0, duration_s=1.0)
    assert flight.check_lockstep(10.5) is WatchdogDecision.DEAD
    assert flight.finished and "first step: no actuator command for t = 0.000 s within 10.0 s" in flight.error


def test_a_non_finite_plant_state_ends_the_flight_with_an_error():
    flight = plant_flight(pace=0.0)
    flight.sim.state[0] = np.nan
    flight.command(0, UA, 0)
    flight.advance()
    assert flight.finished and flight.error == "the plant state became non-finite"
    assert flight.timekeeping(1.0)["ticks"] == 1


def _kept(**changed):
    """Timekeeping figures of a paced 30 s flight at 500 Hz that met every target, with ``changed``."""
    return {"pace": 1.0, "ticks": 15_000, "ticks_commanded": 15_000, "realtime_factor": 1.0, "latency_p99_ms": 1.2,
            "failsafe_hold_events": 0, "failsafe_trim_events": 0} | changed


@pytest.mark.parametrize("changed,missed", [
    ({}, None),
    ({"ticks_commanded": 14_999}, None),  # 1 of 15 000 ticks without a command: 99.993 %, above the 99.9 % target
    ({"ticks_commanded": 14_985}, None),  # exactly 99.9 %
    ({"realtime_factor": 0.99}, None),  # exactly the 0.99x target
    ({"ticks_commanded": 14_984}, "99.89 % of 15000 ticks commanded (target 99.9 %)"),
    ({"realtime_factor": 0.985}, "0.985x real time at pace 1 (target 0.99x)"),
    ({"failsafe_hold_events": 1}, "failsafe hold 1 / trim 0 time(s)"),
    ({"pace": 0.0, "realtime_factor": 0.1, "ticks_commanded": 0}, None),  # lockstep has no pace to keep
])
def test_behind_only_when_a_timekeeping_target_is_missed(changed, missed):
    from heli_sim_node.lockstep import behind

    line = behind(_kept(**changed))
    if missed is None:
        assert line is None
    else:
        assert line.startswith("the flight fell behind its timekeeping targets: ") and missed in line
        assert line.count(";") == 0  # one target missed, one phrase


def test_a_paced_flight_that_stops_stepping_ends_as_stalled_on_its_failsafe():
    flight = plant_flight(pace=1.0, duration_s=30.0)  # started at 0.4 s
    assert flight.command(0, UA, 400_000_000) is CommandOutcome.PRIMED  # the first command, at the start
    for k in range(1, 101):  # steps every 2 ms of wall time
        assert not flight.check_stall(0.4 + k * 0.002)
        flight.advance()
    assert not flight.check_stall(0.6 + 1.999)  # just under the stall time: late, not stalled
    flight.advance()
    assert flight.check_stall(2.599 + 2.5)
    assert flight.finished and flight.error == "flight stalled at t = 0.20 s: no step for 2.0 s of wall time"
    assert flight.stalled == {"at_s": pytest.approx(0.202), "for_s": pytest.approx(2.5), "limit_s": 2.0}
    np.testing.assert_array_equal(flight.sim.applied(), flight.sim.trim)  # the plant holds its failsafe
    flight.close_wall_span(5.1)
    figures = flight.timekeeping(9.0)
    assert figures["stalled"] == flight.stalled and figures["wall_time_s"] == pytest.approx(4.7)
    assert behind(figures).startswith("flight stalled at t = 0.20 s: no step for 2.0 s of wall time; ")
