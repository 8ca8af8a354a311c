"""Integral sliding-mode control: :class:`ISMC`, SMC's cascade and inversion on an integral surface.

``S = e_dot + c e + c_i z`` with ``z`` the integral of ``e`` (per channel), started at
``z(0) = -(e_dot(0) + c e(0)) / c_i`` so that ``S(0) = 0`` (the standard form: no reaching phase
from the initial error). Holding ``S_dot = -k S - eta sw(S)`` gives the commanded acceleration
``x_dd_d + c e_dot + c_i e + k S + eta sw(S)``; on ``S = 0`` the error obeys
``e_dd + c e_dot + c_i e = 0``. With ``c_i = c^2 / 4`` (the parameter file's rule) that is a
critically damped double pole at ``-c/2``, and a constant bias the nominal model lacks leaves no
steady error (the integral absorbs it), which SMC's surface cannot do.

Its section ``ismc.*``: eta per channel (the bound procedure of
:mod:`heli_afsmc.analysis.bounds`, as for the others), the boundary layer (as SMC's), and
``c_i``. One loop (control); the integral advances once per control period, clamped: not along
a force the tilt limiter cuts (x, y) or the thrust floor raises (z), and on otherwise (the
switching term keeps the limiter engaged on most ticks, and an integral frozen there would hold
``z(0)``, i.e. the initial error, as the target).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heli_controller_node import kernel
from heli_controller_node.config import SwitchingGains, vector_spec
from heli_controller_node.sliding import SlidingController, switching_gains, switching_specs


@dataclass(frozen=True)
class IntegralGains(SwitchingGains):
    """ISMC's section: switching gains and the integral weights ``c_i`` (3,) per loop, 1/s^2."""

    c_i_position: np.ndarray
    c_i_attitude: np.ndarray


class ISMC(SlidingController):
    """Integral sliding-mode control (module doc)."""

    name = "ismc"
    SPECS = switching_specs("ismc", "ISMC", [10.8, 13.5, 11.4], [18.2, 12.3, 8.0]) + (
        vector_spec("ismc.c_i_position", [0.5625, 0.5625, 0.5625], "Integral weight c_i of S = e_dot + c e + c_i int(e), per axis, 1/s^2"),
        vector_spec("ismc.c_i_attitude", [56.25, 56.25, 25.0], "Integral weight c_i per Euler angle, 1/s^2"),
    )

    @classmethod
    def parse(cls, values) -> IntegralGains:
        g = switching_gains(values, cls.name)
        return IntegralGains(g.eta_position, g.eta_attitude, g.boundary_layer,
                             np.asarray(values["ismc.c_i_position"], dtype=float), np.asarray(values["ismc.c_i_attitude"], dtype=float))

    def _pack(self, config, law: np.ndarray) -> None:
        super()._pack(config, law)
        g: IntegralGains = config.sections[self.name]
        law[kernel.C_I:kernel.C_I + 6] = np.concatenate([g.c_i_position, g.c_i_attitude])
        law[kernel.INTEGRAL] = 1.0
