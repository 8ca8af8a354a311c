"""comparison.md: the paper's Table 3 beside the measured figures, with definitions."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from heli_common.signals import ACTUATOR_NAMES

PAPER = {  # Table 3 of the paper, as printed
    "smc": {"mse": 0.0378, "mae": 0.0927, "iae": 2256, "rise": 1, "overshoot": 2.1},
    "afsmc": {"mse": 0.0209, "mae": 0.0072, "iae": 859, "rise": 0.242, "overshoot": 0.0},
}


STUDY_MD = "actuators.md"
"""The actuator study's markdown (:mod:`heli_afsmc.study`), included in comparison.md when present."""
FRONT_MD = "front.md"
"""The front study's per-point tables (:mod:`heli_afsmc.front`); comparison.md leads with its verdict."""
ROBUSTNESS_MD = "robustness.md"
"""The turbulence and sensor-noise flights (:mod:`heli_afsmc.robustness_report`), included when present."""


def is_papers_scenario(scenario: dict) -> bool:
    """Whether ``scenario`` (a scenario's ``to_dict``) is the paper's section 5, whatever its duration."""
    from heli_common.scenario import Scenario

    paper = Scenario().to_dict()
    return {k: v for k, v in scenario.items() if k != "duration_s"} == {k: v for k, v in paper.items() if k != "duration_s"}


def scenario_summary(scenario: dict) -> str:
    """One line naming what was flown: start, trajectory, wind, plant scale, actuators, sensors, duration."""
    if not scenario:
        return "an unknown scenario (the bags carry no flight information)"
    parts = ["the paper's scenario" if is_papers_scenario(scenario) else "a scenario of its own"]
    parts.append(f"start {scenario.get('initial_position')} m, yaw {scenario.get('initial_yaw', 0.0):g} rad")
    parts.append(f"trajectory {scenario.get('trajectory')}")
    wind = scenario.get("wind")
    if not isinstance(wind, str):
        wind = f"Dryden {wind.get('intensity') or 'custom'}" + (" + eq 5.50" if wind.get("paper") else "")
    parts.append(f"wind {wind}")
    scale = scenario.get("plant_scale") or {}
    parts.append("plant " + (", ".join(f"{k} x{v:g}" for k, v in sorted(scale.items())) if scale else "nominal (Table 2)"))
    act = (scenario.get("actuators") or {}).get("profile", "ideal")
    parts.append(f"actuators {act}")
    sensors = scenario.get("sensors")
    if sensors:
        parts.append(f"sensor suite {sensors['suite']} through the estimator" if "suite" in sensors else "sensors with noise")
    parts.append(f"{scenario.get('duration_s'):g} s")
    return "; ".join(parts)


def _f(v, fmt="{:.4g}"):
    return "n/a" if v is None else fmt.format(v)


U_LABELS = {"Tm_N": "Tm (N)", "L_Nm": "L (N m)", "M_Nm": "M (N m)", "N_Nm": "N (N m)"}
NORM_LABELS = {"theta_m": "theta_m (N of Tm)", "theta_t": "theta_t (N m of N)", "a_s": "a_s (N m of M)", "b_s": "b_s (N m of L)"}


def _ratio(a, s):
    return None if a is None or s is None or s == 0 else a / s


def _chattering_in_units(s: dict, a: dict) -> list[str]:
    """The headline: high-frequency activity per channel of U in N and N m, and per actuator in
    the units of the channel it moves, with AFSMC/SMC ratios."""
    if not (s and a) or "hf_rms_u" not in s.get("chattering", {}) or "hf_rms_u" not in a.get("chattering", {}):
        return []
    cs, ca = s["chattering"], a["chattering"]
    lines = ["", "### High-frequency activity in physical units (t >= 15 s; 5 Hz zero-phase high-pass)", "",
             "| | " + " | ".join(U_LABELS.values()) + " |", "|---" * (len(U_LABELS) + 1) + "|"]
    for name, c in (("SMC", cs), ("AFSMC", ca)):
        lines.append(f"| {name} hf_rms of U | " + " | ".join(_f(c["hf_rms_u"][k]) for k in U_LABELS) + " |")
    lines.append("| AFSMC / SMC | " + " | ".join(_f(_ratio(ca["hf_rms_u"][k], cs["hf_rms_u"][k]), "{:.2f}") for k in U_LABELS) + " |")
    for name, c in (("SMC", cs), ("AFSMC", ca)):
        lines.append(f"| {name} median frequency of the high-passed U (Hz) | " + " | ".join(_f(c["hf_median_hz_u"][k], "{:.0f}") for k in U_LABELS) + " |")
    lines += ["", "| | " + " | ".join(NORM_LABELS.values()) + " |", "|---" * (len(NORM_LABELS) + 1) + "|"]
    for name, c in (("SMC", cs), ("AFSMC", ca)):
        lines.append(f"| {name} hf_rms_norm | " + " | ".join(_f(c["hf_rms_norm"][k]) for k in NORM_LABELS) + " |")
    lines.append("| AFSMC / SMC | " + " | ".join(_f(_ratio(ca["hf_rms_norm"][k], cs["hf_rms_norm"][k]), "{:.2f}") for k in NORM_LABELS) + " |")
    lines += ["", "hf_rms_norm is each actuator's hf_rms times its trim sensitivity (the change of the channel it moves per "
              "rad at the nominal hover trim), so that a radian of the tail collective (a few N m of yaw torque) is not "
              "added to a radian of the main collective (hundreds of N of thrust) as the summed-radian figure above does."]
    return lines


def _saturation(metrics: dict[str, dict]) -> list[str]:
    """How often each law flown runs into its limits (metrics.json ``saturation``), beside the chattering."""
    rows = [(_law_label(name), m.get("saturation")) for name, m in metrics.items() if m and m.get("saturation")]
    if not rows:
        return []
    lines = ["", "### Saturation (t >= 15 s)", "",
             "| controller | on the tilt limit (fraction of ticks) | mean demanded tilt (deg) | limiter bias x, y (m/s^2) | "
             + " | ".join(f"{n} clamped (inverter / servo)" for n in ACTUATOR_NAMES) + " |", "|---" * (4 + len(ACTUATOR_NAMES)) + "|"]
    for name, sat in rows:
        bias = sat.get("limiter_bias_m_s2") or {}
        at = sat.get("at_limit_fraction") or {}
        cells = [f"{_f((at.get(n) or {}).get('inverter'), '{:.3f}')} / {_f((at.get(n) or {}).get('servo'), '{:.3f}')}" for n in ACTUATOR_NAMES]
        lines.append(f"| {name} | {_f(sat.get('tilt_limited_fraction'), '{:.3f}')} | {_f(sat.get('demanded_tilt_mean_deg'), '{:.1f}')} | "
                     f"{_f(bias.get('x'), '{:+.2f}')}, {_f(bias.get('y'), '{:+.2f}')} | " + " | ".join(cells) + " |")
    lines += ["", "On the tilt limit: the position loop's demanded force leans beyond the tilt limit from vertical and the "
              "controller clips it onto that cone (its horizontal part is what the clip shortens); limiter bias: the mean "
              "acceleration the clip adds to the command, which the loop sees as model mismatch. Clamped: the fraction of "
              "commands the inverter clamped at its limits, and where the actuator profile has a range, at or beyond it "
              "(n/a: the ideal profile has none)."]
    return lines


def _tail_side_acceleration() -> float:
    """Tt / m at the nominal hover trim, m/s^2: the body-y force the simplified model (2.10) drops."""
    from heli_common.params import NOMINAL
    from heli_common.rotor import rotor_thrust
    from heli_inverter_node.inverter import hover_trim

    return float(rotor_thrust(NOMINAL.Ct1, NOMINAL.Ct3, hover_trim(NOMINAL)[1]) / NOMINAL.m)


def _what_is_reproduced(s: dict, a: dict, adaptation: dict | None) -> list[str]:
    """Which of the paper's claims hold in this run and by how much; every number from the metrics."""
    if not (s and a) or s.get("mae_after_15s_m") is None or a.get("mae_after_15s_m") is None:
        return []
    cs, ca = s["chattering"], a["chattering"]
    lines = ["", "## What is reproduced", ""]
    mae_s, mae_a = s["mae_after_15s_m"], a["mae_after_15s_m"]
    lines.append(f"- Tracking after the transient: MAE {mae_s * 1e3:.2f} mm (SMC) and {mae_a * 1e3:.2f} mm (AFSMC), "
                 f"max error {_f(s['max_error_after_15s_m'] * 1e3, '{:.1f}')} and {_f(a['max_error_after_15s_m'] * 1e3, '{:.1f}')} mm: "
                 + ("AFSMC tracks at least as well." if mae_a <= mae_s else "AFSMC tracks worse than SMC here."))
    if "hf_rms_u" in cs and "hf_rms_u" in ca:
        ratios = {k: _ratio(ca["hf_rms_u"][k], cs["hf_rms_u"][k]) for k in U_LABELS}
        lower = [U_LABELS[k] for k, r in ratios.items() if r is not None and r < 1]
        higher = [U_LABELS[k] for k, r in ratios.items() if r is not None and r >= 1]
        lines.append("- Switching activity (hf_rms of U, AFSMC/SMC): " + ", ".join(f"{U_LABELS[k]} {_f(r, '{:.2f}')}" for k, r in ratios.items())
                     + (f"; lower on {', '.join(lower)}" if lower else "") + (f"; not lower on {', '.join(higher)}" if higher else "") + ".")
        freqs = [v for c in (cs, ca) for v in c["hf_median_hz_u"].values() if v is not None]
        if freqs:
            lines.append(f"- Not reproduced: under sign(S) both controllers still switch; the median frequency of the "
                         f"high-passed U lies between {min(freqs):.0f} and {max(freqs):.0f} Hz on every channel of both.")
    rng_s, rng_a = cs.get("range_after_15s", {}), ca.get("range_after_15s", {})
    if rng_s.get("theta_t") and rng_s["theta_t"][0] is not None and rng_a.get("theta_t") and rng_a["theta_t"][0] is not None:
        def span(r, k):
            return f"[{r[k][0]:.2f}, {r[k][1]:.2f}]"
        lines.append(f"- Not reproduced: the commands swing far beyond what a servo does; after 15 s theta_t spans "
                     f"{span(rng_s, 'theta_t')} rad (SMC) and {span(rng_a, 'theta_t')} rad (AFSMC), a_s {span(rng_s, 'a_s')} "
                     f"and {span(rng_a, 'a_s')} rad, b_s {span(rng_s, 'b_s')} and {span(rng_a, 'b_s')} rad; the plant has no "
                     "actuator dynamics to stop it"
                     + (f", and the inverter clamped {s['actuator_clamps']} (SMC) and {a['actuator_clamps']} (AFSMC) commands "
                        "at the parameter file's limits." if s.get("actuator_clamps") is not None and a.get("actuator_clamps") is not None
                        else " (a bag does not record the inverter's clamps: see its /diagnostics)."))
    if adaptation:
        rs, ra = s.get("rise_time_s"), a.get("rise_time_s")
        if adaptation.get("first_at_bound_s") is not None and rs is not None and ra is not None:
            lines.append(f"- Rise time {_f(ra, '{:.2f}')} s (AFSMC) against {_f(rs, '{:.2f}')} s (SMC). AFSMC's fuzzy estimate "
                         f"reaches {100 * 0.95:.0f} % of its projection bound theta_max = {adaptation['theta_max_position']:g} m/s^2 on a "
                         f"position axis at t = {adaptation['first_at_bound_s']:.2f} s and stays there {_f(adaptation['at_bound_before_rise_s'], '{:.2f}')} s "
                         "before the rise: during the climb it adds up to theta_max of commanded acceleration with its weights "
                         "at the projection bound, an extra gain set by theta_max, not a learned model of the plant.")
        mean, std = adaptation.get("mean_after_15s") or {}, adaptation.get("std_after_15s") or {}
        if mean:
            bias = (a.get("saturation") or {}).get("limiter_bias_m_s2") or {}
            line = ("- What the fuzzy system learns: after 15 s f_hat acts as a bias estimator, mean (std) "
                    + ", ".join(f"{c} {mean[c]:+.2f} ({std[c]:.2f})" for c in ("x", "y", "z")) + " m/s^2.")
            if bias.get("x") is not None and bias.get("y") is not None:
                line += (f" Most of that horizontal bias is the tilt limiter's: its clip adds {bias['x']:+.2f} (x) and "
                         f"{bias['y']:+.2f} (y) m/s^2 to the command on average (the loop sees it as mismatch), against "
                         f"{_tail_side_acceleration():+.2f} m/s^2 on y of the tail rotor's side force Tt / m that the nominal model "
                         "leaves out (at the nominal hover trim).")
            else:
                line += (f" For scale, the tail rotor's side force the nominal model leaves out is Tt / m = {_tail_side_acceleration():+.2f} "
                         "m/s^2 at the nominal hover trim; this record does not say how much the tilt limiter's clip adds.")
            lines.append(line)
        wg = adaptation.get("wind_gain") or {}
        if wg and all(wg.get(c) is not None for c in ("x", "y", "z")):
            lines.append("- It does not learn the wind: the amplitude of f_hat at the wind's frequency is "
                         + ", ".join(f"{wg[c]:.2f}" for c in ("x", "y", "z")) + " m/s^2 per m/s^2 of wind on x, y, z "
                         "(1 would follow it); the wind is left to the switching term.")
    return lines


def _law_label(name: str) -> str:
    """A law's name as the tables print it (the built-in ones in capitals, as the paper writes SMC and AFSMC)."""
    from heli_controller_node import BUILTIN_LAWS

    return {"pid": "PID"}.get(name, name.upper() if name in BUILTIN_LAWS else name)


def comparison_markdown(metrics: dict[str, dict], adaptation: dict | None = None, sections: Sequence[str] = (),
                        verdict: str | None = None) -> str:
    """The report from every flown law's metrics.json (``metrics`` by law name, in registry order); ``adaptation`` is AFSMC's
    :func:`~heli_afsmc.analysis.metrics.adaptation_metrics` when its metrics lack them (bags do
    not carry f_hat); ``sections`` (markdown) are appended before the definitions, e.g. the
    actuator study's :func:`study_section`; ``verdict`` (markdown, the front study's
    :func:`heli_afsmc.front.verdict_section`) leads, before the one gain point flown here."""
    s, a = metrics.get("smc", {}), metrics.get("afsmc", {})
    scenario = (s or a).get("scenario") or {}
    paper = is_papers_scenario(scenario)
    lines = [f"# {' vs '.join(_law_label(n) for n in metrics)}: {scenario_summary(scenario)}", ""]
    if verdict:
        lines += [verdict.rstrip(), "", "## One gain point: the parameter file's switching gains (scale 1 of the front)", ""]
    lines += ["The tables below are one flight per controller at the parameter file's gains: one gain point, not a comparison "
              "of the laws (" + ("the verdict above compares them over their fronts)." if verdict else
                                 "`heli-afsmc study front --out` this directory puts the comparison over their fronts first)."), ""]
    eng = {m.get("engine") for m in metrics.values()}
    sim = {m.get("sim_time_s") for m in metrics.values()}
    bags = all(m.get("bag") for m in metrics.values())
    lines += [f"Engine: {', '.join(sorted(str(e) for e in eng))}; flight length: {', '.join(_f(x) for x in sim)} s; "
              + ("figures recomputed from the bags (`heli-afsmc metrics BAG`)." if bags else "figures from the flights' metrics.json."), ""]
    if paper:
        lines += ["## Table 3, paper vs measured (whole flight)", ""]
    else:
        lines += ["The paper reports figures for its own scenario only (section 5); this one differs from it, so Table 3 is not "
                  "shown beside these.", "", "## Whole flight", ""]
    lines += ["| controller | source | MSE (m^2) | MAE (m) | IAE paper (sum over 1 ms) | IAE (m s) | rise time (s) | max overshoot |",
              "|---|---|---|---|---|---|---|---|"]
    for name, m in metrics.items():
        p = PAPER.get(name)
        label = _law_label(name)
        if paper and p:
            lines.append(f"| {label} | paper | {p['mse']} | {p['mae']} | {p['iae']} | - | {p['rise']} | {p['overshoot']} % |")
        if m:
            lines.append(f"| {label} | measured | {_f(m['mse_m2'])} | {_f(m['mae_m'])} | {_f(m['iae_paper'], '{:.0f}')} | "
                         f"{_f(m['iae_m_s'])} | {_f(m['rise_time_s'])} | {_f(m['overshoot_pct'], '{:.2f}')} % |")
    lines += ["", "## After the transient (t >= 15 s)", "", "| controller | MAE (m) | max error (m) | diverged |", "|---|---|---|---|"]
    for name, m in metrics.items():
        if m:
            lines.append(f"| {_law_label(name)} | {_f(m['mae_after_15s_m'])} | {_f(m['max_error_after_15s_m'])} | {m['diverged']} |")
    lines += ["", "## Chattering (t >= 15 s)", "",
              "| controller | measure | theta_m | theta_t | a_s | b_s | sum |", "|---|---|---|---|---|---|---|"]
    for name, m in metrics.items():
        if not m:
            continue
        for key, unit in (("tv_per_s", "rad/s"), ("hf_rms", "rad")):
            c = m["chattering"][key]
            vals = [c[k] for k in ACTUATOR_NAMES]
            total = sum(v for v in vals if v is not None)
            lines.append(f"| {_law_label(name)} | {key} ({unit}) | " + " | ".join(_f(v) for v in vals) + f" | {_f(total)} |")
    lines += _chattering_in_units(s, a)
    lines += _saturation(metrics)
    lines += _what_is_reproduced(s, a, adaptation or a.get("adaptation"))
    for section in sections:
        lines += ["", section.rstrip()]
    lines += ["", "## Definitions", "",
              "e(k) = ||P_d(t_k) - P(t_k)||, the Euclidean norm of the position error, at every state sample of the bag "
              "(the control rate, 500 Hz).",
              "MSE = mean e^2; MAE = mean e; IAE (m s) = trapezoidal integral of e dt; IAE paper = sum of e over 1 ms samples "
              "(e interpolated onto a 1 ms grid), the convention that reproduces the order of Table 3's AFSMC IAE; "
              "rise time = first t with e <= 0.1 e(0); max overshoot = 100 max(0, max_t (z - z_d)) / 10 m; "
              "tv_per_s = total variation of each actuator command per second; hf_rms = RMS of the command after a "
              "4th-order zero-phase Butterworth high-pass at 5 Hz. The paper does not define whether e is per axis or "
              "the norm; here it is the norm.",
              ]
    if paper:
        lines += ["", "## Where the figures differ from the paper, and why", "",
              "- The whole-flight indices are dominated by the first seconds: the vehicle starts at [3, -2, 0] m, 3.6 m "
              "from the path's start, and the reference (5.49) itself asks for z_dot = 3 m/s at t = 0 and steps y_dot by "
              "about 5.5 m/s at t = 10 s. An underactuated helicopter must tilt before it can move sideways, so an error "
              "of metres in the first second is physics, not tuning; reaching the paper's MSE of 0.02 would need a "
              "closed-loop time constant near 0.25 s (tens of m/s^2). The after-transient figures are the fair comparison.",
              "- Table 3's rows are not mutually consistent: the AFSMC IAE (859) matches a sum of e over 1 ms samples, "
              "while the SMC row does not fit the same convention with its own MAE. Both conventions are reported here.",
              "- The switching gains are not tuned for looks: each eta comes from its own condition over the design class "
              "(m and rotor coefficients +-20 %): the Lyapunov quantity -sign(S) rho averaged below 5 Hz, rho reconstructed "
              "from the flight's sliding dynamics (SMC: the whole mismatch with the cascade's residuals; AFSMC: what f_hat "
              "leaves), plus the wind bound (3.35-3.37 vs 3.48; `heli-afsmc bounds`, README \"Switching gains\"). The tilt "
              "limiter's clip is left out of rho: it grows with eta, and with it no eta meets the condition.",
              "- The plant is the full model (2.1-2.9) while both controllers use the simplified affine model: about 5 N "
              "of unmodelled sideways tail-rotor force at hover, and the flapping-tilted thrust, are what the adaptation "
              "absorbs. Table 2 implies a hover collective of about 0.93 rad and a tail collective of about 2.95 rad: "
              "not physical, but the paper's model; the actuator plots show the ranges as flown.",
              "- Wind follows eq 5.50, including the vertical wind from 80 s to 120 s that the text does not mention.",
              ]
    lines.append("")
    return "\n".join(lines)


def study_section(study_dir: Path, name: str = STUDY_MD) -> str | None:
    """A study's markdown in ``study_dir`` (``heli-afsmc study actuators|robustness --out DIR``
    wrote ``DIR/actuators.md`` or ``DIR/robustness.md``), or None if it has not run. Its figure
    links are relative to DIR, so run the study into comparison.md's directory."""
    path = Path(study_dir) / name
    return path.read_text() if path.is_file() else None


def write_comparison(metrics: dict[str, dict], out: Path, adaptation: dict | None = None, sections: Sequence[str] = (),
                     studies_dir: Path | None = None) -> Path:
    """Write ``out/comparison.md``; the studies found in ``studies_dir`` (default ``out``; :func:`study_section`) are included,
    and the front study's verdict leads when ``studies_dir/front.parquet`` is there."""
    path = out / "comparison.md"
    studies_dir = out if studies_dir is None else studies_dir
    robustness = study_section(studies_dir, ROBUSTNESS_MD)
    if robustness:  # a document of its own: its headings one level down inside comparison.md
        robustness = "\n".join("#" + line if line.startswith("#") else line for line in robustness.splitlines())
    studies = [text for text in (study_section(studies_dir, STUDY_MD), robustness) if text]
    from heli_afsmc.front import verdict_section

    path.write_text(comparison_markdown(metrics, adaptation, list(sections) + studies, verdict_section(studies_dir)))
    return path
