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


def test_suites_table_flies_every_law_on_each_suite_over_the_plants(tmp_path):
    """16 s flights of 2 plants on one worker: every (suite, law) row holds its flights, a plant's
    noise realisation is its own (the sample's seed), the perfect suite's plant is the fronts'
    plant flown on the true state, and each cost is the ratio of the two rows' medians."""
    import math

    import numpy as np

    from heli_afsmc.analysis.metrics import compute_metrics
    from heli_afsmc.engines.offline import fly_scenario
    from heli_afsmc.front import ensemble_spec
    from heli_afsmc.robustness_report import SUITES, fly_suites, robustness_markdown
    from heli_afsmc.sweep import draw_sample
    from heli_controller_node.config import ControllerConfig

    suites = fly_suites(tmp_path, duration_s=16.0, plants=2, workers=1)
    assert [(r["suite"], r["controller"]) for r in suites["rows"]] == [(s, n) for s in SUITES for n in law_names()]
    assert all(r["plants"] == 2 for r in suites["rows"]) and suites["flights"] == 2 * len(SUITES) * len(law_names())
    spec = ensemble_spec({"duration_s": 16.0, "sensors": {"suite": "gps_ins"}}, [{"name": "smc"}], 2, seed_keys=("sensors.seed",))
    seeds = {draw_sample(spec, i).scenario.suite.seed for i in range(2)}
    assert len(seeds) == 2
    perfect = ensemble_spec({"duration_s": 16.0, "sensors": {"suite": "perfect"}}, [{"name": "afsmc"}], 2)
    m = compute_metrics(fly_scenario(draw_sample(perfect, 1).scenario, ControllerConfig.from_file(), "afsmc").record)
    row = next(r for r in suites["rows"] if (r["suite"], r["controller"]) == ("perfect", "afsmc"))
    assert row["mae_after_15s_m_by_plant"][1] == m["mae_after_15s_m"]
    for c in suites["costs"]:
        a, b = (next(r for r in suites["rows"] if (r["suite"], r["controller"]) == (s, c["controller"])) for s in (c["suite"], "perfect"))
        if c["ratio"] is not None:
            va = np.nanmedian([math.nan if v is None else v for v in a["mae_after_15s_m_by_plant"]])
            vb = np.nanmedian([math.nan if v is None else v for v in b["mae_after_15s_m_by_plant"]])
            assert c["ratio"][0] == va / vb
    md = robustness_markdown([], None, suites)
    assert "## Sensor suites" in md and md.count("| gps_ins |") == len(law_names())
