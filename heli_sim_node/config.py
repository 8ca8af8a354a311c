"""The plant node's parameters: the scenario's (:func:`heli_common.scenario.scenario_specs`), and
how it keeps time and decides to start (:mod:`heli_sim_node.lockstep`)."""

from __future__ import annotations

from heli_common.paramspec import ParamSpec
from heli_common.scenario import scenario_specs

NODE_NAME = "heli_sim_node"

SIM_SPECS = scenario_specs() + [
    ParamSpec("pace", "float", 0.0, "0 = lockstep; > 0 = sim seconds per wall second (1.0 = real time)", 0.0, 1000.0, read_only=True),
    ParamSpec("lockstep_timeout_s", "float", 10.0, "Wall seconds without an actuator command before a lockstep flight stops", 0.1, 3600.0),
    ParamSpec("start_timeout_s", "float", 30.0, "Wall seconds to wait for subscribers before the first step", 0.1, 3600.0),
    ParamSpec("min_state_subscribers", "int", 1, "Subscribers of /heli/pose required before the first step", 0, 100),
    ParamSpec("require_subscribers", "str", "", "Further start condition: comma-separated /topic=count (readers matched by the topic's writers)",
              read_only=True),
    ParamSpec("wait_for_recorder", "bool", False, "Start only after heli_bag_recorder announces that it has every topic", read_only=True),
    ParamSpec("start_settle_s", "float", 0.3, "Wall seconds to wait after the start condition holds (endpoint matching)", 0.0, 60.0),
    ParamSpec("retry_s", "float", 1.0, "Wall seconds before re-publishing an unanswered step", 0.01, 3600.0),
    ParamSpec("stale_hold_s", "float", 0.02, "Paced: sim seconds without a command before the failsafe warns that it holds the last one",
              0.0, 3600.0),
    ParamSpec("max_command_age_s", "float", 0.1, "Paced: commands older than this (sim s) are dropped, never applied", 0.0, 3600.0),
    ParamSpec("stall_timeout_s", "float", 2.0, "Paced: wall seconds without a step before the flight ends as stalled", 0.1, 3600.0),
    ParamSpec("progress_file", "str", "", "Where the plant keeps its tick and step times for its supervisor "
              "(heli_common.flightwatch.ProgressBoard; empty: nowhere)", read_only=True),
    ParamSpec("stale_trim_s", "float", 0.05, "Paced: sim seconds without a command before the failsafe applies hover trim", 0.0, 3600.0),
]
