"""A synthetic actuators.json summary, built by the study's own :func:`heli_afsmc.study.summarize`
from made-up sweep rows (no flights): for the findings' wording and the README's generated sections."""

from __future__ import annotations

from collections.abc import Callable

from heli_afsmc.analysis.metrics import U_CHANNELS
from heli_afsmc.study import SERVO_PARAMS_FILE, StudyFlights, study_cases, study_entries, summarize
from heli_common.paramspec import DEFAULT_PARAMS_FILE
from heli_common.scenario import Scenario
from heli_controller_node.config import ControllerConfig

CASES = ("ideal", "lag_0", "lag_50", "servo")
PLANTS = 4


def synthetic_summary(diverged: Callable[[str, str, str], bool], cases=CASES, plants: int = PLANTS) -> dict:
    """Every registered law's rows over ``plants`` plants in ``cases``: ``diverged(controller, law,
    case)`` says which rows lose every plant (and the nominal plant); the others hold every plant,
    AFSMC at 3 mm and every other law at 4 mm after 15 s (max 9 mm), U's hf RMS 1 on sign laws and
    1e-4 on the others."""
    files = {"sign": DEFAULT_PARAMS_FILE, "smooth": SERVO_PARAMS_FILE}
    entries = study_entries(files, {k: ControllerConfig.from_file(v) for k, v in files.items()})
    flown = study_cases(Scenario(), cases)

    def row(e, case, sample):
        gone = diverged(e.controller, e.law, case)
        return {"controller": e.label, "sample": sample, "status": "diverged" if gone else "ok",
                "mae_after_15s_m": 0.003 if e.controller == "afsmc" else 0.004, "max_error_after_15s_m": 0.009,
                **{f"chattering.hf_rms_u.{k}": 1.0 if e.law == "sign" else 1e-4 for k in U_CHANNELS}}

    ensembles = {case: [row(e, case, p) for p in range(plants) for e in entries] for case, _ in flown}
    nominal = {case: [row(e, case, 0) for e in entries] for case, _ in flown}
    return summarize(flown, entries, StudyFlights(ensembles, nominal, 1.0, 1), files, dict.fromkeys(cases, 0.001), 7)
