"""``heli-afsmc study actuators``: the paper's flight on real actuators (offline engine).

The paper claims smooth control efforts for AFSMC, where SMC's switching is one "there is not any
actuator to react" to (section 5, around Fig. 9). This study flies the paper's scenario (figure-8,
wind (5.50), start 3.6 m off the path) with SMC and AFSMC, each with its sign(S) law (the parameter
file, as the paper) and with the servo-aware smooth law (``config/servo.yaml``), on

* first-order servo lags of 0, 10, 20, 50, 100 and 200 ms on every actuator, with the main rotor's
  flapping lag (0.0682 s) on ``a_s`` and ``b_s``, no delay, rate limit or range (the lag alone);
* the full ``servo`` profile (:data:`heli_common.scenario.SERVO_DEFAULTS`: delay, lag, rate limit,
  range, flapping) and the profiles named by their source, ``ardupilot_sitl`` and ``digital_servo``
  (:data:`heli_common.scenario.PROFILE_DEFAULTS`);
* ideal actuators, for the chattering of the virtual control U (N, N m) above 5 Hz.

It writes ``fig10_actuator_lag.png`` (MAE after 15 s against the lag), ``fig11_control_servo.png``
(Fig. 9 for the full servo profile, commanded and applied Ua), ``actuators.md`` (the table and the
paragraph that comparison.md includes, :func:`heli_afsmc.report.comparison_markdown`) and
``actuators.json`` (every number in them). Every sentence of the paragraph is computed from the
flights it describes. Beside every case it prints, tabulates and draws the delay-limited floor
(:mod:`heli_afsmc.analysis.floor`): the MAE after 15 s that the case's actuator delay and lags
leave on the scenario's wind even to a controller that knew the disturbance.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from heli_afsmc.analysis.floor import mae_floor
from heli_afsmc.analysis.metrics import FlightRecord, chattering, compute_metrics
from heli_afsmc.engines.offline import fly_scenario
from heli_afsmc.report import STUDY_MD
from heli_common.paramspec import DEFAULT_PARAMS_FILE
from heli_common.scenario import PROFILE_DEFAULTS, SERVO_DEFAULTS, Actuators, Scenario
from heli_controller_node.config import ControllerConfig
from heli_inverter_node.config import load_limits
from heli_sim_node.wind import wind_lines

LAGS_MS = (0, 10, 20, 50, 100, 200)
CONTROLLERS = ("smc", "afsmc")
LAWS = ("sign", "smooth")
SERVO_PARAMS_FILE = DEFAULT_PARAMS_FILE.with_name("servo.yaml")
PROFILE_CASES = ("servo", "ardupilot_sitl", "digital_servo")
"""The whole-profile cases, each flown on :data:`heli_common.scenario.PROFILE_DEFAULTS`'s entry."""
U_NAMES = ("Tm", "Q1", "Q2", "Q3")
U_UNITS = ("N", "N m", "N m", "N m")


def lag_actuators(lag_s: float) -> Actuators:
    """A first-order servo lag ``lag_s`` on every actuator with the servo profile's flapping lag, nothing else."""
    return replace(SERVO_DEFAULTS, delay_s=0.0, tau_s=(lag_s,) * 4, rate_limit=(math.inf,) * 4,
                   range=((-math.inf, math.inf),) * 4)


@dataclass
class Flight:
    controller: str
    law: str
    case: str  # "lag_<ms>", a PROFILE_CASES name or "ideal"
    mae_after_15s_m: float | None
    max_error_after_15s_m: float | None
    diverged: bool
    u_hf_rms: dict[str, float | None]  # > 5 Hz RMS of U per channel, N and N m
    record: FlightRecord

    def summary(self) -> dict:
        return {"controller": self.controller, "law": self.law, "case": self.case, "mae_after_15s_m": self.mae_after_15s_m,
                "max_error_after_15s_m": self.max_error_after_15s_m, "diverged": self.diverged, "u_hf_rms": self.u_hf_rms}


def _fly(scenario: Scenario, config: ControllerConfig, controller: str, law: str, case: str, limits) -> Flight:
    rec = fly_scenario(scenario, config, controller, limits=limits).record
    m = compute_metrics(rec)
    hf = chattering(rec.t_command, rec.virtual_control)["hf_rms"]
    return Flight(controller, law, case, None if m["diverged"] else m["mae_after_15s_m"],
                  None if m["diverged"] else m["max_error_after_15s_m"], bool(m["diverged"]),
                  dict(zip(U_NAMES, hf.values())), rec)


def run_actuator_study(out: Path, sign_params: Path | None = None, smooth_params: Path | None = None,
                       duration_s: float | None = None, progress=print) -> dict:
    """Fly every case, write the figures, ``actuators.md`` and ``actuators.json`` into ``out``; return the summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"sign": Path(sign_params) if sign_params else DEFAULT_PARAMS_FILE, "smooth": Path(smooth_params) if smooth_params else SERVO_PARAMS_FILE}
    configs = {law: ControllerConfig.from_file(path) for law, path in files.items()}
    limits = load_limits(files["sign"])
    base = Scenario(rates=configs["sign"].rates).with_duration(duration_s)
    cases = [(f"lag_{ms}", replace(base, actuators=lag_actuators(ms / 1000.0))) for ms in LAGS_MS]
    cases += [(name, replace(base, actuators=PROFILE_DEFAULTS[name])) for name in PROFILE_CASES] + [("ideal", base)]
    floors = case_floors(cases)
    flights: list[Flight] = []
    for case, scenario in cases:
        if progress:
            progress(f"study actuators: {case:14s} delay-limited floor of the MAE after 15 s {1000 * floors[case]:.2f} mm")
        for law in LAWS:
            for controller in CONTROLLERS:
                f = _fly(scenario, configs[law], controller, law, case, limits)
                flights.append(f)
                if progress:
                    mae = "diverged" if f.diverged else f"{1000 * f.mae_after_15s_m:.1f} mm"
                    progress(f"study actuators: {case:14s} {law:6s} {controller:5s} MAE after 15 s {mae}")
    summary = {"params": {law: str(p) for law, p in files.items()}, "duration_s": base.duration_s, "lags_ms": list(LAGS_MS),
               "servo_profile": SERVO_DEFAULTS.to_dict(), "profiles": {n: PROFILE_DEFAULTS[n].to_dict() for n in PROFILE_CASES},
               "floor_mae_after_15s_m": floors, "flights": [f.summary() for f in flights]}
    (out / "actuators.json").write_text(json.dumps(summary, indent=2) + "\n")
    _fig10(flights, out, floors)
    _fig11([f for f in flights if f.case == "servo" and f.law == "smooth"], out)
    (out / STUDY_MD).write_text(study_markdown(summary))
    return summary


def case_floors(cases: list[tuple[str, Scenario]]) -> dict[str, float]:
    """Per case, the delay-limited floor of the MAE after 15 s, m, for its scenario's wind and actuators."""
    return {case: mae_floor(wind_lines(sc.wind), sc.actuators, sc.rates.control_hz, sc.duration_s) for case, sc in cases}


def _find(summary: dict, controller: str, law: str, case: str) -> dict:
    return next(f for f in summary["flights"] if f["controller"] == controller and f["law"] == law and f["case"] == case)


def _mm(f: dict) -> str:
    return "diverged" if f["diverged"] else f"{1000 * f['mae_after_15s_m']:.1f}"


LAW_LABELS = {"sign": "sign(S), config/heli_afsmc.yaml", "smooth": "smooth, config/servo.yaml"}


def actuator_table(summary: dict) -> list[str]:
    """The study's MAE table (mm after 15 s), one line per row, with the delay-limited floor as its
    last row, from its summary (``actuators.json``): in ``actuators.md`` and, generated, in the README."""
    lags = summary["lags_ms"]
    columns = ["ideal"] + [f"lag_{ms}" for ms in lags] + list(PROFILE_CASES)
    lines = ["| controller | law | ideal | " + " | ".join(f"lag {ms} ms" for ms in lags) + " | "
             + " | ".join(f"{p} profile" for p in PROFILE_CASES) + " |",
             "|---|---|---|" + "---|" * (len(lags) + len(PROFILE_CASES))]
    for law in LAWS:
        for c in CONTROLLERS:
            row = [_mm(_find(summary, c, law, case)) for case in columns]
            lines.append(f"| {c.upper()} | {LAW_LABELS[law]} | " + " | ".join(row) + " |")
    floors = summary["floor_mae_after_15s_m"]
    lines.append("| floor | delay-limited | " + " | ".join(f"{1000 * floors[c]:.2f}" for c in columns) + " |")
    return lines


def study_markdown(summary: dict) -> str:
    """The table and paragraph of the study, from its summary (``actuators.json``)."""
    lines = ["## Real actuators: servo lag, flapping and the smooth laws", "",
             f"`heli-afsmc study actuators` (offline engine, {summary['duration_s']:g} s flights of the paper's scenario). "
             "MAE after 15 s in mm (diverged: the flight left the path by more than 50 m or stopped). The lag columns put a "
             "first-order lag on every actuator and the rotor's flapping lag (0.0682 s) on a_s, b_s, which also lags the body's roll "
             "and pitch rates; the servo column is the legacy `servo` profile (50 ms delay, 20 ms lag, rate limits and ranges, "
             "flapping), the ardupilot_sitl and digital_servo columns the profiles named by their source (heli_common/scenario.py). "
             "Sign laws use the parameter file's gains (the paper gives none: the file states the rule of each); the smooth laws "
             "config/servo.yaml (its rules are in the file); both controllers share every gain except eta. Inside the boundary "
             "layer (|S| < phi) a smooth law is linear: eta sat(S / phi) = (eta / phi) S, a proportional gain beside k, so there "
             "the smooth laws are linear sliding-surface controllers with no switching, and AFSMC's eta acts like SMC's.", "",
             "![Fig. 10](fig10_actuator_lag.png)", ""] + actuator_table(summary) + ["", FLOOR_SENTENCE]
    ref = _find(summary, "smc", "sign", "ideal")["u_hf_rms"]
    lines += ["", "High-frequency content of the virtual control U on ideal actuators (RMS after a 5 Hz high-pass, t >= 15 s):", "",
              "| controller | law | " + " | ".join(f"{n} ({u})" for n, u in zip(U_NAMES, U_UNITS)) + " | max ratio to sign-SMC |",
              "|---|---|" + "---|" * len(U_NAMES) + "---|"]
    for law in LAWS:
        for c in CONTROLLERS:
            hf = _find(summary, c, law, "ideal")["u_hf_rms"]
            ratio = _max_ratio(hf, ref)
            lines.append(f"| {c.upper()} | {law} | " + " | ".join("n/a" if hf[n] is None else f"{hf[n]:.3g}" for n in U_NAMES)
                         + f" | {'n/a' if ratio is None else f'{100 * ratio:.2g} %'} |")
    lines += ["", "![Fig. 11](fig11_control_servo.png)", "", "What this measures:", ""]
    lines += [f"- {s}" for s in findings(summary)]
    lines.append("")
    return "\n".join(lines)


FLOOR_SENTENCE = (
    "The floor row is the MAE after 15 s that each case's actuators leave on eq 5.50's wind (1 m/s^2 at pi rad/s) even "
    "to a controller that knew the disturbance: the residual |1 - G(i pi)| per unit of disturbance, G the chain of delay, "
    "servo and flapping lags (2 sin(omega T / 2) for a delay T) and half a control period of hold, moved by the residual over "
    "omega^2 on each world axis (heli_afsmc/analysis/floor.py).")


def _max_ratio(hf: dict, ref: dict) -> float | None:
    vals = [hf[n] / ref[n] for n in U_NAMES if hf[n] is not None and ref[n]]
    return max(vals) if len(vals) == len(U_NAMES) else None


def _cmp(a: dict, b: dict) -> str:
    """How AFSMC's flight ``a`` compares with SMC's ``b``."""
    if a["diverged"] and b["diverged"]:
        return "both diverge"
    if a["diverged"]:
        return "AFSMC diverges, SMC does not"
    if b["diverged"]:
        return "SMC diverges, AFSMC does not"
    r = a["mae_after_15s_m"] / b["mae_after_15s_m"]
    return f"AFSMC's MAE is {r:.2g} of SMC's" + (" (AFSMC better)" if r < 1 else " (AFSMC not better)")


def findings(summary: dict) -> list[str]:
    """The study's findings, one sentence each, computed from its summary (``actuators.json``)."""
    lags = summary["lags_ms"]
    out = []
    for law in LAWS:
        parts = [f"{ms} ms: {_cmp(_find(summary, 'afsmc', law, f'lag_{ms}'), _find(summary, 'smc', law, f'lag_{ms}'))}" for ms in lags]
        held = [ms for ms in lags if not _find(summary, "afsmc", law, f"lag_{ms}")["diverged"]]
        out.append(f"{law} laws: " + "; ".join(parts) + ". "
                   + ("AFSMC diverges (50 m criterion) at every lag" if not held else
                      "AFSMC does not diverge (50 m criterion) at any lag" if len(held) == len(lags) else
                      f"AFSMC does not diverge (50 m criterion) at {', '.join(str(ms) for ms in held)} ms of lag") + ".")
        out.append(f"{law} laws on the full servo profile: {_cmp(_find(summary, 'afsmc', law, 'servo'), _find(summary, 'smc', law, 'servo'))}.")
    a50 = _find(summary, "afsmc", "smooth", "lag_50")
    full = _find(summary, "afsmc", "smooth", "servo")
    out.append("Target, smooth AFSMC within 5 mm after 15 s with a 50 ms lag: "
               + ("measured: diverged: not met." if a50["diverged"] else
                  f"measured {_mm(a50)} mm: " + ("met." if a50["mae_after_15s_m"] <= 0.005 else "not met.")))
    worst = full["max_error_after_15s_m"]
    ok_full = not full["diverged"] and worst is not None and worst <= 0.01
    out.append("Target, smooth AFSMC within 1 cm after 15 s on the full servo profile, never diverged: "
               + ("measured: diverged" if full["diverged"] else f"MAE {_mm(full)} mm"
                  + ("" if worst is None else f", max {1000 * worst:.1f} mm"))
               + (": met." if ok_full else ": not met."))
    ratio = _max_ratio(_find(summary, "afsmc", "smooth", "ideal")["u_hf_rms"], _find(summary, "smc", "sign", "ideal")["u_hf_rms"])
    out.append("Target, smooth AFSMC's > 5 Hz RMS of U below 2 % of sign-SMC's on every channel (ideal actuators): "
               + ("n/a" if ratio is None else f"largest ratio {100 * ratio:.2g} %" + (": met." if ratio < 0.02 else ": not met.")))
    return out


FIG10_LAW_STYLE = {"sign": ("--", "o"), "smooth": ("-", "s")}
"""Fig. 10's line style and marker of each law (the colour is the controller's, :mod:`heli_afsmc.palette`)."""


def _fig10(flights: list[Flight], out: Path, floors: dict[str, float]) -> Path:
    """MAE after 15 s against the servo lag on a true (linear) ms scale, the ideal actuators and
    each actuator profile as their own columns beside it, the delay-limited floor of every case
    (:mod:`heli_afsmc.analysis.floor`) as a dotted grey line or mark, and a row above that marks
    every flight that diverged (which has no MAE)."""
    from heli_afsmc.figures import plt, save_figure
    from heli_afsmc.palette import law_color, law_label

    fig = plt.figure(figsize=(11, 6.4))
    gs = fig.add_gridspec(2, 2 + len(PROFILE_CASES), height_ratios=[1.1, 4], width_ratios=[1, 6] + [1] * len(PROFILE_CASES), hspace=0.08, wspace=0.06)
    series = [(c, law) for c in CONTROLLERS for law in LAWS]
    columns = (("ideal", ["ideal"]), ("lag", [f"lag_{ms}" for ms in LAGS_MS])) + tuple((p, [p]) for p in PROFILE_CASES)
    mae_axes, div_axes = [], []
    for j, (kind, cases) in enumerate(columns):
        d = fig.add_subplot(gs[0, j], sharey=div_axes[0] if div_axes else None)
        a = fig.add_subplot(gs[1, j], sharex=d, sharey=mae_axes[0] if mae_axes else None)
        div_axes.append(d)
        mae_axes.append(a)
        for row, (c, law) in enumerate(series):
            ls, marker = FIG10_LAW_STYLE[law]
            fl = [next(f for f in flights if f.controller == c and f.law == law and f.case == case) for case in cases]
            x = np.array(LAGS_MS, dtype=float) if kind == "lag" else np.array([(row - 1.5) * 0.15])
            y = np.array([np.nan if f.diverged else f.mae_after_15s_m for f in fl])
            a.plot(x, y, ls=ls if kind == "lag" else "none", marker=marker, color=law_color(c), label=f"{law_label(c)}, {law} law")
            gone = [xi for xi, f in zip(x, fl) if f.diverged]
            d.plot(gone, [row] * len(gone), "X", color=law_color(c), ms=9)
        floor_x = np.array(LAGS_MS, dtype=float) if kind == "lag" else np.array([-0.4, 0.4])
        floor_y = [floors[case] for case in cases] if kind == "lag" else [floors[cases[0]]] * 2
        a.plot(floor_x, floor_y, ":", color="0.3", lw=1.5, label="delay-limited floor (eq 5.50 wind)" if kind == "lag" else None)
        a.set_yscale("log")
        a.grid(alpha=0.3, which="both")
        d.grid(alpha=0.3, axis="x")
        d.tick_params(labelbottom=False)
        if kind != "lag":
            a.set_xlim(-0.5, 0.5)
            a.set_xticks([0.0], ["ideal\nactuators" if kind == "ideal" else kind.replace("_", "\n") + "\nprofile"], fontsize=8)
        if j:
            a.tick_params(labelleft=False)
            d.tick_params(labelleft=False)
    lag_ax = mae_axes[1]
    lag_ax.set_xlim(-8, 208)
    lag_ax.set_xticks(list(LAGS_MS))
    lag_ax.set_xlabel("servo lag on every actuator, ms (linear scale); the rotor's flapping lag, 68 ms, on a_s and b_s")
    mae_axes[0].set_ylabel("MAE after 15 s (m)")
    d0 = div_axes[0]
    d0.set_ylim(len(series) - 0.5, -0.5)
    d0.set_yticks(range(len(series)), [f"{law_label(c)} {law}" for c, law in series], fontsize=8)
    div_axes[1].set_title("diverged (left the path by > 50 m or stopped): no MAE", fontsize=9)
    handles, labels = lag_ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.02), ncol=4, fontsize=9, frameon=False)
    fig.suptitle("Fig. 10 - tracking against actuator lag (paper's figure-8)")
    return save_figure(fig, out / "fig10_actuator_lag.png")


FIG11_ZOOM_S = 1.0


def _fig11(flights: list[Flight], out: Path) -> Path:
    from heli_afsmc.figures import control_figure, default_zoom
    from heli_afsmc.palette import series_styles

    records = {f.controller: f.record for f in flights}
    # Smooth laws: a 1 s zoom shows their commands as lines and the servos' lag behind them.
    return control_figure(records, series_styles((c, c) for c in records), default_zoom(records.values(), FIG11_ZOOM_S),
                          "Fig. 11 - control efforts on the servo profile (smooth laws): commanded Ua (range shaded, ticks in the zoom) "
                          "and applied Ua (line)", out / "fig11_control_servo.png", applied=True)


def _sig2(x: float) -> float:
    return float(f"{x:.2g}")


def servo_law_parameters(actuators: Actuators, config: ControllerConfig) -> dict[str, object]:
    """The smooth laws' parameters for ``actuators`` by the rules of ``config/servo.yaml`` (each
    rounded to 2 significant digits, in this order), from ``config``'s position gains and SMC etas.

    1. ``tau_sum`` = delay + servo tau + flapping tau on roll and pitch, delay + tail servo tau on
       yaw; attitude ``c = k = 1 / (4 tau_sum)``.
    2. Boundary layer ``phi = max over channels of eta_SMC / k`` (Slotine's balance).
    3. Adaptation gain ``1/rho = k^2 / 4`` (position: the smallest position k; attitude: the smallest attitude k).
    """
    a = actuators
    tau_cyclic = a.delay_s + max(a.tau_s[2], a.tau_s[3]) + a.flapping_tau_s
    tau_yaw = a.delay_s + a.tau_s[1]
    lam = [_sig2(1.0 / (4.0 * tau_cyclic))] * 2 + [_sig2(1.0 / (4.0 * tau_yaw))]
    k_all = np.concatenate([config.k_position, lam])
    eta_all = np.concatenate([config.smc.eta_position, config.smc.eta_attitude])
    phi = _sig2(float(np.max(eta_all / k_all)))
    return {"shared.c_attitude": lam, "shared.k_attitude": lam, "smc.boundary_layer": phi, "afsmc.boundary_layer": phi,
            "afsmc.gain_position": _sig2(float(np.min(config.k_position)) ** 2 / 4.0),
            "afsmc.gain_attitude": _sig2(min(lam) ** 2 / 4.0), "afsmc.freeze_outside_domain": True}
