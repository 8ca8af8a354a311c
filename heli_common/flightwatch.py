"""Watching a paced flight from outside its nodes: the plant's progress board, the stall watch,
and the starvation guard that keeps SCHED_FIFO threads from taking the machine.

A paced flight's nodes run on SCHED_FIFO (:mod:`heli_common.scheduling`). If a thread of theirs
ever spins, nothing on the default scheduler runs on its core, the supervising ``heli-afsmc``
included, and the node itself may be the thread that cannot go on. So the watching is done by
whoever still runs:

* the plant writes its tick and the wall times of its first and last steps to a
  :class:`ProgressBoard`, a small memory-mapped file (a store per tick, no system call);
* the supervisor reads it (:class:`StallWatch`): no step for ``stall_s`` of wall time ends the flight;
* :func:`guard_main` (``python -m heli_common.flightwatch``), a process one SCHED_FIFO level above
  the flight's nodes that sleeps between looks, puts every thread of the watched processes back
  on the default scheduler once their SCHED_FIFO / SCHED_RR threads have taken more than
  ``max_share`` of the machine, or one thread more than ``max_thread_share`` of a core, over the
  last ``window_s`` (:class:`StarvationGuard`), or once its parent is gone.

Wall times are CLOCK_MONOTONIC nanoseconds (``time.monotonic_ns``; rclpy's steady clock is the
same clock), so all processes of the machine share them. Pure: imports nothing from ROS.
"""

from __future__ import annotations

import argparse
import mmap
import os
import signal
import struct
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from heli_common.scheduling import reset_start

STALLED_EXIT = 3  # the plant's exit status when it ended its flight as stalled
_LAYOUT = struct.Struct("<5q")  # tick, first step ns, last step ns, finished (0/1), stalled for ns (0: not stalled)


class ProgressBoard:
    """The plant's progress in a 40-byte file: written by the plant, read by anyone.

    ``writer=True`` creates (truncates) the file; readers see zeros until the first step."""

    def __init__(self, path: Path | str, writer: bool = False) -> None:
        self.path = Path(path)
        if writer:
            self.path.write_bytes(bytes(_LAYOUT.size))
        self._file = open(self.path, "r+b" if writer else "rb")
        self._map = mmap.mmap(self._file.fileno(), _LAYOUT.size, access=mmap.ACCESS_WRITE if writer else mmap.ACCESS_READ)

    def write(self, tick: int, first_ns: int, last_ns: int, finished: bool, stalled_ns: int = 0) -> None:
        _LAYOUT.pack_into(self._map, 0, tick, first_ns, last_ns, int(finished), stalled_ns)

    def read(self) -> tuple[int, int, int, bool]:
        """``(tick, first_step_ns, last_step_ns, finished)``; first_step_ns 0: not started."""
        tick, first, last, finished, _stalled = _LAYOUT.unpack_from(self._map, 0)
        return tick, first, last, bool(finished)

    def stalled_ns(self) -> int:
        """How long the plant found itself without a step when it ended the flight as stalled (0: it did not)."""
        return _LAYOUT.unpack_from(self._map, 0)[4]

    def close(self) -> None:
        self._map.close()
        self._file.close()


@dataclass
class Stall:
    """A flight that stopped stepping: at sim time ``at_s``, for ``for_s`` wall seconds so far."""

    at_s: float
    for_s: float
    limit_s: float

    def message(self) -> str:
        return (f"flight stalled at t = {self.at_s:.2f} s: no step for {self.limit_s:.1f} s of wall time; "
                "its SCHED_FIFO threads were put back on the default scheduler and every node was stopped")

    def to_dict(self) -> dict:
        return {"at_s": self.at_s, "for_s": self.for_s, "limit_s": self.limit_s}


class StallWatch:
    """A started, unfinished flight whose tick has not changed for ``stall_s`` of wall time is stalled."""

    def __init__(self, stall_s: float, control_hz: int) -> None:
        self.stall_s, self.control_hz = stall_s, control_hz
        self._tick: int | None = None
        self._since = 0

    def poll(self, tick: int, started: bool, finished: bool, now_ns: int) -> Stall | None:
        if not started or finished:
            self._tick = None
            return None
        if tick != self._tick:
            self._tick, self._since = tick, now_ns
            return None
        quiet = (now_ns - self._since) / 1e9
        return Stall(tick / self.control_hz, quiet, self.stall_s) if quiet >= self.stall_s else None


def whole_flight_timing(board: tuple[int, int, int, bool], control_hz: int, end_ns: int) -> dict | None:
    """The real-time figures of a flight over all of its wall time: from its first step to its
    last step if it finished, else to ``end_ns`` (when it was stopped). None before the first step."""
    tick, first, last, finished = board
    if not first:
        return None
    wall_s = ((last if finished else max(end_ns, last)) - first) / 1e9
    sim_s = tick / control_hz
    return {"sim_time_s": sim_s, "wall_time_s": wall_s, "realtime_factor": sim_s / wall_s if wall_s > 0 else None,
            "ticks": tick, "finished": finished}


# --- the starvation guard ------------------------------------------------------------------------

RT_POLICIES = (os.SCHED_FIFO, os.SCHED_RR)
# Of the whole machine (all CPUs): a pace-1.0 flight's five SCHED_FIFO nodes took 80 % of two
# cores over 2 s under load (load average 51); a livelock takes the 95 % that RT throttling leaves.
DEFAULT_MAX_SHARE = 0.9
DEFAULT_MAX_THREAD_SHARE = 0.95  # of one core: only a thread that never blocks stays above it for a whole window
LOOK_S = 0.1  # the guard's period: it reads /proc and sleeps


def _thread_cpu_ns(pid: int) -> dict[int, tuple[int, int]]:
    """``{tid: (utime + stime in ns, policy)}`` for every thread of ``pid`` (empty once it is gone)."""
    tick_ns = 1e9 / os.sysconf("SC_CLK_TCK")
    out = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            fields = Path(f"/proc/{pid}/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        # after the name: state is field 3 of stat(5); utime 14, stime 15, policy 41
        out[int(tid)] = (int((int(fields[11]) + int(fields[12])) * tick_ns), int(fields[38]))
    return out


def demote(pids) -> int:
    """Every thread of ``pids`` that is on SCHED_FIFO or SCHED_RR goes back to SCHED_OTHER; returns how many did."""
    n = 0
    for pid in pids:
        reset_start(pid)  # a start-up's weight (scheduling.hasten_start) does not come back with the default policy
        for tid, (_cpu, policy) in _thread_cpu_ns(pid).items():
            if policy in RT_POLICIES:
                try:
                    os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
                    n += 1
                except OSError:  # gone meanwhile
                    pass
    return n


class StarvationGuard:
    """Decides from CPU-time samples whether real-time threads have taken too much for too long.

    ``sample(now_ns, {tid: (cpu_ns, policy)})`` returns None, or one line saying what was taken,
    once the real-time threads' CPU time over the last ``window_s`` exceeds ``max_share`` of
    ``cpus`` cores, or one real-time thread's exceeds ``max_thread_share`` of a core."""

    def __init__(self, window_s: float, cpus: int, max_share: float = DEFAULT_MAX_SHARE,
                 max_thread_share: float = DEFAULT_MAX_THREAD_SHARE) -> None:
        self.window_ns = int(window_s * 1e9)
        self.cpus, self.max_share, self.max_thread_share = cpus, max_share, max_thread_share
        self._samples: deque[tuple[int, dict[int, tuple[int, int]]]] = deque()

    def sample(self, now_ns: int, threads: dict[int, tuple[int, int]]) -> str | None:
        self._samples.append((now_ns, threads))
        while len(self._samples) > 1 and now_ns - self._samples[1][0] >= self.window_ns:
            self._samples.popleft()
        then, before = self._samples[0]
        span = now_ns - then
        if span < self.window_ns:
            return None
        used = {tid: cpu - before[tid][0] for tid, (cpu, policy) in threads.items() if policy in RT_POLICIES and tid in before}
        total = sum(used.values()) / span
        top = max(used.values(), default=0) / span
        window = f"{span / 1e9:.1f} s"
        if total > self.max_share * self.cpus:
            return f"the flight's real-time threads took {total / self.cpus:.0%} of the machine for {window}"
        if top > self.max_thread_share:
            return f"a real-time thread of the flight took {top:.0%} of a core for {window}"
        return None


def guard_main(argv: list[str] | None = None) -> int:
    """The guard process (see the module docstring): ``python -m heli_common.flightwatch --priority N
    --window S PID...``. Exits once every watched process is gone, after demoting them if it had to."""
    p = argparse.ArgumentParser(prog="heli_common.flightwatch")
    p.add_argument("pids", type=int, nargs="+")
    p.add_argument("--priority", type=int, required=True, help="this guard's SCHED_FIFO priority (above the flight's)")
    p.add_argument("--window", type=float, default=2.0)
    p.add_argument("--max-share", type=float, default=DEFAULT_MAX_SHARE)
    p.add_argument("--max-thread-share", type=float, default=DEFAULT_MAX_THREAD_SHARE)
    args = p.parse_args(argv)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the terminal's Ctrl-C is for the flight; the guard ends with it
    parent = os.getppid()
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.priority))
    except OSError:
        pass  # without it the guard runs when the kernel's RT throttling leaves time (sched_rt_runtime_us)
    guard = StarvationGuard(args.window, os.cpu_count() or 1, args.max_share, args.max_thread_share)
    pids = list(args.pids)
    while pids:
        if os.getppid() != parent:  # the supervisor is gone: nobody would stop a spinning flight
            demote(pids)
            print("heli-afsmc: warning: the flight's supervisor is gone: its nodes are back on the default scheduler",
                  file=sys.stderr, flush=True)
            return 0
        threads: dict[int, tuple[int, int]] = {}
        for pid in pids:
            threads |= _thread_cpu_ns(pid)
        pids = [pid for pid in pids if os.path.exists(f"/proc/{pid}")]
        verdict = guard.sample(time.monotonic_ns(), threads)
        if verdict:
            demote(pids)
            print(f"heli-afsmc: warning: {verdict}: they are back on the default scheduler", file=sys.stderr, flush=True)
            return 0
        time.sleep(LOOK_S)
    return 0


if __name__ == "__main__":
    sys.exit(guard_main())
