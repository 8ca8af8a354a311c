"""The paper's wind disturbance, eq (5.50), as a world-frame acceleration in m/s^2.

:func:`wind_into` is compiled: the plant's RK4 (:mod:`heli_sim_node.dynamics`) evaluates it at
every stage; :func:`wind_acceleration` is the same function for Python callers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from heli_common.scenario import WINDS

WIND_CODES = {name: code for code, name in enumerate(WINDS)}
"""Scenario wind name -> the integer the compiled code takes."""
_PAPER = WIND_CODES["paper"]


@njit(cache=True)
def wind_into(t, code, out):
    """``out`` (3,) <- d(t): for the paper's model, zero for t <= 40 s, ``[sin(pi t), sin(pi t), 0]``
    for 40 < t <= 80 s, ``[0, 0, sin(pi t)]`` for 80 < t <= 120 s, and zero after 120 s (the paper's
    flight ends there; longer flights see no wind after it). Any other code: zero."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    if code != _PAPER or t <= 40.0 or t > 120.0:
        return
    s = math.sin(math.pi * t)
    if t <= 80.0:
        out[0] = s
        out[1] = s
    else:
        out[2] = s


def wind_acceleration(t: float, model: str = "paper") -> tuple[float, float, float]:
    """Disturbance acceleration d(t) of eq (5.50) for the scenario wind ``model``, world frame, m/s^2."""
    out = np.empty(3)
    wind_into(float(t), WIND_CODES[model], out)
    return (float(out[0]), float(out[1]), float(out[2]))


@dataclass(frozen=True)
class WindLine:
    """One line of a disturbance's spectrum: ``amplitude sin(omega t)`` m/s^2 on world ``axis``
    (0 x, 1 y, 2 z) for ``t_start < t <= t_end`` s."""

    axis: int
    amplitude: float
    omega: float
    t_start: float
    t_end: float


def wind_lines(model: str = "paper") -> tuple[WindLine, ...]:
    """The spectrum of :func:`wind_into` for the scenario wind ``model``: eq 5.50 is one line at
    pi rad/s, 1 m/s^2, on x and y over 40-80 s and on z over 80-120 s; ``none`` has none."""
    if WIND_CODES[model] != _PAPER:
        return ()
    return (WindLine(0, 1.0, math.pi, 40.0, 80.0), WindLine(1, 1.0, math.pi, 40.0, 80.0), WindLine(2, 1.0, math.pi, 80.0, 120.0))
