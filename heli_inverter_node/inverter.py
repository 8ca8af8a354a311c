"""The Dynamic Inverter of Lemma 2.1 / Fig. 4 and its forward map.

Virtual control ``U = [Tm, Q1, Q2, Q3]`` (N, N m, body frame) and actual control
``Ua = [theta_m, theta_t, a_s, b_s]`` (rad) are related through the simplified model
(2.10)-(2.16)::

    Tm  = Cm1 theta_m + Cm3 theta_m^3              (2.15)
    Qm  = Cqm |Tm|^1.5 + Dqm                       (2.16)
    Tt  = Ct1 theta_t + Ct3 theta_t^3              (2.15)
    Q   = QA(Tm, Qm) [Tt, a_s, b_s]^T + QB(Tm, Qm) (2.11)-(2.14)

The inverse solves the cubic for theta_m, evaluates Qm, solves the 3x3 system for
``tau = [Tt, a_s, b_s]`` and solves the tail-rotor cubic for theta_t.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from heli_common.params import NOMINAL, HeliParams
from heli_common.rotor import rotor_pitch, rotor_thrust, rotor_torque

ACTUATOR_NAMES: tuple[str, ...] = ("theta_m", "theta_t", "a_s", "b_s")
VIRTUAL_NAMES: tuple[str, ...] = ("Tm", "Q1", "Q2", "Q3")


class InverterError(ValueError):
    """Raised when the inverter is given input it cannot map to a finite actuator command."""


def qa_qb(params: HeliParams, tm: float, qm: float) -> tuple[np.ndarray, np.ndarray]:
    """QA (3, 3) of eq (2.13) and QB (3,) of eq (2.14)."""
    p = params
    qa = np.array(
        [
            [p.ht, qm, tm * p.hm + p.Lb],
            [0.0, tm * p.hm + p.Ma, -qm],
            [-p.lt, 0.0, -tm * p.lm],
        ]
    )
    return qa, np.array([0.0, tm * p.lm, qm])


def qa_determinant(params: HeliParams, tm: float) -> float:
    """det QA(Tm, Qm(Tm)) of eq (2.13)."""
    qa, _ = qa_qb(params, tm, rotor_torque(params.Cqm, params.Dqm, tm))
    return _det3(qa)


def _det3(a) -> float:
    return (
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    )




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


def invert(u: Sequence[float], params: HeliParams = NOMINAL) -> tuple[float, float, float, float]:
    """U -> Ua, the Dynamic Inverter. Returns ``(theta_m, theta_t, a_s, b_s)`` in rad.

    Raises
    ------
    InverterError
        If ``u`` has not four finite entries, or QA is singular at this thrust. No NaN is
        ever returned.
    """
    if len(u) != 4:
        raise InverterError(f"virtual control must have 4 entries [Tm, Q1, Q2, Q3], got {len(u)}")
    tm, q1, q2, q3 = (float(v) for v in u)
    if not (math.isfinite(tm) and math.isfinite(q1) and math.isfinite(q2) and math.isfinite(q3)):
        raise InverterError(f"non-finite virtual control U = {[tm, q1, q2, q3]!r}")
    p = params
    th_m = rotor_pitch(p.Cm1, p.Cm3, tm)
    qm = rotor_torque(p.Cqm, p.Dqm, tm)
    # tau = QA^-1 (Q - QB) by Cramer's rule (3x3, well conditioned over the envelope). Written
    # out: each determinant is _det3's expression on QA with column j replaced by the right-hand
    # side, term for term (same operations in the same order, so the same bits as _det3).
    a00, a01, a02 = p.ht, qm, tm * p.hm + p.Lb
    a10, a11, a12 = 0.0, tm * p.hm + p.Ma, -qm
    a20, a21, a22 = -p.lt, 0.0, -tm * p.lm
    r0, r1, r2 = q1, q2 - tm * p.lm, q3 - qm
    det = a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)
    if not abs(det) > 1e-9:
        raise InverterError(f"QA is singular at Tm = {tm!r} (det = {det!r})")
    tt = (r0 * (a11 * a22 - a12 * a21) - a01 * (r1 * a22 - a12 * r2) + a02 * (r1 * a21 - a11 * r2)) / det
    a_s = (a00 * (r1 * a22 - a12 * r2) - r0 * (a10 * a22 - a12 * a20) + a02 * (a10 * r2 - r1 * a20)) / det
    b_s = (a00 * (a11 * r2 - r1 * a21) - a01 * (a10 * r2 - r1 * a20) + r0 * (a10 * a21 - a11 * a20)) / det
    th_t = rotor_pitch(p.Ct1, p.Ct3, tt)
    out = (th_m, th_t, a_s, b_s)
    if not all(math.isfinite(v) for v in out):  # pragma: no cover - guarded by the checks above
        raise InverterError(f"inverter produced a non-finite command {out!r} from U = {u!r}")
    return out


def hover_trim(params: HeliParams = NOMINAL) -> tuple[float, float, float, float]:
    """Ua that holds the simplified model in level hover: ``Tm = m g``, ``Q = 0``."""
    return invert((params.m * params.g, 0.0, 0.0, 0.0), params)


@dataclass(frozen=True)
class ActuatorLimits:
    """Bounds on Ua (rad). The defaults are wide enough that the paper's flights, SMC and AFSMC,
    nominal and with +-20 % parameters, never reach them (tested); they exist to stop garbage."""

    theta_m: tuple[float, float] = (-1.0, 2.0)
    theta_t: tuple[float, float] = (-10.0, 10.0)
    a_s: tuple[float, float] = (-1.5, 1.5)
    b_s: tuple[float, float] = (-1.5, 1.5)

    def __post_init__(self) -> None:
        for name in ACTUATOR_NAMES:
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"limits.{name}: need finite [min, max] with min < max, got {[lo, hi]!r}")

    def clamp(self, ua: Sequence[float]) -> tuple[tuple[float, float, float, float], tuple[str, ...]]:
        """``ua`` clamped into the limits, and the names of the actuators that were clamped."""
        out = []
        hit = []
        for name, v in zip(ACTUATOR_NAMES, ua):
            lo, hi = getattr(self, name)
            c = min(max(v, lo), hi)
            if c != v:
                hit.append(name)
            out.append(c)
        return tuple(out), tuple(hit)  # type: ignore[return-value]
