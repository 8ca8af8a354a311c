"""Third-order command filter giving a desired signal and its first two derivatives.

Transfer function ``omega^3 / (s + omega)^3`` per channel (triple pole at ``-omega``),
discretised exactly for a zero-order-held input (ERRATA: a second-order filter passes the
sign-function chattering straight into the second derivative).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


class CommandFilter:
    """Filter ``channels`` signals at a fixed step: the compiled controller advances
    :attr:`x` with :func:`heli_controller_node.kernel.filter_advance`.

    Parameters
    ----------
    omega : float
        Pole magnitude, rad/s.
    dt : float
        Sample period, s.
    channels : int
        Number of independent signals.
    """

    def __init__(self, omega: float, dt: float, channels: int = 3) -> None:
        if not (omega > 0 and dt > 0):
            raise ValueError("command filter needs omega > 0 and dt > 0")
        a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-omega**3, -3 * omega**2, -3 * omega]])
        m = np.zeros((4, 4))
        m[:3, :3] = a
        m[2, 3] = omega**3
        e = expm(m * dt)
        self.transition = e[:3, :3].copy()  # x(k+1) = transition x(k) + input_gain command(k)
        self.input_gain = e[:3, 3].copy()
        self.x = np.zeros((3, channels))  # rows: value, first, second derivative
