"""Table 2 of the paper: the helicopter's physical and aerodynamic parameters.

All values are SI: kg, kg m^2, m, and the rotor coefficients of eqs (2.15)-(2.16) in the
units that make ``T = C1 theta + C3 theta**3`` a force in N for a pitch in rad and
``Q = Cq |T|**1.5 + Dq`` a torque in N m.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

GRAVITY = 9.81
"""Gravitational acceleration g of Table 2, m/s^2."""


@dataclass(frozen=True)
class HeliParams:
    """Model-scaled helicopter parameters (Table 2).

    Attributes
    ----------
    m : float
        Gross mass, kg.
    Ixx, Iyy, Izz, Ixz : float
        Inertia matrix entries about the body axes (eq 2.6), kg m^2.
    hm, lm : float
        Vertical and horizontal distance main rotor hub -> centre of gravity, m.
    ht, lt : float
        Vertical and horizontal distance tail rotor hub -> centre of gravity, m.
    Cm1, Cm3, Ct1, Ct3 : float
        Rotor thrust coefficients (eq 2.15), N/rad and N/rad^3.
    Cqm, Dqm, Cqt, Dqt : float
        Rotor torque coefficients (eq 2.16).
    Ma, Lb : float
        Main rotor longitudinal and lateral stiffness, N m/rad.
    g : float
        Gravitational acceleration, m/s^2 (not scalable).
    """

    m: float = 8.75
    Ixx: float = 0.19
    Iyy: float = 0.34
    Izz: float = 0.3
    Ixz: float = 0.05
    hm: float = 0.29
    lm: float = 0.015
    ht: float = 0.12
    lt: float = 0.87
    Cm1: float = 6.46
    Cm3: float = 100.38
    Ct1: float = 0.18
    Ct3: float = 0.15
    Cqm: float = 0.004
    Dqm: float = 0.63
    Cqt: float = 0.005
    Dqt: float = 0.008
    Ma: float = 25.23
    Lb: float = 25.23
    g: float = GRAVITY

    def inertia_is_positive_definite(self) -> bool:
        """J = [[Ixx, 0, -Ixz], [0, Iyy, 0], [-Ixz, 0, Izz]] of eq (2.4) is positive definite (the
        model can be integrated: it inverts J)."""
        return self.Ixx > 0.0 and self.Iyy > 0.0 and self.Ixx * self.Izz - self.Ixz * self.Ixz > 0.0

    def scaled(self, factors: Mapping[str, float]) -> HeliParams:
        """Return a copy with each named parameter multiplied by its factor.

        Parameters
        ----------
        factors : mapping of str to float
            Table 2 names (see :data:`SCALABLE`) to strictly positive finite factors.

        Raises
        ------
        ValueError
            For an unknown name or a factor that is not a positive finite number.
        """
        changes = {}
        for name, factor in factors.items():
            if name not in SCALABLE:
                raise ValueError(f"plant_scale: unknown parameter {name!r}; known: {', '.join(SCALABLE)}")
            factor = float(factor)
            if not (factor > 0.0 and factor < float("inf")):
                raise ValueError(f"plant_scale.{name}: factor must be a positive finite number, got {factor!r}")
            changes[name] = getattr(self, name) * factor
        return replace(self, **changes)


SCALABLE: tuple[str, ...] = tuple(f.name for f in fields(HeliParams) if f.name != "g")
"""Names of the Table 2 parameters that a scenario may scale (all but g)."""

NOMINAL = HeliParams()
"""The paper's nominal Table 2 parameters. The controller always uses these."""
