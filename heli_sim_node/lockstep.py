"""The plant node's rules, pure: when to start, when to re-publish or give up a lockstep step,
what to apply when paced commands stop coming, how late commands were, and (:class:`PlantFlight`)
the whole flight made of them.

:class:`~heli_sim_node.node.HeliSimNode` feeds a :class:`PlantFlight` the graph's events and wall
times and publishes the steps it takes; nothing here holds a ROS object, so every rule is testable
without a graph. Times are seconds: ``wall`` ones from a steady clock, ``sim`` ones from the
plant's tick count.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from heli_common.flightwatch import Stall


class StartDecision(Enum):
    WAIT = "wait"
    START = "start"
    TIMEOUT = "timeout"


class StartGate:
    """The first step waits until every consumer is there, then ``settle_s`` more (endpoint
    matching); if that never happens within ``timeout_s`` the flight cannot start."""

    def __init__(self, settle_s: float, timeout_s: float, now_wall: float) -> None:
        self.settle_s, self.timeout_s = settle_s, timeout_s
        self._opened = now_wall
        self._ready_since: float | None = None

    def poll(self, graph_ready: bool, now_wall: float) -> StartDecision:
        if self._ready_since is None and graph_ready:
            self._ready_since = now_wall
        if self._ready_since is not None and now_wall - self._ready_since >= self.settle_s:
            return StartDecision.START
        if now_wall - self._opened > self.timeout_s:
            return StartDecision.TIMEOUT
        return StartDecision.WAIT


class WatchdogDecision(Enum):
    OK = "ok"
    RETRY = "retry"  # publish the same step again (duplicates are idempotent downstream)
    DEAD = "dead"  # no command for too long: a node of the graph is missing or dead


class LockstepWatchdog:
    """Lockstep: a step unanswered for ``retry_s`` is published again; ``timeout_s`` without any
    progress ends the flight."""

    def __init__(self, retry_s: float, timeout_s: float, now_wall: float) -> None:
        self.retry_s, self.timeout_s = retry_s, timeout_s
        self._progress = now_wall
        self._publish = now_wall

    def progressed(self, now_wall: float) -> None:
        """A command for the current step arrived."""
        self._progress = now_wall

    def published(self, now_wall: float) -> None:
        self._publish = now_wall

    def poll(self, now_wall: float) -> WatchdogDecision:
        if now_wall - self._progress > self.timeout_s:
            return WatchdogDecision.DEAD
        if now_wall - self._publish > self.retry_s:
            return WatchdogDecision.RETRY
        return WatchdogDecision.OK


READER_WINDOW_TICKS = 250
"""How far (control ticks) a lockstep plant may run ahead of its slowest reader of the whole
flight: half the writers' history (``heli_common.ros.qos.FLIGHT_DATA``, 500 messages), the other
half the margin for a report's age (one every 20 ms of wall time) and the messages in flight."""


class ReaderWindow:
    """Lockstep: the plant stays within ``window_ticks`` of its slowest lossless reader.

    A reader that must take every message of the flight (the recorder, a live view's bridge)
    reports on ``/heli/reader_progress`` the stamp through which it has taken every per-tick topic.
    A reader starved of the CPU falls behind while the chain steps on; once it is more than a
    writer's history behind (``qos.FLIGHT_DATA``'s depth) the writers drop what it had not
    acknowledged, and its record has holes. So a lockstep step that would take the plant more than
    ``window_ticks`` past a reader waits for its next report; a paced flight keeps real time and
    never waits (its bag says what it lacks). Readers are known by node name from their first
    report; one whose node is gone is forgotten (:meth:`forget_all_but`). A reader first heard of
    in mid-flight (started by hand, or matched late) counts from the plant's tick then: it cannot
    take what was published before it matched, and the state it waits for is re-published while a
    step waits (the lockstep retry), so a reader that joins late is never waited for in vain."""

    def __init__(self, window_ticks: int, period_ns: int) -> None:
        self.window_ticks, self.period_ns = window_ticks, period_ns
        self.through: dict[str, int] = {}  # per reader, the tick through which it has taken everything
        self.held_since: float | None = None  # wall time a step began to wait, None when none waits
        self.events = 0
        self.waited_s = 0.0

    def report(self, reader: str, stamp_ns: int, plant_tick: int) -> None:
        """``reader`` has taken every per-tick topic through ``stamp_ns``; the plant is at ``plant_tick``."""
        first = plant_tick if reader not in self.through else self.through[reader]
        self.through[reader] = max(first, stamp_ns // self.period_ns)

    def forget_all_but(self, alive: set[str]) -> None:
        for name in [n for n in self.through if n not in alive]:
            del self.through[name]

    def slowest(self) -> tuple[str, int] | None:
        """The reader furthest behind, and the tick it has taken everything through."""
        return min(self.through.items(), key=lambda item: item[1], default=None)

    def allows(self, tick: int) -> bool:
        """Whether the plant may publish the state of ``tick`` (asked every tick: no names looked at)."""
        through = self.through
        return not through or tick - min(through.values()) <= self.window_ticks

    def hold(self, now_wall: float) -> None:
        if self.held_since is None:
            self.held_since = now_wall
            self.events += 1

    def release(self, now_wall: float) -> None:
        if self.held_since is not None:
            self.waited_s += now_wall - self.held_since
            self.held_since = None

    def held_for(self, now_wall: float) -> float:
        return 0.0 if self.held_since is None else now_wall - self.held_since


class FailsafeMode(Enum):
    NONE = "none"  # commands arrive: apply them
    HOLD = "hold"  # the last command is held (as between ticks), with a warning
    TRIM = "trim"  # the full plant's hover trim replaces it


@dataclass
class FailsafeCounts:
    """How often each failsafe mode began, and how long it lasted in all (sim s)."""

    hold_events: int = 0
    hold_s: float = 0.0
    trim_events: int = 0
    trim_s: float = 0.0


class PacedFailsafe:
    """Paced flights: what the plant applies while commands are missing or stale.

    The last command is held; once it is ``hold_s`` of sim time old the node warns (HOLD); at
    ``trim_s`` the full plant's hover trim replaces it (TRIM). The hold is short on purpose:
    measured on the hovering AFSMC vehicle (offline), holding the last sliding-mode command, or
    the mean of the last 50 ms, rolls it past 70 deg within 0.5 s (a sliding-mode command is only
    right for the instant it was computed); the full-model trim tilts it by about 10 deg in 0.5 s.
    Open loop either way: it holds a vehicle near hover, not one in a manoeuvre. Commands older
    than ``max_age_s`` or out of order are dropped; a fresh command ends the failsafe.
    """

    def __init__(self, control_hz: int, hold_s: float, trim_s: float, max_age_s: float) -> None:
        self.control_hz = control_hz
        self.hold_s, self.trim_s, self.max_age_s = hold_s, trim_s, max_age_s
        self.mode = FailsafeMode.NONE
        self.counts = FailsafeCounts()
        self._last_command_tick = 0
        self._last_command_ns = -1

    def restart(self, tick: int) -> None:
        """The flight starts at ``tick``: commands are due from now on."""
        self._last_command_tick = tick

    def accept(self, command_ns: int, now_ns: int, tick: int) -> bool:
        """A command stamped ``command_ns`` arrives at sim time ``now_ns`` (tick ``tick``): apply it?

        Ends the failsafe if it is on (see :attr:`mode` before and after)."""
        if command_ns < self._last_command_ns or now_ns - command_ns > self.max_age_s * 1e9:
            return False
        self._last_command_ns = command_ns
        self._last_command_tick = tick
        self.mode = FailsafeMode.NONE
        return True

    def step(self, tick: int) -> FailsafeMode | None:
        """Before integrating tick ``tick``: the mode that begins now, if one does."""
        age = (tick - self._last_command_tick) / self.control_hz
        period = 1.0 / self.control_hz
        if self.mode is FailsafeMode.HOLD:
            self.counts.hold_s += period
        elif self.mode is FailsafeMode.TRIM:
            self.counts.trim_s += period
        if age >= self.trim_s and self.mode is not FailsafeMode.TRIM:
            self.mode = FailsafeMode.TRIM
            self.counts.trim_events += 1
            return self.mode
        if self.hold_s <= age < self.trim_s and self.mode is FailsafeMode.NONE:
            self.mode = FailsafeMode.HOLD
            self.counts.hold_events += 1
            return self.mode
        return None

    def age_s(self, tick: int) -> float:
        """Sim seconds since the last applied command."""
        return (tick - self._last_command_tick) / self.control_hz


class LatencyLog:
    """State published -> actuator command received for it, per tick (wall clock), one slot per
    tick allocated once (no per-tick allocation over a long flight)."""

    def __init__(self, ticks: int, window: int = 2000) -> None:
        self.latencies_ns = np.zeros(ticks + 1, dtype=np.int64)
        self.count = 0
        self._sent: dict[int, int] = {}
        self._window = window

    def sent(self, tick: int, wall_ns: int) -> None:
        """The state of ``tick`` went out at ``wall_ns`` (a re-publication keeps the first time)."""
        self._sent.setdefault(tick, wall_ns)
        if len(self._sent) > self._window:
            self._sent.pop(next(iter(self._sent)))

    def received(self, tick: int, wall_ns: int) -> None:
        """The command for ``tick`` arrived at ``wall_ns`` (a duplicate counts once)."""
        sent = self._sent.pop(tick, None)
        if sent is not None and self.count < len(self.latencies_ns):
            self.latencies_ns[self.count] = wall_ns - sent
            self.count += 1

    def figures(self, period_ns: int) -> dict[str, float | int | None]:
        """Latency median, p99 and max (ms), ticks commanded, and ticks whose command came later than one period."""
        lat = self.latencies_ns[: self.count]
        if not len(lat):
            return {"latency_median_ms": None, "latency_p99_ms": None, "latency_max_ms": None, "ticks_commanded": 0, "ticks_late": 0}
        return {"latency_median_ms": float(np.median(lat)) / 1e6, "latency_p99_ms": float(np.percentile(lat, 99)) / 1e6,
                "latency_max_ms": float(lat.max()) / 1e6, "ticks_commanded": int(self.count), "ticks_late": int((lat > period_ns).sum())}

    def summary(self) -> str:
        """One log line: median and p99 over the flight."""
        lat = self.latencies_ns[: self.count]
        if not len(lat):
            return "latency: no commands received"
        return (f"latency state->actuators: median {np.median(lat) / 1e6:.3f} ms, p99 {np.percentile(lat, 99) / 1e6:.3f} ms "
                f"over {len(lat)} ticks")


def timekeeping(pace: float, ticks: int, control_hz: int, wall_s: float, latency: LatencyLog, failsafe: FailsafeCounts,
                stalled: dict | None = None, readers: ReaderWindow | None = None) -> dict:
    """How a flight kept time: the figures the plant reports on ``/diagnostics`` and a flight's
    ``metrics.json`` carries as ``realtime`` (names and units in the README).

    ``wall_s`` is the wall time from the first step to the last (for a stalled flight, to when the
    stall was found); ``ticks`` the control ticks stepped; ``stalled`` None, or where and for how
    long the flight stopped stepping (:meth:`heli_common.flightwatch.Stall.to_dict`); ``readers``
    how often and how long (wall s) a lockstep flight waited for a reader to catch up."""
    sim_s = ticks / control_hz
    figures = {"pace": float(pace), "ticks": int(ticks), "sim_time_s": sim_s, "wall_time_s": float(wall_s),
               "realtime_factor": sim_s / wall_s if wall_s > 0 else None, "stalled": stalled}
    figures |= latency.figures(1_000_000_000 // control_hz)
    figures |= {"failsafe_hold_events": failsafe.hold_events, "failsafe_hold_s": failsafe.hold_s,
                "failsafe_trim_events": failsafe.trim_events, "failsafe_trim_s": failsafe.trim_s}
    figures |= {"reader_wait_events": readers.events if readers else 0, "reader_wait_s": readers.waited_s if readers else 0.0}
    return figures


REALTIME_TARGET = 0.99
"""A paced flight keeps time when its real-time factor is at least this times its pace, ..."""
COMMANDED_TARGET = 0.999
"""... at least this share of its ticks got their command, and no failsafe (hold or trim) began."""


def missed_targets(figures: dict) -> list[str]:
    """The timekeeping targets a paced flight missed (:data:`REALTIME_TARGET`,
    :data:`COMMANDED_TARGET`, no failsafe), each as a phrase with the measured figure; empty for
    a flight that met them all, and for lockstep."""
    if not figures.get("pace") or figures.get("realtime_factor") is None:
        return []
    pace, rtf, ticks = figures["pace"], figures["realtime_factor"], figures["ticks"]
    missed = []
    if rtf < REALTIME_TARGET * pace:
        missed.append(f"{rtf:.3f}x real time at pace {pace:g} (target {REALTIME_TARGET * pace:g}x)")
    commanded = figures["ticks_commanded"] / ticks if ticks else 1.0
    if commanded < COMMANDED_TARGET:
        missed.append(f"{100 * commanded:.2f} % of {ticks} ticks commanded (target {100 * COMMANDED_TARGET:g} %)")
    if figures.get("failsafe_hold_events") or figures.get("failsafe_trim_events"):
        missed.append(f"failsafe hold {figures.get('failsafe_hold_events', 0)} / trim {figures.get('failsafe_trim_events', 0)} time(s) "
                      "(target: none)")
    return missed


def behind(figures: dict) -> str | None:
    """One line if a paced flight missed a timekeeping target (:func:`missed_targets`), saying
    which and by how much; None when it met them all, and for lockstep."""
    if figures.get("stalled"):
        return Stall(**figures["stalled"]).message() + f"; {figures['realtime_factor']:.2f}x real time over the whole flight"
    missed = missed_targets(figures)
    if not missed:
        return None
    p99 = figures.get("latency_p99_ms")
    return ("the flight fell behind its timekeeping targets: " + "; ".join(missed) + ", latency p99 "
            + ("n/a" if p99 is None else f"{p99:.1f} ms"))


class CommandOutcome(Enum):
    """What an actuator command does to the flight (:meth:`PlantFlight.command`)."""

    STEP = "step"  # lockstep: the command of the current tick: integrate the tick now
    PRIMED = "primed"  # paced: the first tick's command: the timer steps the plant from now on
    HELD = "held"  # paced: applied from the next timer step on
    RESUMED = "resumed"  # paced: applied, and it ends the failsafe that was on (:attr:`PlantFlight.ended_failsafe`)
    STALE = "stale"  # paced: out of order, or older than max_command_age_s: dropped
    IGNORED = "ignored"  # lockstep: a duplicate or a stale command (lockstep moved on), or no flight under way


@dataclass(frozen=True)
class FlightTiming:
    """The plant node's timing parameters (:data:`heli_sim_node.config.SIM_SPECS`): wall seconds
    for the start and lockstep, sim seconds for the paced failsafe."""

    start_settle_s: float
    start_timeout_s: float
    retry_s: float
    lockstep_timeout_s: float
    stall_timeout_s: float
    stale_hold_s: float
    stale_trim_s: float
    max_command_age_s: float

    @classmethod
    def from_parameters(cls, params: dict) -> FlightTiming:
        return cls(**{name: float(params[name]) for name in cls.__dataclass_fields__})


class PlantFlight:
    """One flight of the plant in control ticks, without ROS: the start, lockstep or paced
    stepping of ``sim`` (a :class:`heli_sim_node.simulator.Simulator`), the failsafe, latency and
    the end. The node feeds it events and wall times (steady clock) and publishes the state of
    :attr:`tick` whenever a method says a step happened.

    ``pace`` 0 is lockstep: tick k is integrated once the command stamped ``t_k`` arrives. ``pace``
    > 0: a timer steps the plant with the newest command (:meth:`paced_failsafe`, then :meth:`advance`),
    from the first command on: the first tick is lockstep (:attr:`primed`), so a chain whose first
    answer is slow (a controller's first call, a loaded machine) does not begin the flight in the
    failsafe, and the real-time figures count from the first paced step."""

    def __init__(self, sim, duration_s: float, pace: float, timing: FlightTiming, now_wall: float,
                 reader_window_ticks: int = READER_WINDOW_TICKS) -> None:
        rates = sim.rates
        self.sim, self.pace, self.timing = sim, pace, timing
        self.control_hz, self.period_ns = rates.control_hz, rates.control_period_ns
        self.n_ticks = int(round(duration_s * rates.control_hz))
        self.tick = 0
        self.started = self.finished = False
        self.primed = pace <= 0.0  # paced: the first command (for tick 0) has come, the timer steps from now on
        self.error: str | None = None
        self.ended_failsafe: FailsafeMode | None = None  # the failsafe the last RESUMED command ended
        self.gate = StartGate(timing.start_settle_s, timing.start_timeout_s, now_wall)
        self.watchdog = LockstepWatchdog(timing.retry_s, timing.lockstep_timeout_s, now_wall)
        self.failsafe = PacedFailsafe(rates.control_hz, timing.stale_hold_s, timing.stale_trim_s, timing.max_command_age_s)
        self.latency = LatencyLog(self.n_ticks)
        self._wall_span: list[float] = []  # wall time of the first step, and of the last once the flight ends
        self._last_step_wall = now_wall
        self.stalled: dict | None = None  # paced: where and for how long the flight stopped stepping (check_stall)
        self.readers = ReaderWindow(reader_window_ticks, self.period_ns)

    def stamp_ns(self) -> int:
        """Sim time of the current tick, ns."""
        return self.tick * self.period_ns

    def published(self, wall_ns: int) -> None:
        """The state of the current tick went out at ``wall_ns``."""
        self.watchdog.published(wall_ns / 1e9)
        self.latency.sent(self.tick, wall_ns)

    def try_start(self, graph_ready: bool, now_wall: float) -> StartDecision:
        """Before the first step: START (publish the first state) once the graph is ready and
        settled; TIMEOUT ends the flight with :attr:`error`."""
        decision = self.gate.poll(graph_ready, now_wall)
        if decision is StartDecision.START:
            self.started = True
            self._wall_span = [now_wall]
            self._last_step_wall = now_wall
            self.watchdog.progressed(now_wall)
            self.failsafe.restart(self.tick)
        elif decision is StartDecision.TIMEOUT:
            self.fail(f"no controller/inverter appeared within {self.timing.start_timeout_s} s; is the graph running?")
        return decision

    def check_lockstep(self, now_wall: float) -> WatchdogDecision:
        """Lockstep (or paced, not yet :attr:`primed`), under way: RETRY (publish the same state again) or DEAD (ended, :attr:`error`).

        A step waiting for a reader (:meth:`may_step`) is re-published like an unanswered one (a
        reader that matched late gets something to take); it is DEAD once it has waited
        ``lockstep_timeout_s`` for that reader."""
        if self.readers.held_for(now_wall) > self.timing.lockstep_timeout_s:
            name, through = self.readers.slowest()
            self.fail(f"lockstep: {name} took nothing past t = {through * self.period_ns / 1e9:.3f} s within "
                      f"{self.timing.lockstep_timeout_s} s while the flight waited for it (a reader of the whole flight: "
                      "starved, stopped or dead)")
            return WatchdogDecision.DEAD
        decision = self.watchdog.poll(now_wall)
        if decision is WatchdogDecision.DEAD:
            self.fail(f"{'first step' if self.pace > 0.0 else 'lockstep'}: no actuator command for t = {self.stamp_ns() / 1e9:.3f} s within "
                      f"{self.timing.lockstep_timeout_s} s; a node of the graph is missing or dead")
        return decision

    def check_stall(self, now_wall: float) -> bool:
        """Paced, before a timer step at ``now_wall``: True (the flight ended, :attr:`error` and
        :attr:`stalled` say where) if no step was taken for ``stall_timeout_s`` of wall time; the
        plant then holds its failsafe, the hover trim."""
        quiet = now_wall - self._last_step_wall
        self._last_step_wall = now_wall
        if quiet < self.timing.stall_timeout_s:
            return False
        stall = Stall(self.tick / self.control_hz, quiet, self.timing.stall_timeout_s)
        self.stalled = stall.to_dict()
        self.sim.set_command(self.sim.trim)
        self.fail(stall.message().split(";")[0])
        return True

    def command(self, ns: int, ua, wall_ns: int) -> CommandOutcome:
        """An actuator command ``ua`` (4,) stamped ``ns`` arrived at ``wall_ns``."""
        if ns % self.period_ns == 0 and ns // self.period_ns < self.n_ticks:  # the final state's answer steps nothing
            self.latency.received(ns // self.period_ns, wall_ns)
        if self.pace > 0.0 and self.primed:
            was = self.failsafe.mode
            if not self.failsafe.accept(ns, self.stamp_ns(), self.tick):
                return CommandOutcome.STALE
            self.sim.set_command(ua)
            self.ended_failsafe = None if was is FailsafeMode.NONE else was
            return CommandOutcome.HELD if was is FailsafeMode.NONE else CommandOutcome.RESUMED
        # Lockstep, and a paced flight's first tick: only the current tick's command counts.
        if self.finished or not self.started or ns != self.stamp_ns():
            return CommandOutcome.IGNORED
        self.sim.set_command(ua)
        self._last_step_wall = wall_ns / 1e9
        if self.pace > 0.0:  # the timer steps the plant from now on, and its figures count from here
            self.primed = True
            self._wall_span = [wall_ns / 1e9]
            self.failsafe.accept(ns, ns, self.tick)
            return CommandOutcome.PRIMED
        self.watchdog.progressed(wall_ns / 1e9)
        return CommandOutcome.STEP

    def may_step(self, now_wall: float) -> bool:
        """Lockstep, the current tick's command in hand (STEP): integrate it now, or (False) wait
        until the slowest reader's report lets the next state go out (:class:`ReaderWindow`)."""
        if self.readers.allows(self.tick + 1):
            self.readers.release(now_wall)
            self.watchdog.progressed(now_wall)
            return True
        self.readers.hold(now_wall)
        return False

    def paced_failsafe(self) -> FailsafeMode | None:
        """Paced, before a timer step: the failsafe mode that begins now (TRIM has applied the hover trim)."""
        began = self.failsafe.step(self.tick)
        if began is FailsafeMode.TRIM:
            self.sim.set_command(self.sim.trim)
        return began

    def advance(self) -> None:
        """Integrate one control tick with the held command; the flight ends at its last tick, or
        with :attr:`error` when the state becomes non-finite."""
        self.sim.advance(self.sim.rates.substeps)
        self.tick += 1
        if self.sim.diverged():
            self.fail("the plant state became non-finite")
        elif self.tick >= self.n_ticks:
            self.finished = True

    def fail(self, reason: str) -> None:
        self.error = reason
        self.finished = True

    def wall_span_ns(self) -> tuple[int, int]:
        """Wall times (ns) of the first step and of the last one so far."""
        span = self._wall_span
        return int(span[0] * 1e9), int((span[1] if len(span) > 1 else self._last_step_wall) * 1e9)

    def close_wall_span(self, now_wall: float) -> None:
        """The flight has ended and its last messages are out: the wall time it took ends now."""
        if self.finished and len(self._wall_span) == 1:
            self._wall_span.append(now_wall)

    def timekeeping(self, now_wall: float) -> dict:
        """How the flight keeps (kept) time so far: :func:`timekeeping`."""
        span = self._wall_span
        wall_s = 0.0 if not span else (span[1] if len(span) > 1 else now_wall) - span[0]
        return timekeeping(self.pace, self.tick, self.control_hz, wall_s, self.latency, self.failsafe.counts, self.stalled, self.readers)

    def summary(self, now_wall: float) -> str:
        """The flight's end, one log line: how it kept time."""
        figures = self.timekeeping(now_wall)
        rate = f"{figures['realtime_factor'] or 0:.2f}x real time"
        missing = figures["ticks"] - figures["ticks_commanded"]
        kept = f"kept time: {rate} at pace {self.pace:g}" + (f", {missing} of {figures['ticks']} ticks without a command" if missing > 0 else "")
        return behind(figures) or (kept if self.pace else f"lockstep: {rate}")
