"""robustness.md: the flights it reports and the table it writes."""

from heli_afsmc.palette import law_label
from heli_afsmc.robustness_report import SENSORS, SIGMA_MOD_LABEL, TURBULENCE, fly_robustness, noisy, robustness_markdown
from heli_common.scenario import Scenario
from heli_controller_node import law_names


def test_noisy_scenario_keeps_the_paper_wind_and_adds_turbulence_and_sensors():
    sc = noisy(Scenario())
    assert sc.wind == "paper" and sc.turbulence == TURBULENCE and sc.sensors == SENSORS
    assert noisy(Scenario(), turbulence=False).turbulence is None


def test_table_reports_each_flight_of_every_registered_law_as_measured():
    rows = fly_robustness(duration_s=1.0)
    labels = [law_label(n) for n in law_names()]
    assert {"SMC", "AFSMC", "ISMC", "PID"} <= set(labels)
    assert [(r.scenario, r.controller) for r in rows] == [
        (s, c) for s in ("paper", "turbulence + noise") for c in (*labels, SIGMA_MOD_LABEL)]
    by = {(r.scenario, r.controller): r for r in rows}
    assert by["paper", "SMC"].at_bound is None and by["paper", "AFSMC"].at_bound is not None
    assert by["paper", "PID"].at_bound is None and by["paper", "ISMC"].metrics["mae_m"] != by["paper", "SMC"].metrics["mae_m"]
    # The noisy flight is another flight: its true-state error differs from the clean one's.
    assert by["turbulence + noise", "AFSMC"].metrics["mae_m"] != by["paper", "AFSMC"].metrics["mae_m"]
    md = robustness_markdown(rows)
    for r in rows:
        assert f"| {r.scenario} | {r.controller} | {r.metrics['mse_m2']:.3g} | {r.metrics['mae_m']:.3g} |" in md
    assert "moderate" in md and "The adaptive law under noise" not in md


def test_the_example_scenario_file_is_the_reported_flight():
    from heli_afsmc.robustness_report import SOAK_FILE
    from heli_common.scenario import load_scenario

    assert load_scenario(SOAK_FILE.parent / "turbulent_noisy.yaml") == noisy(Scenario())
