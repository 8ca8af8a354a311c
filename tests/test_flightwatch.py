"""Watching a paced flight from outside (heli_common/flightwatch.py): the progress board, the stall
watch, the whole flight's real-time figures, the starvation guard and its process."""

import os
import subprocess
import sys
import time

import pytest

from heli_common.flightwatch import (
    ProgressBoard,
    StallWatch,
    StarvationGuard,
    demote,
    whole_flight_timing,
)
from heli_common.scheduling import fifo_refused

S = 1_000_000_000  # ns


def test_the_board_carries_the_plants_progress_to_a_reader(tmp_path):
    writer = ProgressBoard(tmp_path / "p", writer=True)
    reader = ProgressBoard(tmp_path / "p")
    assert reader.read() == (0, 0, 0, False)  # before the first step
    writer.write(7300, 5 * S, 20 * S, False)
    assert reader.read() == (7300, 5 * S, 20 * S, False) and reader.stalled_ns() == 0
    writer.write(7300, 5 * S, 22 * S, True, 2 * S)
    assert reader.read()[3] and reader.stalled_ns() == 2 * S
    writer.close()
    reader.close()


def test_a_flight_whose_tick_stands_still_for_the_stall_time_is_stalled():
    watch = StallWatch(stall_s=2.0, control_hz=500)
    assert watch.poll(0, False, False, 0) is None  # not started: the start has its own timeout
    assert watch.poll(7290, True, False, 1 * S) is None
    assert watch.poll(7290, True, False, 2 * S) is None
    assert watch.poll(7291, True, False, int(2.9 * S)) is None  # a step: the quiet time starts again
    assert watch.poll(7291, True, False, int(4.8 * S)) is None
    stall = watch.poll(7291, True, False, int(4.9 * S))
    assert stall.at_s == pytest.approx(14.582) and stall.for_s == pytest.approx(2.0)
    assert stall.message().startswith("flight stalled at t = 14.58 s: no step for 2.0 s of wall time; ")
    assert watch.poll(7291, True, True, 99 * S) is None  # a finished flight does not stall


def test_a_stopped_flight_is_timed_to_its_stop_a_finished_one_to_its_last_step():
    # 15 s flown in the first 15 s of wall time, then nothing for 16 minutes: 0.016x, not 1.0x
    stopped = whole_flight_timing((7500, 100 * S, 115 * S, False), 500, (115 + 960) * S)
    assert stopped["wall_time_s"] == pytest.approx(975.0) and stopped["realtime_factor"] == pytest.approx(15 / 975)
    finished = whole_flight_timing((7500, 100 * S, 115 * S, True), 500, (115 + 960) * S)
    assert finished["realtime_factor"] == pytest.approx(1.0)
    assert whole_flight_timing((0, 0, 0, False), 500, S) is None


def _threads(**cpu_s):
    """{tid: (cpu ns, policy)}: tids 1, 2 on SCHED_FIFO, 3 on SCHED_OTHER."""
    policy = {1: os.SCHED_FIFO, 2: os.SCHED_FIFO, 3: os.SCHED_OTHER}
    return {int(k[1:]): (int(v * S), policy[int(k[1:])]) for k, v in cpu_s.items()}


def test_the_guard_lets_a_flights_usual_share_be_and_stops_a_spinner_after_one_window():
    guard = StarvationGuard(window_s=2.0, cpus=2)
    # a paced flight: two real-time threads at 40 % and 30 % of a core; the default scheduler's thread does not count
    for i in range(31):
        assert guard.sample(int(i * 0.1 * S), _threads(t1=0.04 * i, t2=0.03 * i, t3=0.1 * i)) is None
    guard = StarvationGuard(window_s=2.0, cpus=2)
    verdicts = [guard.sample(int(i * 0.1 * S), _threads(t1=0.1 * i, t2=0.01 * i, t3=0.0)) for i in range(21)]
    assert verdicts[:20] == [None] * 20  # less than a window seen
    assert verdicts[20] == "a real-time thread of the flight took 100% of a core for 2.0 s"


def test_the_guard_bounds_the_real_time_threads_share_of_the_machine():
    guard = StarvationGuard(window_s=2.0, cpus=2, max_share=0.8)
    verdicts = [guard.sample(int(i * 0.1 * S), _threads(t1=0.09 * i, t2=0.09 * i, t3=0.0)) for i in range(21)]
    assert verdicts[20] == "the flight's real-time threads took 90% of the machine for 2.0 s"


@pytest.fixture
def fifo_allowed():
    refused = fifo_refused(1)
    if refused:
        pytest.skip(refused)


def _policy(pid: int) -> int:
    return os.sched_getscheduler(pid)


def test_demote_puts_every_thread_of_a_process_back_on_the_default_scheduler(fifo_allowed):
    child = subprocess.Popen([sys.executable, "-c", "import os, sys, time; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1));"
                              "print(1, flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "1" and _policy(child.pid) == os.SCHED_FIFO
        assert demote([child.pid]) == 1
        assert _policy(child.pid) == os.SCHED_OTHER
    finally:
        child.kill()
        child.wait()


def test_the_guard_process_takes_a_spinning_real_time_process_off_sched_fifo(fifo_allowed):
    """A real spinner (a Python busy loop on SCHED_FIFO 1, the lowest level) under the guard: the
    guard demotes it after one window and says so in one line; the spinner is killed either way."""
    spinner = subprocess.Popen([sys.executable, "-c", "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1));"
                                "print(1, flush=True)\nwhile True: pass"], stdout=subprocess.PIPE, text=True)
    try:
        assert spinner.stdout.readline().strip() == "1"
        guard = subprocess.run([sys.executable, "-m", "heli_common.flightwatch", "--priority", "2", "--window", "1.0", str(spinner.pid)],
                               capture_output=True, text=True, timeout=60)
        assert _policy(spinner.pid) == os.SCHED_OTHER
        assert guard.returncode == 0
        # which bound trips first depends on what else the machine runs: one line either way
        line = guard.stderr.strip()
        assert "\n" not in line and line.startswith("heli-afsmc: warning: ") and line.endswith(": they are back on the default scheduler")
        assert "of a core for 1.0 s" in line or "of the machine for 1.0 s" in line
    finally:
        spinner.kill()
        spinner.wait()


def test_the_guard_process_ends_once_its_processes_are_gone():
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    start = time.monotonic()
    guard = subprocess.run([sys.executable, "-m", "heli_common.flightwatch", "--priority", "2", str(child.pid)],
                           capture_output=True, text=True, timeout=60)
    assert guard.returncode == 0 and guard.stderr == "" and time.monotonic() - start < 30
