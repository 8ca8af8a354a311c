"""Which controller tick can run, from timers and messages that arrive in any order (pure).

The control, approximation and adaptation loops each have a timer on sim time (the paper's
Fig. 5), and the state and reference of a tick arrive as five messages. Tick k runs once every
input stamped t_k is in and every loop due at t_k has had its timer fire at a sim time t >= t_k
(tick 0 runs all loops: the timers' first fires are one period after start). A fire read late,
at a later tick's sim time, still opens the ticks before it: an executor may run a timer after
the clock has moved on (rclpy's fires once for a jump of many periods; its EventsExecutor
fires late under a running clock), and the loop's period boundary has passed either way.
Older ticks are never run after a newer one, and ticks far behind the newest state (a paced
backlog) are skipped.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping
from enum import Enum
from typing import Any, NamedTuple

from heli_common.rates import Rates

INPUTS = ("pose", "twist", "ref_pose", "ref_twist", "ref_accel")
LOOPS = ("control", "approximation", "adaptation")
MAX_LAG_TICKS = 5


class DueTick(NamedTuple):
    """Tick ``k`` is ready: its inputs by name, and the loops due at it (a tuple: made every tick)."""

    k: int
    inputs: Mapping[str, Any]
    approximation: bool
    adaptation: bool


class Repeat(Enum):
    """The plant repeated the state of the last finished tick: answer it with the same command."""

    LAST = "last"


class TickAssembly:
    """Collects timer fires and inputs per tick and says when a tick is due.

    Parameters
    ----------
    rates : Rates
        The loops' rates (the approximation and adaptation loops tick every few control ticks).
    max_lag_ticks : int
        Ticks more than this behind the newest state are skipped.
    """

    def __init__(self, rates: Rates, max_lag_ticks: int = MAX_LAG_TICKS) -> None:
        self._approximation_every, self._adaptation_every = rates.approximation_every, rates.adaptation_every
        self.max_lag_ticks = max_lag_ticks
        self.last_tick = -1
        self.newest_state_tick = -1
        self._inputs: dict[int, dict[str, Any]] = defaultdict(dict)
        self._fired_at = dict.fromkeys(LOOPS, -1)  # per loop, the newest tick its timer fired at

    def timer(self, loop: str, k: int) -> DueTick | None:
        """The timer of ``loop`` fired at tick ``k``: the newest waiting tick it completes, if any."""
        if k <= self.last_tick:
            return None
        if k > self._fired_at[loop]:
            self._fired_at[loop] = k
        waiting = self._inputs
        if not waiting:
            return None  # no input waiting: no tick for this fire to complete
        if len(waiting) == 1:  # a lockstep flight's case: the one tick in assembly
            for j in waiting:
                return self._due(j) if j <= k else None
        for j in sorted((j for j in waiting if j <= k), reverse=True):
            due = self._due(j)
            if due is not None:
                return due
        return None

    def input(self, name: str, k: int, values: Any) -> DueTick | Repeat | None:
        """Input ``name`` (one of :data:`INPUTS`) stamped at tick ``k`` arrived, already validated."""
        if k <= self.last_tick:
            return Repeat.LAST if (k == self.last_tick and name == "pose") else None
        inputs = self._inputs[k]
        inputs[name] = values
        if name == "pose" and k > self.newest_state_tick:
            self.newest_state_tick = k
        return self._due(k) if len(inputs) == len(INPUTS) else None  # a tick is due only with all its inputs

    def pending(self, k: int) -> Mapping[str, Any]:
        """The inputs of tick ``k`` received so far (empty once it ran)."""
        return self._inputs.get(k, {})

    def _due(self, k: int) -> DueTick | None:
        if k < self.newest_state_tick - self.max_lag_ticks:
            return None  # far behind the newest state: catch up instead of computing stale commands
        inputs = self._inputs.get(k)
        if inputs is None or len(inputs) < len(INPUTS):
            return None
        approximation = k % self._approximation_every == 0
        adaptation = k % self._adaptation_every == 0
        fired = self._fired_at
        if k > 0 and (fired["control"] < k or approximation and fired["approximation"] < k or adaptation and fired["adaptation"] < k):
            return None  # a loop due at k whose timer has not fired at k yet
        return DueTick(k, inputs, approximation, adaptation)

    def done(self, k: int) -> None:
        """Tick ``k`` ran: forget it and everything older."""
        self.last_tick = k
        for old in [j for j in self._inputs if j <= k]:
            del self._inputs[old]
