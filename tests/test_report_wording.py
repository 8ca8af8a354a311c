"""What the reports say in words follows what was flown: the actuator study's findings when every
lag diverges, and the front's verdict naming the laws its table holds (no flights: synthetic inputs)."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from heli_afsmc import front as fr
from heli_afsmc.analysis.metrics import U_CHANNELS
from heli_afsmc.study import findings

from .actuator_summary import PLANTS
from .actuator_summary import synthetic_summary as summary


def held_line(lines: list[str], row: str) -> str:
    """The part of the held sentence about ``row`` (e.g. ``AFSMC smooth``)."""
    text = next(line for line in lines if line.startswith("Plants held"))
    return text.split(f" {row} (", 1)[1].split(". ", 1)[0]


def test_findings_say_afsmc_lost_every_plant_at_every_lag_when_it_does():
    lines = findings(summary(lambda c, law, case: law == "smooth" and case != "ideal"))
    assert held_line(lines, "AFSMC smooth").endswith("held every plant: ideal; none: lag 0 ms, lag 50 ms, servo profile")
    assert held_line(lines, "AFSMC sign").endswith(f"held every plant: {', '.join(['ideal', 'lag 0 ms', 'lag 50 ms', 'servo profile'])}")
    smooth = next(line for line in lines if line.startswith("smooth laws, AFSMC's median"))
    assert "lag 50 ms: both lost every plant" in smooth and "ideal: 0.75 [0.75, 0.75] (AFSMC better)" in smooth
    target_lag = next(line for line in lines if "with a 50 ms lag" in line)
    target_servo = next(line for line in lines if "on the full servo profile, never diverged" in line)
    assert target_lag.endswith(f"with a 50 ms lag on every plant: held 0/{PLANTS}: not met.")  # no median: nothing held
    assert target_servo.endswith(f"never diverged: held 0/{PLANTS}: not met.")


def test_findings_name_where_afsmc_holds_and_the_figures_of_a_row_that_held():
    lines = findings(summary(lambda c, law, case: c == "afsmc" and case == "lag_50"))
    assert held_line(lines, "AFSMC sign").endswith("held every plant: ideal, lag 0 ms, servo profile; none: lag 50 ms")
    assert any(line.endswith(f"never diverged: held {PLANTS}/{PLANTS}, worst max error 9.0 mm over the held plants: met.") for line in lines)
    sign = next(line for line in lines if line.startswith("sign laws, AFSMC's median"))
    assert f"lag 50 ms: AFSMC lost every plant, SMC held {PLANTS}/{PLANTS}" in sign
    lines = findings(summary(lambda c, law, case: False))
    assert any(line.endswith(f"with a 50 ms lag on every plant: held {PLANTS}/{PLANTS}, median 3.0 [3.0, 3.0] mm: met.") for line in lines)
    best = next(line for line in lines if line.startswith("Lowest median MAE"))
    assert "ideal: AFSMC sign 3.0 mm" in best


def write_front(path, controllers: tuple[str, ...], scales=(0.5, 2.0), plants=(0, 1)) -> None:
    """A front.parquet of ``controllers``: MAE and activity falling and rising with the scale, AFSMC below SMC."""
    rows = []
    for i, c in enumerate(controllers):
        for s in scales:
            for p in plants:
                rows.append({"controller_name": c, "law": "sign", "scale": s, "sample": p, "status": "ok",
                             "mae_after_15s_m": 0.01 * (1 + i) / s * (1 + 0.1 * p), "activity": s * (1 + 0.05 * p),
                             **{f"chattering.hf_rms_u.{k}": s for k in U_CHANNELS}, "saturation.tilt_limited_fraction": 0.5})
    pq.write_table(pa.Table.from_pylist(rows), path / fr.FRONT_PARQUET)


@pytest.mark.parametrize("controllers, flown", [
    (("afsmc", "smc", "ismc"), "AFSMC, SMC and ISMC, each at 2 scales of its switching gains"),
    (("afsmc", "smc"), "AFSMC and SMC, each at 2 scales"),
    (("smc",), "SMC at 2 scales"),
])
def test_the_verdict_names_the_laws_the_front_flew(tmp_path, controllers, flown):
    write_front(tmp_path, controllers)
    section = fr.verdict_section(tmp_path)
    assert flown in section and "both controllers" not in section
    assert "The verdict compares AFSMC with SMC" in section
    if "afsmc" not in controllers:
        assert "No verdict: the front study lacks AFSMC or SMC." in section
