"""Network defaults applied by every heli-afsmc process before it touches DDS, and the executor choice.

DDS must never leave this machine: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` keeps discovery
and traffic on loopback. ``FASTRTPS_DEFAULT_PROFILES_FILE`` is the project's Fast DDS profile
(:data:`FASTDDS_PROFILE`), which keeps Fast DDS's busy-waiting sender thread off SCHED_FIFO
(:mod:`heli_common.scheduling`). A value already set in the environment wins, except that an
empty value is treated as unset. Pure: imports nothing from ROS.
"""

from __future__ import annotations

import os
from importlib.resources import files

FASTDDS_PROFILE = str(files("heli_common").joinpath("config", "fastdds.xml"))
"""The Fast DDS XML profile every heli-afsmc process loads (its comment says why)."""
DEFAULTS = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "FASTRTPS_DEFAULT_PROFILES_FILE": FASTDDS_PROFILE}

EXECUTOR_ENV = "HELI_AFSMC_EXECUTOR"
"""``single`` spins the node on rclpy's SingleThreadedExecutor; unset (or anything else), on
its EventsExecutor (the in-process graph flies 3.6x faster on it, BENCHMARKS.md). ROS_NOTES records that
the EventsExecutor fires sim-time timers wrongly; what it does here under a running 500 Hz clock
is fire late now and then (README, "Time"), which the controller's tick assembly takes
(:mod:`heli_controller_node.ticks`)."""
SUPERVISOR_ENV = "HELI_AFSMC_SUPERVISOR"
"""The process id of the ``heli-afsmc`` that started a node (``fly``, ``up``); unset when started by hand."""
EXECUTORS = ("events", "single")  # rclpy executors a node or an in-process graph can spin on


def apply_network_defaults(environ: dict | None = None) -> dict:
    """Set the defaults in ``environ`` (default ``os.environ``) where unset; return it."""
    env = os.environ if environ is None else environ
    for key, value in DEFAULTS.items():
        if not env.get(key):
            env[key] = value
    return env


def run_domain_id(pid: int | None = None) -> int:
    """A ROS domain for one run (a test session, a flight), 10..99 from the process id (the
    Makefile's shell formula is the same): runs side by side on one machine do not hear each other."""
    return 10 + (os.getpid() if pid is None else pid) % 90


def domain_id(environ: dict | None = None) -> int:
    """``ROS_DOMAIN_ID`` if set, else this process's :func:`run_domain_id`."""
    env = os.environ if environ is None else environ
    return int(env.get("ROS_DOMAIN_ID") or run_domain_id())


def sibling_domain_id(base: int, index: int) -> int:
    """The ``index``-th domain next to ``base`` (a flight of ``compare``, a test), in 1..100."""
    return (base + 1 + index) % 100 + 1


MAX_DOMAIN_ID = 232  # the largest ROS_DOMAIN_ID DDS accepts (its ports must fit below 65536)
SAFE_DOMAIN_IDS = (range(0, 102), range(215, MAX_DOMAIN_ID + 1))
"""The domains whose DDS ports stay clear of Linux's ephemeral ports (ROS 2's "Choosing a domain ID")."""


def parse_domain(text: str) -> int:
    """A ``--domain`` value as an id; ValueError (one line) for anything else."""
    try:
        d = int(text)
    except ValueError:
        raise ValueError(f"--domain: expected a ROS domain id 0..{MAX_DOMAIN_ID} or 'free', got {text!r}") from None
    if not 0 <= d <= MAX_DOMAIN_ID:
        raise ValueError(f"--domain: {d} is not a ROS domain id (0..{MAX_DOMAIN_ID})")
    return d


def domains_from(start: int):
    """``start`` and the safe domain ids after it, in order (where a free one is looked for)."""
    yield start
    for ids in SAFE_DOMAIN_IDS:
        yield from (d for d in ids if d > start)
