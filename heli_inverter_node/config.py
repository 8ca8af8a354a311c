"""The inverter's parameters (actuator limits, the lead): specs, and loading them from a params file."""

from __future__ import annotations

from heli_common.paramspec import ParamSpec, load_node_parameters, validate
from heli_common.signals import ACTUATOR_NAMES
from heli_inverter_node.inverter import ActuatorLimits
from heli_inverter_node.lead import LeadConfig

NODE_NAME = "heli_inverter_node"
_DEFAULT = ActuatorLimits()
_LEAD = LeadConfig()
LIMIT_SPECS = [
    ParamSpec(f"limits.{n}", "float[]", list(getattr(_DEFAULT, n)), f"[min, max] of {n}, rad; commands beyond are clamped",
              -100.0, 100.0, length=2)
    for n in ACTUATOR_NAMES
]
LEAD_SPECS = [
    ParamSpec("lead.enabled", "bool", _LEAD.enabled, "Lead the commands through the modelled servo and flapping lags "
              "(heli_inverter_node/lead.py); off in the paper's scenario", read_only=True),
    ParamSpec("lead.tau_s", "float[]", list(_LEAD.tau_s), "Modelled first-order servo lag per actuator [theta_m, theta_t, a_s, b_s], s",
              0.0, 10.0, length=4, read_only=True),
    ParamSpec("lead.rate_limit", "float[]", list(_LEAD.rate_limit), "Modelled servo rate limit per actuator, rad/s (0: none)",
              0.0, 1e6, length=4, read_only=True),
    ParamSpec("lead.flapping_tau_s", "float", _LEAD.flapping_tau_s, "Modelled tip-path-plane lag behind the cyclic servos, s (0: none)",
              0.0, 10.0, read_only=True),
    ParamSpec("lead.tc_fraction", "float", _LEAD.tc_fraction, "Time constant the led chain follows with, as a fraction of the "
              "modelled one (1: no lead)", 0.05, 1.0, read_only=True),
]
INVERTER_SPECS = LIMIT_SPECS + LEAD_SPECS


def limits_from_parameters(values: dict) -> ActuatorLimits:
    """The limits of validated flat parameters (raises ValueError naming a bad one)."""
    return ActuatorLimits(**{n: tuple(values[f"limits.{n}"]) for n in ACTUATOR_NAMES})


def lead_from_parameters(values: dict) -> LeadConfig:
    """The lead of validated flat parameters."""
    return LeadConfig(enabled=values["lead.enabled"], tau_s=tuple(values["lead.tau_s"]), rate_limit=tuple(values["lead.rate_limit"]),
                      flapping_tau_s=values["lead.flapping_tau_s"], tc_fraction=values["lead.tc_fraction"])


def check_parameters(values: dict) -> None:
    """Refuse parameters the inverter cannot take (ValueError naming the bad one)."""
    limits_from_parameters(values)
    lead_from_parameters(values)


def _load(path, prefix: str, specs) -> dict:
    values = {k: v for k, v in load_node_parameters(NODE_NAME, path).items() if k.startswith(prefix)}
    return validate(specs, values)


def load_limits(path=None) -> ActuatorLimits:
    """The inverter's limits from a params file (default: the package's), as the node and the offline engine apply them."""
    return limits_from_parameters(_load(path, "limits.", LIMIT_SPECS))


def load_lead(path=None) -> LeadConfig:
    """The inverter's lead from a params file (default: the package's: off)."""
    return lead_from_parameters(_load(path, "lead.", LEAD_SPECS))
