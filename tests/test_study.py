"""The actuator study (heli-afsmc study actuators): every registered law, each case and row an
ensemble over the fronts' plants (16 s flights of 2 plants here: the after-15 s metrics exist),
rows the same on 1 and 2 workers; and the servo-aware parameter file."""

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from heli_afsmc.analysis.metrics import compute_metrics
from heli_afsmc.cli import main
from heli_afsmc.engines.offline import fly_scenario
from heli_afsmc.report import comparison_markdown, study_section
from heli_afsmc.study import (
    CASES,
    COMPENSATED_DIR,
    LAGS_MS,
    PROFILE_CASES,
    ROWS_PARQUET,
    SERVO_PARAMS_FILE,
    Entry,
    afsmc_over_smc,
    ensemble_row,
    lag_actuators,
    study_cases,
    study_entries,
    study_specs,
)
from heli_common.paramspec import DEFAULT_PARAMS_FILE
from heli_common.scenario import SERVO_DEFAULTS, Scenario
from heli_controller_node import law_names
from heli_controller_node.config import ControllerConfig, SwitchingGains

PLANTS = 2
ARGS = ["study", "actuators", "--duration", "16", "--plants", str(PLANTS)]
FILES = {"sign": DEFAULT_PARAMS_FILE, "smooth": SERVO_PARAMS_FILE}


def entries(files=FILES, out=None):
    """The study's rows; with the output ``out`` of a study, its compensated rows too."""
    compensated = None if out is None else {case: out / COMPENSATED_DIR / f"{case}.yaml" for case in CASES}
    return study_entries(files, {k: ControllerConfig.from_file(v) for k, v in files.items()}, compensated)


def test_servo_yaml_gives_every_sliding_law_its_layer_and_keeps_todays_etas():
    base, servo = ControllerConfig.from_file(), ControllerConfig.from_file(SERVO_PARAMS_FILE)
    k = np.concatenate([servo.k_position, servo.k_attitude])
    for law in ("smc", "afsmc", "ismc"):
        g = getattr(servo, law)
        # Slotine's balance (config/servo.yaml's rule 3): eta / phi <= k on every channel, met with equality on one
        ratio = np.concatenate([g.eta_position, g.eta_attitude]) / g.boundary_layer / k
        assert g.boundary_layer > 0.0 and ratio.max() <= 1.0 and ratio.max() > 0.9
    for law in ("smc", "afsmc", "ismc"):
        np.testing.assert_array_equal(getattr(servo, law).eta_position, getattr(base, law).eta_position)
        np.testing.assert_array_equal(getattr(servo, law).eta_attitude, getattr(base, law).eta_attitude)
    # ISMC's integral keeps its rule c_i = c^2 / 4 on the designed c (tests/test_design.py checks the file is the design's)
    np.testing.assert_allclose(servo.ismc.c_i_attitude, servo.c_attitude ** 2 / 4.0, rtol=1e-9)
    np.testing.assert_allclose(servo.ismc.c_i_position, servo.c_position ** 2 / 4.0, rtol=1e-9)
    # the file sets nothing the PID flies with (its packed parameters are the same): it has no smooth variant
    from heli_controller_node.registry import make_controller

    np.testing.assert_array_equal(make_controller(servo, "pid").law_params, make_controller(base, "pid").law_params)


def test_lag_cases_are_the_lag_and_the_flapping_only():
    a = lag_actuators(0.05)
    assert a.tau_s == (0.05,) * 4 and a.delay_s == 0.0 and a.flapping_tau_s == SERVO_DEFAULTS.flapping_tau_s
    assert all(r == float("inf") for r in a.rate_limit)


def test_every_registered_law_is_a_row_the_pid_once_labelled_so(tmp_path):
    rows = entries()
    assert list(dict.fromkeys(e.controller for e in rows)) == list(law_names())
    config = ControllerConfig.from_file()
    for name in law_names():
        mine = [e for e in rows if e.controller == name]
        if isinstance(config.sections[name], SwitchingGains):
            assert [(e.law, e.params) for e in mine] == [("sign", DEFAULT_PARAMS_FILE), ("smooth", SERVO_PARAMS_FILE)]
        else:
            assert [(e.law, e.params) for e in mine] == [("single", DEFAULT_PARAMS_FILE)]
            assert mine[0].note.startswith("no switching term")
    # a sliding law the smooth file gives no boundary layer is one row too, and says why
    smooth = tmp_path / "smooth.yaml"
    smooth.write_text("heli_controller_node:\n  ros__parameters:\n    smc:\n      boundary_layer: 5.0\n")
    rows = entries({"sign": DEFAULT_PARAMS_FILE, "smooth": smooth})
    assert [e.law for e in rows if e.controller == "afsmc"] == ["single"]
    assert next(e for e in rows if e.controller == "afsmc").note.startswith("no boundary layer in smooth.yaml")
    assert [e.law for e in rows if e.controller == "smc"] == ["sign", "smooth"]


def flights(statuses, maes):
    return [{"sample": i, "controller": "smc:sign", "status": s, "mae_after_15s_m": m, "max_error_after_15s_m": None if m is None else 2 * m}
            for i, (s, m) in enumerate(zip(statuses, maes))]


def test_an_ensemble_row_is_computed_from_its_flights():
    from heli_afsmc.analysis.fronts import resamples

    idx = resamples(8, np.random.default_rng(1), 500)
    statuses = ["ok", "diverged", "ok", "ok", "error", "ok", "ok", "ok"]
    maes = [0.004, 300.0, 0.002, 0.006, None, 0.003, 0.005, 0.001]
    r = ensemble_row("lag_50", Entry("smc", "sign", DEFAULT_PARAMS_FILE), flights(statuses, maes), idx)
    assert (r["plants"], r["held"], r["errors"]) == (8, 6, 1) and r["status_by_plant"] == statuses
    # Wilson score interval of 6/8 at 95 % (z = 1.96): 0.4093 to 0.9285 (to 4 decimals)
    np.testing.assert_allclose(r["held_rate"], [0.75, 0.4093, 0.9285], atol=5e-5)
    # the median is over the held plants only: the diverged flight's 300 m and the error are not in it
    held = [m for s, m in zip(statuses, maes) if s == "ok"]
    med, lo, hi = r["mae_after_15s_m"]
    assert med == np.median(held) and min(held) <= lo <= med <= hi <= max(held)
    assert r["worst_max_error_after_15s_m"] == 2 * max(held)
    assert r["mae_after_15s_m_by_plant"][1] is None and r["mae_after_15s_m_by_plant"][0] == 0.004
    # a row that held no plant has no median
    gone = ensemble_row("servo", Entry("smc", "sign", DEFAULT_PARAMS_FILE), flights(["diverged"] * 8, [None] * 8), idx)
    assert gone["held"] == 0 and gone["mae_after_15s_m"] is None and gone["held_rate"][1] == 0.0


def test_afsmc_over_smc_is_the_paired_ratio_of_medians():
    from heli_afsmc.analysis.fronts import resamples

    idx = resamples(4, np.random.default_rng(2), 500)
    smc = [0.002, 0.004, 0.008, 0.016]
    rows = [{"controller": c, "law": "sign", "case": "ideal", "mae_after_15s_m_by_plant": v}
            for c, v in (("smc", smc), ("afsmc", [2 * v for v in smc]))]
    (c,) = afsmc_over_smc(rows, idx)
    # AFSMC is twice SMC on every plant: every paired resample's ratio is 2 (to rounding)
    assert c["law"] == "sign" and c["case"] == "ideal"
    np.testing.assert_allclose(c["ratio"], [2.0, 2.0, 2.0], rtol=1e-12)


@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    assert main(ARGS + ["--workers", "2", "--out", str(out)]) == 0
    return out


def summary_of(out):
    return json.loads((out / "actuators.json").read_text())


def test_study_writes_every_law_in_every_case_as_an_ensemble(short_study):
    for name in ("fig10_actuator_lag.png", "fig11_control_servo.png", "actuators.md", "actuators.json", ROWS_PARQUET):
        assert (short_study / name).stat().st_size > 0, name
    summary = summary_of(short_study)
    rows = entries(out=short_study)
    want = [(case, e.controller, e.law) for case in CASES for e in rows]
    assert {e.law for e in rows} == {"sign", "smooth", "compensated", "single"}
    assert [(r["case"], r["controller"], r["law"]) for r in summary["rows"]] == want
    assert [(f["case"], f["controller"], f["law"]) for f in summary["flights"]] == want
    assert {e["controller"] for e in summary["entries"]} == set(law_names())
    assert all(r["plants"] == PLANTS and len(r["status_by_plant"]) == PLANTS for r in summary["rows"])
    md = (short_study / "actuators.md").read_text()
    for name in law_names():
        assert f"| ideal | {name.upper()} |" in md
    # the table's figures are the rows' (mm, one decimal) and the nominal flights'
    r = next(r for r in summary["rows"] if (r["controller"], r["law"], r["case"]) == ("pid", "single", "lag_10"))
    f = next(f for f in summary["flights"] if (f["controller"], f["law"], f["case"]) == ("afsmc", "sign", "ideal"))
    assert f"{1000 * f['mae_after_15s_m']:.1f}" in md
    assert f"| {r['held']}/{PLANTS} (" in md and (r["mae_after_15s_m"] is None or f"{1000 * r['mae_after_15s_m'][0]:.1f} [" in md)


def test_the_rows_are_the_flights_they_name(short_study):
    """A nominal figure is Table 2's plant from the paper's start; an ensemble row's plant i is
    sample i of the fronts' class, the same plant and start in every case and row."""
    summary = summary_of(short_study)
    config = ControllerConfig.from_file(SERVO_PARAMS_FILE)
    nominal = compute_metrics(fly_scenario(Scenario(duration_s=16.0), config, "ismc").record)
    f = next(f for f in summary["flights"] if (f["controller"], f["law"], f["case"]) == ("ismc", "smooth", "ideal"))
    assert f["mae_after_15s_m"] == nominal["mae_after_15s_m"]
    from heli_afsmc.sweep import draw_sample

    cases = study_cases(Scenario(duration_s=16.0), ("lag_20", "servo"))
    ensembles = study_specs(cases, entries(), PLANTS).ensembles
    scenarios = [draw_sample(spec, 1).scenario for spec in ensembles.values()]
    assert scenarios[0].plant_scale == scenarios[1].plant_scale and scenarios[0].initial_position == scenarios[1].initial_position
    flown = compute_metrics(fly_scenario(scenarios[1], ControllerConfig.from_file(), "pid").record)
    r = next(r for r in summary["rows"] if (r["controller"], r["law"], r["case"]) == ("pid", "single", "servo"))
    if flown["diverged"]:
        assert r["status_by_plant"][1] == "diverged"
    else:
        assert r["mae_after_15s_m_by_plant"][1] == flown["mae_after_15s_m"]
    table = pq.read_table(short_study / ROWS_PARQUET).to_pylist()
    laws = len(law_names())  # the compensated rows' references: each profile's laws on ideal actuators
    assert len(table) == (PLANTS + 1) * len(CASES) * len(entries(out=short_study)) + PLANTS * len(PROFILE_CASES) * laws


def test_the_held_rate_of_each_row_counts_its_flights(short_study):
    from heli_afsmc.sweep_report import wilson

    table = pq.read_table(short_study / ROWS_PARQUET).to_pylist()
    for r in summary_of(short_study)["rows"]:
        mine = [t for t in table if t["ensemble"] and t["case"] == r["case"] and t["controller"] == f"{r['controller']}:{r['law']}"]
        k = sum(t["status"] == "ok" for t in mine)
        assert len(mine) == PLANTS and r["held"] == k
        np.testing.assert_allclose(r["held_rate"], [k / PLANTS, *wilson(k, PLANTS)], rtol=1e-12)


VARYING = {"wall_time_s"}


def test_one_worker_gives_the_same_rows(short_study, tmp_path):
    """Each case is its own sweep: three of them on one worker give the rows the full study gave on two."""
    from heli_afsmc.study import run_actuator_study

    some = ("ideal", "lag_50", "servo")
    one = run_actuator_study(tmp_path, duration_s=16.0, plants=PLANTS, workers=1, cases=some, progress=None)
    two = summary_of(short_study)
    assert one["ensemble"]["workers"] == 1 and two["ensemble"]["workers"] == 2
    for key in ("rows", "flights", "afsmc_over_smc"):
        assert one[key] == [r for r in two[key] if r["case"] in some], key

    def table(out):
        return [{k: v for k, v in r.items() if k not in VARYING} for r in pq.read_table(out / ROWS_PARQUET).to_pylist()
                if r["ensemble"] and r["case"] in some]

    assert table(tmp_path) == table(short_study) != []


def test_comparison_includes_the_study_section(short_study):
    section = study_section(short_study)
    assert section is not None and section.startswith("## Real actuators")
    assert section in comparison_markdown({}, sections=[section])
    assert study_section(short_study / "nothing") is None


@pytest.mark.parametrize("args, words", [
    (["study", "actuators", "--smooth-params", "none.yaml"], "--smooth-params: no such file"),
    (["study", "actuators", "--scales", "1", "2"], "--scales applies to study front"),
    (["study", "robustness", "--plants", "3"], "--plants applies to study front and study actuators"),
    (["study", "actuators", "--soak"], "--soak applies to study robustness"),
])
def test_study_refuses_bad_input_in_one_line(args, words, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args + ["--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out" / "actuators.json").exists()


def test_study_prints_tabulates_and_stores_the_floor_of_each_case(short_study):
    from heli_afsmc.analysis.floor import mae_floor
    from heli_common.rates import Rates
    from heli_common.scenario import PROFILE_DEFAULTS, Actuators
    from heli_sim_node.wind import wind_lines

    summary = summary_of(short_study)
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
    assert md.count(" | 0.00 |") == len(CASES) * len(entries(out=short_study))  # the floor column of every line
    assert not math.isnan(summary["ensemble"]["wall_s"])
