"""What counts as a bad input message, in one place (pure).

A value is refused when it is not finite or when it is absurd for this vehicle: beyond the
bounds below, which are orders of magnitude past anything a flight of the paper's model
reaches (|P| of 40 m, |V| of 15 m/s, |omega| of 10 rad/s, |U| of 300 N). Refused messages
are dropped by the node that receives them (never forwarded or integrated), counted on
``/diagnostics`` and warned about (throttled), and the node keeps its last good value.
"""

from __future__ import annotations

import math

POSITION_MAX_M = 1e5
VELOCITY_MAX_M_S = 1e3
RATE_MAX_RAD_S = 1e3
ACCEL_MAX_M_S2 = 1e4
QUATERNION_NORM_TOL = 1e-3
THRUST_MAX_N = 1e5
TORQUE_MAX_NM = 1e4
ACTUATOR_MAX_RAD = 100.0


class BadMessageError(ValueError):
    """A field of a message is non-finite or absurd. ``field`` names it (e.g. ``pose.position.x``)."""

    def __init__(self, field: str, value: object, why: str) -> None:
        super().__init__(f"{field} = {value!r} ({why})")
        self.field = field


def check(field: str, value: float, bound: float) -> float:
    """Return ``value`` as float, or raise :class:`BadMessageError`."""
    v = float(value)
    if not math.isfinite(v):
        raise BadMessageError(field, v, "not finite")
    if abs(v) > bound:
        raise BadMessageError(field, v, f"|value| > {bound:g}")
    return v


def check_quaternion(field: str, x: float, y: float, z: float, w: float) -> tuple[float, float, float, float]:
    q = tuple(check(f"{field}.{n}", v, 1.0 + QUATERNION_NORM_TOL) for n, v in zip("xyzw", (x, y, z, w)))
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > QUATERNION_NORM_TOL:
        raise BadMessageError(field, norm, f"quaternion norm is not 1 within {QUATERNION_NORM_TOL:g}")
    return q  # type: ignore[return-value]
