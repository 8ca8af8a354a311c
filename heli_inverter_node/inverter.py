"""The Dynamic Inverter of Lemma 2.1 / Fig. 4, the actuator limits, and the forward map.

Virtual control ``U = [Tm, Q1, Q2, Q3]`` (N, N m, body frame) and actual control
``Ua = [theta_m, theta_t, a_s, b_s]`` (rad) are related through the simplified model
(2.10)-(2.16)::

    Tm  = Cm1 theta_m + Cm3 theta_m^3              (2.15)
    Qm  = Cqm |Tm|^1.5 + Dqm                       (2.16)
    Tt  = Ct1 theta_t + Ct3 theta_t^3              (2.15)
    Q   = QA(Tm, Qm) [Tt, a_s, b_s]^T + QB(Tm, Qm) (2.11)-(2.14)

The inverse solves the cubic for theta_m, evaluates Qm, solves the 3x3 system for
``tau = [Tt, a_s, b_s]`` by Cramer's rule (det QA > 0 over the whole thrust range, tested) and
solves the tail-rotor cubic for theta_t. :func:`invert_clamp` (compiled) is the one
implementation; the inverter node and the offline engine both run it through :class:`Inverter`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from heli_common.params import NOMINAL, HeliParams
from heli_common.rotor import pitch_of_thrust, rotor_thrust, rotor_torque
from heli_common.signals import ACTUATOR_NAMES
from heli_inverter_node.lead import STATE_SIZE as LEAD_STATE_SIZE
from heli_inverter_node.lead import LeadConfig, lead_into, pack_lead

REFUSED = -1
"""What :func:`invert_clamp` returns for a non-finite U or a singular QA (:class:`Inverter` says which)."""


class InverterError(ValueError):
    """Raised when the inverter is given input it cannot map to a finite actuator command."""


@dataclass(frozen=True)
class ActuatorLimits:
    """Bounds on Ua, rad: commands beyond them are clamped, flagged and counted.

    The defaults only stop garbage: they are far outside any servo's travel (theta_t's +-10 rad
    is more than a turn and a half). What the paper's flights command is reported, not hidden."""

    theta_m: tuple[float, float] = (-1.0, 2.0)
    theta_t: tuple[float, float] = (-10.0, 10.0)
    a_s: tuple[float, float] = (-1.5, 1.5)
    b_s: tuple[float, float] = (-1.5, 1.5)

    def __post_init__(self) -> None:
        for name in ACTUATOR_NAMES:
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"limits.{name}: need finite [min, max] with min < max, got {[lo, hi]!r}")

    def packed(self) -> np.ndarray:
        """Rows (4, 2) ``[min, max]`` in the order of ``ACTUATOR_NAMES``."""
        return np.array([getattr(self, n) for n in ACTUATOR_NAMES], dtype=float)


NO_LIMITS = np.array([[-math.inf, math.inf]] * 4)


def pack(p: HeliParams) -> np.ndarray:
    """The model parameters the inverter reads, in :func:`invert_clamp`'s order."""
    return np.array([p.Cm1, p.Cm3, p.Ct1, p.Ct3, p.Cqm, p.Dqm, p.ht, p.hm, p.lm, p.lt, p.Lb, p.Ma])


@njit(cache=True)
def invert_clamp(u, p, limits, ua):
    """``ua`` (4,) <- clamp(invert(``u`` (4,))) with ``limits`` (4, 2). Returns the bit mask of the
    clamped actuators (bit i for ``ACTUATOR_NAMES[i]``), or REFUSED (``ua`` untouched)."""
    tm, q1, q2, q3 = u[0], u[1], u[2], u[3]
    if not (math.isfinite(tm) and math.isfinite(q1) and math.isfinite(q2) and math.isfinite(q3)):
        return REFUSED
    cm1, cm3, ct1, ct3, cqm, dqm, ht, hm, lm, lt, lb, ma = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11]
    th_m = pitch_of_thrust(cm1, cm3, tm)
    qm = rotor_torque(cqm, dqm, tm)
    # tau = QA^-1 (Q - QB), QA and QB of eqs (2.13)-(2.14), by Cramer's rule.
    a00, a01, a02 = ht, qm, tm * hm + lb
    a10, a11, a12 = 0.0, tm * hm + ma, -qm
    a20, a21, a22 = -lt, 0.0, -tm * lm
    r0, r1, r2 = q1, q2 - tm * lm, q3 - qm
    det = a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)
    if not abs(det) > 1e-9:
        return REFUSED
    tt = (r0 * (a11 * a22 - a12 * a21) - a01 * (r1 * a22 - a12 * r2) + a02 * (r1 * a21 - a11 * r2)) / det
    a_s = (a00 * (r1 * a22 - a12 * r2) - r0 * (a10 * a22 - a12 * a20) + a02 * (a10 * r2 - r1 * a20)) / det
    b_s = (a00 * (a11 * r2 - r1 * a21) - a01 * (a10 * r2 - r1 * a20) + r0 * (a10 * a21 - a11 * a20)) / det
    th_t = pitch_of_thrust(ct1, ct3, tt)
    if not (math.isfinite(th_m) and math.isfinite(th_t) and math.isfinite(a_s) and math.isfinite(b_s)):
        return REFUSED
    clamped = 0
    values = (th_m, th_t, a_s, b_s)
    for i in range(4):
        v = values[i]
        c = min(max(v, limits[i, 0]), limits[i, 1])
        if c != v:
            clamped |= 1 << i
        ua[i] = c
    return clamped


def clamped_names(mask: int) -> tuple[str, ...]:
    """The actuator names of an :func:`invert_clamp` bit mask."""
    return tuple(n for i, n in enumerate(ACTUATOR_NAMES) if mask >> i & 1)


class ClampTally:
    """How often each actuator was clamped, and over which span of sim time: the inverter node's
    one summary line per actuator (:meth:`lines`), where a line per clamp would repeat itself at
    500 Hz for as long as a command stays beyond its limit."""

    def __init__(self) -> None:
        self.commands = 0
        self.count = [0] * len(ACTUATOR_NAMES)
        self.first_ns: list[int | None] = [None] * len(ACTUATOR_NAMES)
        self.last_ns: list[int | None] = [None] * len(ACTUATOR_NAMES)

    def add(self, mask: int, stamp_ns: int) -> None:
        """Count one command with :func:`invert_clamp`'s ``mask``, stamped ``stamp_ns`` (sim time, ns)."""
        self.commands += 1
        i = 0
        while mask:
            if mask & 1:
                self.count[i] += 1
                if self.first_ns[i] is None:
                    self.first_ns[i] = stamp_ns
                self.last_ns[i] = stamp_ns
            mask >>= 1
            i += 1

    def lines(self, limits: ActuatorLimits | None) -> list[str]:
        """One line per actuator that was clamped at least once (none for the others)."""
        out = []
        for i, name in enumerate(ACTUATOR_NAMES):
            if self.count[i]:
                bounds = "" if limits is None else f" {list(getattr(limits, name))} rad"
                out.append(f"actuator {name} clamped to its limits{bounds} on {self.count[i]} of {self.commands} commands, "
                           f"from t = {self.first_ns[i] / 1e9:.3f} s to {self.last_ns[i] / 1e9:.3f} s")
        return out


class Inverter:
    """U -> Ua through :func:`invert_clamp` for one set of model parameters and limits.

    Parameters
    ----------
    params : HeliParams
        The model inverted (always the nominal Table 2 in the graph).
    limits : ActuatorLimits or None
        The clamp; None inverts without one.
    lead : LeadConfig or None
        The lead through the modelled servo and flapping lags (:mod:`heli_inverter_node.lead`),
        clamped to ``limits``; None or disabled: the command is the inverse itself.
    """

    def __init__(self, params: HeliParams = NOMINAL, limits: ActuatorLimits | None = None, lead: LeadConfig | None = None) -> None:
        self.params = params
        self._packed = pack(params)
        self.limits = limits
        self._limits = NO_LIMITS if limits is None else limits.packed()
        self.lead = lead if lead is not None and lead.enabled else None
        self._lead = pack_lead(self.lead, self._limits)
        self.lead_state = np.zeros(LEAD_STATE_SIZE)
        self._last_ns: int | None = None
        self.ua = np.empty(4)
        self(np.array([params.m * params.g, 0.0, 0.0, 0.0]))  # load the compiled code now, not at the first command
        lead_into(self._lead, self.lead_state.copy(), self.ua.copy(), 0.0)

    def into(self, u: np.ndarray, ua: np.ndarray) -> int:
        """The fast path: ``ua`` (4,) <- Ua for ``u`` (4,) float array; the clamped bit mask, or REFUSED (``ua`` untouched)."""
        return invert_clamp(u, self._packed, self._limits, ua)

    def kernel_arguments(self) -> tuple[np.ndarray, np.ndarray]:
        """:func:`invert_clamp`'s ``p`` (the packed model) and ``limits`` (4, 2): for a compiled caller."""
        return self._packed, self._limits

    def lead_arguments(self) -> tuple[np.ndarray, np.ndarray]:
        """:func:`heli_inverter_node.lead.lead_into`'s ``p`` and ``s`` (updated in place): for a compiled caller."""
        return self._lead, self.lead_state

    def carry_lead(self, other: Inverter) -> None:
        """Take ``other``'s lead model (the same actuators under new limits)."""
        self.lead_state[:] = other.lead_state
        self._last_ns = other._last_ns

    def command(self, u, stamp_ns: int) -> tuple[np.ndarray, int]:
        """The node's path: :meth:`__call__`, then the lead (if any) with the time since the last
        command's stamp (stamps in ns of sim time; the first command starts the model).

        Raises
        ------
        InverterError
            As :meth:`__call__` (the lead's model is left as it was)."""
        ua, mask = self(u)
        if self.lead is not None:
            dt = 0.0 if self._last_ns is None else max(0, stamp_ns - self._last_ns) / 1e9
            mask |= lead_into(self._lead, self.lead_state, ua, dt)
            self._last_ns = stamp_ns
        return ua, mask

    def __call__(self, u) -> tuple[np.ndarray, int]:
        """``(Ua (4,) rad, clamped bit mask)`` for ``u`` (4,). ``Ua`` is this object's buffer,
        overwritten by the next call.

        Raises
        ------
        InverterError
            If ``u`` has not four finite entries, or QA is singular at this thrust. No NaN is
            ever returned."""
        u = np.asarray(u, dtype=float)
        if u.shape != (4,):
            raise InverterError(f"virtual control must have 4 entries [Tm, Q1, Q2, Q3], got {u.shape}")
        mask = self.into(u, self.ua)
        if mask == REFUSED:
            if not np.all(np.isfinite(u)):
                raise InverterError(f"non-finite virtual control U = {u.tolist()!r}")
            raise InverterError(f"QA is singular at Tm = {u[0]!r}, or the command is not finite there")
        return self.ua, mask


def invert(u: Sequence[float], params: HeliParams = NOMINAL) -> tuple[float, float, float, float]:
    """U -> Ua with no clamp, as a tuple ``(theta_m, theta_t, a_s, b_s)`` in rad (raises :class:`InverterError`)."""
    ua, _ = Inverter(params)(u)
    return tuple(float(v) for v in ua)  # type: ignore[return-value]


def forward(ua: Sequence[float], params: HeliParams = NOMINAL) -> tuple[float, float, float, float]:
    """Ua -> U through the simplified model. Returns ``(Tm, Q1, Q2, Q3)``."""
    p = params
    th_m, th_t, a_s, b_s = (float(v) for v in ua)
    tm = rotor_thrust(p.Cm1, p.Cm3, th_m)
    tt = rotor_thrust(p.Ct1, p.Ct3, th_t)
    qm = rotor_torque(p.Cqm, p.Dqm, tm)
    q1 = p.ht * tt + qm * a_s + (tm * p.hm + p.Lb) * b_s
    q2 = tm * p.lm + (tm * p.hm + p.Ma) * a_s - qm * b_s
    q3 = -p.lt * tt - tm * p.lm * b_s + qm
    return tm, q1, q2, q3


def hover_trim(params: HeliParams = NOMINAL) -> tuple[float, float, float, float]:
    """Ua that holds the simplified model in level hover: ``Tm = m g``, ``Q = 0``."""
    return invert((params.m * params.g, 0.0, 0.0, 0.0), params)
