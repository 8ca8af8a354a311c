"""robustness.md: the paper's flight in Dryden turbulence with sensor noise, and the adaptive law under noise.

Offline engine, every registered law (:func:`heli_controller_node.law_names`) with the gains of
the parameter file (nothing retuned for this). Two tables:

* :func:`fly_robustness`: the paper's flight as specified, then with moderate turbulence
  (:data:`TURBULENCE`, added to eq 5.50's wind) and moderate sensor noise (:data:`SENSORS`), for
  every registered law, and AFSMC with the sigma-modification of :data:`ROBUST_OVERRIDES`;
* :func:`fly_suites`: every law flying on the estimate of each sensor suite (:data:`SUITES`:
  heli_estimator_node's EKF fusing the suite's sensors, :mod:`heli_common.scenario`), each row an
  ensemble over the fronts' plants with a noise realisation per plant, and what each suite costs
  in tracking against the true state (``perfect``) on the same plants;
* :func:`adaptation_on_soak`: the 30-minute soak flight (``config/scenarios/soak.yaml``) clean,
  with the noise, and with the noise and each robust modification: where the fuzzy weights end
  (the share on the projection bound ``theta_max``, their RMS over ``theta_max``) and the
  tracking after the climb.

``heli-afsmc study robustness --out OUT [--soak]`` writes ``OUT/robustness.md``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from heli_afsmc.analysis.metrics import compute_metrics
from heli_afsmc.engines.offline import fly_scenario
from heli_afsmc.report import ROBUSTNESS_MD
from heli_common.imperfections import Sensors, turbulence_from_dict
from heli_common.paramspec import DEFAULT_PARAMS_FILE
from heli_common.scenario import Scenario, load_scenario
from heli_controller_node.config import ControllerConfig
from heli_controller_node.registry import law_classes, make_controller
from trajectory_node.reference import Figure8

TURBULENCE = turbulence_from_dict({"model": "dryden", "intensity": "moderate", "seed": 1})[0]
"""Moderate low-altitude Dryden turbulence at the paper's 10 m (MIL-F-8785C), the default drag."""
SENSORS = Sensors(position_sigma_m=0.05, velocity_sigma_mps=0.1, attitude_sigma_rad=0.01, rate_sigma_radps=0.02, seed=2)
"""Moderate sensor noise (1 sigma, every control tick, no bias or delay): 5 cm, 0.1 m/s, 0.57 deg, 1.1 deg/s,
about an RTK-GNSS position and velocity fix with a hobby-grade IMU and attitude filter."""
ROBUST_OVERRIDES = {"afsmc.sigma_modification": 0.1}
"""The robust modification flown in both tables: leakage sigma = 0.1 1/s (time constant 10 s)."""
WEAK_LEAK_OVERRIDES = {"afsmc.sigma_modification": 0.02}
"""A weaker leak for the soak table, sigma = 0.02 1/s (time constant 50 s)."""
DEAD_ZONE_OVERRIDES = {"afsmc.dead_zone_position": 0.4, "afsmc.dead_zone_attitude": 0.45}
"""The dead zone: about 3 sigma of the noise in S under :data:`SENSORS` (S = e_dot + c e: position
sqrt(0.1^2 + (1.5 * 0.05)^2) = 0.125 m/s, attitude about sqrt(0.02^2 + (15 * 0.01)^2) = 0.15 rad/s)."""
SOAK_FILE = DEFAULT_PARAMS_FILE.parent / "scenarios" / "soak.yaml"
SUITES_JSON = "suites.json"
PATH_X_AMPLITUDE_M, PATH_Y_AMPLITUDE_M = Figure8().ax, Figure8().ay
"""The figure-8's half-widths, m (eq 5.49)."""


def noisy(scenario: Scenario, turbulence: bool = True) -> Scenario:
    """``scenario`` with :data:`SENSORS` and (if ``turbulence``) :data:`TURBULENCE` on top of its own wind."""
    return replace(scenario, sensors=SENSORS, turbulence=TURBULENCE if turbulence else scenario.turbulence)


@dataclass(frozen=True)
class FlightRow:
    """One flight: its label, the metrics of :func:`compute_metrics`, and where the AFSMC weights ended."""

    scenario: str
    controller: str
    metrics: dict
    at_bound: tuple[float, float] | None  # share of weights with |theta| >= 0.999 theta_max: position, attitude channels
    rms_over_max: tuple[float, float] | None  # RMS of theta / theta_max: position, attitude channels
    rms_over_max_early: tuple[float, float] | None = None  # the same at SNAPSHOT_S (drift: compare with the end)


SNAPSHOT_S = 300.0
"""Sim time of the early weight snapshot of flights longer than it (the soak flight)."""
_GROUPS = (slice(0, 3), slice(3, 6))


def _rms_over_max(ctrl) -> tuple[float, float]:
    ratio = ctrl.theta / ctrl.theta_max.reshape(6, 1)
    return tuple(float(np.sqrt(np.mean(ratio[sl] ** 2))) for sl in _GROUPS)


def fly_row(scenario: Scenario, scenario_label: str, controller: str, label: str, config: ControllerConfig) -> FlightRow:
    ctrl = make_controller(replace(config, rates=scenario.rates), controller)
    early = []

    def snapshot(t_sim, _wall):
        if controller == "afsmc" and round(t_sim) == SNAPSHOT_S < scenario.duration_s:
            early.append(_rms_over_max(ctrl))

    result = fly_scenario(scenario, config, controller, controller=ctrl, progress=snapshot)
    at_bound = rms = None
    if controller == "afsmc":
        ratio = ctrl.theta / ctrl.theta_max.reshape(6, 1)
        at_bound = tuple(float(np.mean(np.abs(ratio[sl]) >= 0.999)) for sl in _GROUPS)
        rms = _rms_over_max(ctrl)
    return FlightRow(scenario_label, label, compute_metrics(result.record), at_bound, rms, early[0] if early else None)


SIGMA_MOD_LABEL = "AFSMC, sigma-mod"


def robustness_laws() -> list[str]:
    """The laws the tables fly, in registry order: every registered law that loads."""
    return list(law_classes())


def fly_robustness(config: ControllerConfig | None = None, duration_s: float | None = None) -> list[FlightRow]:
    """The paper's flight, clean and in turbulence with noise, for every registered law (its
    :func:`~heli_afsmc.palette.law_label` the row's controller) and AFSMC with sigma-modification."""
    from heli_afsmc.palette import law_label

    config = config or ControllerConfig.from_file()
    robust = ControllerConfig.from_file(overrides=ROBUST_OVERRIDES)
    paper = Scenario().with_duration(duration_s)
    rows = []
    for label, sc in (("paper", paper), ("turbulence + noise", noisy(paper))):
        rows += [fly_row(sc, label, name, law_label(name), config) for name in robustness_laws()]
        rows.append(fly_row(sc, label, "afsmc", SIGMA_MOD_LABEL, robust))
    return rows


def adaptation_on_soak(duration_s: float | None = None) -> list[FlightRow]:
    """AFSMC on the soak flight: clean, with :data:`SENSORS`, and with each robust modification."""
    soak = load_scenario(SOAK_FILE).with_duration(duration_s)
    base = ControllerConfig.from_file()
    rows = [fly_row(soak, "soak", "afsmc", "AFSMC", base)]
    variants = (("AFSMC", {}), ("AFSMC, sigma-mod", ROBUST_OVERRIDES), ("AFSMC, sigma-mod 0.02", WEAK_LEAK_OVERRIDES),
                ("AFSMC, dead zone", DEAD_ZONE_OVERRIDES))
    for label, overrides in variants:
        rows.append(fly_row(noisy(soak, turbulence=False), "soak + noise", "afsmc", label, ControllerConfig.from_file(overrides=overrides)))
    return rows


SUITES = ("perfect", "mocap", "rtk_gps_ins", "gps_ins")
"""The sensor suites the suites table flies, ``perfect`` first (the reference of each cost)."""
SUITE_PLANTS = 8
"""Plants per suite and law (the ensembles' floor of the issues: at least 8 per row)."""
SUITE_JOURNALS = "suite_flights"
"""Where the suites' sweeps keep their journals, under the study's output."""


def fly_suites(out: Path, duration_s: float | None = None, plants: int = SUITE_PLANTS, workers: int | None = None,
               scheduler: str | None = None) -> dict:
    """Fly every registered law on each suite of :data:`SUITES` over ``plants`` plants and starts of
    the fronts' class (:func:`heli_afsmc.front.ensemble_spec`; the sensors' seed is each sample's
    own), and summarise: per (suite, law) the plants held with their Wilson interval and the
    median MAE after 15 s over the held plants with its bootstrap interval
    (:func:`heli_afsmc.study.ensemble_row`), and per suite other than ``perfect`` the cost: its
    median over ``perfect``'s on the same plants, with the paired bootstrap interval."""
    from heli_afsmc.analysis.fronts import BOOTSTRAP, median_ratio_interval, resamples
    from heli_afsmc.front import BOOTSTRAP_SEED, ensemble_spec
    from heli_afsmc.study import Entry, ensemble_row
    from heli_afsmc.sweep import dask_client, run_sweep

    laws = robustness_laws()
    controllers = [{"name": n, "label": n} for n in laws]
    base = {"duration_s": Scenario().with_duration(duration_s).duration_s}
    specs = {s: ensemble_spec(base | {"sensors": {"suite": s}}, controllers, plants, source=f"study robustness, suite {s}",
                              seed_keys=() if s == "perfect" else ("sensors.seed",)) for s in SUITES}
    start = time.perf_counter()
    with dask_client(scheduler, workers) as client:
        flown = {s: run_sweep(spec, out / SUITE_JOURNALS / s, client).rows for s, spec in specs.items()}
        n_workers = len(client.scheduler_info()["workers"])
    idx = resamples(plants, np.random.default_rng(BOOTSTRAP_SEED), BOOTSTRAP)
    rows, costs = [], []
    for s in SUITES:
        for name in laws:
            mine = sorted((r for r in flown[s] if r["controller"] == name), key=lambda r: r["sample"])
            rows.append(ensemble_row(s, Entry(name, "single", DEFAULT_PARAMS_FILE), mine, idx) | {"suite": s})
    by = {(r["suite"], r["controller"]): r for r in rows}
    for s in SUITES[1:]:
        for name in laws:
            a, b = (np.array([math.nan if v is None else v for v in by[k, name]["mae_after_15s_m_by_plant"]]) for k in (s, "perfect"))
            ratio = median_ratio_interval(a, b, idx)
            costs.append({"suite": s, "controller": name, "ratio": None if math.isnan(ratio[0]) else [float(v) for v in ratio]})
    return {"plants": plants, "suites": list(SUITES), "laws": laws, "rows": rows, "costs": costs,
            "flights": sum(len(v) for v in flown.values()), "wall_s": round(time.perf_counter() - start, 1), "workers": n_workers,
            "path_half_width_m": [PATH_X_AMPLITUDE_M, PATH_Y_AMPLITUDE_M]}


def _suite_table(suites: dict) -> list[str]:
    from heli_afsmc.palette import law_label
    from heli_afsmc.study import held_cell, median_cell

    cost = {(c["suite"], c["controller"]): c["ratio"] for c in suites["costs"]}
    out = [f"| suite | controller | held, of {suites['plants']} plants (95 % Wilson) | median MAE after 15 s over the held plants "
           "(mm, 95 % bootstrap) | cost: median over perfect's (95 % paired bootstrap) |", "|---|---|---|---|---|"]
    for r in suites["rows"]:
        c = cost.get((r["suite"], r["controller"]))
        cell = "reference" if r["suite"] == "perfect" else "n/a (no held plants)" if c is None else f"{c[0]:.3g}x [{c[1]:.3g}, {c[2]:.3g}]"
        out.append(f"| {r['suite']} | {law_label(r['controller'])} | {held_cell(r)} | {median_cell(r)} | {cell} |")
    return out


def suite_findings(suites: dict) -> list[str]:
    """What each suite costs each law, and what metre-level GNSS means on this path, from the rows."""
    from heli_afsmc.palette import law_label

    out = []
    for s in SUITES[1:]:
        parts = []
        for c in (c for c in suites["costs"] if c["suite"] == s):
            r = next(r for r in suites["rows"] if (r["suite"], r["controller"]) == (s, c["controller"]))
            held = f"{r['held']}/{r['plants']} held"
            parts.append(f"{law_label(c['controller'])} " + (f"{c['ratio'][0]:.3g}x ({held})" if c["ratio"] else f"no held plants ({held})"))
        out.append(f"{s}: the median MAE after 15 s over the true state's on the same plants: " + ", ".join(parts) + ".")
    gps = [r for r in suites["rows"] if r["suite"] == "gps_ins" and r["mae_after_15s_m"] is not None]
    if gps:
        best = min(gps, key=lambda r: r["mae_after_15s_m"][0])
        hx, hy = suites["path_half_width_m"]
        out.append(f"gps_ins (metre-level GNSS): the best median, {law_label(best['controller'])}'s "
                   f"{1000 * best['mae_after_15s_m'][0]:.0f} mm, is {100 * best['mae_after_15s_m'][0] / hy:.2g} % of the figure-8's "
                   f"{hy:g} m half-width across (and {100 * best['mae_after_15s_m'][0] / hx:.2g} % of its {hx:g} m along): the vehicle "
                   "flies the shape where the estimate puts it, and the estimate's GNSS error is the tracking error.")
    return out


def _f(v, fmt="{:.3g}"):
    return "n/a" if v is None else fmt.format(v)


def _pct(pair):
    return "-" if pair is None else f"{100 * pair[0]:.0f} % / {100 * pair[1]:.0f} %"


def _pair(pair):
    return "-" if pair is None else f"{pair[0]:.2f} / {pair[1]:.2f}"


def _table(rows: list[FlightRow]) -> list[str]:
    out = ["| flight | controller | MSE (m^2) | MAE (m) | MAE t >= 15 s (m) | max error t >= 15 s (m) | command HF RMS sum (rad) "
           "| weights on theta_max (pos / att) | RMS theta / theta_max (pos / att) |", "|---|---|---|---|---|---|---|---|---|"]
    early = any(r.rms_over_max_early for r in rows)
    if early:
        out[0] += f" RMS theta / theta_max at {SNAPSHOT_S:g} s |"
        out[1] += "---|"
    for r in rows:
        m = r.metrics
        hf = m["chattering"]["hf_rms"]
        hf_sum = None if any(v is None for v in hf.values()) else sum(hf.values())
        out.append(f"| {r.scenario} | {r.controller} | {_f(m['mse_m2'])} | {_f(m['mae_m'])} | {_f(m['mae_after_15s_m'])} | "
                   f"{_f(m['max_error_after_15s_m'])} | {_f(hf_sum)} | {_pct(r.at_bound)} | {_pair(r.rms_over_max)} |"
                   + (f" {_pair(r.rms_over_max_early)} |" if early else "") + (" diverged |" if m["diverged"] else ""))
    return out


def robustness_markdown(flights: list[FlightRow], soak: list[FlightRow] | None = None, suites: dict | None = None) -> str:
    t = TURBULENCE
    lines = ["# Turbulence, sensor noise and the adaptive law", "",
             f"Offline engine; every registered law ({', '.join(robustness_laws())}) with the gains of the parameter file "
             "(none retuned here). "
             f"Turbulence: Dryden, {t.intensity} (MIL-F-8785C low altitude at {t.altitude_m:g} m): sigma "
             f"[{', '.join(f'{v:.2f}' for v in t.sigma_mps)}] m/s, L [{', '.join(f'{v:.1f}' for v in t.length_m)}] m, "
             f"frozen at {t.airspeed_mps:g} m/s, drag [{', '.join(f'{v:g}' for v in t.drag_per_s)}] 1/s, seed {t.seed}, "
             "added to eq 5.50's wind. Sensors (1 sigma): "
             f"position {SENSORS.position_sigma_m:g} m, velocity {SENSORS.velocity_sigma_mps:g} m/s, attitude "
             f"{SENSORS.attitude_sigma_rad:g} rad, body rates {SENSORS.rate_sigma_radps:g} rad/s, every control tick, seed "
             f"{SENSORS.seed}. Every metric is computed on the true state; a flight is a single run (the nominal plant), "
             "not an ensemble. sigma-mod: "
             f"sigma = {ROBUST_OVERRIDES['afsmc.sigma_modification']:g} 1/s; dead zone: |S| <= "
             f"{DEAD_ZONE_OVERRIDES['afsmc.dead_zone_position']:g} m/s (position), "
             f"{DEAD_ZONE_OVERRIDES['afsmc.dead_zone_attitude']:g} rad/s (attitude). Weight columns: at the end of the flight.",
             "", "## The paper's flight", ""]
    lines += _table(flights)
    if suites:
        lines += ["", "## Sensor suites: every law flying on the estimate", "",
                  f"Each law reads heli_estimator_node's estimate (the EKF fusing the suite's sensors; heli_common/scenario.py cites "
                  f"every figure) on the paper's flight, over the same {suites['plants']} plants and starts of the fronts' +-20 % class, "
                  "a noise realisation per plant (the sample's seed); metrics on the true state. The cost is a suite's median over "
                  f"the perfect suite's (the true state) on the same plants. {suites['flights']} flights, {suites['wall_s']:g} s on "
                  f"{suites['workers']} Dask worker(s).", ""]
        lines += _suite_table(suites)
        lines += [""] + [f"- {s}" for s in suite_findings(suites)]
    if soak:
        lines += ["", "## The adaptive law under noise: the soak flight (30 min, AFSMC)", ""]
        lines += _table(soak)
    lines.append("")
    return "\n".join(lines)


def write_robustness(out: Path, soak: bool = False, duration_s: float | None = None, suite_plants: int = SUITE_PLANTS,
                     workers: int | None = None, scheduler: str | None = None) -> Path:
    """Fly the tables and write ``out/robustness.md`` (and the suites' summary, ``out/suites.json``)."""
    out.mkdir(parents=True, exist_ok=True)
    suites = fly_suites(out, duration_s, suite_plants, workers, scheduler)
    (out / SUITES_JSON).write_text(json.dumps(suites, indent=2) + "\n")
    path = out / ROBUSTNESS_MD
    path.write_text(robustness_markdown(fly_robustness(duration_s=duration_s), adaptation_on_soak() if soak else None, suites))
    return path
