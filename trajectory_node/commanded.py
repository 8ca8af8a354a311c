"""References commanded at run time or from a file: waypoints, and setpoint transitions.

:class:`WaypointTrajectory` passes through a waypoint file's points (:mod:`heli_common.commands`)
at their times: a quintic Hermite spline with, at each point, the velocity of the monotone
(PCHIP) cubic through the points (zero at both ends and wherever a coordinate turns back or
holds) and zero acceleration. So position, velocity and acceleration are continuous everywhere,
holding included, and a coordinate does not overshoot its waypoints where they hold it level:
a box of waypoints is flown as a box with rounded-off starts and stops, where a C2 cubic
spline through the same points would bulge out of it by metres.

:class:`Commanded` follows a trajectory until a setpoint comes (``/heli/setpoint`` at run time,
or a scenario's scripted ``setpoints``), then leaves it from the reference's state at that tick
(position, velocity, acceleration, yaw) on a minimum-jerk (quintic) transition to the point at
rest, and holds it until the next setpoint. The transition's duration is the shortest that keeps
it feasible: speed within :data:`MAX_SPEED` m/s, acceleration within :data:`MAX_ACCEL` m/s^2 and
yaw rate within :data:`MAX_YAW_RATE` rad/s, or within the reference's own speed and acceleration
at the switch where those are higher (a transition starts from them); at least :data:`MIN_TRANSITION_S`.
Each is evaluated element-wise with the same operations for a float or an array of times, so
the offline engine (all ticks at once) and trajectory_node (one tick at a time) compute the same
reference.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import BPoly, PchipInterpolator

from heli_common.commands import Setpoint, Waypoints
from heli_common.scenario import WAYPOINTS
from heli_common.signals import Reference
from trajectory_node.reference import make_trajectory

MAX_SPEED = 3.0
"""m/s: a transition's speed bound (the paper's figure-8 reaches 5.5 m/s, so this is within what the laws track)."""
MAX_ACCEL = 1.5
"""m/s^2: a transition's acceleration bound (the figure-8's x acceleration peaks at 1.49 m/s^2, its y at 2.98)."""
MAX_YAW_RATE = 0.5
"""rad/s: a transition's yaw-rate bound."""
MIN_TRANSITION_S = 1.0
"""s: the shortest transition (a setpoint at the reference's own position still blends its velocity to rest)."""
_CHECK_POINTS = 64  # samples of a candidate transition checked against the bounds
_GROW = 1.2  # a candidate that breaks a bound is lengthened by this factor


class WaypointTrajectory:
    """The C2 reference through a waypoint file's points (see the module docstring)."""

    def __init__(self, waypoints: Waypoints) -> None:
        t = np.asarray(waypoints.t_s, dtype=float)
        p = np.asarray(waypoints.position, dtype=float)
        yaw = np.unwrap(np.asarray(waypoints.yaw, dtype=float))
        self.t0, self.t1 = float(t[0]), float(t[-1])
        values = np.column_stack([p, yaw])
        vel = PchipInterpolator(t, values, axis=0)(t, 1)
        vel[[0, -1]] = 0.0
        acc = np.zeros_like(values)
        self.spline = BPoly.from_derivatives(t, np.stack([values, vel, acc], axis=1), extrapolate=False)
        self.start, self.end = values[0], values[-1]

    def __call__(self, t: float | np.ndarray) -> Reference:
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, self.t0, self.t1)  # before the first and after the last waypoint: hold it (v = a = 0 there)
        v = self.spline(tc)
        d1, d2 = self.spline(tc, 1), self.spline(tc, 2)
        hold = ((t < self.t0) | (t > self.t1))[..., None]
        d1, d2 = np.where(hold, 0.0, d1), np.where(hold, 0.0, d2)
        return Reference(np.moveaxis(v[..., :3], -1, 0), np.moveaxis(d1[..., :3], -1, 0), np.moveaxis(d2[..., :3], -1, 0), v[..., 3])


def _quintic(x0: np.ndarray, v0: np.ndarray, a0: np.ndarray, x1: np.ndarray, T: float) -> np.ndarray:
    """Coefficients (6, k) of the quintic from ``(x0, v0, a0)`` to ``(x1, 0, 0)`` over ``T`` s, in powers of ``s = t - t0``."""
    d = x1 - x0
    c3 = (20 * d - (12 * v0 + 3 * a0 * T) * T) / (2 * T**3)
    c4 = (-30 * d + (16 * v0 + 3 * a0 * T) * T) / (2 * T**4)
    c5 = (12 * d - (6 * v0 + a0 * T) * T) / (2 * T**5)
    return np.array([x0, v0, a0 / 2, c3, c4, c5])


def _poly(c: np.ndarray, s: np.ndarray, order: int) -> np.ndarray:
    """The ``order``-th derivative of the quintics ``c`` (6, k) at ``s`` (...,): shape (k, ...)."""
    k = np.arange(6)
    coef = c.copy()
    for _ in range(order):
        coef = (coef * k[:, None])[1:]
        k = k[1:] - 1
    out = np.zeros((c.shape[1],) + s.shape)
    for row in coef[::-1]:  # Horner
        out = out * s + row.reshape((-1,) + (1,) * s.ndim)
    return out


class Transition:
    """A minimum-jerk move from the reference's state at ``t0`` to ``setpoint`` at rest (see the module docstring)."""

    def __init__(self, t0: float, start: Reference, setpoint: Setpoint) -> None:
        p0, v0, a0 = (np.asarray(x, dtype=float).reshape(3) for x in (start.position, start.velocity, start.acceleration))
        yaw0 = float(np.asarray(start.yaw))
        yaw1 = yaw0 + math.remainder(setpoint.yaw - yaw0, 2 * math.pi)  # the short way round
        self.t0 = t0
        x0, x1 = np.append(p0, yaw0), np.append(np.asarray(setpoint.position, dtype=float), yaw1)
        vv, aa = np.append(v0, 0.0), np.append(a0, 0.0)
        dist = float(np.linalg.norm(x1[:3] - x0[:3]))
        speed_cap = max(MAX_SPEED, float(np.linalg.norm(v0)))
        accel_cap = max(MAX_ACCEL, float(np.linalg.norm(a0)))
        # Rest-to-rest minimum jerk peaks at 1.875 d / T in speed and 5.77 d / T^2 in acceleration.
        T = max(MIN_TRANSITION_S, 1.875 * dist / speed_cap, math.sqrt(5.774 * dist / accel_cap), 1.875 * abs(yaw1 - yaw0) / MAX_YAW_RATE)
        s = np.linspace(0.0, 1.0, _CHECK_POINTS)
        for _ in range(40):  # each round grows T by 1.2: 40 rounds are a factor 1470
            c = _quintic(x0, vv, aa, x1, T)
            d1, d2 = _poly(c, s * T, 1), _poly(c, s * T, 2)
            if (np.linalg.norm(d1[:3], axis=0).max() <= speed_cap * (1 + 1e-9) and np.linalg.norm(d2[:3], axis=0).max() <= accel_cap * (1 + 1e-9)
                    and np.abs(d1[3]).max() <= MAX_YAW_RATE * (1 + 1e-9)):
                break
            T *= _GROW
        self.duration = T
        self.coef = c
        self.target = x1

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(position (3, ...), velocity, acceleration, yaw (...))`` at ``t`` (>= t0): the move, then the point at rest."""
        s = np.minimum(t - self.t0, self.duration)
        moving = (t - self.t0) < self.duration
        x, d1, d2 = _poly(self.coef, s, 0), _poly(self.coef, s, 1), _poly(self.coef, s, 2)
        x = np.where(moving, x, self.target.reshape((-1,) + (1,) * np.ndim(t)))
        d1, d2 = np.where(moving, d1, 0.0), np.where(moving, d2, 0.0)
        return x[:3], d1[:3], d2[:3], x[3]


class Commanded:
    """``base`` until the first setpoint, then each setpoint's :class:`Transition` from the reference at its tick.

    ``setpoints`` are scripted ones, each starting at the first control tick (``period_ns``
    apart) at or after its ``t_s``, at that tick's time as the engines compute it (``k *
    period_ns / 1e9``); :meth:`command` adds one at run time."""

    def __init__(self, base, period_ns: int, setpoints=()) -> None:
        self.base, self.period_ns = base, period_ns
        self.transitions: list[Transition] = []
        for sp in setpoints:
            self.command(math.ceil(sp.t_s * 1e9 / period_ns - 1e-6) * period_ns / 1e9, sp)

    def command(self, t0: float, setpoint: Setpoint) -> Transition:
        """Leave the reference at ``t0`` s (not before the last switch) for ``setpoint``."""
        if self.transitions and t0 < self.transitions[-1].t0:
            raise ValueError(f"a setpoint at {t0:g} s comes before the last one, at {self.transitions[-1].t0:g} s")
        start = self(t0)
        tr = Transition(t0, start, setpoint)
        self.transitions.append(tr)
        return tr

    def __call__(self, t: float | np.ndarray) -> Reference:
        ref = self.base(t)
        if not self.transitions:
            return ref
        t = np.asarray(t, dtype=float)
        pos = np.array(np.broadcast_to(ref.position, (3,) + t.shape), dtype=float)
        vel = np.array(np.broadcast_to(ref.velocity, (3,) + t.shape), dtype=float)
        acc = np.array(np.broadcast_to(ref.acceleration, (3,) + t.shape), dtype=float)
        yaw = np.array(np.broadcast_to(ref.yaw, t.shape), dtype=float)
        starts = np.array([tr.t0 for tr in self.transitions])
        which = np.searchsorted(starts, t, side="right") - 1  # the last transition started at or before t
        for i, tr in enumerate(self.transitions):
            mine = which == i
            if np.any(mine):
                p, v, a, y = tr(t)
                pos, vel, acc, yaw = np.where(mine, p, pos), np.where(mine, v, vel), np.where(mine, a, acc), np.where(mine, y, yaw)
        if t.ndim == 0:
            return Reference(pos, vel, acc, float(yaw))
        return Reference(pos, vel, acc, yaw)


def commanded_reference(trajectory: str, waypoints: Waypoints | None, setpoints, period_ns: int) -> Commanded:
    """The reference a flight follows: its named trajectory (or its waypoints, for :data:`WAYPOINTS`)
    with its scripted ``setpoints``, open to setpoints at run time."""
    base = WaypointTrajectory(waypoints) if trajectory == WAYPOINTS else make_trajectory(trajectory)
    return Commanded(base, period_ns, setpoints)


BLOCK_TICKS = 500
"""Control ticks :class:`TickReference` evaluates at once: a sim second at 500 Hz."""


class TickReference:
    """``reference`` at control ticks, evaluated a block of ticks at a time and kept as Python floats.

    trajectory_node asks for the reference at every tick: evaluated one tick at a time, the
    trajectory's numpy arithmetic on 0-d arrays cost more than the node's messages. A block is the
    offline engine's own array call, so every value is the same float (``t = k period_ns / 1e9``,
    as the node computes it). A run-time setpoint changes the reference from its tick on:
    :meth:`command` passes it to ``reference`` and drops the block. A block is four flat lists of
    floats, not a row object per tick: objects that live for a block's ticks would feed the
    garbage collector's generations, and a full collection of this process's heap takes about
    0.1 s (measured: 30 instead of 10 us per tick over the 5000 ticks that held one).
    """

    def __init__(self, reference: Commanded, period_ns: int, block_ticks: int = BLOCK_TICKS) -> None:
        self.reference, self.period_ns, self.block_ticks = reference, period_ns, block_ticks
        self._first = self._n = 0
        self._position: list[float] = []
        self._velocity: list[float] = []
        self._acceleration: list[float] = []
        self._yaw: list[float] = []

    def at(self, k: int) -> tuple[list[float], list[float], list[float], float]:
        """``(position, velocity, acceleration, yaw)`` at tick ``k`` (sim time ``k period_ns``)."""
        i = k - self._first
        if not 0 <= i < self._n:
            self._fill(k)
            i = 0
        j = 3 * i
        return self._position[j:j + 3], self._velocity[j:j + 3], self._acceleration[j:j + 3], self._yaw[i]

    def command(self, t0: float, setpoint: Setpoint) -> Transition:
        """:meth:`Commanded.command`, and the block evaluated anew at the next tick asked for."""
        self._n = 0
        return self.reference.command(t0, setpoint)

    def _fill(self, k: int) -> None:
        t = np.arange(k, k + self.block_ticks, dtype=np.int64) * self.period_ns / 1e9
        ref = self.reference(t)
        self._position = ref.position.T.ravel().tolist()
        self._velocity = ref.velocity.T.ravel().tolist()
        self._acceleration = ref.acceleration.T.ravel().tolist()
        self._yaw = np.broadcast_to(np.asarray(ref.yaw, dtype=float), t.shape).tolist()
        self._first, self._n = k, self.block_ticks
