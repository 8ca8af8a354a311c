"""Traditional sliding-mode control (3.34), hierarchical, on the nominal model: :class:`SMC`.

Its section ``smc.*``: the switching gains eta (from the bound procedure,
:mod:`heli_afsmc.analysis.bounds`) and the boundary layer; the surfaces and reaching gains are
the shared ones (:mod:`.config`). One loop (control); ``f_hat`` is zero.
"""

from __future__ import annotations

from heli_controller_node.sliding import SlidingController, switching_gains, switching_specs


class SMC(SlidingController):
    """Traditional sliding-mode control (3.34) on the nominal model, hierarchical (:mod:`.sliding`)."""

    name = "smc"
    SPECS = switching_specs("smc", "SMC", [11.0, 13.6, 11.6], [18.0, 12.9, 9.0])

    @classmethod
    def parse(cls, values):
        return switching_gains(values, cls.name)
