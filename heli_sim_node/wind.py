"""The paper's wind disturbance, eq (5.50), as a world-frame acceleration in m/s^2."""

from __future__ import annotations

import math
from typing import Literal

WindModel = Literal["paper", "none"]
WIND_MODELS: tuple[str, ...] = ("paper", "none")


def wind_acceleration(t: float, model: str = "paper") -> tuple[float, float, float]:
    """Disturbance acceleration d(t) of eq (5.50), world frame, m/s^2.

    ``paper``: zero for t <= 40 s, ``[sin(pi t), sin(pi t), 0]`` for 40 < t <= 80 s,
    ``[0, 0, sin(pi t)]`` for 80 < t <= 120 s, and zero after 120 s (the paper's flight ends
    there; longer flights see no wind after it). ``none``: always zero.
    """
    if model == "none" or t <= 40.0 or t > 120.0:
        return (0.0, 0.0, 0.0)
    s = math.sin(math.pi * t)
    if t <= 80.0:
        return (s, s, 0.0)
    return (0.0, 0.0, s)
