"""The actuator-aware inverter: a lead through the modelled servo and flapping lags.

The Dynamic Inverter gives the actuator positions ``a*`` (4,) that produce ``U`` at once. Real
servos follow their command with a first-order lag ``tau_s`` (rate limited), and the main
rotor's tip-path plane follows the cyclic servos with the flapping lag ``tau_f``; uncompensated,
the rotor reaches ``a*`` only after ``tau_s + tau_f``. The lead runs a model of that chain on
the inverter's own commands and sends the command that makes the model follow ``a*`` with the
shorter time constants ``tc = f tau`` (``f`` = ``lead.tc_fraction``)::

    x_s* = a_f + (tau_f / tc_f) (a* - a_f)      cyclic (a_s, b_s): the servo position that drives
                                                 the modelled flap a_f to a* with time constant tc_f
    x_s* = a*                                   theta_m, theta_t (no flapping)
    u    = x_s + (tau_s / tc_s) (x_s* - x_s)    the command that drives the modelled servo x_s to
                                                 x_s* with time constant tc_s (tau_s 0: u = x_s*)
    u    <- clamp(u, limits)                    the actuator's range (the inverter's limits)

With ``x_s' = (u - x_s) / tau_s`` this gives ``x_s' = (x_s* - x_s) / tc_s``, and with
``a_f' = (x_s - a_f) / tau_f``, ``a_f' = (a* - a_f) / tc_f`` once the servo has caught up.
At the next command the model first advances over the time ``dt`` the last one was held (the
stamps' difference; 0 for a repeated command, which is answered the same): the servo exactly for
a first-order lag under a held input, ``x_s <- u + (x_s - u) e^(-dt / tau_s)``, its change
limited to ``rate dt``; the flap on the mean of the servo's start and end,
``a_f <- y + (a_f - y) e^(-dt / tau_f)``. The model starts at rest on the first command (the
vehicle starts trimmed: its servos sit near what the controller's first tick commands).

The model runs on the commands as sent: the transport delay shifts when the chain responds, not
how, so the modelled state is the chain's state at the moment this command takes effect (the
controller's predictor, :mod:`heli_controller_node.predictor`, takes the delay). What it leaves:
the flapping's rate coupling (``-q``, ``-p``: the rotor's damping, which needs the body rate
the inverter does not read), the rate and range limits beyond the model's, and the servos'
mismatch to their model. Every figure comes from the configured actuator model (``lead.*``),
none from the plant.

Packed layouts (:func:`pack_lead`):

``params`` (PARAMS_SIZE,)
    ``on (0 or 1), tc_fraction, tau_s (4) s, rate limit (4) /s (0: none), flapping tau s,
    range min (4), range max (4)``.
``state`` (STATE_SIZE,)
    ``started (0 or 1), servo x_s (4), flap a_f, b_f, the last command sent (4)`` (model units,
    rad): the model's state when that command took over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

ON, FRACTION, TAU, RATE, FLAP_TAU, LO, HI = 0, 1, 2, 6, 10, 11, 15
PARAMS_SIZE = 19
STARTED, SERVO, FLAP, SENT = 0, 1, 5, 7
STATE_SIZE = 11


@dataclass(frozen=True)
class LeadConfig:
    """The actuator model the lead compensates (``lead.*`` of the inverter's parameters).

    ``tau_s`` (4,) s and ``rate_limit`` (4,) per second (0: no limit) per actuator
    ``[theta_m, theta_t, a_s, b_s]``; ``flapping_tau_s`` s (0: no flapping lag); the lagged
    chain follows ``a*`` with time constants ``tc_fraction`` times its own."""

    enabled: bool = False
    tau_s: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    rate_limit: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    flapping_tau_s: float = 0.0
    tc_fraction: float = 0.5


def pack_lead(lead: LeadConfig | None, limits: np.ndarray) -> np.ndarray:
    """``params`` (PARAMS_SIZE,) of ``lead`` with the range ``limits`` (4, 2) (None: off)."""
    p = np.zeros(PARAMS_SIZE)
    if lead is None or not lead.enabled:
        return p
    p[ON], p[FRACTION] = 1.0, lead.tc_fraction
    p[TAU:TAU + 4] = lead.tau_s
    p[RATE:RATE + 4] = lead.rate_limit
    p[FLAP_TAU] = lead.flapping_tau_s
    p[LO:LO + 4] = limits[:, 0]
    p[HI:HI + 4] = limits[:, 1]
    return p


@njit(cache=True)
def _advance(p, s, dt):
    """The model ``s`` one held command (its last, ``s[SENT:]``) ``dt`` s further."""
    tf = p[FLAP_TAU]
    for i in range(4):
        c = s[SENT + i]
        tau = p[TAU + i]
        start = s[SERVO + i]
        if tau > 0.0:
            x = c + (start - c) * math.exp(-dt / tau)
            r = p[RATE + i]
            if r > 0.0:
                x = min(max(x, start - r * dt), start + r * dt)
        else:
            x = c
        s[SERVO + i] = x
        if i >= 2 and tf > 0.0:
            y = 0.5 * (start + x) if tau > 0.0 else c
            s[FLAP + i - 2] = y + (s[FLAP + i - 2] - y) * math.exp(-dt / tf)
    if tf == 0.0:
        s[FLAP], s[FLAP + 1] = s[SERVO + 2], s[SERVO + 3]


@njit(cache=True)
def lead_into(p, s, ua, dt):
    """``ua`` (4,) <- the led command for the positions ``ua`` (4,) the inverter computed, after
    the model ``s`` has advanced ``dt`` s (the time since the last command; 0 on a repeat) on the
    last command sent; the bit mask of the actuators the range clamped (0 when the lead is off:
    ``ua`` unchanged)."""
    if p[ON] == 0.0:
        return 0
    if s[STARTED] == 0.0:
        for i in range(4):
            s[SERVO + i] = min(max(ua[i], p[LO + i]), p[HI + i])
        s[FLAP], s[FLAP + 1] = s[SERVO + 2], s[SERVO + 3]
        s[STARTED] = 1.0
    elif dt > 0.0:
        _advance(p, s, dt)
    f = p[FRACTION]
    clamped = 0
    for i in range(4):
        target = ua[i]
        if i >= 2 and p[FLAP_TAU] > 0.0:
            af = s[FLAP + i - 2]
            target = af + (target - af) / f  # x_s* = a_f + (tau_f / tc_f)(a* - a_f), tau_f / tc_f = 1 / f
        x = s[SERVO + i]
        u = x + (target - x) / f if p[TAU + i] > 0.0 else target
        c = min(max(u, p[LO + i]), p[HI + i])
        if c != u:
            clamped |= 1 << i
        ua[i] = c
        s[SENT + i] = c
    return clamped
