"""The actuator study (heli-afsmc study actuators) and the servo-aware parameter file."""

import json

import numpy as np
import pytest

from heli_afsmc.cli import main
from heli_afsmc.report import comparison_markdown, study_section
from heli_afsmc.study import LAGS_MS, PROFILE_CASES, SERVO_PARAMS_FILE, lag_actuators, servo_law_parameters
from heli_common.paramspec import load_node_parameters
from heli_common.scenario import SERVO_DEFAULTS
from heli_controller_node.config import ControllerConfig


def test_servo_yaml_is_what_its_rules_give():
    """config/servo.yaml's comments state rules; the file holds exactly what they compute."""
    want = servo_law_parameters(SERVO_DEFAULTS, ControllerConfig.from_file())
    have = load_node_parameters("heli_controller_node", SERVO_PARAMS_FILE)
    assert have == want


def test_servo_yaml_shares_every_gain_but_eta_and_keeps_todays_etas():
    base, servo = ControllerConfig.from_file(), ControllerConfig.from_file(SERVO_PARAMS_FILE)
    assert servo.smc.boundary_layer == servo.afsmc.boundary_layer > 0.0
    for law in ("smc", "afsmc"):
        np.testing.assert_array_equal(getattr(servo, law).eta_position, getattr(base, law).eta_position)
        np.testing.assert_array_equal(getattr(servo, law).eta_attitude, getattr(base, law).eta_attitude)


def test_lag_cases_are_the_lag_and_the_flapping_only():
    a = lag_actuators(0.05)
    assert a.tau_s == (0.05,) * 4 and a.delay_s == 0.0 and a.flapping_tau_s == SERVO_DEFAULTS.flapping_tau_s
    assert all(r == float("inf") for r in a.rate_limit)


@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    assert main(["study", "actuators", "--out", str(out), "--duration", "16"]) == 0
    return out


def test_study_writes_figures_table_and_numbers(short_study):
    for name in ("fig10_actuator_lag.png", "fig11_control_servo.png", "actuators.md", "actuators.json"):
        assert (short_study / name).stat().st_size > 0, name
    summary = json.loads((short_study / "actuators.json").read_text())
    assert len(summary["flights"]) == (len(LAGS_MS) + len(PROFILE_CASES) + 1) * 4
    md = (short_study / "actuators.md").read_text()
    # The table's numbers are the flights' (mm, one decimal).
    f = next(f for f in summary["flights"] if (f["controller"], f["law"], f["case"]) == ("afsmc", "sign", "ideal"))
    assert f"{1000 * f['mae_after_15s_m']:.1f}" in md


def test_comparison_includes_the_study_section(short_study):
    section = study_section(short_study)
    assert section is not None and section.startswith("## Real actuators")
    assert section in comparison_markdown({}, sections=[section])
    assert study_section(short_study / "nothing") is None


def test_study_refuses_a_missing_parameter_file(tmp_path, capsys):
    assert main(["study", "actuators", "--out", str(tmp_path), "--smooth-params", str(tmp_path / "none.yaml")]) == 2
    assert "--smooth-params" in capsys.readouterr().err


def test_study_prints_tabulates_and_stores_the_floor_of_each_case(short_study):
    from heli_afsmc.analysis.floor import mae_floor
    from heli_common.rates import Rates
    from heli_common.scenario import PROFILE_DEFAULTS, Actuators
    from heli_sim_node.wind import wind_lines

    summary = json.loads((short_study / "actuators.json").read_text())
    floors = summary["floor_mae_after_15s_m"]
    assert set(floors) == {f"lag_{ms}" for ms in LAGS_MS} | set(PROFILE_CASES) | {"ideal"}
    hz = Rates().control_hz
    # 16 s flights: the paper's wind starts at 40 s, so every floor is zero here ...
    assert all(v == 0.0 for v in floors.values())
    # ... while over the paper's 120 s a longer chain leaves more: the hold alone < a 50 ms lag and the
    # flapping < the SITL's 50 ms delay and the flapping (a delay costs 2 sin(wT/2) > wT / |1 + iwT|).
    chain = [Actuators(), lag_actuators(0.05), PROFILE_DEFAULTS["ardupilot_sitl"]]
    full = [mae_floor(wind_lines("paper"), act, hz, 120.0) for act in chain]
    assert 0.0 < full[0] < full[1] < full[2]
    md = (short_study / "actuators.md").read_text()
    assert "| floor | delay-limited |" in md
