"""``heli-afsmc study actuators``: the paper's flight on real actuators (offline engine).

The paper claims smooth control efforts for AFSMC, where SMC's switching is one "there is not any
actuator to react" to (section 5, around Fig. 9). This study flies the paper's scenario (figure-8,
wind (5.50), start 3.6 m off the path) with SMC and AFSMC, each with its sign(S) law (the parameter
file, as the paper) and with the servo-aware smooth law (``config/servo.yaml``), on

* first-order servo lags of 0, 10, 20, 50, 100 and 200 ms on every actuator, with the main rotor's
  flapping lag (0.0682 s) on ``a_s`` and ``b_s``, no delay, rate limit or range (the lag alone);
* the full ``servo`` profile (:data:`heli_common.scenario.SERVO_DEFAULTS`: delay, lag, rate limit,
  range, flapping);
* ideal actuators, for the chattering of the virtual control U (N, N m) above 5 Hz.

It writes ``fig10_actuator_lag.png`` (MAE after 15 s against the lag), ``fig11_control_servo.png``
(Fig. 9 for the full servo profile, commanded and applied Ua), ``actuators.md`` (the table and the
paragraph that comparison.md includes, :func:`heli_afsmc.report.comparison_markdown`) and
``actuators.json`` (every number in them). Every sentence of the paragraph is computed from the
flights it describes.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from heli_afsmc.analysis.metrics import FlightRecord, chattering, compute_metrics
from heli_afsmc.engines.offline import fly_scenario
from heli_afsmc.report import STUDY_MD
from heli_common.paramspec import DEFAULT_PARAMS_FILE
from heli_common.scenario import SERVO_DEFAULTS, Actuators, Scenario
from heli_controller_node.config import ControllerConfig
from heli_inverter_node.config import load_limits

LAGS_MS = (0, 10, 20, 50, 100, 200)
CONTROLLERS = ("smc", "afsmc")
LAWS = ("sign", "smooth")
SERVO_PARAMS_FILE = DEFAULT_PARAMS_FILE.with_name("servo.yaml")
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
    case: str  # "lag_<ms>", "servo" or "ideal"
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
    cases += [("servo", replace(base, actuators=SERVO_DEFAULTS)), ("ideal", base)]
    flights: list[Flight] = []
    for case, scenario in cases:
        for law in LAWS:
            for controller in CONTROLLERS:
                f = _fly(scenario, configs[law], controller, law, case, limits)
                flights.append(f)
                if progress:
                    mae = "diverged" if f.diverged else f"{1000 * f.mae_after_15s_m:.1f} mm"
                    progress(f"study actuators: {case:8s} {law:6s} {controller:5s} MAE after 15 s {mae}")
    summary = {"params": {law: str(p) for law, p in files.items()}, "duration_s": base.duration_s, "lags_ms": list(LAGS_MS),
               "servo_profile": SERVO_DEFAULTS.to_dict(), "flights": [f.summary() for f in flights]}
    (out / "actuators.json").write_text(json.dumps(summary, indent=2) + "\n")
    _fig10(flights, out)
    _fig11([f for f in flights if f.case == "servo" and f.law == "smooth"], out)
    (out / STUDY_MD).write_text(study_markdown(summary))
    return summary


def _find(summary: dict, controller: str, law: str, case: str) -> dict:
    return next(f for f in summary["flights"] if f["controller"] == controller and f["law"] == law and f["case"] == case)


def _mm(f: dict) -> str:
    return "diverged" if f["diverged"] else f"{1000 * f['mae_after_15s_m']:.1f}"


def study_markdown(summary: dict) -> str:
    """The table and paragraph of the study, from its summary (``actuators.json``)."""
    lags = summary["lags_ms"]
    label = {"sign": "sign(S), config/heli_afsmc.yaml", "smooth": "smooth, config/servo.yaml"}
    lines = ["## Real actuators: servo lag, flapping and the smooth laws", "",
             f"`heli-afsmc study actuators` (offline engine, {summary['duration_s']:g} s flights of the paper's scenario). "
             "MAE after 15 s in mm (diverged: the flight left the path by more than 50 m or stopped). The lag columns put a "
             "first-order lag on every actuator and the rotor's flapping lag (0.0682 s) on a_s, b_s; the servo column is the full "
             "`servo` profile (50 ms delay, 20 ms lag, rate limits and ranges, flapping; heli_common/scenario.py). "
             "Sign laws use the parameter file's gains (the paper gives none: the file states the rule of each); the smooth laws "
             "config/servo.yaml (its rules are in the file); both controllers share every gain except eta. Inside the boundary "
             "layer (|S| < phi) a smooth law is linear: eta sat(S / phi) = (eta / phi) S, a proportional gain beside k, so there "
             "the smooth laws are linear sliding-surface controllers with no switching, and AFSMC's eta acts like SMC's.", "",
             "![Fig. 10](fig10_actuator_lag.png)", "",
             "| controller | law | ideal | " + " | ".join(f"lag {ms} ms" for ms in lags) + " | servo profile |",
             "|---|---|---|" + "---|" * len(lags) + "---|"]
    for law in LAWS:
        for c in CONTROLLERS:
            row = [_mm(_find(summary, c, law, "ideal"))] + [_mm(_find(summary, c, law, f"lag_{ms}")) for ms in lags]
            row.append(_mm(_find(summary, c, law, "servo")))
            lines.append(f"| {c.upper()} | {label[law]} | " + " | ".join(row) + " |")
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
    lines += [f"- {s}" for s in _findings(summary)]
    lines.append("")
    return "\n".join(lines)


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


def _findings(summary: dict) -> list[str]:
    lags = summary["lags_ms"]
    out = []
    for law in LAWS:
        parts = [f"{ms} ms: {_cmp(_find(summary, 'afsmc', law, f'lag_{ms}'), _find(summary, 'smc', law, f'lag_{ms}'))}" for ms in lags]
        held = [ms for ms in lags if not _find(summary, "afsmc", law, f"lag_{ms}")["diverged"]]
        out.append(f"{law} laws: " + "; ".join(parts) + ". AFSMC does not diverge (50 m criterion) "
                   + (f"at {', '.join(str(ms) for ms in held)} ms of lag" if held else "at any lag") + ".")
        out.append(f"{law} laws on the full servo profile: {_cmp(_find(summary, 'afsmc', law, 'servo'), _find(summary, 'smc', law, 'servo'))}.")
    a50 = _find(summary, "afsmc", "smooth", "lag_50")
    full = _find(summary, "afsmc", "smooth", "servo")
    out.append("Target, smooth AFSMC within 5 mm after 15 s with a 50 ms lag: measured " + _mm(a50)
               + (" mm: met." if not a50["diverged"] and a50["mae_after_15s_m"] <= 0.005 else " mm: not met."))
    ok_full = not full["diverged"] and full["max_error_after_15s_m"] is not None and full["max_error_after_15s_m"] <= 0.01
    out.append("Target, smooth AFSMC within 1 cm after 15 s on the full servo profile, never diverged: MAE " + _mm(full)
               + (f" mm, max {1000 * full['max_error_after_15s_m']:.1f} mm" if not full["diverged"] else "")
               + (": met." if ok_full else ": not met."))
    ratio = _max_ratio(_find(summary, "afsmc", "smooth", "ideal")["u_hf_rms"], _find(summary, "smc", "sign", "ideal")["u_hf_rms"])
    out.append("Target, smooth AFSMC's > 5 Hz RMS of U below 2 % of sign-SMC's on every channel (ideal actuators): "
               + ("n/a" if ratio is None else f"largest ratio {100 * ratio:.2g} %" + (": met." if ratio < 0.02 else ": not met.")))
    return out


def _fig10(flights: list[Flight], out: Path) -> Path:
    from heli_afsmc.figures import COLORS, plt, save_figure

    fig, ax = plt.subplots(figsize=(9, 5.5))
    x = np.array(LAGS_MS, dtype=float)
    xpos = np.where(x == 0, 5.0, x)  # the log axis has no 0: the ideal-lag column sits at 5 ms, labelled 0
    top = 1.0
    vals = [f.mae_after_15s_m for f in flights if f.mae_after_15s_m]
    if vals:
        top = max(vals) * 3
    row = 0
    for c in CONTROLLERS:
        for law, style in (("sign", "--"), ("smooth", "-")):
            row += 1
            y_div = top * 1.35 ** row  # one row of diverged markers per line, so none hides another
            ys = [next(f for f in flights if f.controller == c and f.law == law and f.case == f"lag_{ms}") for ms in LAGS_MS]
            y = np.array([np.nan if f.diverged else f.mae_after_15s_m for f in ys])
            ax.plot(xpos, y, style, marker="o", color=COLORS[c], label=f"{c.upper()} {law}")
            div = [xp for xp, f in zip(xpos, ys) if f.diverged]
            ax.plot(div, [y_div] * len(div), "x" if law == "sign" else "+", color=COLORS[c], ms=10, mew=2)
    ax.axhline(top, color="0.6", lw=0.8)
    ax.plot([], [], "kx", ms=8, mew=2, ls="none", label="diverged, sign (above the line)")
    ax.plot([], [], "k+", ms=8, mew=2, ls="none", label="diverged, smooth (above the line)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(xpos)
    ax.set_xticklabels([str(ms) for ms in LAGS_MS])
    ax.set_xlabel("servo lag tau (ms), with the flapping lag 68 ms")
    ax.set_ylabel("MAE after 15 s (m)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("Fig. 10 - tracking against actuator lag (paper's figure-8)")
    return save_figure(fig, out / "fig10_actuator_lag.png")


def _fig11(flights: list[Flight], out: Path) -> Path:
    from heli_afsmc.figures import COLORS, control_panels, default_zoom, plt

    fig, axes = plt.subplots(4, 2, figsize=(13, 10), gridspec_kw={"width_ratios": [3, 1]})
    zoom = default_zoom([f.record for f in flights])
    for i, (full, z) in enumerate(axes):
        for f in flights:
            rec, color = f.record, COLORS[f.controller]
            full.plot(rec.t_command, rec.actuators[:, i], color=color, lw=0.4, alpha=0.5, label=f"{f.controller.upper()} commanded")
            full.plot(rec.t_command, rec.actuators_applied[:, i], color=color, lw=1.0, label=f"{f.controller.upper()} applied")
            m = (rec.t_command >= zoom[0]) & (rec.t_command <= zoom[1])
            z.step(rec.t_command[m], rec.actuators[m, i], where="post", color=color, lw=0.5, alpha=0.6)
            z.plot(rec.t_command[m], rec.actuators_applied[m, i], color=color, lw=1.2)
    return control_panels(fig, axes, zoom, "Fig. 11 - control efforts on the servo profile (smooth laws): commanded (thin) and applied (thick) Ua",
                          out / "fig11_control_servo.png", fontsize=8)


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
