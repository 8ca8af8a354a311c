"""Named layouts of the signals that flow through the loop, and their dataclass views.

Every engine and node passes these as flat float arrays (the compiled kernels read them); the
slices below are the one place that says which entry is which.

``state`` (12,)
    Plant state ``[P (3) m, V (3) m/s, gamma (3) rad, omega (3) rad/s]``: world position and
    velocity (z up), ZYX Euler angles (phi roll, theta pitch, psi yaw), body rates.
``reference`` (10,)
    ``[P_d (3) m, V_d (3) m/s, A_d (3) m/s^2, psi_d rad]``, world frame.
``U`` (4,)
    Virtual control ``[Tm N, Q1, Q2, Q3 N m]``, body frame.
``Ua`` (4,)
    Actuator command ``[theta_m, theta_t, a_s, b_s]``, rad.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from heli_common.rotations import euler_from_quaternion, quaternion_from_euler

STATE_NAMES: tuple[str, ...] = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
STATE_SIZE = len(STATE_NAMES)
POSITION = slice(0, 3)
VELOCITY = slice(3, 6)
ATTITUDE = slice(6, 9)
BODY_RATES = slice(9, 12)

REFERENCE_SIZE = 10
REF_POSITION = slice(0, 3)
REF_VELOCITY = slice(3, 6)
REF_ACCELERATION = slice(6, 9)
REF_YAW = 9

ACTUATOR_NAMES: tuple[str, ...] = ("theta_m", "theta_t", "a_s", "b_s")


@dataclass(frozen=True)
class VehicleState:
    """Measured state: world position (m), world velocity (m/s), ZYX attitude (rad), body rates (rad/s); each (3,)."""

    position: np.ndarray
    velocity: np.ndarray
    attitude: np.ndarray
    body_rates: np.ndarray

    def pack(self, out: np.ndarray | None = None) -> np.ndarray:
        """The state layout (12,), into ``out`` if given."""
        return pack_state(self.position, self.velocity, self.attitude, self.body_rates, np.empty(STATE_SIZE) if out is None else out)


@dataclass(frozen=True)
class Reference:
    """Desired position, velocity, acceleration (world frame; (3,) or (3, n)) and yaw (rad)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: float = 0.0

    def pack(self, out: np.ndarray | None = None) -> np.ndarray:
        """The reference layout (10,) of one time, into ``out`` if given."""
        return pack_reference(self.position, self.velocity, self.acceleration, self.yaw,
                              np.empty(REFERENCE_SIZE) if out is None else out)


def pack_state(position, velocity, attitude, body_rates, out: np.ndarray) -> np.ndarray:
    """The state layout (12,) into ``out``: each argument (3,) or a sequence of 3 floats."""
    out[POSITION], out[VELOCITY], out[ATTITUDE], out[BODY_RATES] = position, velocity, attitude, body_rates
    return out


def pack_reference(position, velocity, acceleration, yaw: float, out: np.ndarray) -> np.ndarray:
    """The reference layout (10,) of one time into ``out``."""
    out[REF_POSITION], out[REF_VELOCITY], out[REF_ACCELERATION], out[REF_YAW] = position, velocity, acceleration, yaw
    return out


def pack_references(ref: Reference, n: int) -> np.ndarray:
    """Rows (n, 10) of a :class:`Reference` evaluated at ``n`` times (arrays of shape (3, n)).

    The yaw is the one the controller reads off ``/trajectory/pose``: through the unit
    quaternion, as on the wire (a yaw of 0 comes back 0)."""
    rows = np.empty((n, REFERENCE_SIZE))
    rows[:, REF_POSITION], rows[:, REF_VELOCITY], rows[:, REF_ACCELERATION] = ref.position.T, ref.velocity.T, ref.acceleration.T
    rows[:, REF_YAW] = ref.yaw
    if np.any(rows[:, REF_YAW] != 0.0):
        yaw = rows[:, REF_YAW].copy()
        _yaw_as_sent(yaw, rows[:, REF_YAW])
    return rows


@njit(cache=True)
def _yaw_as_sent(yaw, out):
    """``out[i]``: the yaw of ``quaternion_from_euler(0, 0, yaw[i])`` read back, as trajectory_node sends it and the controller reads it."""
    for i in range(len(yaw)):
        x, y, z, w = quaternion_from_euler(0.0, 0.0, yaw[i])
        out[i] = euler_from_quaternion(x, y, z, w)[2]


def initial_state(position: Sequence[float], yaw: float = 0.0) -> np.ndarray:
    """A state at rest at ``position`` (m, world) with level attitude and yaw ``yaw`` (rad)."""
    s = np.zeros(STATE_SIZE)
    s[POSITION] = [float(v) for v in position]
    s[ATTITUDE.start + 2] = float(yaw)
    return s


@njit(cache=True)
def measure(state, meas):
    """``meas`` (12,) from a plant state (12,): what the controller reads off ``/heli/pose`` and
    ``/heli/twist``, the attitude passed through the unit quaternion exactly as on the wire."""
    for i in range(6):
        meas[i] = state[i]
    for i in range(9, 12):
        meas[i] = state[i]
    x, y, z, w = quaternion_from_euler(state[6], state[7], state[8])
    meas[6], meas[7], meas[8] = euler_from_quaternion(x, y, z, w)
