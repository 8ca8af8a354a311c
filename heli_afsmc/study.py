"""``heli-afsmc study actuators``: the paper's flight on real actuators, every law, over an ensemble of plants.

The paper claims smooth control efforts for AFSMC, where SMC's switching is one "there is not any
actuator to react" to (section 5, around Fig. 9). This study flies the paper's scenario (figure-8,
wind (5.50)) with every registered law (:func:`heli_controller_node.law_names`), on

* first-order servo lags of 0, 10, 20, 50, 100 and 200 ms on every actuator, with the main rotor's
  flapping lag (0.0682 s) on ``a_s`` and ``b_s``, no delay, rate limit or range (the lag alone);
* the full ``servo`` profile (:data:`heli_common.scenario.SERVO_DEFAULTS`: delay, lag, rate limit,
  range, flapping) and the profiles named by their source, ``ardupilot_sitl`` and ``digital_servo``
  (:data:`heli_common.scenario.PROFILE_DEFAULTS`);
* ideal actuators, for the chattering of the virtual control U (N, N m) above 5 Hz.

The rows (:func:`study_entries`): a law with switching gains flies its sign(S) law (the parameter
file, as the paper) and its smooth law (``config/servo.yaml``, whose rules give SMC, AFSMC and
ISMC a boundary layer) as two rows; a law with no switching term (the cascaded PID), or one the
smooth file gives no boundary layer (a plugin's), is one row, flown on the parameter file and
labelled so: the smooth file changes nothing it has. Every law also flies a ``compensated`` row:
in each case the file ``heli-afsmc design`` writes for that case's actuators with the actuator
compensation on (:func:`write_compensated_files`: the controller's predictor and rate-damping
term, the inverter's lead), and, per actuator profile, the same gains without the compensation
on ideal actuators over the same plants (``ideal_references``: what the compensated law would
track if the actuators were ideal, the targets' reference).

Every (case, row) is an ensemble: the same N plants and starts of the +-20 % class the fronts fly
(:func:`heli_afsmc.front.ensemble_spec`: every Table 2 parameter but g uniform in +-20 %, starts
within 5 m of the path's start; plant i the same in every case and row, so every comparison is
paired), on the sweep's Dask machinery (:func:`heli_afsmc.sweep.run_sweep`: batched tasks, rows
independent of the number of workers), one sweep per case. Per row: the plants it held (not
diverged: :data:`heli_afsmc.analysis.metrics.DIVERGENCE_M`) with the Wilson 95 % interval, the
median MAE after 15 s over the plants it held with its 95 % bootstrap interval (the fronts'
paired resamples of the plants, :mod:`heli_afsmc.analysis.fronts`), and the figure of the nominal
plant from the paper's start (3.6 m off the path), one more sweep: its flights are the table's
nominal column, the chattering table (ideal actuators) and the targets.

It writes ``fig10_actuator_lag.png`` (held fraction and median MAE after 15 s against the lag),
``fig11_control_servo.png`` (Fig. 9 for the full servo profile, every law's smooth row, commanded
and applied Ua; nominal plant), ``actuators.md`` (the tables and the findings that comparison.md
includes, :func:`heli_afsmc.report.comparison_markdown`), ``actuators.json`` (every number in
them) and ``actuators.parquet`` (one row per flight, the sweep's row with ``case`` and
``ensemble``); the sweeps' journals are in ``OUT/actuator_flights``. Every sentence of the
findings is computed from the flights it describes. Beside every case it prints, tabulates and
draws the delay-limited floor (:mod:`heli_afsmc.analysis.floor`): the MAE after 15 s that the
case's actuator delay and lags leave on the scenario's wind even to a controller that knew the
disturbance.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from heli_afsmc.analysis.floor import mae_floor
from heli_afsmc.analysis.metrics import DIVERGENCE_M, U_CHANNELS
from heli_afsmc.report import STUDY_MD
from heli_common.paramspec import DEFAULT_PARAMS_FILE
from heli_common.scenario import PROFILE_DEFAULTS, SERVO_DEFAULTS, Actuators, Scenario
from heli_controller_node.config import ControllerConfig, SwitchingGains
from heli_sim_node.wind import wind_lines

LAGS_MS = (0, 10, 20, 50, 100, 200)
SERVO_PARAMS_FILE = DEFAULT_PARAMS_FILE.with_name("servo.yaml")
PROFILE_CASES = ("servo", "ardupilot_sitl", "digital_servo")
"""The whole-profile cases, each flown on :data:`heli_common.scenario.PROFILE_DEFAULTS`'s entry."""
CASES = ("ideal",) + tuple(f"lag_{ms}" for ms in LAGS_MS) + PROFILE_CASES
"""Every case, in the order of the tables and the figure."""
LAWS = ("sign", "smooth", "compensated", "single")
"""A row's law: the sign(S) law of the parameter file, the smooth law of the smooth file, the law
``heli-afsmc design`` gives each case's actuators with the actuator compensation on, or the one law
of a row that has no smooth variant (:func:`study_entries`)."""
COMPENSATED_DIR = "compensated"
"""Where the study writes each case's compensated parameter file (``OUT/compensated/CASE.yaml``)."""
DEFAULT_PLANTS = 8
"""Plants per row in ``make demo`` (at least 8: the actuator issue's floor for an ensemble row)."""
ROWS_PARQUET = "actuators.parquet"
JOURNAL_DIR = "actuator_flights"
NOMINAL = "nominal"
"""The journal directory (under :data:`JOURNAL_DIR`) of the nominal plant's flights."""
U_LABELS = {"Tm_N": "Tm (N)", "L_Nm": "L (N m)", "M_Nm": "M (N m)", "N_Nm": "N (N m)"}


def lag_actuators(lag_s: float) -> Actuators:
    """A first-order servo lag ``lag_s`` on every actuator with the servo profile's flapping lag, nothing else."""
    return replace(SERVO_DEFAULTS, delay_s=0.0, tau_s=(lag_s,) * 4, rate_limit=(math.inf,) * 4,
                   range=((-math.inf, math.inf),) * 4)


def study_cases(base: Scenario, names: Sequence[str] = CASES) -> list[tuple[str, Scenario]]:
    """``(case, scenario)`` for each name of :data:`CASES` in ``names``: ``base`` on that case's actuators."""
    unknown = [n for n in names if n not in CASES]
    if unknown:
        raise ValueError(f"study actuators: unknown case {unknown[0]!r}; cases: {', '.join(CASES)}")
    out = []
    for name in (n for n in CASES if n in names):
        act = base.actuators if name == "ideal" else PROFILE_DEFAULTS[name] if name in PROFILE_CASES else lag_actuators(int(name[4:]) / 1000.0)
        out.append((name, replace(base, actuators=act)))
    return out


@dataclass(frozen=True)
class Entry:
    """A row of the study: law ``controller`` flying its ``law`` (:data:`LAWS`) with parameter file
    ``params``, or in each case the file ``per_case`` names for it (the compensated rows)."""

    controller: str
    law: str
    params: Path
    note: str = ""  # a single row: why it has no smooth variant
    per_case: tuple[tuple[str, str], ...] = ()

    @property
    def label(self) -> str:
        """The row's label in the sweeps' rows (their ``controller`` column)."""
        return f"{self.controller}:{self.law}"

    def params_for(self, case: str) -> Path:
        """The parameter file this row flies in ``case``."""
        return Path(dict(self.per_case).get(case, self.params))

    def to_dict(self) -> dict:
        out = {"controller": self.controller, "law": self.law, "params": str(self.params), "note": self.note}
        return out | ({"params_by_case": dict(self.per_case)} if self.per_case else {})


def study_entries(files: dict[str, Path], configs: dict[str, ControllerConfig], compensated: dict[str, Path] | None = None) -> list[Entry]:
    """The rows, in registry order: a law whose section has switching gains in both files and a
    boundary layer in the smooth one flies both (``sign`` on ``files["sign"]``, ``smooth`` on
    ``files["smooth"]``); any other flies once (``single``, on ``files["sign"]``): the smooth
    file's rules change nothing such a law has (module doc). With ``compensated`` (case -> the
    file :func:`write_compensated_files` wrote for it) every law also flies a ``compensated`` row:
    the compensation is in front of and behind any law, so every law has one."""
    out = []
    for name, section in configs["sign"].sections.items():
        smooth = configs["smooth"].sections.get(name)
        if isinstance(section, SwitchingGains) and isinstance(smooth, SwitchingGains) and smooth.boundary_layer > 0:
            out += [Entry(name, "sign", files["sign"]), Entry(name, "smooth", files["smooth"])]
        else:
            why = "no switching term" if not isinstance(section, SwitchingGains) else f"no boundary layer in {files['smooth'].name}"
            out.append(Entry(name, "single", files["sign"], f"{why}: one row, flown on {files['sign'].name}"))
        if compensated:
            out.append(Entry(name, "compensated", next(iter(compensated.values())),
                             per_case=tuple((case, str(path)) for case, path in compensated.items())))
    return out


def write_compensated_files(out: Path, cases: list[tuple[str, Scenario]], base_file: Path) -> dict[str, Path]:
    """Per case, ``out/CASE.yaml``: what ``heli-afsmc design --scenario <the case> --params
    base_file --out ...`` writes (the loop gains for the case's actuators with the compensation
    on, the switching gains kept from ``base_file``; :mod:`heli_afsmc.analysis.loop_design`), and
    ``out/CASE_on_ideal.yaml`` (:func:`on_ideal_file`): the same gains without the compensation,
    which ideal actuators do not need (a predictor of a delay that is not there, a lead through
    lags that are not there, would be a different law)."""
    import yaml

    from heli_afsmc.analysis.loop_design import design_loops, parameter_file

    out.mkdir(parents=True, exist_ok=True)
    base = ControllerConfig.from_file(base_file)
    files = {}
    for case, sc in cases:
        design = design_loops(sc.actuators, sc.rates, base, compensation=True)
        path = out / f"{case}.yaml"
        text = parameter_file(design, f"heli-afsmc study actuators, case {case} (heli_afsmc/study.py write_compensated_files)")
        path.write_text(text)
        doc = yaml.safe_load(text)
        doc["heli_controller_node"]["ros__parameters"].pop("compensation", None)
        doc.pop("heli_inverter_node", None)
        on_ideal_file(path).write_text("# " + path.name + "'s gains without the actuator compensation (heli_afsmc/study.py "
                                       "write_compensated_files)\n" + yaml.safe_dump(doc, sort_keys=False))
        files[case] = path
    return files


def on_ideal_file(path: Path) -> Path:
    """The file beside a case's compensated ``path`` with its gains and no compensation."""
    return Path(path).with_name(Path(path).stem + "_on_ideal.yaml")


def case_floors(cases: list[tuple[str, Scenario]]) -> dict[str, float]:
    """Per case, the delay-limited floor of the MAE after 15 s, m, for its scenario's wind and actuators."""
    return {case: mae_floor(wind_lines(sc.wind), sc.actuators, sc.rates.control_hz, sc.duration_s) for case, sc in cases}


# -- the sweeps ------------------------------------------------------------------------------------

def _controllers(entries: list[Entry], case: str) -> list[dict]:
    return [{"name": e.controller, "label": e.label, "params": str(e.params_for(case).resolve())} for e in entries]


@dataclass(frozen=True)
class StudySpecs:
    """The sweep SPECs of the study, each keyed by case: ``ensembles`` (the plants of the class),
    ``nominal`` (Table 2's plant from the case scenario's own start, one sample) and ``references``
    (per actuator profile, its compensated rows' gains flown on ideal actuators without the
    compensation over the same plants: the ideal-actuator figure of the same law, :func:`on_ideal_file`)."""

    ensembles: dict
    nominal: dict
    references: dict


def study_specs(cases: list[tuple[str, Scenario]], entries: list[Entry], plants: int, seed: int | None = None) -> StudySpecs:
    """The study's sweeps (:class:`StudySpecs`; :func:`heli_afsmc.front.ensemble_spec` for the ensembles)."""
    from heli_afsmc.front import ensemble_spec
    from heli_afsmc.sweep import spec_from_dict

    ensembles = {case: ensemble_spec(sc.to_dict(), _controllers(entries, case), plants, seed, f"study actuators, {case}")
                 for case, sc in cases}
    nominal = {case: spec_from_dict({"samples": 1, "scenario": sc.to_dict(), "controllers": _controllers(entries, case)},
                                    source=f"study actuators, {case}, the nominal plant") for case, sc in cases}
    ideal = replace(cases[0][1], actuators=Actuators()).to_dict()
    compensated = [e for e in entries if e.law == "compensated"]
    references = {case: ensemble_spec(ideal, [c | {"params": str(on_ideal_file(Path(c["params"])))} for c in _controllers(compensated, case)],
                                      plants, seed, f"study actuators, {case}'s laws on ideal actuators")
                  for case, _ in cases if case in PROFILE_CASES and compensated}
    return StudySpecs(ensembles, nominal, references)


@dataclass
class StudyFlights:
    """The rows of every sweep of the study by case: ``ensembles``, ``nominal`` and ``references``
    (:class:`StudySpecs`; the sweeps' rows, sorted)."""

    ensembles: dict[str, list[dict]]
    nominal: dict[str, list[dict]]
    wall_s: float
    workers: int
    references: dict[str, list[dict]] = field(default_factory=dict)

    def count(self) -> int:
        return sum(len(rows) for group in (self.ensembles, self.nominal, self.references) for rows in group.values())


def fly_study(out: Path, cases: list[tuple[str, Scenario]], entries: list[Entry], plants: int, seed: int | None = None,
              scheduler: str | None = None, workers: int | None = None, progress: Callable[[str], None] | None = None) -> StudyFlights:
    """Fly the nominal sweep and one ensemble sweep per case on one Dask cluster; journals in ``out/JOURNAL_DIR``."""
    from heli_afsmc.sweep import dask_client, draw_samples, run_sweep

    specs = study_specs(cases, entries, plants, seed)
    for group in (specs.nominal, specs.ensembles, specs.references):
        for spec in group.values():
            draw_samples(spec)  # every scenario is valid before a cluster starts
    start = time.perf_counter()
    with dask_client(scheduler, workers) as client:
        nominal_rows = {case: run_sweep(spec, out / JOURNAL_DIR / NOMINAL / case, client).rows for case, spec in specs.nominal.items()}
        rows = {}
        for case, spec in specs.ensembles.items():
            run = run_sweep(spec, out / JOURNAL_DIR / case, client)
            rows[case] = run.rows
            if progress:
                progress(f"study actuators: {case:14s} {len(run.rows)} flights, {run.wall_s:.1f} s on {run.workers} worker(s)")
        references = {case: run_sweep(spec, out / JOURNAL_DIR / f"{case}_laws_on_ideal", client).rows
                      for case, spec in specs.references.items()}
        n = len(client.scheduler_info()["workers"])
    return StudyFlights(rows, nominal_rows, time.perf_counter() - start, n, references)


# -- the summary -----------------------------------------------------------------------------------

def _none(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _ci(t) -> list[float | None] | None:
    return None if math.isnan(t[0]) else [_none(v) for v in t]


def _held(r: dict) -> bool:
    return r["status"] == "ok" and r.get("mae_after_15s_m") is not None


def ensemble_row(case: str, entry: Entry, rows: list[dict], idx: np.ndarray) -> dict:
    """One row of the study from its flights ``rows`` (one per plant, in plant order) and the
    paired bootstrap resamples ``idx`` (B, N): plants held (not diverged, no error) with the
    Wilson 95 % interval, the median MAE after 15 s over the held plants with its 95 % bootstrap
    interval (:func:`heli_afsmc.analysis.fronts.median_interval`: a resample's median over its held
    plants), the worst max error after 15 s over them, and each plant's status and MAE."""
    from heli_afsmc.analysis.fronts import median_interval
    from heli_afsmc.sweep_report import wilson

    n, held = len(rows), [_held(r) for r in rows]
    k = sum(held)
    mae = np.array([r["mae_after_15s_m"] if h else math.nan for r, h in zip(rows, held)], dtype=float)
    worst = [r["max_error_after_15s_m"] for r, h in zip(rows, held) if h and r.get("max_error_after_15s_m") is not None]
    return {"case": case, **{key: v for key, v in entry.to_dict().items() if key in ("controller", "law")}, "plants": n,
            "held": k, "errors": sum(r["status"] == "error" for r in rows), "held_rate": [k / n, *wilson(k, n)],
            "mae_after_15s_m": _ci(median_interval(mae, idx)), "worst_max_error_after_15s_m": max(worst) if worst else None,
            "status_by_plant": [r["status"] for r in rows], "mae_after_15s_m_by_plant": [_none(v) for v in mae]}


def nominal_flight(case: str, entry: Entry, row: dict) -> dict:
    """The nominal plant's flight of ``entry`` in ``case`` from its sweep row."""
    held = _held(row)
    return {"case": case, "controller": entry.controller, "law": entry.law, "diverged": not held,
            "mae_after_15s_m": row["mae_after_15s_m"] if held else None,
            "max_error_after_15s_m": row.get("max_error_after_15s_m") if held else None,
            "u_hf_rms": {k: row.get(f"chattering.hf_rms_u.{k}") if held else None for k in U_CHANNELS}}


def afsmc_over_smc(rows: list[dict], idx: np.ndarray) -> list[dict]:
    """Per law (sign, smooth) and case where both have that row: AFSMC's median MAE after 15 s over
    SMC's, each over the plants it held, with the paired bootstrap interval (the same resamples of
    the plants for both: :func:`heli_afsmc.analysis.fronts.median_ratio_interval`)."""
    from heli_afsmc.analysis.fronts import median_ratio_interval

    by = {(r["controller"], r["law"], r["case"]): r for r in rows}
    out = []
    for law in ("sign", "smooth", "compensated"):
        for case in dict.fromkeys(r["case"] for r in rows):
            a, b = by.get(("afsmc", law, case)), by.get(("smc", law, case))
            if a is None or b is None:
                continue
            va, vb = (np.array([math.nan if v is None else v for v in r["mae_after_15s_m_by_plant"]]) for r in (a, b))
            out.append({"law": law, "case": case, "ratio": _ci(median_ratio_interval(va, vb, idx))})
    return out


def summarize(cases: list[tuple[str, Scenario]], entries: list[Entry], flights: StudyFlights, files: dict[str, Path],
              floors: dict[str, float], seed: int) -> dict:
    """``actuators.json``: what was flown, each row of each case, the nominal flights, AFSMC against SMC."""
    from heli_afsmc.analysis.fronts import BOOTSTRAP, CONFIDENCE, resamples
    from heli_afsmc.front import BOOTSTRAP_SEED, ENSEMBLE_SPEC

    plants = len(next(iter(flights.ensembles.values()))) // len(entries)
    idx = resamples(plants, np.random.default_rng(BOOTSTRAP_SEED), BOOTSTRAP)
    rows, nominal, references = [], [], []
    for case, _sc in cases:
        for e in entries:
            mine = sorted((r for r in flights.ensembles[case] if r["controller"] == e.label), key=lambda r: r["sample"])
            rows.append(ensemble_row(case, e, mine, idx))
            nominal.append(nominal_flight(case, e, next(r for r in flights.nominal[case] if r["controller"] == e.label)))
            if case in flights.references and e.law == "compensated":
                mine = sorted((r for r in flights.references[case] if r["controller"] == e.label), key=lambda r: r["sample"])
                references.append(ensemble_row(case, e, mine, idx))
    duration = cases[0][1].duration_s
    return {"params": {law: str(p) for law, p in files.items()}, "duration_s": duration, "lags_ms": list(LAGS_MS),
            "cases": [c for c, _ in cases], "servo_profile": SERVO_DEFAULTS.to_dict(),
            "profiles": {n: PROFILE_DEFAULTS[n].to_dict() for n in PROFILE_CASES},
            "floor_mae_after_15s_m": floors, "entries": [e.to_dict() for e in entries],
            "ensemble": {"plants": plants, "seed": seed, "class": str(ENSEMBLE_SPEC.relative_to(ENSEMBLE_SPEC.parents[2])),
                         "bootstrap": BOOTSTRAP, "bootstrap_seed": BOOTSTRAP_SEED, "confidence": CONFIDENCE,
                         "divergence_m": DIVERGENCE_M, "flights": flights.count(),
                         "wall_s": round(flights.wall_s, 1), "workers": flights.workers},
            "rows": rows, "flights": nominal, "afsmc_over_smc": afsmc_over_smc(rows, idx),
            "ideal_references": references}


def run_actuator_study(out: Path, sign_params: Path | None = None, smooth_params: Path | None = None,
                       duration_s: float | None = None, progress: Callable[[str], None] | None = print, plants: int = DEFAULT_PLANTS,
                       workers: int | None = None, scheduler: str | None = None, seed: int | None = None,
                       cases: Sequence[str] = CASES) -> dict:
    """Fly every case of ``cases`` (:data:`CASES`), write the figures, ``actuators.md``,
    ``actuators.json`` and ``actuators.parquet`` into ``out``; return the summary."""
    from heli_afsmc.front import ENSEMBLE_SPEC
    from heli_afsmc.sweep import rows_table
    from heli_common.files import read_yaml

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"sign": Path(sign_params) if sign_params else DEFAULT_PARAMS_FILE, "smooth": Path(smooth_params) if smooth_params else SERVO_PARAMS_FILE}
    configs = {law: ControllerConfig.from_file(path) for law, path in files.items()}
    flown = study_cases(Scenario(rates=configs["sign"].rates).with_duration(duration_s), cases)
    entries = study_entries(files, configs, write_compensated_files(out / COMPENSATED_DIR, flown, files["sign"]))
    floors = case_floors(flown)
    if progress:
        for case, _ in flown:
            progress(f"study actuators: {case:14s} delay-limited floor of the MAE after 15 s {1000 * floors[case]:.2f} mm")
    flights = fly_study(out, flown, entries, plants, seed, scheduler, workers, progress)
    seed = read_yaml(ENSEMBLE_SPEC, "SPEC").get("seed", 0) if seed is None else seed
    summary = summarize(flown, entries, flights, files, floors, seed)
    import pyarrow.parquet as pq

    table = [r | {"case": case, "ensemble": True} for case, rs in flights.ensembles.items() for r in rs]
    table += [r | {"case": case, "ensemble": False} for case, rs in flights.nominal.items() for r in rs]
    table += [r | {"case": f"{case}_laws_on_ideal", "ensemble": True} for case, rs in flights.references.items() for r in rs]
    pq.write_table(rows_table(table), out / ROWS_PARQUET)
    (out / "actuators.json").write_text(json.dumps(summary, indent=2) + "\n")
    if progress:
        for r in summary["rows"]:
            progress(f"study actuators: {r['case']:14s} {r['law']:6s} {r['controller']:5s} {held_cell(r)}, median MAE {median_cell(r)} mm")
    _fig10(summary, out)
    fig11 = [e for e in entries if e.law != "sign"]
    _fig11(dict(flown).get("servo"), fig11, out)
    (out / STUDY_MD).write_text(study_markdown(summary))
    return summary


# -- tables and findings -----------------------------------------------------------------------------

def _find(summary: dict, controller: str, law: str, case: str, key: str = "flights") -> dict | None:
    """The nominal flight (``key`` "flights") or ensemble row (``key`` "rows") of a row in a case, or None."""
    return next((f for f in summary[key] if f["controller"] == controller and f["law"] == law and f["case"] == case), None)


def _mm(f: dict) -> str:
    return "diverged" if f["diverged"] else f"{1000 * f['mae_after_15s_m']:.1f}"


def law_text(entry: dict, summary: dict) -> str:
    """How the tables name a row's law: ``sign(S), heli_afsmc.yaml``, ``smooth, servo.yaml``, or a single row's note."""
    if entry["law"] == "single":
        return entry["note"]
    if entry["law"] == "compensated":
        return f"compensated, heli-afsmc design per case ({COMPENSATED_DIR}/CASE.yaml)"
    return ("sign(S), " if entry["law"] == "sign" else "smooth, ") + Path(entry["params"]).name


def row_name(controller: str, law: str) -> str:
    """A row in words: ``AFSMC sign``, ``SMC smooth``, ``PID`` (a single row)."""
    from heli_afsmc.palette import law_label

    return law_label(controller) + ("" if law == "single" else f" {law}")


def case_name(case: str) -> str:
    return case if case == "ideal" else f"lag {case[4:]} ms" if case.startswith("lag_") else f"{case} profile"


def held_cell(r: dict) -> str:
    rate, lo, hi = r["held_rate"]
    return f"{r['held']}/{r['plants']} ({100 * lo:.0f}-{100 * hi:.0f} %)" + (f", {r['errors']} error(s)" if r["errors"] else "")


def median_cell(r: dict) -> str:
    m = r["mae_after_15s_m"]
    return "none held" if m is None else f"{1000 * m[0]:.1f} [{1000 * m[1]:.1f}, {1000 * m[2]:.1f}]"


def actuator_table(summary: dict) -> list[str]:
    """The study's table, one line per line, from its summary (``actuators.json``): a line per
    case and row with the nominal plant's MAE after 15 s, the plants held with their Wilson
    interval, the median MAE over them with its bootstrap interval and the case's delay-limited
    floor; in ``actuators.md`` and, generated, in the README."""
    ens, floors = summary["ensemble"], summary["floor_mae_after_15s_m"]
    lines = [f"| case | controller | law | nominal plant (mm) | held, of {ens['plants']} plants (95 % Wilson) | "
             "median over the held plants (mm, 95 % bootstrap) | floor (mm) |", "|---|---|---|---|---|---|---|"]
    for case in summary["cases"]:
        for e in summary["entries"]:
            r = _find(summary, e["controller"], e["law"], case, "rows")
            f = _find(summary, e["controller"], e["law"], case)
            lines.append(f"| {case_name(case)} | {e['controller'].upper()} | {law_text(e, summary)} | {_mm(f)} | {held_cell(r)} | "
                         f"{median_cell(r)} | {1000 * floors[case]:.2f} |")
    return lines


def study_markdown(summary: dict) -> str:
    """The tables and findings of the study, from its summary (``actuators.json``)."""
    ens = summary["ensemble"]
    lines = ["## Real actuators: servo lag, flapping and the smooth laws", "",
             f"`heli-afsmc study actuators` (offline engine, {summary['duration_s']:g} s flights of the paper's scenario, every "
             f"registered law). Each case and row is flown over the same {ens['plants']} plants and starts of the +-20 % class "
             f"({ens['class']}, seed {ens['seed']}: every Table 2 parameter but g, starts within 5 m of the path's start), paired "
             f"across cases and rows; a plant is held when its flight did not diverge (left the path by more than "
             f"{ens['divergence_m']:g} m or stopped). Medians of the MAE after 15 s are over the held plants, with 95 % "
             f"percentile-bootstrap intervals ({ens['bootstrap']} paired resamples of the plants, seed {ens['bootstrap_seed']}); "
             "the nominal column is Table 2's plant from the paper's start (3.6 m off the path). "
             f"{ens['flights']} flights, {ens['wall_s']:g} s on {ens['workers']} Dask worker(s). The lag cases put a first-order "
             "lag on every actuator and the rotor's flapping lag (0.0682 s) on a_s, b_s, which also lags the body's roll and "
             "pitch rates; the servo case is the legacy `servo` profile (50 ms delay, 20 ms lag, rate limits and ranges, "
             "flapping), the ardupilot_sitl and digital_servo cases the profiles named by their source (heli_common/scenario.py). "
             "Sign laws use the parameter file's gains (the paper gives none: the file states the rule of each); the smooth laws "
             "config/servo.yaml (its rules are in the file); the compensated rows, for every law, the file `heli-afsmc design` "
             "writes for each case's actuators with the actuator compensation on (the controller's predictor over the delay and "
             "the rotor's rate damping, the inverter's lead through the servo and flapping lags; OUT/compensated/CASE.yaml); "
             "the sliding laws share every gain except their own (eta, AFSMC's adaptation, ISMC's integral). "
             "Inside the boundary layer (|S| < phi) a smooth law is linear: eta sat(S / phi) = "
             "(eta / phi) S, a proportional gain beside k, so there the smooth laws are linear sliding-surface controllers with "
             "no switching, and AFSMC's eta acts like SMC's. A law with no switching term (PID) has no smooth variant: it is one "
             "row, flown on the parameter file.", "",
             "![Fig. 10](fig10_actuator_lag.png)", ""] + actuator_table(summary) + ["", FLOOR_SENTENCE]
    ref = _find(summary, "smc", "sign", "ideal")
    ref = ref["u_hf_rms"] if ref else None
    lines += ["", "High-frequency content of the virtual control U on ideal actuators, nominal plant (RMS after a 5 Hz high-pass, "
              "t >= 15 s):", "",
              "| controller | law | " + " | ".join(U_LABELS[k] for k in U_CHANNELS) + " | max ratio to sign-SMC |",
              "|---|---|" + "---|" * len(U_CHANNELS) + "---|"]
    for e in summary["entries"]:
        hf = _find(summary, e["controller"], e["law"], "ideal")["u_hf_rms"]
        ratio = _max_ratio(hf, ref)
        law = e["note"].split(":")[0] if e["law"] == "single" else e["law"]
        lines.append(f"| {e['controller'].upper()} | {law} | " + " | ".join("n/a" if hf[k] is None else f"{hf[k]:.3g}" for k in U_CHANNELS)
                     + f" | {'n/a' if ratio is None else f'{100 * ratio:.2g} %'} |")
    lines += ["", "![Fig. 11](fig11_control_servo.png)", "", "What this measures:", ""]
    lines += [f"- {s}" for s in findings(summary)]
    lines.append("")
    return "\n".join(lines)


FLOOR_SENTENCE = (
    "The floor column is the MAE after 15 s that each case's actuators leave on eq 5.50's wind (1 m/s^2 at pi rad/s) even "
    "to a controller that knew the disturbance: the residual |1 - G(i pi)| per unit of disturbance, G the chain of delay, "
    "servo and flapping lags (2 sin(omega T / 2) for a delay T) and half a control period of hold, moved by the residual over "
    "omega^2 on each world axis (heli_afsmc/analysis/floor.py).")


def _max_ratio(hf: dict | None, ref: dict | None) -> float | None:
    if hf is None or ref is None:
        return None
    vals = [hf[k] / ref[k] for k in U_CHANNELS if hf[k] is not None and ref[k]]
    return max(vals) if len(vals) == len(U_CHANNELS) else None


def _ratio_words(c: dict, a: dict, b: dict) -> str:
    """AFSMC's row ``a`` against SMC's ``b`` in one case, with their ratio ``c`` (:func:`afsmc_over_smc`)."""
    if not a["held"] and not b["held"]:
        return "both lost every plant"
    if not a["held"] or not b["held"]:
        lost, kept = ("AFSMC", b) if not a["held"] else ("SMC", a)
        return f"{lost} lost every plant, {'SMC' if lost == 'AFSMC' else 'AFSMC'} held {kept['held']}/{kept['plants']}"
    r, lo, hi = c["ratio"]
    word = "AFSMC better" if hi < 1 else "AFSMC worse" if lo > 1 else "not distinguishable"
    return f"{r:.2g} [{lo:.2g}, {hi:.2g}] ({word})"


def _held_sentence(summary: dict, e: dict) -> str:
    """Where row ``e`` held every plant, some, none."""
    rows = [_find(summary, e["controller"], e["law"], case, "rows") for case in summary["cases"]]
    every = [case_name(r["case"]) for r in rows if r["held"] == r["plants"]]
    some = [f"{case_name(r['case'])} ({r['held']}/{r['plants']})" for r in rows if 0 < r["held"] < r["plants"]]
    none = [case_name(r["case"]) for r in rows if r["held"] == 0]
    parts = [f"held every plant: {', '.join(every)}" if every else "held every plant in no case",
             *([f"some: {', '.join(some)}"] if some else []), *([f"none: {', '.join(none)}"] if none else [])]
    return f"{row_name(e['controller'], e['law'])} ({law_text(e, summary)}): " + "; ".join(parts) + "."


def findings(summary: dict) -> list[str]:
    """The study's findings, one sentence each, computed from its summary (``actuators.json``)."""
    n = summary["ensemble"]["plants"]
    out = [f"Plants held (of {n}; a plant is lost when its flight diverges, 50 m criterion) per row:"]
    out = [out[0] + " " + " ".join(_held_sentence(summary, e) for e in summary["entries"])]
    for law in ("sign", "smooth", "compensated"):
        comps = [c for c in summary["afsmc_over_smc"] if c["law"] == law]
        if comps:
            parts = [f"{case_name(c['case'])}: " + _ratio_words(c, _find(summary, "afsmc", law, c["case"], "rows"),
                                                                 _find(summary, "smc", law, c["case"], "rows")) for c in comps]
            out.append(f"{law} laws, AFSMC's median MAE after 15 s over SMC's (each over the plants it held; 95 % paired bootstrap): "
                       + "; ".join(parts) + ".")
    best = []
    for case in summary["cases"]:
        full = [r for r in summary["rows"] if r["case"] == case and r["held"] == r["plants"] and r["mae_after_15s_m"] is not None]
        if full:
            r = min(full, key=lambda r: r["mae_after_15s_m"][0])
            best.append(f"{case_name(case)}: {row_name(r['controller'], r['law'])} {1000 * r['mae_after_15s_m'][0]:.1f} mm")
        else:
            best.append(f"{case_name(case)}: no row held every plant")
    out.append("Lowest median MAE after 15 s among the rows that held every plant: " + "; ".join(best) + ".")
    out += _targets(summary)
    return out


def _targets(summary: dict) -> list[str]:
    """The smooth-AFSMC targets, measured on the ensemble (and the nominal plant's chattering)."""
    out = []
    a50, full = _find(summary, "afsmc", "smooth", "lag_50", "rows"), _find(summary, "afsmc", "smooth", "servo", "rows")
    if a50 is not None:
        m = a50["mae_after_15s_m"]
        met = a50["held"] == a50["plants"] and m is not None and m[2] <= 0.005
        out.append("Target, smooth AFSMC within 5 mm after 15 s with a 50 ms lag on every plant: held "
                   f"{a50['held']}/{a50['plants']}" + ("" if m is None else f", median {median_cell(a50)} mm")
                   + (": met." if met else ": not met."))
    if full is not None:
        worst = full["worst_max_error_after_15s_m"]
        met = full["held"] == full["plants"] and worst is not None and worst <= 0.01
        out.append("Target, smooth AFSMC within 1 cm after 15 s on the full servo profile, never diverged: held "
                   f"{full['held']}/{full['plants']}" + ("" if worst is None else f", worst max error {1000 * worst:.1f} mm over the held plants")
                   + (": met." if met else ": not met."))
    a, s = _find(summary, "afsmc", "smooth", "ideal"), _find(summary, "smc", "sign", "ideal")
    if a is not None and s is not None:
        ratio = _max_ratio(a["u_hf_rms"], s["u_hf_rms"])
        out.append("Target, smooth AFSMC's > 5 Hz RMS of U below 2 % of sign-SMC's on every channel (ideal actuators, nominal plant): "
                   + ("n/a" if ratio is None else f"largest ratio {100 * ratio:.2g} %" + (": met." if ratio < 0.02 else ": not met.")))
    out += _compensated_targets(summary)
    return out


COMPENSATED_MAE_M = 0.040
"""Target: compensated AFSMC's median MAE after 15 s on each realistic profile (issue 24)."""
COMPENSATED_OVER_IDEAL = 1.5
"""Target: that median over the same law's on ideal actuators, at most."""
COMPENSATED_HF = 0.01
"""Target: compensated AFSMC's > 5 Hz RMS of U over sign-SMC's on ideal actuators, every channel, below."""


def _compensated_targets(summary: dict) -> list[str]:
    """Per actuator profile: the compensated AFSMC row against the targets, with what misses and by how much."""
    out = []
    ref_smc = _find(summary, "smc", "sign", "ideal")
    for case in (c for c in summary["cases"] if c in PROFILE_CASES):
        r = _find(summary, "afsmc", "compensated", case, "rows")
        if r is None:
            continue
        ideal = next((x for x in summary.get("ideal_references", []) if x["controller"] == "afsmc" and x["case"] == case), None)
        m, mi = r["mae_after_15s_m"], None if ideal is None else ideal["mae_after_15s_m"]
        parts = [f"held {r['held']}/{r['plants']}" + ("" if r["held"] == r["plants"] else " (target: no divergence, not met)")]
        if m is not None:
            parts.append(f"median {1000 * m[0]:.1f} mm (target <= {1000 * COMPENSATED_MAE_M:.0f} mm: {'met' if m[0] <= COMPENSATED_MAE_M else 'not met'})")
        if m is not None and mi is not None:
            ratio = m[0] / mi[0]
            parts.append(f"{ratio:.2f}x the same law on ideal actuators ({1000 * mi[0]:.1f} mm; target <= {COMPENSATED_OVER_IDEAL:g}x: "
                         f"{'met' if ratio <= COMPENSATED_OVER_IDEAL else 'not met'})")
        f = _find(summary, "afsmc", "compensated", case)
        ratio = None if f is None or ref_smc is None else _max_ratio(f["u_hf_rms"], ref_smc["u_hf_rms"])
        parts.append("> 5 Hz RMS of U " + ("n/a (nominal plant diverged)" if ratio is None else
                                           f"at most {100 * ratio:.2g} % of sign-SMC's on ideal actuators (target < {100 * COMPENSATED_HF:g} %: "
                                           f"{'met' if ratio < COMPENSATED_HF else 'not met'})"))
        out.append(f"Target, compensated AFSMC on the {case} profile (heli-afsmc design, floor {1000 * summary['floor_mae_after_15s_m'][case]:.1f} mm): "
                   + "; ".join(parts) + ".")
    return out


# -- figures ---------------------------------------------------------------------------------------

FIG10_LAW_STYLE = {"sign": ("--", "o"), "smooth": ("-", "s"), "compensated": ((0, (5, 1, 1, 1)), "D"), "single": ("-.", "^")}
"""Fig. 10's line style and marker of each law (the colour is the controller's, :mod:`heli_afsmc.palette`)."""


def _fig10(summary: dict, out: Path) -> Path:
    """Per row: the fraction of the plants held (upper panels, Wilson intervals) and the median MAE
    after 15 s over the held plants (lower panels, bootstrap intervals; the nominal plant's figure a
    hollow marker) against the servo lag on a true (linear) ms scale, the ideal actuators and each
    actuator profile as their own columns beside it, and the delay-limited floor of every case
    (:mod:`heli_afsmc.analysis.floor`) as a dotted grey line or mark."""
    from heli_afsmc.figures import plt, save_figure
    from heli_afsmc.palette import law_color

    floors, entries = summary["floor_mae_after_15s_m"], summary["entries"]
    have = set(summary["cases"])
    columns = [(k, cs) for k, cs in (("ideal", ["ideal"]), ("lag", [f"lag_{ms}" for ms in LAGS_MS])) + tuple((p, [p]) for p in PROFILE_CASES)
               if all(c in have for c in cs)]
    fig = plt.figure(figsize=(12, 7.5))
    gs = fig.add_gridspec(2, len(columns), height_ratios=[1.6, 4], width_ratios=[6 if k == "lag" else 1.2 for k, _ in columns],
                          hspace=0.08, wspace=0.06)
    mae_axes, held_axes = [], []
    n = len(entries)
    for j, (kind, cases) in enumerate(columns):
        h = fig.add_subplot(gs[0, j], sharey=held_axes[0] if held_axes else None)
        a = fig.add_subplot(gs[1, j], sharex=h, sharey=mae_axes[0] if mae_axes else None)
        held_axes.append(h)
        mae_axes.append(a)
        for i, e in enumerate(entries):
            ls, marker = FIG10_LAW_STYLE[e["law"]]
            color = law_color(e["controller"])
            rows = [_find(summary, e["controller"], e["law"], c, "rows") for c in cases]
            nom = [_find(summary, e["controller"], e["law"], c) for c in cases]
            off = i - (n - 1) / 2
            x = np.array(LAGS_MS, dtype=float) + 1.2 * off if kind == "lag" else np.array([0.8 * off / max(n - 1, 1)])
            style = dict(ls=ls if kind == "lag" else "none", marker=marker, color=color, ms=4)
            rate = np.array([r["held_rate"] for r in rows], dtype=float)
            h.errorbar(x, rate[:, 0], yerr=[rate[:, 0] - rate[:, 1], rate[:, 2] - rate[:, 0]], elinewidth=0.8, capsize=0, **style)
            med = np.array([[np.nan] * 3 if r["mae_after_15s_m"] is None else r["mae_after_15s_m"] for r in rows], dtype=float)
            a.errorbar(x, med[:, 0], yerr=[med[:, 0] - med[:, 1], med[:, 2] - med[:, 0]], elinewidth=0.8, capsize=0,
                       label=f"{row_name(e['controller'], e['law'])}", **style)
            a.plot(x, [np.nan if f["diverged"] else f["mae_after_15s_m"] for f in nom], marker, mfc="none", mec=color, ms=7, ls="none")
        floor_x = np.array(LAGS_MS, dtype=float) if kind == "lag" else np.array([-0.45, 0.45])
        floor_y = [floors[c] for c in cases] if kind == "lag" else [floors[cases[0]]] * 2
        a.plot(floor_x, floor_y, ":", color="0.3", lw=1.5, label="delay-limited floor (eq 5.50 wind)" if kind == "lag" else None)
        a.set_yscale("log")
        for ax in (a, h):
            ax.grid(alpha=0.3, which="both")
        h.tick_params(labelbottom=False)
        h.set_ylim(-0.05, 1.05)
        if kind != "lag":
            a.set_xlim(-0.5, 0.5)
            a.set_xticks([0.0], ["ideal\nactuators" if kind == "ideal" else kind.replace("_", "\n") + "\nprofile"], fontsize=8)
        else:
            a.set_xlim(-8, 208)
            a.set_xticks(list(LAGS_MS))
            a.set_xlabel("servo lag on every actuator, ms (linear scale); the rotor's flapping lag, 68 ms, on a_s and b_s")
            h.set_title(f"plants held of {summary['ensemble']['plants']} (not diverged, 50 m), 95 % Wilson interval", fontsize=9)
        if j:
            a.tick_params(labelleft=False)
            h.tick_params(labelleft=False)
    mae_axes[0].set_ylabel("median MAE after 15 s over the held plants (m)\n95 % bootstrap; hollow: nominal plant")
    held_axes[0].set_ylabel("fraction held")
    lag_ax = next((a for a, (k, _) in zip(mae_axes, columns) if k == "lag"), mae_axes[0])
    handles, labels = lag_ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.02), ncol=4, fontsize=9, frameon=False)
    fig.suptitle(f"Fig. 10 - tracking against actuator lag (paper's figure-8), every law over {summary['ensemble']['plants']} plants")
    return save_figure(fig, out / "fig10_actuator_lag.png")


FIG11_ZOOM_S = 1.0


def _fig11(scenario: Scenario | None, entries: list[Entry], out: Path) -> Path | None:
    """Fig. 11: the control efforts of ``entries`` (every law's smooth or single row) on the full
    servo profile, nominal plant, flown here for their records (the same flights as the nominal
    sweep's: both engines of a flight are deterministic). None without the servo case."""
    if scenario is None or not entries:
        return None
    from heli_afsmc.engines.offline import fly_scenario
    from heli_afsmc.figures import control_figure, default_zoom
    from heli_afsmc.palette import series_styles
    from heli_inverter_node.config import load_lead, load_limits

    records = {}
    for e in entries:
        config = ControllerConfig.from_file(e.params)
        records[e.controller] = fly_scenario(scenario, config, e.controller, limits=load_limits(e.params),
                                              lead=load_lead(e.params)).record
    # Smooth laws: a 1 s zoom shows their commands as lines and the servos' lag behind them.
    return control_figure(records, series_styles((c, c) for c in records), default_zoom(records.values(), FIG11_ZOOM_S),
                          "Fig. 11 - control efforts on the servo profile (smooth laws; PID: no switching term), nominal plant: "
                          "commanded Ua (range shaded, ticks in the zoom) and applied Ua (line)", out / "fig11_control_servo.png",
                          applied=True)
