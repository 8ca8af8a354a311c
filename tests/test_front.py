"""heli-afsmc study front: the ensemble is the +-20 % class, scales do what they say, the comparison
is paired, rows are the same on 1 and 2 workers and on resume, comparison.md leads with the
verdict, bad input is one line. Flights of 16 s (the after-15 s metrics exist) of 2 plants x 2 scales."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from heli_afsmc import front as fr
from heli_afsmc import sweep as sw
from heli_afsmc.analysis.metrics import compute_metrics
from heli_afsmc.cli import main
from heli_afsmc.engines.offline import fly_scenario
from heli_afsmc.report import comparison_markdown
from heli_afsmc.study import SERVO_PARAMS_FILE
from heli_common.files import read_yaml
from heli_common.params import SCALABLE
from heli_common.scenario import scenario_from_dict
from heli_controller_node.config import ControllerConfig

ARGS = ["study", "front", "--plants", "2", "--scales", "0.5", "2", "--duration", "16"]
VARYING = {"wall_time_s"}


def table(out: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in VARYING} for r in pq.read_table(out / fr.FRONT_PARQUET).to_pylist()]


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory):
    out = tmp_path_factory.mktemp("front2")
    assert main(ARGS + ["--workers", "2", "--out", str(out)]) == 0
    return out


def test_the_ensemble_is_every_table_2_parameter_at_the_design_uncertainty():
    u = ControllerConfig.from_file().design_uncertainty
    dims = read_yaml(fr.ENSEMBLE_SPEC, "SPEC")["dimensions"]
    assert {k: v for k, v in dims.items() if k.startswith("plant_scale.")} == {f"plant_scale.{p}": {"uniform": [1 - u, 1 + u]} for p in SCALABLE}


def test_default_scales_are_a_log_grid_from_a_32nd_to_eight_through_one():
    s = np.array(fr.DEFAULT_SCALES)
    assert len(s) >= 7 and s[0] == 1 / 32 and s[-1] == 8.0 and 1.0 in s
    np.testing.assert_allclose(np.diff(np.log(s)), np.log(256) / (len(s) - 1), rtol=1e-12)


def test_a_scale_multiplies_every_eta_and_a_smooth_laws_boundary_layer():
    sign, smooth = ControllerConfig.from_file(), ControllerConfig.from_file(SERVO_PARAMS_FILE)
    o = fr.scaled_overrides(sign, "smc", 0.25)
    assert o == {"smc.eta_position": (sign.smc.eta_position * 0.25).tolist(), "smc.eta_attitude": (sign.smc.eta_attitude * 0.25).tolist()}
    o = fr.scaled_overrides(smooth, "afsmc", 4.0)
    assert o["afsmc.boundary_layer"] == 4.0 * smooth.afsmc.boundary_layer
    scaled = ControllerConfig.from_file(SERVO_PARAMS_FILE, o)
    # inside the layer the law is linear with gain eta / phi: unchanged by the scale
    np.testing.assert_allclose(scaled.afsmc.eta_position / scaled.afsmc.boundary_layer,
                               smooth.afsmc.eta_position / smooth.afsmc.boundary_layer, rtol=1e-12)
    assert (fr.law_of(sign, "smc"), fr.law_of(smooth, "smc")) == ("sign", "smooth")


def test_the_front_flies_every_registered_law_with_switching_gains_and_leaves_pid_out():
    laws = fr.front_laws(ControllerConfig.from_file())
    assert laws[:3] == ("afsmc", "smc", "ismc") and "pid" not in laws  # pid has no eta to scale (front.py's doc)


def test_front_writes_its_files_every_point_flies_the_same_plants(two_workers):
    rows = table(two_workers)
    laws = fr.front_laws(ControllerConfig.from_file())
    assert [(r["controller_name"], r["scale"], r["sample"]) for r in rows] == [(c, s, p) for c in laws for s in (0.5, 2.0) for p in (0, 1)]
    for p in (0, 1):  # paired: every point flew plant p from the same start
        scen = {r["scenario"] for r in rows if r["sample"] == p}
        assert len(scen) == 1
    for name in (fr.FRONT_PARQUET, "front.md", fr.FIGURE):
        assert (two_workers / name).stat().st_size > 0
    assert all(r["status"] == "ok" and r["saturation.tilt_limited_fraction"] is not None for r in rows)
    md = (two_workers / "front.md").read_text()
    assert "## Verdict" in md and md.count("| sign |") == 2 * len(laws)  # a row per (law, scale)


def test_a_row_is_the_flight_of_its_plant_at_its_scale(two_workers):
    rows = table(two_workers)
    r = next(r for r in rows if r["controller_name"] == "smc" and r["scale"] == 2.0 and r["sample"] == 1)
    base = ControllerConfig.from_file()
    config = ControllerConfig.from_file(None, fr.scaled_overrides(base, "smc", 2.0))
    expected = sw.flatten(compute_metrics(fly_scenario(scenario_from_dict(json.loads(r["scenario"])), config, "smc").record))
    assert {k: r[k] for k in expected} == expected
    hf = {k: r[f"chattering.hf_rms_u.{k}"] for k in ("Tm_N", "L_Nm", "M_Nm", "N_Nm")}
    assert r["activity"] == fr.activity(hf)


def test_one_worker_and_resume_give_the_same_rows(two_workers, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(ARGS + ["--workers", "1", "--out", str(out)]) == 0
    assert table(out) == table(two_workers)
    capsys.readouterr()
    assert main(ARGS + ["--workers", "1", "--resume", "--out", str(out)]) == 0
    assert "0 flown now" in capsys.readouterr().out
    assert table(out) == table(two_workers)


def test_comparison_leads_with_the_verdict_of_the_front(two_workers):
    section = fr.verdict_section(two_workers)
    assert section.startswith("## Verdict: AFSMC against SMC over their fronts")
    md = comparison_markdown({}, verdict=section)
    assert md.index("## Verdict") < md.index("## One gain point") < md.index("## Whole flight")
    assert fr.verdict_section(two_workers / "nothing") is None
    (tmp := two_workers / "broken").mkdir(exist_ok=True)
    (tmp / fr.FRONT_PARQUET).write_bytes(b"not parquet")
    assert "No verdict: " in fr.verdict_section(tmp)  # a damaged table is said, compare still writes its report


@pytest.mark.parametrize("args, words", [
    (["study", "front", "--scales", "0"], "--scales"),
    (["study", "front", "--scales", "1"], "at least two scales"),
    (["study", "front", "--scales", "1", "1.0000001"], "same to 6 digits"),
    (["study", "front", "--plants", "0"], "--plants"),
    (["study", "front", "--scenario", "/nonexistent.yaml"], "--scenario"),
    (["study", "actuators", "--scenario", "s.yaml"], "--scenario applies to study front"),
    (["study", "robustness", "--plants", "3"], "--plants applies to study front and study actuators"),
    (["study", "front", "--soak"], "--soak does not apply"),
    (["study", "front", "--duration", "10"], "at least 16"),
])
def test_bad_input_is_one_line(args, words, tmp_path, capsys):
    try:
        code = main(args + ["--out", str(tmp_path / "o")])
    except SystemExit as exc:  # argparse's own refusals exit from the parser
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
