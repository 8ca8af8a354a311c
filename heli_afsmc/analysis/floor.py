"""The delay-limited floor: the tracking error that the actuators' delay and lags leave even to a
controller that knew the disturbance.

Take a controller that cancels the disturbance acceleration it sees, exactly and at once. Its
cancelling acceleration reaches the vehicle through the actuators, with their frequency response
``G(i omega)``; a disturbance line ``A sin(omega t)`` then leaves the residual acceleration
``Im[(1 - G(i omega)) A e^{i omega t}]``, of amplitude ``|1 - G| A``. For a pure delay ``T``,
``|1 - e^{-i omega T}| = 2 sin(omega T / 2)`` (eq 5.50's line, 1 m/s^2 at pi rad/s, against 50 ms:
0.157 m/s^2). Unopposed at that frequency the residual moves the vehicle by ``residual / omega^2``
(15.9 mm per axis for 50 ms). That position error, per world axis and summed over the lines active
at each instant, is the floor; its error norm averaged over ``t >= 15 s`` on a 1 ms grid is the
floor of the study's MAE after 15 s (:mod:`heli_afsmc.analysis.metrics`: the world-frame error
norm; the wind is world-frame, so the figure-8's shape does not enter).

The channels: a horizontal acceleration comes from tilting the thrust, through the cyclic
(``a_s``, ``b_s``: delay, servo lag, flapping lag); a vertical one from the collective
(``theta_m``: delay, servo lag). Both also wait half a control period (the zero-order hold).
Rate and range limits are not in it (a linear floor), nor the attitude loop's own lag, which is
the controller's, not the actuators'. Eq 5.50 is all lines; a Dryden turbulence is not counted.
"""

from __future__ import annotations

import math

import numpy as np

from heli_afsmc.analysis.metrics import AFTER_S
from heli_common.scenario import Actuators
from heli_sim_node.wind import WindLine

FLOOR_GRID_S = 1e-3
"""The floor's time grid, s: the study's error samples are 1 ms apart."""
HORIZONTAL, VERTICAL = "horizontal", "vertical"


def channel_response(actuators: Actuators, omega: float, channel: str, control_hz: float) -> complex:
    """``G(i omega)`` from a commanded to an achieved acceleration on ``channel`` (horizontal:
    the cyclic and the flapping; vertical: the collective), with the control period's hold."""
    delay = actuators.delay_s + 0.5 / control_hz
    g = complex(math.cos(omega * delay), -math.sin(omega * delay))
    lags = [actuators.tau_s[0]] if channel == VERTICAL else [max(actuators.tau_s[2], actuators.tau_s[3]), actuators.flapping_tau_s]
    for tau in lags:
        g /= complex(1.0, omega * tau)
    return g


def floor_error(lines: tuple[WindLine, ...], actuators: Actuators, control_hz: float, t: np.ndarray) -> np.ndarray:
    """The floor's position error (len(t), 3), m, world frame, at the times ``t`` (s)."""
    e = np.zeros((len(t), 3))
    for line in lines:
        channel = VERTICAL if line.axis == 2 else HORIZONTAL
        res = (1.0 - channel_response(actuators, line.omega, channel, control_hz)) * line.amplitude
        on = (t > line.t_start) & (t <= line.t_end)
        # The particular solution of e'' = -residual: the residual over omega^2, in phase.
        e[on, line.axis] -= (res * np.exp(1j * line.omega * t[on])).imag / line.omega ** 2
    return e


def mae_floor(lines: tuple[WindLine, ...], actuators: Actuators, control_hz: float, duration_s: float) -> float:
    """The floor of the MAE after 15 s, m: the mean of the floor's error norm over ``t >= 15 s``."""
    t = np.arange(0.0, duration_s + 0.5 * FLOOR_GRID_S, FLOOR_GRID_S)
    t = t[t >= AFTER_S - 1e-9]
    if not len(t):
        return math.nan
    return float(np.mean(np.linalg.norm(floor_error(lines, actuators, control_hz, t), axis=1)))
