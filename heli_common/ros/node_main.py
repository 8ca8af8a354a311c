"""The standard ``main()`` of a heli-afsmc node (the rclpy demos' pattern, Jazzy-safe)."""

from __future__ import annotations

import gc
import inspect
import os
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from heli_common.ros.rosenv import EXECUTOR_ENV, EXECUTORS, SUPERVISOR_ENV, apply_network_defaults
from heli_common.scheduling import FIFO_ENV, parse_priority, set_fifo


class FatalNodeError(RuntimeError):
    """Raised from a callback when the node cannot go on (e.g. the disk is full): main() prints
    the one-line reason and exits with status 1."""


def make_executor(kind: str | None = None, context=None):
    """rclpy's EventsExecutor (``events``) or SingleThreadedExecutor (``single``) on ``context``;
    ``kind`` None: the one :data:`EXECUTOR_ENV` asks for."""
    if kind is None:
        kind = "single" if os.environ.get(EXECUTOR_ENV) == "single" else "events"
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    raise ValueError(f"executor: unknown {kind!r}; choose one of {', '.join(EXECUTORS)}")


def share_sim_clock(nodes) -> int:
    """Drive the sim-time clocks of ``nodes`` (one process, one executor) from one ``/clock``
    subscription: the first sim-time node's TimeSource, to which the others' clocks are attached
    after their own subscriptions are removed. Each node keeps its ``use_sim_time`` and its clock
    (timers, ``now()``, stamps are as before); what goes is the same /clock message decoded and
    dispatched once per node per tick. Returns the number of subscriptions removed.

    rclpy gives a node's TimeSource no public handle: ``Node._time_source`` is read here, the one
    place, and only ``TimeSource.detach_node`` and ``attach_clock`` (public) are called on it."""
    timed = [n for n in nodes if n.get_parameter("use_sim_time").value]
    if len(timed) < 2:
        return 0
    source = timed[0]._time_source
    for node in timed[1:]:
        node._time_source.detach_node()
        source.attach_clock(node.get_clock())
    return len(timed) - 1


def load_logging() -> None:
    """Index the loaded modules for rclpy's logging now, while the node starts: every log call
    inspects its caller's frame, and the first one in a process maps every module to its file
    (``inspect.getmodule``: 35 ms here), which at a flight's first warning stalls a 500 Hz node."""
    inspect.getframeinfo(sys._getframe())


def spin_until_shutdown(node, executor) -> int:
    """Spin until the context shuts down (Ctrl-C, SIGTERM) or the node's domain guard finds a
    second graph. ``spin_once`` in a loop: the EventsExecutor's ``spin()`` never fires timers here (ROS_NOTES)."""
    from heli_common.ros.domain_guard import raise_if_foreign

    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
        raise_if_foreign(node)
    return 0


def _follow_supervisor() -> bool:
    """A node started by a supervisor gets SIGTERM when it dies (Linux PR_SET_PDEATHSIG): no node
    of a flight outlives it. False if it is gone already."""
    supervisor = os.environ.get(SUPERVISOR_ENV)
    if not supervisor or not sys.platform.startswith("linux"):
        return True
    import ctypes
    import signal

    pr_set_pdeathsig = 1
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    return os.getppid() == int(supervisor)


def spin_node(node_factory, name: str, args=None, run=None) -> int:
    """The standard main(): init, spin one node, clean shutdown.

    ``run(node, executor) -> int`` replaces :func:`spin_until_shutdown` for a node that ends by
    itself (the plant); its return value is the exit status. Bad parameters exit 2, a
    :class:`FatalNodeError` exits 1, each with one line on stderr.
    """
    apply_network_defaults()
    if not _follow_supervisor():
        return 143  # the supervisor that started this node is already gone
    try:  # before rclpy.init: the DDS threads it starts take the policy too
        refused = set_fifo(parse_priority(os.environ.get(FIFO_ENV)))
    except ValueError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    if refused:
        print(f"{name}: warning: {refused}", file=sys.stderr)
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_factory()
        load_logging()
        executor = make_executor()
        executor.add_node(node)
        gc.freeze()  # what start-up made stays out of the collector's scans for the whole flight
        code = (run or spin_until_shutdown)(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if not rclpy.ok():
            pass  # a signal shut the context down while the node was starting: what failed then is its echo
        elif isinstance(exc, (ValueError, FatalNodeError)):
            print(f"{name}: {exc}", file=sys.stderr)
            code = 2 if isinstance(exc, ValueError) else 1
        else:
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
