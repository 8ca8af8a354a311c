"""Reference trajectories with analytic first and second derivatives.

Every function takes a time ``t`` (s; a float or an array of shape (n,)) and returns a
:class:`Reference` whose arrays have shape (3,) or (3, n): position (m), velocity (m/s) and
acceleration (m/s^2) in the world frame (z up), and the desired yaw (rad, always 0 here).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numba import njit

from heli_common.scenario import TRAJECTORIES
from heli_common.signals import Reference


@njit(cache=True)
def _libm(x: np.ndarray, which: int) -> np.ndarray:
    out = np.empty_like(x)
    for i in range(x.size):  # scalar calls: libm's, not a vector routine (numba here has no SVML)
        out[i] = math.exp(x[i]) if which == 0 else math.sin(x[i]) if which == 1 else math.cos(x[i])
    return out


def _elementwise(which: int):
    """exp (0), sin (1) or cos (2) of the C library, over a float or an array element by element.
    numpy's own ``exp``, ``sin`` and ``cos`` are SIMD routines it chooses by CPU: on an AVX-512
    machine they differ from the C library's in the last bit for a few per cent of arguments, and
    so did a flight's figures (AFSMC's MAE after 15 s on the paper's flight by 1 %, measured with
    numpy's AVX-512 routines on and off)."""

    def apply(x) -> np.ndarray:
        a = np.asarray(x, dtype=float)
        return _libm(a.ravel(), which).reshape(a.shape)

    return apply


_exp, _sin, _cos = _elementwise(0), _elementwise(1), _elementwise(2)


class Trajectory(Protocol):
    """Anything that gives a :class:`Reference` at time ``t``."""

    def __call__(self, t: float | np.ndarray) -> Reference: ...


class Figure8:
    """The 8-shaped path of eq (5.49).

    For ``t <= t_switch`` (10 s) the vehicle climbs, ``z_d = 10 (1 - exp(-0.3 t))``, with
    ``x_d = y_d = 0``; after it ``x_d = 20 (1 - cos(2 pi tau / 23))`` and
    ``y_d = 10 sin(4 pi tau / 23)`` with ``tau = t - 10`` while ``z_d`` keeps its formula.
    The path is continuous but not smooth: at 10 s ``y_dot_d`` steps by ``40 pi / 23``
    (about 5.46 m/s), and ``z_dot_d(0) = 3`` m/s (ERRATA, the scenario's oddities).
    """

    def __init__(self, height: float = 10.0, rate: float = 0.3, t_switch: float = 10.0,
                 x_amplitude: float = 20.0, y_amplitude: float = 10.0, period: float = 23.0) -> None:
        self.height, self.rate, self.t_switch = height, rate, t_switch
        self.ax, self.ay = x_amplitude, y_amplitude
        self.wx = 2.0 * math.pi / period
        self.wy = 4.0 * math.pi / period

    def __call__(self, t: float | np.ndarray) -> Reference:
        t = np.asarray(t, dtype=float)
        ez = _exp(-self.rate * t)
        z = self.height * (1.0 - ez)
        dz = self.height * self.rate * ez
        ddz = -self.height * self.rate**2 * ez
        tau = np.maximum(t - self.t_switch, 0.0)
        on = (t > self.t_switch).astype(float)
        cx, sx = _cos(self.wx * tau), _sin(self.wx * tau)
        cy, sy = _cos(self.wy * tau), _sin(self.wy * tau)
        pos = np.array([on * self.ax * (1.0 - cx), on * self.ay * sy, z])
        vel = np.array([on * self.ax * self.wx * sx, on * self.ay * self.wy * cy, dz])
        acc = np.array([on * self.ax * self.wx**2 * cx, -on * self.ay * self.wy**2 * sy, ddz])
        return Reference(pos, vel, acc, 0.0)


class Hover:
    """Hold a fixed world-frame point (m) with zero velocity, acceleration and yaw."""

    def __init__(self, position: Sequence[float] = (0.0, 0.0, 10.0)) -> None:
        self.point = np.asarray(position, dtype=float).reshape(3)
        if not np.all(np.isfinite(self.point)):
            raise ValueError(f"hover position must be finite, got {position!r}")

    def __call__(self, t: float | np.ndarray) -> Reference:
        t = np.asarray(t, dtype=float)
        ones = np.ones_like(t)
        pos = self.point.reshape((3,) + (1,) * t.ndim) * ones
        zero = np.zeros_like(pos)
        return Reference(pos, zero, zero.copy(), 0.0)


class Soak:
    """For long runs: the paper's climb, then cycles of 30 s hover and two figure-8 loops (46 s).

    Each cycle starts and ends at the figure-8's start point (x = y = 0), so the path is
    continuous; like eq 5.49 itself, the velocity steps where a figure-8 starts or stops.
    """

    def __init__(self, hover_s: float = 30.0, loops: int = 2) -> None:
        self.f8 = Figure8()
        self.hover_s = hover_s
        self.loop_s = loops * 23.0
        self.cycle = hover_s + self.loop_s

    def __call__(self, t: float | np.ndarray) -> Reference:
        t = np.asarray(t, dtype=float)
        z = self.f8(t)  # z keeps eq 5.49's formula throughout
        phase = np.mod(np.maximum(t - self.f8.t_switch, 0.0), self.cycle)
        flying = (t > self.f8.t_switch) & (phase >= self.hover_s)
        f8 = self.f8(self.f8.t_switch + np.where(flying, phase - self.hover_s, 0.0))
        on = flying.astype(float)
        pos = np.array([on * f8.position[0], on * f8.position[1], z.position[2]])
        vel = np.array([on * f8.velocity[0], on * f8.velocity[1], z.velocity[2]])
        acc = np.array([on * f8.acceleration[0], on * f8.acceleration[1], z.acceleration[2]])
        return Reference(pos, vel, acc, 0.0)


def make_trajectory(name: str) -> Trajectory:
    """The trajectory called ``name`` (one of :data:`TRAJECTORIES`)."""
    if name == "figure8":
        return Figure8()
    if name == "hover":
        return Hover()
    if name == "soak":
        return Soak()
    raise ValueError(f"trajectory: unknown {name!r}; choose one of {', '.join(TRAJECTORIES)}")
