"""Dryden turbulence as the plant's disturbance acceleration, drawn at the physics rate.

The shaping filters are the Dryden forms of MIL-F-8785C in time (Taylor's frozen turbulence at
speed ``V``, time constant ``T = L / V``), one per world axis:

* x (longitudinal): ``H_u(s) = 1 / (1 + T_u s)``, one-sided PSD
  ``S_u(f) = sigma_u^2 (4 L_u / V) / (1 + (2 pi f T_u)^2)`` in (m/s)^2/Hz;
* y and z (lateral, vertical): ``H(s) = (1 + sqrt(3) T s) / (1 + T s)^2``,
  ``S(f) = sigma^2 (2 L / V) (1 + 3 (2 pi f T)^2) / (1 + (2 pi f T)^2)^2``.

(Each integrates to ``sigma^2`` over 0 <= f < inf; tests/test_imperfections.py checks the samples against them.) RotorPy's
``rotorpy/wind/dryden_winds.py`` (after goromal/wind-dynamics) runs the same transfer functions
through a Tustin recursion driven by uniform noise, whose variance then depends on the step.
Here each filter is a state-space model discretised exactly for white-noise input: with the
stationary covariance ``P`` of the continuous state (Lyapunov equation) and ``A_d = exp(A h)``,
the step noise has covariance ``Q_d = P - A_d P A_d^T``, so the samples have exactly the
continuous process's autocovariance at the sample times, at any physics rate, and the first
state is drawn from ``N(0, P)`` (stationary from t = 0).

The gust velocity ``g_k`` of physics step k is held over that step (all four RK4 stages): its
bandwidth, ``1 / T`` (0.07 to 0.5 rad/s at the defaults), is far below the 1 kHz step. The
plant's disturbance is ``d_k = drag_per_s * (mean_mps + g_k)`` (:mod:`heli_common.imperfections`
states the drag model and its source), added to eq 5.50's wind.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.linalg import expm, solve_continuous_lyapunov

from heli_common.imperfections import Turbulence

CHUNK_STEPS = 1000
"""Physics steps drawn at a time: the stream depends on the seed only, not on how callers advance."""


def _continuous(tc: float, longitudinal: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A (2, 2), B (2,), C (2,)) of the unit-gain shaping filter with time constant ``tc`` s.

    The longitudinal filter is first order; its second state is a decoupled, zero-gain pad
    (A = -1/tc, B = 0, C = 0) so that every axis runs the same 2-state recursion."""
    if longitudinal:
        return np.array([[-1.0 / tc, 0.0], [0.0, -1.0 / tc]]), np.array([1.0 / tc, 0.0]), np.array([1.0, 0.0])
    # (1 + sqrt3 T s) / (T s + 1)^2 in controllable canonical form.
    a = np.array([[0.0, 1.0], [-1.0 / tc**2, -2.0 / tc]])
    return a, np.array([0.0, 1.0]), np.array([1.0 / tc**2, math.sqrt(3.0) / tc])


def discretise(t: Turbulence, physics_hz: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation of the three filters at step ``1 / physics_hz``.

    Returns
    -------
    transition : (3, 2, 2) ``A_d`` per axis.
    noise_gain : (3, 2, 2) lower Cholesky factor of ``Q_d`` per axis (state units per unit normal).
    output : (3, 2) ``C`` per axis, scaled so that the stationary output std is ``sigma_mps``, m/s.
    initial_gain : (3, 2, 2) lower Cholesky factor of ``P`` (the stationary state covariance).
    """
    h = 1.0 / physics_hz
    transition = np.zeros((3, 2, 2))
    noise_gain = np.zeros((3, 2, 2))
    output = np.zeros((3, 2))
    initial_gain = np.zeros((3, 2, 2))
    for axis in range(3):
        longitudinal = axis == 0
        a, b, c = _continuous(t.length_m[axis] / t.airspeed_mps, longitudinal)
        bb = np.outer(b, b)
        if longitudinal:
            bb[1, 1] = 1.0  # the pad: any positive intensity keeps P positive definite; C ignores it
        p = solve_continuous_lyapunov(a, -bb)
        ad = expm(a * h)
        qd = p - ad @ p @ ad.T
        qd = 0.5 * (qd + qd.T)
        var = float(c @ p @ c)
        transition[axis] = ad
        noise_gain[axis] = _cholesky_psd(qd)
        initial_gain[axis] = _cholesky_psd(p)
        output[axis] = c * (t.sigma_mps[axis] / math.sqrt(var))
    return transition, noise_gain, output, initial_gain


def _cholesky_psd(m: np.ndarray) -> np.ndarray:
    """Lower factor L with L L^T = m for a 2x2 symmetric positive semi-definite m (numerically tiny
    negative pivots, from ``P - A_d P A_d^T`` at small steps, are clipped to zero)."""
    l00 = math.sqrt(max(m[0, 0], 0.0))
    l10 = m[1, 0] / l00 if l00 > 0.0 else 0.0
    l11 = math.sqrt(max(m[1, 1] - l10 * l10, 0.0))
    return np.array([[l00, 0.0], [l10, l11]])


@njit(cache=True)
def dryden_fill(transition, noise_gain, output, x, normals, out):
    """``out`` (n, 3) <- the gust velocity of n steps (m/s), advancing the filter state ``x`` (3, 2) in place.

    Row k is ``C x_k``; then ``x_{k+1} = A_d x_k + L z_k`` with ``normals[k]`` (3, 2) = z_k."""
    n = out.shape[0]
    for k in range(n):
        for ax in range(3):
            x0, x1 = x[ax, 0], x[ax, 1]
            out[k, ax] = output[ax, 0] * x0 + output[ax, 1] * x1
            z0, z1 = normals[k, ax, 0], normals[k, ax, 1]
            x[ax, 0] = transition[ax, 0, 0] * x0 + transition[ax, 0, 1] * x1 + noise_gain[ax, 0, 0] * z0
            x[ax, 1] = transition[ax, 1, 0] * x0 + transition[ax, 1, 1] * x1 + noise_gain[ax, 1, 0] * z0 + noise_gain[ax, 1, 1] * z1


class DrydenGenerator:
    """The gust and disturbance stream of one flight, drawn from its own seeded generator.

    Parameters
    ----------
    turbulence : Turbulence
        Intensities, length scales, mean wind, drag and seed.
    physics_hz : int
        The plant's step rate; one sample per step.
    rng : numpy.random.Generator or None
        The stream's generator; default ``np.random.default_rng(turbulence.seed)``.
    """

    def __init__(self, turbulence: Turbulence, physics_hz: int, rng: np.random.Generator | None = None) -> None:
        self.turbulence = turbulence
        self.rng = np.random.default_rng(turbulence.seed) if rng is None else rng
        self._transition, self._noise_gain, self._output, initial_gain = discretise(turbulence, physics_hz)
        z = self.rng.standard_normal((3, 2))
        self._x = np.einsum("aij,aj->ai", initial_gain, z)
        self._drag = np.asarray(turbulence.drag_per_s, dtype=float)
        self._mean = np.asarray(turbulence.mean_mps, dtype=float)
        self._gust = np.empty((0, 3))
        self._accel = np.empty((0, 3))
        self._first = 0  # step index of row 0 of the buffers

    def _extend(self, rows: int) -> None:
        """Draw the next ``rows`` steps, rounded up to whole chunks, with one call to the generator
        (the normals of k chunks drawn at once are those of k draws of one chunk, in order)."""
        n = -(-rows // CHUNK_STEPS) * CHUNK_STEPS
        gust = np.empty((n, 3))
        dryden_fill(self._transition, self._noise_gain, self._output, self._x, self.rng.standard_normal((n, 3, 2)), gust)
        self._gust = np.concatenate([self._gust, gust])
        self._accel = np.concatenate([self._accel, self._drag * (self._mean + gust)])

    def _rows(self, step0: int, n: int) -> slice:
        if step0 < self._first:
            raise ValueError(f"turbulence: step {step0} was already consumed (the stream only goes forward)")
        need = step0 + n - self._first
        if self._gust.shape[0] < need:
            self._extend(need - self._gust.shape[0])
        drop = step0 - self._first
        if drop:
            self._gust, self._accel = self._gust[drop:], self._accel[drop:]
            self._first = step0
        return slice(0, n)

    def acceleration(self, step0: int, n: int) -> np.ndarray:
        """Disturbance accelerations (n, 3) m/s^2 (world) of steps ``step0 .. step0 + n - 1``."""
        rows = self._rows(step0, n)
        return self._accel[rows]

    def gust(self, step0: int, n: int) -> np.ndarray:
        """Gust velocities (n, 3) m/s (world, mean excluded) of steps ``step0 ..``."""
        rows = self._rows(step0, n)
        return self._gust[rows]
