"""Third-order command filter giving a desired signal and its first two derivatives.

Transfer function ``omega^3 / (s + omega)^3`` per channel (triple pole at ``-omega``),
discretised exactly for a zero-order-held input (ERRATA: a second-order filter passes the
sign-function chattering straight into the second derivative).

The discretisation is in closed form (:func:`zoh_triple_pole`), with the C library's ``exp``:
a matrix exponential (scipy's ``expm``) runs on the BLAS kernels OpenBLAS picks by CPU, which
round differently (with it, AFSMC's MAE after 15 s on the paper's flight was 3.838 mm on
OpenBLAS's Zen or Haswell kernels, 3.875 mm on Prescott's and 3.885 mm on SkylakeX's).
"""

from __future__ import annotations

import math

import numpy as np


def zoh_triple_pole(omega: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``x(k+1) = transition x(k) + input_gain u(k)`` for the filter ``(d/dt + omega)^3 y = omega^3 u``
    with ``u`` held over the step, ``x = (y, dy/dt, d2y/dt2)``.

    With ``z = exp(omega t) y`` the homogeneous equation is ``d3z/dt3 = 0``, so ``z`` is the
    quadratic with ``z(0) = y``, ``z'(0) = y' + omega y``, ``z''(0) = y'' + 2 omega y' + omega^2 y``;
    and ``y = exp(-omega t) z``, ``y' = exp(-omega t) (z' - omega z)``,
    ``y'' = exp(-omega t) (z'' - 2 omega z' + omega^2 z)``. A held ``u`` moves the equilibrium to
    ``(u, 0, 0)``, so ``input_gain = e_1 - transition e_1``.

    Returns
    -------
    transition : ndarray, shape (3, 3)
    input_gain : ndarray, shape (3,)
    """
    p, h = omega, dt
    tau = p * h
    e = math.exp(-tau)
    transition = np.array([
        [e * (1.0 + tau + 0.5 * tau * tau), e * h * (1.0 + tau), e * 0.5 * h * h],
        [-e * p * 0.5 * tau * tau, e * (1.0 + tau - tau * tau), e * h * (1.0 - 0.5 * tau)],
        [e * p * p * (0.5 * tau * tau - tau), e * p * (tau * tau - 3.0 * tau), e * (1.0 - 2.0 * tau + 0.5 * tau * tau)],
    ])
    input_gain = np.array([_one_minus_e_quadratic(tau), e * p * 0.5 * tau * tau, e * p * p * (tau - 0.5 * tau * tau)])
    return transition, input_gain


def _one_minus_e_quadratic(tau: float) -> float:
    """``1 - exp(-tau) (1 + tau + tau^2 / 2)`` without the cancellation of its terms at small ``tau``:
    ``exp(-tau)`` times the tail ``tau^3 / 3! + tau^4 / 4! + ...`` of ``exp(tau)`` (for ``tau < 1``,
    where the direct form loses up to ``-log10(tau^3 / 6)`` digits)."""
    if tau >= 1.0:
        return 1.0 - math.exp(-tau) * (1.0 + tau + 0.5 * tau * tau)
    term, total = tau * tau * tau / 6.0, 0.0
    for n in range(4, 40):  # tau < 1: the terms fall by at least 1/n each; 40 terms reach far below an ulp
        total += term
        term *= tau / n
        if term <= 1e-17 * total:
            break
    return math.exp(-tau) * total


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
        self.transition, self.input_gain = zoh_triple_pole(omega, dt)  # x(k+1) = transition x(k) + input_gain command(k)
        self.x = np.zeros((3, channels))  # rows: value, first, second derivative
