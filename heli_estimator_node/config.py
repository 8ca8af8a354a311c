"""The estimator node's parameters: the rates, the sensor suite and the start (the scenario's own specs)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from heli_common.rates import RATE_SPECS, Rates
from heli_common.scenario import SENSOR_SUITE_SPEC, SensorSuite, scenario_specs, suite_from_parameter
from heli_common.signals import initial_state

NODE_NAME = "heli_estimator_node"
START_SPECS = ("scenario.initial_position", "scenario.initial_yaw")
ESTIMATOR_SPECS = RATE_SPECS + (SENSOR_SUITE_SPEC,) + tuple(s for s in scenario_specs() if s.name in START_SPECS)


def estimator_setup(values: Mapping[str, Any]) -> tuple[SensorSuite, Rates, np.ndarray]:
    """The suite, the rates and the start state (12,) of the node's parameters; raises ValueError
    (ScenarioError) naming the parameter for a bad suite, or none (perfect sensing needs no estimator)."""
    rates = Rates.from_parameters(values)
    suite = suite_from_parameter(values[SENSOR_SUITE_SPEC.name], rates)
    if suite is None:
        raise ValueError(f"{SENSOR_SUITE_SPEC.name}: empty; the estimator fuses a sensor suite's readings (perfect sensing flies without it)")
    return suite, rates, initial_state(values["scenario.initial_position"], values["scenario.initial_yaw"])
