"""Real-time scheduling of a paced flight's processes: SCHED_FIFO where the OS permits it.

Paced, the graph's five Python processes share two cores with everything else, and under the
default scheduler a tick's chain (plant -> trajectory -> controller -> inverter -> plant) waits
behind whatever else is runnable: BENCHMARKS.md has the flights with and without. On SCHED_FIFO
a node runs as soon as its message arrives. The nodes block in rcl_wait between messages, but a
thread that spins on SCHED_FIFO keeps its core from everything of lower or equal priority, and the
kernel's real-time throttling (``kernel.sched_rt_runtime_us``, 95 % by default) leaves the rest of
the machine 5 %: Fast DDS 2.14's sender thread (dds.asyn) does spin when a writer's sample is being
removed while it delivers, and two such spinners on two cores kept the very threads they waited for
off the CPU for 16 minutes (issue 22). So that thread runs on the default scheduler
(``heli_common/config/fastdds.xml``), and whatever else might spin is bounded from outside: the
starvation guard and the stall watch of :mod:`heli_common.flightwatch`. Where the OS refuses (no
CAP_SYS_NICE, an RLIMIT_RTPRIO of 0), the process says so in one line and flies on the default
scheduler.
"""

from __future__ import annotations

import os
from pathlib import Path

FIFO_ENV = "HELI_AFSMC_FIFO_PRIORITY"
"""A node process's SCHED_FIFO priority (1-99; 0 or unset: the default scheduler), set by the engines."""
DEFAULT_FIFO_PRIORITY = 10  # any level above SCHED_OTHER does: the graph's nodes share one level


def parse_priority(text: str | int | None) -> int:
    """A priority from :data:`FIFO_ENV` or an option: 0 (off) or 1-99."""
    try:
        value = int(text or 0)
    except ValueError:
        value = -1
    if not 0 <= value <= 99:
        raise ValueError(f"{FIFO_ENV}: {text!r} is not a SCHED_FIFO priority (0 = off, 1-99)")
    return value


def set_fifo(priority: int) -> str | None:
    """Put this process, and every thread it starts from now on, on SCHED_FIFO at ``priority``
    (0 leaves the scheduler alone). Returns None, or why the OS refused."""
    reset_start()  # the start-up's weight (hasten_start) ends here, whatever the policy
    if priority == 0:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return f"SCHED_FIFO priority {priority} is not permitted here ({exc.strerror or exc}); running on the default scheduler"
    return None


START_NICE = -20
"""The nice value of a paced flight's node process's session (its CFS autogroup) until it takes
SCHED_FIFO (:func:`hasten_start`). With autogroups on (``kernel.sched_autogroup_enabled``, 1
here) the default scheduler shares the CPU between sessions first, and a thread's own nice value
counts only within its session: beside about twenty busy sessions a node's imports and start
(1.2 s of CPU) took 25 s of wall time, at nice -20 as at nice 0."""


def hasten_start(pid: int) -> None:
    """Give node process ``pid``, which leads a session of its own, :data:`START_NICE` for its
    start-up, where the OS permits it (else nothing). The default scheduler still shares the
    machine: the session is weighted, not on a real-time policy. :func:`set_fifo` (in the node)
    and :func:`reset_start` end it."""
    try:
        Path(f"/proc/{pid}/autogroup").write_text(str(START_NICE))
    except OSError:
        pass


def reset_start(pid: int | None = None) -> None:
    """Process ``pid`` (None: this one) back at its session's usual weight (nice 0; raising a nice value needs no privilege)."""
    try:
        Path(f"/proc/{pid or 'self'}/autogroup").write_text("0")
    except OSError:  # gone meanwhile, or no autogroups
        pass


def set_default() -> None:
    """Back on the default scheduler (SCHED_OTHER)."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def fifo_refused(priority: int) -> str | None:
    """Whether the OS would refuse ``priority`` to this process's children (tried on this
    process, then undone): None, or why."""
    refused = set_fifo(priority)
    if refused is None and priority:
        set_default()
    return refused
