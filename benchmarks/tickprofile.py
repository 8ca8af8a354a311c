"""Where an in-process lockstep tick goes: CPU time per node and stage (``make bench`` only).

The benchmark process wraps, before the nodes are made, the functions each stage of a tick
calls (decode, kernel, encode, publish, the recorder's write, its derived /tf and markers,
compression, diagnostics) with a pair of ``time.thread_time_ns`` reads; nothing of the product
changes and a flight that is not a benchmark carries none of it. Times are exclusive (a stage's
own CPU time, its wrapped callees' taken out) and CPU time of the calling thread, so that they
hold on a loaded machine where wall times do not. A stage is booked to the node whose callback
runs it (the outermost wrapped callback on the thread's stack); what the executor thread spends
outside every callback is rclpy's executor (taking messages, wake-ups, calling callbacks), and
what the process spends on other threads is DDS's (the in-process graph delivers on the publishing
thread, so little).
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict

_cpu = time.thread_time_ns


class StageClock:
    """Exclusive CPU time and call counts per ``(node, stage)``."""

    def __init__(self) -> None:
        self.ns: dict[tuple[str, str], int] = defaultdict(int)
        self.calls: dict[tuple[str, str], int] = defaultdict(int)
        self._local = threading.local()

    def _stack(self) -> list:
        s = getattr(self._local, "stack", None)
        if s is None:
            s = self._local.stack = []
        return s

    def timed(self, fn, stage: str, node: str | None = None):
        """``fn`` with its exclusive CPU time booked to ``stage`` of ``node`` (None: the caller's node)."""
        book_ns, book_calls, stack_of = self.ns, self.calls, self._stack

        def wrapper(*a, **k):
            stack = stack_of()
            owner = node or (stack[-1][0] if stack else "outside a callback")
            frame = [owner, 0]
            stack.append(frame)
            t0 = _cpu()
            try:
                return fn(*a, **k)
            finally:
                dt = _cpu() - t0
                stack.pop()
                key = (owner, stage)
                book_ns[key] += dt - frame[1]
                book_calls[key] += 1
                if stack:
                    stack[-1][1] += dt

        wrapper.__wrapped__ = fn
        return wrapper

    def wrap(self, owner, name: str, stage: str, node: str | None = None) -> None:
        setattr(owner, name, self.timed(getattr(owner, name), stage, node))

    def snapshot(self) -> dict[tuple[str, str], int]:
        return dict(self.ns)


def install(clock: StageClock) -> None:
    """Wrap the graph's per-tick functions (call before the nodes are made)."""
    import zstandard
    from rclpy.publisher import Publisher
    from rclpy.time_source import TimeSource

    import heli_bag_recorder.node as recorder_node
    import heli_controller_node.node as controller_node
    import heli_inverter_node.node as inverter_node
    import heli_sim_node.node as sim_node
    import trajectory_node.node as trajectory_node
    from heli_bag_recorder.writer import McapBagWriter
    from heli_common.ros import diagnostics, matching, messages
    from heli_common.ros.scene import SceneDeriver
    from heli_controller_node.law import ControlLaw
    from heli_controller_node.ticks import TickAssembly
    from heli_inverter_node.inverter import Inverter
    from heli_sim_node.lockstep import PlantFlight
    from heli_sim_node.simulator import Simulator
    from trajectory_node.commanded import TickReference

    w = clock.wrap
    # Callbacks: the node a stage is booked to.
    sim, traj, ctrl, inv, rec = "plant", "trajectory", "controller", "inverter", "recorder"
    w(sim_node.HeliSimNode, "_on_actuators", "callback", sim)
    w(sim_node.HeliSimNode, "_lockstep_watch", "watchdog timer", sim)
    w(trajectory_node.TrajectoryNode, "_on_clock", "callback", traj)
    w(controller_node.HeliControllerNode, "_on_input", "callback", ctrl)
    w(controller_node.HeliControllerNode, "_on_timer", "timer callbacks", ctrl)
    w(inverter_node.HeliInverterNode, "_on_u", "callback", inv)
    if hasattr(recorder_node.HeliBagRecorder, "_on_raw"):
        w(recorder_node.HeliBagRecorder, "_on_raw", "callback", rec)
    else:  # one closure per topic
        receiver = recorder_node.HeliBagRecorder._receiver
        recorder_node.HeliBagRecorder._receiver = lambda self, topic: clock.timed(receiver(self, topic), "callback", rec)
    w(TimeSource, "clock_callback", "callback", "rclpy TimeSource (/clock -> sim time)")
    w(diagnostics.InputGuard, "publish", "callback", "diagnostics (1 Hz)")
    w(matching.MatchReporter, "_poll", "callback", "diagnostics (1 Hz)")
    # Stages.
    for name in ("clock_ns", "joint_values", "pose_values", "twist_values", "accel_values", "wrench_values"):
        w(messages, name, "decode")
    for kind in list(messages.VALIDATORS):
        messages.VALIDATORS[kind] = clock.timed(messages.VALIDATORS[kind], "decode")
    w(inverter_node, "wrench_values", "decode")
    w(recorder_node, "stamp_ns", "decode")
    for name in ("clock", "pose", "twist", "accel", "vector", "wrench", "joint"):
        w(messages, name, "encode")
    w(controller_node, "wrench", "encode")
    w(inverter_node, "joint", "encode")
    w(Publisher, "publish", "publish")
    w(Simulator, "advance", "kernel")
    w(Simulator, "sensed_state", "kernel")
    w(Simulator, "wind", "kernel")
    w(Simulator, "applied", "kernel")
    for name in ("command", "advance", "published"):
        w(PlantFlight, name, "lockstep bookkeeping")
    w(TickReference, "at", "kernel")  # the trajectory node's reference at a tick
    w(ControlLaw, "step_vector", "kernel")
    w(controller_node, "pack_state", "tick assembly")
    w(controller_node, "pack_reference", "tick assembly")
    for name in ("input", "timer", "done"):
        w(TickAssembly, name, "tick assembly")
    w(Inverter, "__call__", "kernel")
    w(diagnostics.InputGuard, "event", "logging, diagnostics counters")
    w(diagnostics.InputGuard, "refused", "logging, diagnostics counters")
    w(McapBagWriter, "write", "bag write")
    w(McapBagWriter, "flush", "bag write")
    w(SceneDeriver, "from_pose", "derived /tf, markers")
    w(zstandard, "compress", "compression")
    try:
        from heli_bag_recorder.recording import QueuedRecording
    except ImportError:
        return
    w(QueuedRecording, "_write", "writing (the bag, its /tf and markers, listeners)")


def thread_cpu_ns() -> dict[int, int]:
    """CPU time of each of this process's threads, ns (``/proc/self/task/*/schedstat``)."""
    import os

    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/schedstat") as f:
                out[int(tid)] = int(f.read().split()[0])
        except (OSError, ValueError, IndexError):
            pass
    return out
