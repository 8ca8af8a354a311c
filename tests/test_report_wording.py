"""What the reports say in words follows what was flown: the actuator study's findings when every
lag diverges, and the front's verdict naming the laws its table holds (no flights: synthetic inputs)."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from heli_afsmc import front as fr
from heli_afsmc.analysis.metrics import U_CHANNELS
from heli_afsmc.study import CONTROLLERS, LAWS, U_NAMES, findings

LAGS = (0, 50)


def summary(diverged) -> dict:
    """An actuators.json summary: ``diverged(controller, law, case)`` says which flights diverged;
    the others have SMC at 4 mm and AFSMC at 3 mm after 15 s (max 9 mm)."""
    flights = []
    for c in CONTROLLERS:
        for law in LAWS:
            for case in ("ideal", *(f"lag_{ms}" for ms in LAGS), "servo"):
                gone = diverged(c, law, case)
                flights.append({"controller": c, "law": law, "case": case, "diverged": gone,
                                "mae_after_15s_m": None if gone else (0.003 if c == "afsmc" else 0.004),
                                "max_error_after_15s_m": None if gone else 0.009,
                                "u_hf_rms": {n: 1e-4 if law == "smooth" else 1.0 for n in U_NAMES}})
    return {"lags_ms": list(LAGS), "flights": flights}


def law_line(lines: list[str], law: str) -> str:
    return next(line for line in lines if line.startswith(f"{law} laws: "))


def test_findings_say_afsmc_diverges_at_every_lag_when_it_does():
    lines = findings(summary(lambda c, law, case: law == "smooth" and case != "ideal"))
    smooth = law_line(lines, "smooth")
    assert smooth.endswith("AFSMC diverges (50 m criterion) at every lag.") and "does not diverge" not in smooth
    assert law_line(lines, "sign").endswith("AFSMC does not diverge (50 m criterion) at any lag.")
    target_lag = next(line for line in lines if "with a 50 ms lag" in line)
    target_servo = next(line for line in lines if "on the full servo profile, never diverged" in line)
    assert target_lag.endswith("with a 50 ms lag: measured: diverged: not met.") and " mm" not in target_lag.split(": ", 1)[1]
    assert target_servo.endswith("never diverged: measured: diverged: not met.")


def test_findings_name_the_lags_afsmc_holds_and_the_figures_of_a_flight_that_held():
    lines = findings(summary(lambda c, law, case: c == "afsmc" and case == "lag_50"))
    assert law_line(lines, "sign").endswith("AFSMC does not diverge (50 m criterion) at 0 ms of lag.")
    assert any(line.endswith("never diverged: MAE 3.0 mm, max 9.0 mm: met.") for line in lines)
    lines = findings(summary(lambda c, law, case: False))
    assert any(line.endswith("with a 50 ms lag: measured 3.0 mm: met.") for line in lines)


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
