"""The sliding laws' loop gains from the actuators, with explicit margins and time-scale separation.

``heli-afsmc design`` (:func:`design_loops`, :func:`parameter_file`). Pure: no ROS, no flights.

The model: per channel, what the actuators make of a commanded acceleration
--------------------------------------------------------------------------
A sliding law commands ``x_dd_cmd = x_dd_ref + v`` per channel and the nominal inversion turns it
into ``U`` and ``Ua``. The actuators then deliver ``x_dd = G(s) x_dd_cmd``, ``G`` from
:class:`heli_common.scenario.Actuators` and Table 2 (:func:`actuator_path`):

* every channel waits half a control period, the zero-order hold's phase (``e^(-s h/2)``,
  ``h = 1 / control_hz``), and the transport delay ``delay_s``;
* the servo that drives the channel is a first-order lag ``1 / (1 + s tau_i)``: roll on ``b_s``,
  pitch on ``a_s``, yaw on the tail collective ``theta_t``, z on the main collective ``theta_m``;
* roll and pitch go through the rotor's tip-path plane, which follows the cyclic with the
  flapping lag ``tau_f`` and lags the body's rate (:mod:`heli_sim_node.actuators`:
  ``b_f' = (x_b - b_f) / tau_f - p``). With ``a`` the angular acceleration per radian of flap at
  hover (:func:`flap_authority`: roll ``(m g hm + Lb) (J^-1)_11``, pitch ``(m g hm + Ma) / Iyy``),
  the inverter's static map (``b_s = L / (Tm hm + Lb)``) meets ``p' = a b_f``, so that the
  achieved over the commanded angular acceleration is ``(s / tau_f) / (s^2 + s / tau_f + a)``: the
  flapping lag ``1 / (1 + s tau_f)`` far above ``sqrt(a)``, and far below it a rate command, the
  rotor's roll and pitch damping ``a tau_f`` (1/s) taking what the nominal model would have
  turned into acceleration (a test checks this against the plant's own code). The cross terms of
  the main rotor's torque (``Qm a_s``, ``Qm b_s``: 3.8 N m per rad at hover) are left out beside
  the flaps' 50 N m per rad;
* rate and range limits are not in it (a linear model: small signals).

Compensation (:data:`COMPENSATION_KEYS` its parameters; :mod:`heli_controller_node.predictor`,
:mod:`heli_inverter_node.lead`): the controller's predictor removes the transport delay (taken as
exact) and its rate-damping term adds back the torque the flap's lag behind the body rate takes
(``tau_f p`` on the flap: ``b_f' = (x_b - b_f) / tau_f``, a pure lag ``1 / (1 + s tau_f)``), and
a lead ``(1 + s tau) / (1 + s f tau)`` in the inverter on each servo's command (``f`` =
``lead.tc_fraction``, :data:`TC_FRACTION`) turns each servo lag ``tau`` into ``f tau``, the
flapping's ``tau_f`` into ``f tau_f``. The half-period hold stays.

The loops
---------
Inside its boundary layer a sliding law is linear. With ``S = e_dot + c e`` (``e = x_d - x``) and
``K = k + eta / phi`` (the switching term's linear gain beside the reaching gain)
``v = c e_dot + K S`` and ``e'' = -G v``: the open loop is ``L(s) = G(s) C(s) / s^2`` with
(:func:`law_operator`)

* SMC: ``C = (c + K) s + K c``;
* ISMC (``S = e_dot + c e + c_i int(e)``, ``v = c e_dot + c_i e + K S``):
  ``C = (c + K) s + c_i + K c + K c_i e^(-s h/2) / s``, the integral taken by the kernel's
  forward sum (half a period behind the continuous one);
* AFSMC: ``f_hat = theta^T xi`` with ``theta' = -(1/rho) S xi`` integrates S with the gain
  ``(1/rho) sum(xi^2)``, at most ``1/rho`` (normalised firing strengths), and ``-f_hat`` enters
  ``v``: an integral gain ``g`` on S, ``C = (c + K) s + K c + g e^(-s T_a) (s + c) / s``, ``T_a``
  the adaptation's sample and hold (one adaptation period, then half an approximation period).

Outside the layer the switching term saturates and its share of the gain falls towards 0, so a
loop must hold its margins for every ``K`` from ``k`` (saturated) to ``k + eta / phi`` (inside),
and AFSMC's for every ``g`` from 0 to ``1/rho``: these are the operating points
(:data:`LAYER_FRACTIONS`, :data:`ADAPTATION_FRACTIONS`). While the attitude gains are searched,
``eta / phi`` is replaced by its bound ``BALANCE k`` (the layer's rule below), so that they do not
depend on the switching gains; the position gains are searched at the values they write (the
layers then follow from the etas), and the report evaluates the written values.

The position loop sees the attitude loop as part of its actuator: on x (pitch) and y (roll)
``G_xy = e^(-s h/2) F(s) T(s) (1 + s^2 / a)``, with the command filter ``F = w_f^3 / (s + w_f)^3``
(``shared.filter_omega``) behind half a period of its own hold, the attitude loop's reference to
angle ``T = G (s^2 + C) / (s^2 + G C)`` (its feed-forward of the filter's rate and acceleration
included), and ``1 + s^2 / a`` the thrust tilting with the tip-path plane beside the body (eq 2.8:
``Fy = -Tm sin b_s``, so a horizontal acceleration ``g (phi + b_f)`` with ``b_f = phi'' / a``).
The position loop is checked against the attitude loop at each end of the attitude loop's own
operating points (the two sliding variables enter and leave their layers independently). z is the
collective's path alone (at hover the vertical acceleration does not go through the attitude loop).

Beside the margins the report gives each position channel's static error to a constant
disturbance D (``shared.disturbance_bound``) inside the layer, ``D / (c (k + eta / phi))``, the
worst law's before any integral acts: what a slow position loop leaves of a steady force the
nominal model does not have (at the hover trim the plant's tail rotor and trim flaps push 0.59
m/s^2 sideways and 0.26 m/s^2 backwards, which the controller's model of a thrust along body z
omits).

Limits of the model: continuous time with each sample and hold as half its period of delay, which
holds while a crossover stays well below the Nyquist frequency of the loop it runs in (``pi
control_hz``; AFSMC's adaptation ``pi adaptation_hz``, 314 rad/s at 100 Hz, which the ideal
profile's attitude loop exceeds: there its integral path, about a fifteenth of the loop's gain at
crossover, is modelled only roughly); linearised at the nominal hover (Table 2), not over the
design class; no rate or range limit, no tilt limiter.

Margins (:func:`margins`): the gain crossovers (every ``|L| = 1``), the phase margin (the
smallest over them), the gain margin (the smallest factor, up or down, that puts a phase crossover
on -1) and closed-loop stability by the Nyquist criterion: the argument of ``(1 + L) (s / (s +
1))^n`` (``n`` the open loop's poles at 0; no other open-loop pole is in the right half-plane)
must not change along ``s = i w``, ``w`` from 0 to infinity (a delay leaves the criterion as it is).

The rules
---------
1. Attitude: ``c = k = lambda`` per angle; lambda is the largest value on the two-significant-digit
   grid at most ``control_hz`` at which every law's loop is stable with phase margin >=
   :data:`PHASE_MARGIN_MIN_DEG` and gain margin >= :data:`GAIN_MARGIN_MIN` at every operating point,
   its crossover at most :func:`crossover_max` (a tenth of the adaptation's sampling frequency,
   62.8 rad/s at 100 Hz: where the actuators leave more, on ideal ones or a yaw without servo lag,
   the sampled loops set the bandwidth).
2. Position: the base file's ``c`` and ``k`` (its position loop, the paper's), scaled down together
   by the largest factor (``c`` on the two-significant-digit grid, ``k`` in the base's proportion)
   at which every law's loop keeps the same margins and, on x and y, the separation: its highest
   crossover at most 1 / :data:`SEPARATION_MIN` of the attitude loop's lowest (roll and pitch,
   every law and operating point). x and y share one scale (a turned yaw mixes them); z has its own
   and no separation (no inner loop). Below :data:`POSITION_SCALE_MIN` of the base the design is refused.
3. Boundary layer, one per law (the kernel has one, ``<law>.boundary_layer``): Slotine's balance
   ``eta / phi <= BALANCE k`` on every channel, ``phi = max_i eta_i / (BALANCE k_i)``, rounded up.
4. Adaptation (AFSMC): ``1/rho = k^2 / 4`` per loop on its smallest ``k`` (the S loop
   ``S'' + k S' + (1/rho) S = ...`` at least critically damped); the windup guard on
   (``afsmc.freeze_outside_domain``) with actuators that have dynamics.
5. ISMC's integral: ``c_i = c^2 / 4`` (``e'' + c e' + c_i e = 0`` on S = 0 critically damped).
6. Switching gains: the base file's (``configured``) or the bound procedure's
   (:func:`heli_afsmc.analysis.bounds.design`, flown by the CLI) passed in as ``etas``.

Rounded values are the ones checked: every figure reported is evaluated at the values written.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from heli_common.params import NOMINAL, HeliParams
from heli_common.rates import Rates
from heli_common.scenario import ACTUATOR_ORDER, Actuators
from heli_controller_node.config import ControllerConfig

PHASE_MARGIN_MIN_DEG = 45.0
"""Every loop's phase margin, deg, at every operating point (the brief's requirement)."""
GAIN_MARGIN_MIN = 2.0
"""Every loop's gain margin, a factor (6 dB), up or down: the classical companion of 45 deg."""
SEPARATION_MIN = 3.0
"""The attitude loop's lowest crossover over the position loop's highest (x, y), at least."""
BALANCE = 1.0
"""Slotine's balance: ``eta / phi <= BALANCE k``; inside the layer the switching term adds at
most the reaching gain again (``K <= 2 k``), as config/servo.yaml's earlier rule did."""
TC_FRACTION = 0.5
"""``lead.tc_fraction``: the lead's time constant over the lag it cancels (the compensation's default)."""
LAYER_FRACTIONS = (0.0, 0.5, 1.0)
"""Operating points: ``K = k + x eta / phi`` for these x (0: the switching term saturated)."""
ADAPTATION_FRACTIONS = (0.0, 1.0)
"""AFSMC's operating points: the adaptation's integral gain ``x / rho`` (``sum(xi^2)`` in (0, 1]; 0: frozen)."""
POSITION_SCALE_MIN = 0.01
"""Below this fraction of the base's position gains the design is refused: the base's position
loop (c 1.5, k 2 1/s; crossover 4 rad/s) would cross over below 0.05 rad/s, slower than the
figure-8 it flies (23 s period, 0.27 rad/s)."""
LAMBDA_MIN = 0.01
"""1/s: the attitude search's floor (a loop this slow holds no position loop below it)."""
SLIDING_LAWS = ("smc", "afsmc", "ismc")
"""The laws this design sets (their sections of controller_specs()); the cascaded PID has no sliding loop."""
ATTITUDE, POSITION = ("phi", "theta", "psi"), ("x", "y", "z")
CHANNELS = POSITION + ATTITUDE
SERVO_OF = {"phi": 3, "theta": 2, "psi": 1, "z": 0}
"""The actuator (index of :data:`heli_common.scenario.ACTUATOR_ORDER`) that drives each channel."""
TILT_OF = {"x": "theta", "y": "phi"}
"""The attitude channel through which each horizontal axis accelerates (at zero yaw)."""
GRID = np.logspace(-5.0, 5.0, 10 * 300 + 1)
"""rad/s: the frequency grid of every loop (300 points per decade; every crossing is refined within its interval)."""
CROSSOVER_SAMPLES = 10.0
"""The slowest loop's sampling frequency over the highest crossover, at least (:func:`crossover_max`)."""
REFINE_BELOW = 50.0
"""Phase crossings with ``|L|`` below ``1 / REFINE_BELOW`` keep their grid value (gain margin > 50, far from the 2 required)."""
COMPENSATION_KEYS = {
    "heli_controller_node": ("compensation.delay_s", "compensation.flapping_tau_s"),
    "heli_inverter_node": ("lead.enabled", "lead.tau_s", "lead.rate_limit", "lead.flapping_tau_s", "lead.tc_fraction"),
}
"""The compensation's parameters the file carries (controller and inverter node; a test checks the
nodes declare every one)."""


CONFIGURED = "configured, the base parameter file's"
"""Rule 6's words for switching gains kept from the base file."""


class DesignError(ValueError):
    """A design whose margins or separation cannot be met; the message is one line."""


# -- rounding to two significant digits --------------------------------------------------------

def _sig2(x: float, mode: str) -> float:
    """``x`` > 0 to two significant digits, ``mode`` ``floor`` or ``ceil``."""
    e = math.floor(math.log10(x)) - 1
    d = x / 10.0 ** e
    d = math.floor(d * (1 + 1e-12)) if mode == "floor" else math.ceil(d * (1 - 1e-12))
    return float(f"{d}e{e}")


def floor2(x: float) -> float:
    """``x`` rounded down to two significant digits (0 stays 0)."""
    return 0.0 if x <= 0 else _sig2(x, "floor")


def exact(x: float) -> float:
    """``x`` to 10 significant digits: a rule's value on two-digit gains without the float's last bits."""
    return float(f"{x:.10g}")


def ceil2(x: float) -> float:
    """``x`` rounded up to two significant digits (0 stays 0)."""
    return 0.0 if x <= 0 else _sig2(x, "ceil")


def grid2(top: float, bottom: float) -> list[float]:
    """The two-significant-digit values from ``floor2(top)`` down to ``bottom``, descending."""
    out, x = [], floor2(top)
    while x >= bottom * (1 - 1e-12):
        out.append(x)
        e = math.floor(math.log10(x)) - 1
        d = round(x / 10.0 ** e)
        x = float(f"{d - 1}e{e}") if d > 10 else float(f"99e{e - 1}")
    return out


# -- the model ---------------------------------------------------------------------------------

def flap_authority(params: HeliParams = NOMINAL) -> dict[str, float]:
    """Angular acceleration per radian of flap at the nominal hover (1/s^2), ``{"phi": a_roll, "theta": a_pitch}``.

    Roll: ``(m g hm + Lb) (J^-1)_11`` (``J`` with its ``Ixz``, eq 2.6); pitch: ``(m g hm + Ma) / Iyy``."""
    p = params
    t = p.m * p.g
    det = p.Ixx * p.Izz - p.Ixz * p.Ixz
    return {"phi": (t * p.hm + p.Lb) * p.Izz / det, "theta": (t * p.hm + p.Ma) / p.Iyy}


@dataclass(frozen=True)
class LoopModel:
    """What the design knows of one flight's loops: actuators, rates, compensation, the command filter.

    ``compensation``: the delay removed and each lag behind a lead of fraction ``tc_fraction`` (module doc)."""

    actuators: Actuators
    rates: Rates
    compensation: bool = False
    tc_fraction: float = TC_FRACTION
    filter_omega: float = 30.0
    params: HeliParams = NOMINAL

    @property
    def hold_s(self) -> float:
        """Half a control period, s: the zero-order hold's delay."""
        return 0.5 / self.rates.control_hz

    @property
    def delay_s(self) -> float:
        """The transport delay the loops see, s (0 with the predictor)."""
        return 0.0 if self.compensation else self.actuators.delay_s

    @property
    def adaptation_delay_s(self) -> float:
        """AFSMC's integral path, s: one adaptation period and half an approximation period."""
        return 1.0 / self.rates.adaptation_hz + 0.5 / self.rates.approximation_hz

    def lead(self, tau: float, s: np.ndarray) -> np.ndarray | float:
        """The inverter's lead on a lag ``tau``: ``(1 + s tau) / (1 + s f tau)``, 1 without compensation."""
        if not self.compensation or tau <= 0.0:
            return 1.0
        return (1.0 + s * tau) / (1.0 + s * self.tc_fraction * tau)

    def path(self, channel: str, w: np.ndarray) -> np.ndarray:
        """``G(i w)`` of ``channel`` (``phi``, ``theta``, ``psi``, ``z``): :func:`actuator_path`."""
        return actuator_path(self, channel, w)


def actuator_path(model: LoopModel, channel: str, w: np.ndarray) -> np.ndarray:
    """The achieved over the commanded acceleration of ``channel`` at ``w`` (rad/s): hold, delay,
    servo lag (behind its lead with compensation) and, on roll and pitch, the rate-coupled flapping
    (module doc)."""
    if w is GRID:
        return _grid_path(model, channel)
    a = model.actuators
    s = 1j * np.asarray(w, dtype=float)
    g = np.exp(-s * (model.hold_s + model.delay_s))
    tau = a.tau_s[SERVO_OF[channel]]
    if tau > 0.0:
        g = g * model.lead(tau, s) / (1.0 + s * tau)
    if channel in TILT_OF.values() and a.flapping_tau_s > 0.0:
        tf = a.flapping_tau_s
        if model.compensation:  # the controller adds the rate damping back: the flap is a pure lag, behind its lead
            g = g * model.lead(tf, s) / (1.0 + s * tf)
        else:
            g = g * (s / tf) / (s * s + s / tf + flap_authority(model.params)[channel])
    return g


@lru_cache(maxsize=64)
def _grid_path(model: LoopModel, channel: str) -> np.ndarray:
    """:func:`actuator_path` on :data:`GRID`, computed once per model and channel (the search asks it thousands of times)."""
    return actuator_path(model, channel, GRID.copy())


def law_operator(law: str, model: LoopModel, w: np.ndarray, c: float, big_k: float, c_i: float = 0.0, g: float = 0.0) -> np.ndarray:
    """``C(i w)`` of ``v = C e`` inside the layer (module doc): ``big_k`` = k + eta / phi, ``c_i``
    ISMC's integral weight (1/s^2), ``g`` AFSMC's adaptation gain on S (1/s^2)."""
    s = 1j * np.asarray(w, dtype=float)
    out = (c + big_k) * s + big_k * c
    if law == "ismc":
        out = out + c_i + big_k * c_i * np.exp(-s * model.hold_s) / s
    elif law == "afsmc":
        out = out + g * np.exp(-s * model.adaptation_delay_s) * (s + c) / s
    return out


@dataclass(frozen=True)
class LawGains:
    """One channel's gains for one law at one operating point (``big_k`` = k + x eta / phi)."""

    law: str
    c: float
    big_k: float
    c_i: float = 0.0
    g: float = 0.0

    def operator(self, model: LoopModel, w: np.ndarray) -> np.ndarray:
        return law_operator(self.law, model, w, self.c, self.big_k, self.c_i, self.g)


def attitude_loop(model: LoopModel, channel: str, gains: LawGains) -> Callable[[np.ndarray], np.ndarray]:
    """``L(i w)`` of an attitude channel: ``G C / s^2``."""
    def loop(w):
        s = 1j * np.asarray(w, dtype=float)
        return model.path(channel, w) * gains.operator(model, w) / (s * s)
    return loop


def attitude_tracking(model: LoopModel, channel: str, gains: LawGains, w: np.ndarray) -> np.ndarray:
    """``T(i w)``, the attitude loop's reference to angle: ``G (s^2 + C) / (s^2 + G C)``."""
    s = 1j * np.asarray(w, dtype=float)
    g, c = model.path(channel, w), gains.operator(model, w)
    return g * (s * s + c) / (s * s + g * c)


def position_path(model: LoopModel, axis: str, attitude: LawGains | None, w: np.ndarray) -> np.ndarray:
    """The achieved over the commanded acceleration of position ``axis``: z the collective's path;
    x, y the filter's hold, the filter, the attitude loop (``attitude``'s gains on the tilt channel)
    and the tip-path plane's own tilt (module doc)."""
    if axis == "z":
        return model.path("z", w)
    s = 1j * np.asarray(w, dtype=float)
    tilt = TILT_OF[axis]
    wf = model.filter_omega
    f = np.exp(-s * model.hold_s) * (wf / (s + wf)) ** 3
    return f * attitude_tracking(model, tilt, attitude, w) * (1.0 + s * s / flap_authority(model.params)[tilt])


def position_loop(model: LoopModel, axis: str, gains: LawGains, attitude: LawGains | None) -> Callable[[np.ndarray], np.ndarray]:
    """``L(i w)`` of a position axis: its path times ``C / s^2``."""
    def loop(w):
        s = 1j * np.asarray(w, dtype=float)
        return position_path(model, axis, attitude, w) * gains.operator(model, w) / (s * s)
    return loop


# -- margins -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Margins:
    """One loop at one operating point: crossovers (rad/s), phase margin (deg), gain margin
    (factor, up or down; inf: no phase crossover), closed-loop stability."""

    crossovers: tuple[float, ...]
    phase_margin_deg: float
    gain_margin: float
    stable: bool

    @property
    def crossover(self) -> float:
        """The highest gain crossover, rad/s (the loop's bandwidth; nan: none)."""
        return max(self.crossovers) if self.crossovers else math.nan

    def failure(self) -> str | None:
        """Why this operating point fails the requirements, or None."""
        if not self.stable:
            return "unstable"
        if not self.crossovers:
            return "no crossover"
        if self.phase_margin_deg < PHASE_MARGIN_MIN_DEG:
            return f"phase margin {self.phase_margin_deg:.1f} deg < {PHASE_MARGIN_MIN_DEG:g}"
        if self.gain_margin < GAIN_MARGIN_MIN:
            return f"gain margin {self.gain_margin:.2f} < {GAIN_MARGIN_MIN:g}"
        return None


def _roots(loop: Callable[[np.ndarray], np.ndarray], w: np.ndarray, f: Callable[[np.ndarray], np.ndarray],
           idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The zeros of ``f(L)`` in each bracket ``[w[i], w[i + 1]]``, ``i`` in ``idx``: the bracket
    resampled at 65 log-spaced points, then linear interpolation in ``log w`` across the sign
    change. Returns the frequencies (rad/s) and ``L`` there."""
    if not len(idx):
        return np.empty(0), np.empty(0, dtype=complex)
    t = np.linspace(0.0, 1.0, 65)
    lo, hi = np.log(w[idx]), np.log(w[idx + 1])
    lw = lo[:, None] + (hi - lo)[:, None] * t
    fv = f(loop(np.exp(lw).ravel()).reshape(lw.shape))
    j = np.argmax(np.diff(np.signbit(fv), axis=1), axis=1)
    r = np.arange(len(idx))
    a, b = fv[r, j], fv[r, j + 1]
    frac = np.where(a != b, a / np.where(a != b, a - b, 1.0), 0.5)
    at = np.exp(lw[r, j] + frac * (lw[r, j + 1] - lw[r, j]))
    return at, loop(at)


def margins(loop: Callable[[np.ndarray], np.ndarray], w: np.ndarray = GRID) -> Margins:
    """The :class:`Margins` of the open loop ``loop`` (a function of rad/s, vectorised), on the
    grid ``w``, each crossing refined (module doc)."""
    values = loop(w)
    mag = np.abs(values)
    up = np.nonzero(np.diff(np.signbit(mag - 1.0)))[0]
    crossings, at = _roots(loop, w, lambda v: np.log(np.abs(v)), up)
    pm = float(np.min(180.0 - np.abs(np.degrees(np.angle(at))))) if len(at) else math.nan
    ph = np.nonzero(np.diff(np.signbit(values.imag)))[0]
    # Phase crossings far below |L| = 1 (a delay makes thousands) cannot set the smallest margin:
    # only those within a factor REFINE_BELOW of 1 are refined; the others keep the grid's |L|.
    big = np.maximum(mag[ph], mag[ph + 1]) >= 1.0 / REFINE_BELOW
    _, v = _roots(loop, w, lambda v: v.imag, ph[big])
    coarse = values[ph[~big]]
    v = np.concatenate([v, coarse])
    v = v[(v.real < 0.0) & (np.abs(v) > 0.0)]
    gm = float(np.min(np.where(np.abs(v) < 1.0, 1.0 / np.abs(v), np.abs(v)))) if len(v) else math.inf
    return Margins(tuple(float(x) for x in crossings), pm, gm, _stable(values, w))


def _stable(values: np.ndarray, w: np.ndarray) -> bool:
    """The Nyquist criterion (module doc) on ``values`` = L(i w)."""
    n = int(round(-(math.log(abs(values[1])) - math.log(abs(values[0]))) / (math.log(w[1]) - math.log(w[0]))))
    s = 1j * w
    f = (1.0 + values) * (s / (s + 1.0)) ** n
    if not np.all(np.isfinite(f)) or np.any(np.abs(f) == 0.0):
        return False
    turn = np.unwrap(np.angle(f))
    return abs(turn[-1] - turn[0]) < 0.5 * math.pi and abs(values[-1]) < 0.5


# -- the design --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Gains:
    """The values a design writes (per channel arrays in ``[x, y, z]`` and ``[phi, theta, psi]``)."""

    c_position: tuple[float, float, float]
    k_position: tuple[float, float, float]
    c_attitude: tuple[float, float, float]
    k_attitude: tuple[float, float, float]
    boundary_layer: dict[str, float]
    etas: dict[str, tuple[float, ...]]  # law -> (6,) position then attitude
    c_i_position: tuple[float, float, float]
    c_i_attitude: tuple[float, float, float]
    gain_position: float
    gain_attitude: float

    def c(self, ch: str) -> float:
        return (self.c_position + self.c_attitude)[CHANNELS.index(ch)]

    def k(self, ch: str) -> float:
        return (self.k_position + self.k_attitude)[CHANNELS.index(ch)]

    def c_i(self, ch: str) -> float:
        return (self.c_i_position + self.c_i_attitude)[CHANNELS.index(ch)]

    def g(self, ch: str) -> float:
        return self.gain_position if ch in POSITION else self.gain_attitude

    def layer_gain(self, law: str, ch: str) -> float:
        """``eta / phi`` of ``law`` on ``ch``, 1/s (0 without a layer: sign(S) has no linear part to count)."""
        phi = self.boundary_layer.get(law, 0.0)
        return self.etas[law][CHANNELS.index(ch)] / phi if phi > 0 else 0.0


def operating_points(gains: Gains, law: str, ch: str) -> list[LawGains]:
    """``law``'s gains on ``ch`` at every operating point (:data:`LAYER_FRACTIONS` x, for AFSMC,
    :data:`ADAPTATION_FRACTIONS`)."""
    c, k = gains.c(ch), gains.k(ch)
    fracs = ADAPTATION_FRACTIONS if law == "afsmc" else (0.0,)
    return [LawGains(law, c, k + x * gains.layer_gain(law, ch), gains.c_i(ch) if law == "ismc" else 0.0, y * gains.g(ch))
            for x in LAYER_FRACTIONS for y in fracs]


@dataclass(frozen=True)
class ChannelReport:
    """One channel's loop over every law and operating point, at the written gains."""

    channel: str
    c: float
    k: float
    crossover_min: float  # rad/s, the lowest of the loops' highest crossovers
    crossover_max: float  # rad/s, the highest
    phase_margin_deg: float  # the smallest
    phase_margin_law: str
    gain_margin: float  # the smallest factor
    gain_margin_law: str
    stable: bool
    separation: float | None  # x, y: the attitude loop's lowest crossover over this one's highest
    static_error_m: float | None = None  # position: D / (c (k + eta / phi)), the worst law's, before any integral acts
    limited_by: str = ""

    def failure(self) -> str | None:
        if not self.stable:
            return f"{self.channel}: a loop is unstable"
        if self.phase_margin_deg < PHASE_MARGIN_MIN_DEG - 1e-9:
            return f"{self.channel}: phase margin {self.phase_margin_deg:.1f} deg < {PHASE_MARGIN_MIN_DEG:g} ({self.phase_margin_law})"
        if self.gain_margin < GAIN_MARGIN_MIN - 1e-9:
            return f"{self.channel}: gain margin {self.gain_margin:.2f} < {GAIN_MARGIN_MIN:g} ({self.gain_margin_law})"
        if self.separation is not None and self.separation < SEPARATION_MIN - 1e-9:
            return f"{self.channel}: separation {self.separation:.2f} < {SEPARATION_MIN:g}"
        return None


def attitude_points(gains: Gains, law: str, tilt: str) -> list[LawGains]:
    """The tilt channel's loop as the position loop may meet it: the ends of its operating points
    (``K`` from ``k`` to ``k + eta / phi``; AFSMC's integral 0 or ``1/rho``), each with every one
    of the position loop's own (their S leave and enter their layers independently)."""
    c, k, lg = gains.c(tilt), gains.k(tilt), gains.layer_gain(law, tilt)
    fracs = (0.0, 1.0) if law == "afsmc" else (0.0,)
    return [LawGains(law, c, k + x * lg, gains.c_i(tilt) if law == "ismc" else 0.0, y * gains.g(tilt)) for x in (0.0, 1.0) for y in fracs]


def channel_margins(model: LoopModel, gains: Gains, laws: Sequence[str], ch: str) -> list[tuple[str, Margins]]:
    """Every law's loop on ``ch`` at every operating point, as ``(law, margins)``; on x and y with
    every end of the tilt channel's operating points (:func:`attitude_points`)."""
    out = []
    for law in laws:
        inner = attitude_points(gains, law, TILT_OF[ch]) if ch in TILT_OF else [None]
        for point in operating_points(gains, law, ch):
            for att in inner:
                loop = attitude_loop(model, ch, point) if ch in ATTITUDE else position_loop(model, ch, point, att)
                out.append((law, margins(loop)))
    return out


def evaluate(model: LoopModel, gains: Gains, laws: Sequence[str] = SLIDING_LAWS,
             disturbance: Sequence[float] = (1.0, 1.0, 1.0)) -> dict[str, ChannelReport]:
    """The :class:`ChannelReport` of every channel at ``gains`` (the written values); the position
    channels' static error to a constant disturbance ``disturbance`` (m/s^2, the base's D) inside
    the layer, where ``v = c (k + eta / phi) e`` holds it."""
    found = {ch: channel_margins(model, gains, laws, ch) for ch in CHANNELS}
    tilt_low = min(m.crossover for ch in TILT_OF.values() for _, m in found[ch])
    out = {}
    for ch in CHANNELS:
        rows = found[ch]
        pm_law, pm = min(((law, m.phase_margin_deg) for law, m in rows), key=lambda r: (not math.isfinite(r[1]), r[1]))
        gm_law, gm = min(((law, m.gain_margin) for law, m in rows), key=lambda r: r[1])
        cross = [m.crossover for _, m in rows if m.crossovers] or [math.nan]
        sep = tilt_low / max(cross) if ch in TILT_OF else None
        static = (max(disturbance[POSITION.index(ch)] / (gains.c(ch) * (gains.k(ch) + gains.layer_gain(law, ch))) for law in laws)
                  if ch in POSITION else None)
        out[ch] = ChannelReport(ch, gains.c(ch), gains.k(ch), min(cross), max(cross), pm if math.isfinite(pm) else -math.inf, pm_law,
                                gm, gm_law, all(m.stable for _, m in rows) and all(m.crossovers for _, m in rows), sep, static)
    return out


@dataclass(frozen=True)
class LoopDesign:
    """A design: the model it was made for, the written gains, the report at them."""

    model: LoopModel
    laws: tuple[str, ...]
    gains: Gains
    report: dict[str, ChannelReport]
    eta_rule: dict[str, str] = field(default_factory=dict)  # law -> where its etas come from

    @property
    def separation(self) -> float:
        """The attitude loop's lowest crossover over the position loop's highest on x, y."""
        return min(r.separation for r in self.report.values() if r.separation is not None)


def _search_gains(base: Gains, ch: str, lam: float, c_base: tuple | None = None) -> Gains:
    """``base`` with channel ``ch``'s candidate: attitude ``c = k = lam``; position ``c = lam`` and
    ``k`` in the base's proportion (``c_base`` = (c, k) of the base); the integral weights by their
    rules on the channel's own ``k`` and ``c``, and ``eta / phi`` at its bound ``BALANCE k``."""
    i = CHANNELS.index(ch)
    c = lam
    k = lam if c_base is None else floor2(lam * c_base[1] / c_base[0])
    cs, ks = list(base.c_position + base.c_attitude), list(base.k_position + base.k_attitude)
    cs[i], ks[i] = c, k
    cis = list(base.c_i_position + base.c_i_attitude)
    cis[i] = exact(c * c / 4.0)
    g = exact(k * k / 4.0)
    gp, ga = (g, base.gain_attitude) if ch in POSITION else (base.gain_position, g)
    etas = {law: tuple(BALANCE * kk for kk in ks) for law in base.etas}
    return Gains(tuple(cs[:3]), tuple(ks[:3]), tuple(cs[3:]), tuple(ks[3:]), dict.fromkeys(base.etas, 1.0), etas,
                 tuple(cis[:3]), tuple(cis[3:]), gp, ga)


def _largest(candidates: list[float], ok: Callable[[float], str | None]) -> tuple[float, str]:
    """The largest of ``candidates`` (descending) at which ``ok`` returns None, searched every 8th
    value first and then between; and why the value above it failed ("" for the first)."""
    coarse = list(range(0, len(candidates), 8))
    if coarse[-1] != len(candidates) - 1:
        coarse.append(len(candidates) - 1)
    why, prev = "", None
    for j in coarse:
        reason = ok(candidates[j])
        if reason is None:
            lo = prev + 1 if prev is not None else j
            for i in range(lo, j):
                r = ok(candidates[i])
                if r is None:
                    return candidates[i], why
                why = r
            return candidates[j], why
        why, prev = reason, j
    raise DesignError(why)


def crossover_max(rates: Rates) -> float:
    """rad/s: the highest crossover a loop may have, a tenth of the sampling frequency of the
    slowest loop that closes it (AFSMC's adaptation; the laws share the attitude gains): the rule of
    thumb of sampled control (Franklin, Powell and Workman, Digital Control of Dynamic Systems, 11.3:
    sample at 10 to 20 times the closed loop's bandwidth) under which the continuous model with a
    half-period delay per hold holds."""
    return 2.0 * math.pi * min(rates.control_hz, rates.approximation_hz, rates.adaptation_hz) / CROSSOVER_SAMPLES


def _attitude_search(model: LoopModel, laws: Sequence[str], start: Gains, ch: str) -> tuple[float, str]:
    top = crossover_max(model.rates)

    def ok(lam):
        g = _search_gains(start, ch, lam)
        for law, m in channel_margins(model, g, laws, ch):
            why = m.failure()
            if why:
                return f"{law} {why} at lambda {lam:g}"
            if m.crossover > top:
                return f"{law} crossover {m.crossover:.3g} rad/s > {top:.3g} (a tenth of the adaptation's sampling) at lambda {lam:g}"
        return None

    try:
        return _largest(grid2(model.rates.control_hz, LAMBDA_MIN), ok)
    except DesignError as exc:
        raise DesignError(f"the {ch} loop meets phase margin >= {PHASE_MARGIN_MIN_DEG:g} deg and gain margin >= {GAIN_MARGIN_MIN:g} "
                          f"at no c = k down to {LAMBDA_MIN:g} 1/s (last: {exc})") from None


def with_position(gains: Gains, axes: tuple[str, ...], c: float, c0: tuple, k0: tuple, etas: Mapping[str, Sequence[float]]) -> Gains:
    """The written values (:func:`final_gains`) with the position ``axes`` at the candidate ``c``
    of the first one: each axis's c in the base's proportion to it, its k in the base's
    proportion to its c (the base's own values at the base's c), both on the two-digit grid."""
    cp, kp = list(gains.c_position), list(gains.k_position)
    i0 = CHANNELS.index(axes[0])
    for ax in axes:
        i = CHANNELS.index(ax)
        if math.isclose(c, c0[i0]):
            cp[i], kp[i] = c0[i], k0[i]
        else:
            cp[i] = c if i == i0 else floor2(c * c0[i] / c0[i0])
            kp[i] = floor2(cp[i] * k0[i] / c0[i])
    return final_gains(cp, kp, gains.c_attitude, gains.k_attitude, etas)


def _position_search(model: LoopModel, laws: Sequence[str], start: Gains, axes: tuple[str, ...], c0: tuple, k0: tuple,
                     etas: Mapping[str, Sequence[float]], separation: bool) -> tuple[Gains, str]:
    """The largest position candidate (rule 2) for ``axes``, evaluated at the values it writes."""
    i0 = CHANNELS.index(axes[0])

    def ok(c):
        g = with_position(start, axes, c, c0, k0, etas)
        tilt_low = evaluate_partial(model, g, laws) if separation else None
        for ax in axes:
            rows = channel_margins(model, g, laws, ax)
            for law, m in rows:
                why = m.failure()
                if why:
                    return f"{law} {ax} {why} at c {c:g}"
            if tilt_low is not None:
                high = max(m.crossover for _, m in rows)
                if tilt_low / high < SEPARATION_MIN:
                    return f"{ax} separation {tilt_low / high:.2f} < {SEPARATION_MIN:g} at c {c:g}"
        return None

    cands = grid2(c0[i0], c0[i0] * POSITION_SCALE_MIN)
    if not math.isclose(cands[0], c0[i0]):
        cands = [c0[i0]] + cands
    try:
        c, why = _largest(cands, ok)
    except DesignError as exc:
        raise DesignError(f"the {'/'.join(axes)} loop meets its margins{' and separation' if separation else ''} at no c down to "
                          f"{POSITION_SCALE_MIN:g} x the base's {c0[i0]:g} 1/s (last: {exc})") from None
    return with_position(start, axes, c, c0, k0, etas), why


def _etas(base: ControllerConfig, laws: Sequence[str], etas: Mapping[str, Sequence[float]] | None) -> dict[str, tuple[float, ...]]:
    out = {}
    for law in laws:
        if etas is not None and law in etas:
            out[law] = tuple(float(v) for v in etas[law])
        else:
            sec = base.sections[law]
            out[law] = tuple(float(v) for v in np.concatenate([sec.eta_position, sec.eta_attitude]))
        if len(out[law]) != 6:
            raise DesignError(f"{law}: expected 6 switching gains (x, y, z, phi, theta, psi), got {len(out[law])}")
    return out


def final_gains(c_pos, k_pos, c_att, k_att, etas: Mapping[str, Sequence[float]]) -> Gains:
    """The written values from the loop gains by rules 3-5 (module doc), etas as given."""
    ks = np.concatenate([k_pos, k_att])
    phi = {law: ceil2(float(np.max(np.asarray(e) / (BALANCE * ks)))) for law, e in etas.items()}
    return Gains(tuple(c_pos), tuple(k_pos), tuple(c_att), tuple(k_att), phi, {law: tuple(e) for law, e in etas.items()},
                 tuple(exact(c * c / 4.0) for c in c_pos), tuple(exact(c * c / 4.0) for c in c_att),
                 exact(min(k_pos) ** 2 / 4.0), exact(min(k_att) ** 2 / 4.0))


def design_loops(actuators: Actuators, rates: Rates, base: ControllerConfig, compensation: bool = False,
                 laws: Sequence[str] = SLIDING_LAWS, etas: Mapping[str, Sequence[float]] | None = None,
                 eta_rule: Mapping[str, str] | None = None, tc_fraction: float = TC_FRACTION,
                 params: HeliParams = NOMINAL) -> LoopDesign:
    """Design the sliding laws' loops for ``actuators`` at ``rates`` (module doc, rules 1-6).

    Parameters
    ----------
    actuators : Actuators
        The flight's actuator profile (:class:`heli_common.scenario.Actuators`).
    rates : Rates
        The flight's loop rates (control, approximation, adaptation; Hz).
    base : ControllerConfig
        The base parameter file: its position gains (rule 2), ``shared.filter_omega`` and, unless
        ``etas`` gives them, every law's switching gains.
    compensation : bool
        Model the delay predictor and the inverter's lead (module doc).
    laws : sequence of str
        The laws whose loops must hold the margins; the shared gains serve every one of them.
    etas : mapping law -> 6 floats, optional
        Switching gains ``[x, y, z, phi, theta, psi]`` (m/s^2, rad/s^2) replacing the base's.
    eta_rule : mapping law -> str, optional
        Where each law's etas come from, for the written file (default: the base file's).
    tc_fraction : float
        ``lead.tc_fraction`` of the compensation.
    params : HeliParams
        The plant the model is linearised on (Table 2, nominal).

    Returns
    -------
    LoopDesign
        Gains and their report. Raises :class:`DesignError` (one line) when a loop's margins or the
        separation cannot be met.
    """
    laws = tuple(laws)
    for law in laws:
        if law not in SLIDING_LAWS:
            raise DesignError(f"{law}: the design sets the sliding laws' loops ({', '.join(SLIDING_LAWS)}); {law} has none")
    model = LoopModel(actuators, rates, compensation, tc_fraction, float(base.filter_omega), params)
    etas_d = _etas(base, laws, etas)
    c0, k0 = tuple(float(v) for v in base.c_position), tuple(float(v) for v in base.k_position)
    # Rule 1 on the search's values (eta / phi at its bound BALANCE k, each angle's own adaptation gain).
    search = _search_gains(final_gains(c0, k0, (1.0,) * 3, (1.0,) * 3, etas_d), "x", c0[0], (c0[0], k0[0]))
    limited: dict[str, str] = {}
    lams = {}
    for ch in ATTITUDE:
        lams[ch], limited[ch] = _attitude_search(model, laws, search, ch)
        search = _search_gains(search, ch, lams[ch])
    for _ in range(len(grid2(rates.control_hz, LAMBDA_MIN))):
        # Rule 2 on the values written, then every loop evaluated at them.
        att = tuple(lams[ch] for ch in ATTITUDE)
        gains = final_gains(c0, k0, att, att, etas_d)
        gains, limited["x"] = _position_search(model, laws, gains, ("x", "y"), c0, k0, etas_d, True)
        gains, limited["z"] = _position_search(model, laws, gains, ("z",), c0, k0, etas_d, False)
        limited["y"] = limited["x"]
        report = evaluate(model, gains, laws, tuple(float(v) for v in base.disturbance_bound))
        # Where the written values (one adaptation gain for the three angles, eta / phi as written)
        # lose an attitude margin, that angle steps one grid value down and the position loop follows.
        worse = [ch for ch in ATTITUDE if report[ch].failure()]
        if not worse:
            break
        for ch in worse:
            lower = [v for v in grid2(lams[ch], LAMBDA_MIN) if v < lams[ch]]
            if not lower:
                raise DesignError(f"at the written values {report[ch].failure()}")
            limited[ch] = f"the written values' margins at lambda {lams[ch]:g} ({report[ch].failure()})"
            lams[ch] = lower[0]
    report = {ch: _with_limit(r, limited[ch], ch, model) for ch, r in report.items()}
    bad = [r.failure() for r in report.values() if r.failure()]
    if bad:
        raise DesignError("at the written values " + "; ".join(bad))
    rule = {law: (eta_rule or {}).get(law, CONFIGURED) for law in laws}
    return LoopDesign(model, laws, gains, report, rule)


def evaluate_partial(model: LoopModel, gains: Gains, laws: Sequence[str]) -> float:
    """The attitude loop's lowest crossover on roll and pitch (every law and operating point), rad/s."""
    return min(m.crossover for ch in TILT_OF.values() for _, m in channel_margins(model, gains, laws, ch))


def _with_limit(r: ChannelReport, why: str, ch: str, model: LoopModel) -> ChannelReport:
    if ch in POSITION and not why:
        text = "the base file's"
    elif ch in ATTITUDE and not why:
        text = f"the grid's top, control_hz {model.rates.control_hz}"
    else:
        text = "next step up: " + why
    return replace(r, limited_by=text)


# -- the parameter file ------------------------------------------------------------------------

def writes_compensation(design: LoopDesign) -> bool:
    """Whether the file carries the compensation's parameters: it is modelled and the actuators have dynamics."""
    return design.model.compensation and design.model.actuators.profile != "ideal"


def controller_values(design: LoopDesign, laws: Sequence[str] | None = None) -> dict[str, object]:
    """The controller node's flat parameters the design writes for ``laws`` (default the design's), in the file's order."""
    g = design.gains
    lst = lambda v: [float(x) for x in v]  # noqa: E731
    out: dict[str, object] = {"shared.c_position": lst(g.c_position), "shared.k_position": lst(g.k_position),
                              "shared.c_attitude": lst(g.c_attitude), "shared.k_attitude": lst(g.k_attitude),
                              "shared.filter_omega": float(design.model.filter_omega)}
    for law in design.laws if laws is None else laws:
        out[f"{law}.eta_position"] = lst(g.etas[law][:3])
        out[f"{law}.eta_attitude"] = lst(g.etas[law][3:])
        out[f"{law}.boundary_layer"] = g.boundary_layer[law]
        if law == "ismc":
            out["ismc.c_i_position"] = lst(g.c_i_position)
            out["ismc.c_i_attitude"] = lst(g.c_i_attitude)
        if law == "afsmc":
            out["afsmc.gain_position"] = g.gain_position
            out["afsmc.gain_attitude"] = g.gain_attitude
            if design.model.actuators.profile != "ideal":
                out["afsmc.freeze_outside_domain"] = True
    if writes_compensation(design):
        out["compensation.delay_s"] = float(design.model.actuators.delay_s)
        out["compensation.flapping_tau_s"] = float(design.model.actuators.flapping_tau_s)
    return out


def inverter_values(design: LoopDesign) -> dict[str, object]:
    """The inverter node's flat parameters the design writes (empty without compensation)."""
    if not writes_compensation(design):
        return {}
    a = design.model.actuators
    out: dict[str, object] = {"lead.enabled": True, "lead.tau_s": [float(t) for t in a.tau_s],
                              "lead.rate_limit": [float(r) if math.isfinite(r) else 0.0 for r in a.rate_limit],
                              "lead.flapping_tau_s": float(a.flapping_tau_s), "lead.tc_fraction": float(design.model.tc_fraction)}
    for name, (lo, hi) in zip(ACTUATOR_ORDER, a.range):
        if math.isfinite(lo) and math.isfinite(hi):
            out[f"limits.{name}"] = [float(lo), float(hi)]
    return out


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else str(v)


def _g(x: float, digits: int = 3) -> str:
    return "inf" if math.isinf(x) else f"{x:.{digits}g}"


def _db(factor: float) -> str:
    return "inf" if math.isinf(factor) else f"{20 * math.log10(factor):.1f} dB"


def loop_line(r: ChannelReport) -> str:
    """One channel's report as the file's comments and the CLI's table give it."""
    sep = f", separation {_g(r.separation)}" if r.separation is not None else ""
    if r.static_error_m is not None:
        sep += f", static error to D {_g(r.static_error_m)} m"
    return (f"crossover {_g(r.crossover_min)}-{_g(r.crossover_max)} rad/s, phase margin {r.phase_margin_deg:.1f} deg ({r.phase_margin_law}), "
            f"gain margin {_g(r.gain_margin)} = {_db(r.gain_margin)} ({r.gain_margin_law}){sep}")


def _model_lines(design: LoopDesign) -> list[str]:
    m, a = design.model, design.model.actuators
    fa = flap_authority(m.params)
    lines = [f"  hold: half a control period, {1e3 * m.hold_s:g} ms at {m.rates.control_hz} Hz, on every channel;"]
    if a.profile == "ideal":
        lines.append("  ideal actuators: nothing else (the hold alone limits the attitude loop).")
        return lines
    comp = ("compensation on: the predictor removes the delay, a lead (1 + s tau) / (1 + s f tau) with f = "
            f"{_g(m.tc_fraction)} sits on every servo lag and the flapping lag" if m.compensation else "compensation off")
    lines += [f"  delay {_g(a.delay_s)} s{' (removed by the predictor)' if m.compensation else ''}; servo lags "
              + ", ".join(f"{n} {_g(t)} s" for n, t in zip(ACTUATOR_ORDER, a.tau_s)) + ";",
              f"  flapping tau_f {_g(a.flapping_tau_s)} s with the rotor's rate damping: a = {_g(fa['phi'], 4)} (roll), "
              f"{_g(fa['theta'], 4)} (pitch) 1/s^2 of flap authority at hover, a tau_f = {_g(fa['phi'] * a.flapping_tau_s)}, "
              f"{_g(fa['theta'] * a.flapping_tau_s)} 1/s;" if a.flapping_tau_s > 0 else "  no flapping lag;",
              f"  {comp}."]
    return lines


def parameter_file(design: LoopDesign, made_by: str, laws: Sequence[str] | None = None) -> str:
    """The ROS parameter file of ``design``: a header saying what it is, how it was made and the
    model, then every value with its rule beside it and each loop's computed margins above its gains.

    ``made_by`` is the command line that writes it; ``laws`` the law sections written (default
    the design's; the shared gains serve every law the design held to its margins). The compensation's keys
    (:data:`COMPENSATION_KEYS`) are written when the design models compensation on actuators with
    dynamics (:func:`writes_compensation`)."""
    a, m, g, rep = design.model.actuators, design.model, design.gains, design.report
    laws = tuple(design.laws if laws is None else laws)
    head = [f"# heli-afsmc: the smooth sliding laws ({', '.join(law.upper() for law in laws)}) designed for the `{a.profile}` "
            "actuator profile",
            f"# (scenario key `actuators: {{profile: {a.profile}}}`, heli_common/scenario.py), written by",
            f"#   {made_by}",
            "# (heli_afsmc/analysis/loop_design.py). A test checks that this file is what that command writes: change the",
            "# rules or the base file, then run the command again; do not edit the numbers.",
            "# Use it as `--params` with that scenario: parameters not set here keep the defaults of config/heli_afsmc.yaml.",
            "# The cascaded PID (section pid) has no sliding loop and reads nothing set here.",
            "#",
            "# The model (loop_design's doc): per channel the achieved over the commanded acceleration G(s):",
            *("#" + line for line in _model_lines(design)),
            "# Inside its boundary layer a law is linear, v = c e' + K S with K = k + eta / phi (ISMC adds c_i int(e),",
            "# AFSMC's adaptation is an integral gain on S), and its open loop is L = G C / s^2. The position loop's G is the",
            "# command filter, the closed attitude loop and the thrust tilting with the tip-path plane (x, y), or the",
            "# collective's path (z). Required of every loop of every law at every operating point (K from k, the switching",
            "# term saturated, to k + eta / phi; AFSMC's integral from 0 to 1/rho): closed-loop stable (Nyquist), phase margin",
            f"# >= {PHASE_MARGIN_MIN_DEG:g} deg, gain margin >= {GAIN_MARGIN_MIN:g} (6 dB); on x and y the crossover at most 1/{SEPARATION_MIN:g} "
            "of the attitude loop's lowest",
            "# (roll, pitch). Above each gain: per channel the crossover range over every law and operating point, the",
            "# smallest margins (and the law that has them), and what stops the gain one grid step higher.",
            ""]
    lines = head + ["heli_controller_node:", "  ros__parameters:", "    shared:"]
    lines += [f"      # {ch}: {loop_line(rep[ch])}; {rep[ch].limited_by}" for ch in POSITION]
    base_ratio = ", ".join(f"{_g(k / c)}" for c, k in zip(g.c_position, g.k_position))
    lines += [f"      c_position: {_fmt(list(g.c_position))}   # 1/s, rule 2: the base's c, scaled down only as far as the margins and the separation need",
              f"      k_position: {_fmt(list(g.k_position))}   # 1/s, rule 2: k in the base's proportion to c (k / c = {base_ratio})"]
    lines += [f"      # {ch}: {loop_line(rep[ch])}; {rep[ch].limited_by}" for ch in ATTITUDE]
    lines += [f"      c_attitude: {_fmt(list(g.c_attitude))}   # 1/s, rule 1: c = k = lambda, the largest on the two-digit grid that keeps the margins",
              f"      k_attitude: {_fmt(list(g.k_attitude))}   # 1/s, rule 1",
              f"      filter_omega: {_fmt(float(m.filter_omega))}   # rad/s, the base's; the position loop's model counts the filter"]
    ks = g.k_position + g.k_attitude
    balance = "k" if BALANCE == 1.0 else f"({BALANCE:g} k)"
    for law in laws:
        e = g.etas[law]
        phi = g.boundary_layer[law]
        worst = int(np.argmax(np.asarray(e) / np.asarray(ks)))
        lines += [f"    {law}:",
                  f"      eta_position: {_fmt(list(e[:3]))}   # m/s^2, rule 6: {design.eta_rule[law]}",
                  f"      eta_attitude: {_fmt(list(e[3:]))}   # rad/s^2, rule 6: {design.eta_rule[law]}",
                  f"      boundary_layer: {_fmt(phi)}   # rule 3: max eta / {balance} over the channels, {CHANNELS[worst]}'s "
                  f"{_g(e[worst])} / {_g(ks[worst])}, rounded up; eta / phi = " + ", ".join(_g(v / phi) for v in e) + " 1/s on x, y, z, phi, theta, psi"]
        if law == "ismc":
            lines += [f"      c_i_position: {_fmt(list(g.c_i_position))}   # 1/s^2, rule 5: c^2 / 4 on c_position",
                      f"      c_i_attitude: {_fmt(list(g.c_i_attitude))}   # 1/s^2, rule 5: c^2 / 4 on c_attitude"]
        if law == "afsmc":
            lines += [f"      gain_position: {_fmt(g.gain_position)}   # 1/rho, rule 4: k^2 / 4 on the smallest k_position, {_g(min(g.k_position))}",
                      f"      gain_attitude: {_fmt(g.gain_attitude)}   # 1/rho, rule 4: k^2 / 4 on the smallest k_attitude, {_g(min(g.k_attitude))}"]
            if a.profile != "ideal":
                lines.append("      freeze_outside_domain: true   # rule 4: the windup guard, for actuators that cannot follow every command")
    if writes_compensation(design):
        lines += ["    compensation:",
                  f"      delay_s: {_fmt(float(a.delay_s))}   # s, the profile's transport delay, predicted away",
                  f"      flapping_tau_s: {_fmt(float(a.flapping_tau_s))}   # s, the profile's flapping lag, whose rate damping the command adds back"]
        inv = inverter_values(design)
        lines += ["", "heli_inverter_node:", "  ros__parameters:", "    lead:",
                  "      enabled: true   # the lead on every servo's command (the model above counts it)",
                  f"      tau_s: {_fmt(inv['lead.tau_s'])}   # s, the profile's servo lags [theta_m, theta_t, a_s, b_s]",
                  f"      rate_limit: {_fmt(inv['lead.rate_limit'])}   # model units/s, the profile's slew limits (0: none)",
                  f"      flapping_tau_s: {_fmt(inv['lead.flapping_tau_s'])}   # s, the profile's flapping lag",
                  f"      tc_fraction: {_fmt(inv['lead.tc_fraction'])}   # the lead's time constant over each lag it cancels"]
        lim = [k for k in inv if k.startswith("limits.")]
        if lim:
            lines.append("    limits:")
            lines += [f"      {k.split('.', 1)[1]}: {_fmt(inv[k])}   # the profile's range: the lead's output is clamped where the servo clamps"
                      for k in lim]
    return "\n".join(lines) + "\n"


def design_table(design: LoopDesign) -> str:
    """The loops as ``heli-afsmc design`` prints them: per channel c, k, crossover range, margins, separation."""
    rows = [f"{'channel':7s} {'c':>7s} {'k':>7s}  {'crossover rad/s':>17s}  {'PM deg':>7s} {'(law)':7s} {'GM':>12s} {'(law)':7s} "
            f"{'separation':>10s} {'e_D m':>7s}  limited by"]
    for ch in ATTITUDE + POSITION:
        r = design.report[ch]
        rows.append(f"{ch:7s} {_g(r.c):>7s} {_g(r.k):>7s}  {_g(r.crossover_min) + '-' + _g(r.crossover_max):>17s}  "
                    f"{r.phase_margin_deg:7.1f} {r.phase_margin_law:7s} {_g(r.gain_margin) + ' ' + _db(r.gain_margin).join('()'):>12s} "
                    f"{r.gain_margin_law:7s} {(_g(r.separation) if r.separation is not None else '-'):>10s} "
                    f"{(_g(r.static_error_m) if r.static_error_m is not None else '-'):>7s}  {r.limited_by}")
    layers = ", ".join(f"{law} phi {_g(design.gains.boundary_layer[law])}" for law in design.laws)
    rows.append("e_D: the static error to a constant D (shared.disturbance_bound) inside the layer, the worst law's, before any integral acts")
    rows.append(f"boundary layers: {layers}; AFSMC 1/rho position {_g(design.gains.gain_position)}, attitude "
                f"{_g(design.gains.gain_attitude)}" if "afsmc" in design.laws else f"boundary layers: {layers}")
    return "\n".join(rows)
