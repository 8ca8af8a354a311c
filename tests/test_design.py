"""`heli-afsmc design` (heli_afsmc/analysis/loop_design.py): the sliding laws' loop gains from the actuators.

The margins are checked by an evaluation of its own, from the written file's values: the open loop
of every law, channel and operating point on a dense frequency grid, its crossovers found by the
sign change of |L| - 1 and interpolated, the phase margin read there. It shares no code with the
design's evaluation, only the model the design states (its module doc), written here again.
"""

import math
from dataclasses import replace
from functools import cache

import numpy as np
import pytest
import yaml

from heli_afsmc.analysis.loop_design import (
    COMPENSATION_KEYS,
    GAIN_MARGIN_MIN,
    PHASE_MARGIN_MIN_DEG,
    SEPARATION_MIN,
    TC_FRACTION,
    LoopModel,
    actuator_path,
    crossover_max,
    design_loops,
    flap_authority,
    parameter_file,
)
from heli_afsmc.cli import _design_command, build_parser, main
from heli_afsmc.study import SERVO_PARAMS_FILE
from heli_common.params import NOMINAL
from heli_common.paramspec import DEFAULT_PARAMS_FILE, load_node_parameters
from heli_common.rates import Rates
from heli_common.scenario import PROFILE_DEFAULTS, Actuators, load_scenario
from heli_controller_node.config import ControllerConfig, controller_specs
from heli_inverter_node.config import INVERTER_SPECS, load_limits

PROFILES = {"ideal": Actuators(), **PROFILE_DEFAULTS}
CASES = [(name, comp) for name in PROFILES for comp in (False, True)]
SERVO_COMMAND = ["design", "--scenario", "config/scenarios/servo.yaml", "--no-compensation", "--out", "config/servo.yaml"]
W = np.logspace(-4.0, 4.0, 8 * 3000 + 1)
"""rad/s: the test's own grid, 3000 points per decade, ten times the design's."""
PM_TOL_DEG = 0.1
"""deg: the crossover interpolated linearly between grid points 0.08 % apart moves the phase by far less."""


@cache
def designed(profile: str, compensation: bool, rates: Rates | None = None):
    base = ControllerConfig.from_file()
    return design_loops(PROFILES[profile], rates or base.rates, base, compensation)


@cache
def written(profile: str, compensation: bool) -> dict:
    """The written file's sections, parsed: what the independent evaluation reads."""
    return yaml.safe_load(parameter_file(designed(profile, compensation), "heli-afsmc design (test)"))


# -- the independent evaluation ---------------------------------------------------------------

def path(a: Actuators, ch: str, w, comp: bool, hz: float):
    """The model of loop_design's doc: hold, delay (none with the predictor), servo lag (f tau behind
    the lead), and on roll and pitch the flapping with the rotor's rate damping, or with the
    compensation its damping added back and its lag behind the lead (f tau_f)."""
    s = 1j * w
    g = np.exp(-s * (0.5 / hz + (0.0 if comp else a.delay_s)))
    tau = a.tau_s[{"phi": 3, "theta": 2, "psi": 1, "z": 0}[ch]]
    if tau > 0:
        g = g / (1 + s * (TC_FRACTION * tau if comp else tau))
    tf = a.flapping_tau_s
    if ch in ("phi", "theta") and tf > 0:
        p = NOMINAL
        stiff = ((p.m * p.g * p.hm + p.Lb) * p.Izz / (p.Ixx * p.Izz - p.Ixz ** 2) if ch == "phi"
                 else (p.m * p.g * p.hm + p.Ma) / p.Iyy)
        g = g / (1 + s * TC_FRACTION * tf) if comp else g * (s / tf) / (s * s + s / tf + stiff)
    return g


def law(name: str, w, c, big_k, c_i, gain, hz):
    s = 1j * w
    out = (c + big_k) * s + big_k * c
    if name == "ismc":
        out = out + c_i + big_k * c_i * np.exp(-s * 0.5 / hz) / s
    if name == "afsmc":
        out = out + gain * np.exp(-s * (1 / 100 + 0.5 / 250)) * (s + c) / s
    return out


def points(doc: dict, name: str, i: int, layer=(0.0, 0.5, 1.0)):
    """``(c, K, c_i, gain)`` of channel ``i`` (x, y, z, phi, theta, psi) at every operating point:
    ``K = k + x eta / phi`` for x in ``layer``, AFSMC's integral 0 or 1/rho."""
    sh = doc["heli_controller_node"]["ros__parameters"]["shared"]
    sec = doc["heli_controller_node"]["ros__parameters"][name]
    c = (sh["c_position"] + sh["c_attitude"])[i]
    k = (sh["k_position"] + sh["k_attitude"])[i]
    eta = (sec["eta_position"] + sec["eta_attitude"])[i]
    c_i = (sec["c_i_position"] + sec["c_i_attitude"])[i] if name == "ismc" else 0.0
    gain = (sec["gain_position"] if i < 3 else sec["gain_attitude"]) if name == "afsmc" else 0.0
    gains = (0.0, gain) if name == "afsmc" else (0.0,)
    return [(c, k + x * eta / sec["boundary_layer"], c_i, y) for x in layer for y in gains]


def crossover_and_pm(loop) -> tuple[float, float]:
    """The highest gain crossover (rad/s) and the smallest phase margin (deg) of ``loop`` on W."""
    mag = np.abs(loop)
    idx = np.nonzero(np.diff(np.sign(mag - 1.0)))[0]
    assert len(idx), "no gain crossover"
    lm = np.log(mag)
    frac = lm[idx] / (lm[idx] - lm[idx + 1])
    at = W[idx] * (W[idx + 1] / W[idx]) ** frac
    phase = np.angle(loop[idx]) + frac * np.angle(loop[idx + 1] / loop[idx])
    return float(at.max()), float(np.min(180.0 - np.abs(np.degrees(phase))))


def evaluate(profile: str, comp: bool, doc: dict, hz: float = 500.0) -> dict:
    """Per channel: the lowest and highest crossover and the smallest phase margin over every law
    and operating point (x, y with every end of the tilt loop's own operating points)."""
    a = PROFILES[profile]
    wf = doc["heli_controller_node"]["ros__parameters"]["shared"]["filter_omega"]
    s = 1j * W
    out = {}
    for i, ch in enumerate(("x", "y", "z", "phi", "theta", "psi")):
        found = []
        for name in ("smc", "afsmc", "ismc"):
            for c, big_k, c_i, gain in points(doc, name, i):
                if ch in ("phi", "theta", "psi"):
                    inner = [path(a, ch, W, comp, hz)]
                elif ch == "z":
                    inner = [path(a, "z", W, comp, hz)]
                else:
                    tilt = {"x": "theta", "y": "phi"}[ch]
                    j = 3 + ("phi", "theta").index(tilt)
                    stiff = flap_authority()[tilt]
                    inner = []
                    for ct, kt, cit, gt in points(doc, name, j, layer=(0.0, 1.0)):  # the ends of the tilt loop's K
                        g = path(a, tilt, W, comp, hz)
                        cc = law(name, W, ct, kt, cit, gt, hz)
                        t_att = g * (s * s + cc) / (s * s + g * cc)
                        inner.append(np.exp(-s * 0.5 / hz) * (wf / (s + wf)) ** 3 * t_att * (1 + s * s / stiff))
                for g in inner:
                    found.append(crossover_and_pm(g * law(name, W, c, big_k, c_i, gain, hz) / (s * s)))
        out[ch] = (min(f[0] for f in found), max(f[0] for f in found), min(f[1] for f in found))
    return out


# -- the tests --------------------------------------------------------------------------------

@pytest.mark.parametrize("profile, comp", CASES)
def test_written_gains_keep_45_deg_and_the_separation_by_an_evaluation_of_their_own(profile, comp):
    got = evaluate(profile, comp, written(profile, comp))
    for ch, (_low, _high, pm) in got.items():
        assert pm >= PHASE_MARGIN_MIN_DEG - PM_TOL_DEG, (ch, pm)
    att_low = min(got["phi"][0], got["theta"][0])
    for ch in ("x", "y"):
        assert att_low / got[ch][1] >= SEPARATION_MIN * (1 - 1e-3), (ch, att_low, got[ch][1])
    # and the design's own report agrees with it (crossovers to 0.5 %, margins to 0.2 deg)
    rep = designed(profile, comp).report
    for ch, (low, high, pm) in got.items():
        assert rep[ch].crossover_min == pytest.approx(low, rel=5e-3) and rep[ch].crossover_max == pytest.approx(high, rel=5e-3)
        assert rep[ch].phase_margin_deg == pytest.approx(pm, abs=0.2)
        assert rep[ch].gain_margin >= GAIN_MARGIN_MIN and rep[ch].stable


def test_the_evaluation_fails_a_loop_past_the_delay_it_can_take():
    """The check above can fail: servo gains with their delay and lags, flown on twice the delay, lose their margin."""
    doc = written("servo", False)
    PROFILES["servo_2x"] = replace(PROFILES["servo"], delay_s=2 * PROFILES["servo"].delay_s)
    try:
        got = evaluate("servo_2x", False, doc)
    finally:
        del PROFILES["servo_2x"]
    assert min(pm for _, _, pm in got.values()) < PHASE_MARGIN_MIN_DEG


def test_ideal_actuators_leave_the_attitude_loop_to_the_hold_alone():
    d = designed("ideal", False)
    model = d.model
    for ch in ("phi", "theta", "psi"):
        r = d.report[ch]
        w = np.array([r.crossover_max])
        # the actuator path is the half-period hold and nothing else
        np.testing.assert_allclose(actuator_path(model, ch, w), np.exp(-1j * w * 0.5 / model.rates.control_hz), rtol=1e-12)
        # the next grid value crosses over above a tenth of the adaptation's sampling frequency: the
        # sampled loops, not the actuators, set this bandwidth
        assert "sampling" in r.limited_by and r.crossover_max <= crossover_max(model.rates)
    # ... so the bandwidth scales with the rates: every rate doubled doubles lambda (within the
    # two-digit grid's steps, 5 % at 20 and 2.5 % at 40, so 10 % on the ratio)
    fast = designed("ideal", False, Rates(physics_hz=2000, control_hz=1000, approximation_hz=500, adaptation_hz=200))
    ratio = np.asarray(fast.gains.c_attitude) / np.asarray(d.gains.c_attitude)
    assert np.all(np.abs(ratio - 2.0) <= 0.2), ratio
    # the position loop keeps the base's gains: it is far inside its separation and margins
    base = ControllerConfig.from_file()
    assert d.gains.c_position == tuple(base.c_position) and d.gains.k_position == tuple(base.k_position)


def test_the_rate_coupled_flapping_is_the_plants():
    """actuator_path's roll and pitch against the plant's own code (heli_sim_node): a small cyclic
    sinusoid on the hover trim, no delay or servo, the flapping and the rigid body integrated
    together; the body rate's complex amplitude over the command's is G a / (i w) (loop_design's doc).
    Tolerances 1 % and 1 deg: measured 0.02-0.55 % and 0.003-0.18 deg (the small-signal fit and the
    cross terms the model leaves out, Qm a_s, Qm b_s and Ixz's yaw); the lag-only view of the flapping,
    1 / (1 + s tau_f), is off by a factor of about 5 at 3 rad/s."""
    from heli_inverter_node.inverter import hover_trim
    from heli_sim_node.actuators import initial_actuator_state, pack_actuators
    from heli_sim_node.dynamics import pack, rk4_steps
    from heli_sim_node.wind import WIND_CODES

    flap = Actuators(profile="servo", delay_s=0.0, tau_s=(0.0,) * 4, rate_limit=(math.inf,) * 4,
                     range=((-math.inf, math.inf),) * 4, flapping_tau_s=PROFILES["ardupilot_sitl"].flapping_tau_s)
    hz, amp = 1000, 1e-3
    model = LoopModel(flap, Rates(physics_hz=hz, control_hz=hz, approximation_hz=hz, adaptation_hz=hz))
    act = pack_actuators(flap, hz)
    trim = np.asarray(hover_trim(), dtype=float)
    for ch, index, rate in (("phi", 3, 9), ("theta", 2, 10)):
        for omega in (3.0, 15.0):
            s, (xs, buf) = np.zeros(12), initial_actuator_state(act, trim)
            periods = 6
            n = int(round(periods * 2 * math.pi / omega * hz))
            t = (np.arange(n) + 0.5) / hz  # the command at each step's middle: no hold in this test
            rates = np.empty(n)
            for i in range(n):
                ua = trim.copy()
                ua[index] += amp * math.sin(omega * t[i])
                rk4_steps(s, ua, 1, i, float(hz), pack(NOMINAL), WIND_CODES["none"], np.empty((0, 12)), np.empty((0, 3)), act, xs, buf)
                rates[i] = s[rate]
            keep = t > 2 * 2 * math.pi / omega  # the start-up transient left out
            basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones(n), t])[keep]
            coef = np.linalg.lstsq(basis, rates[keep], rcond=None)[0]
            measured = complex(coef[0], coef[1]) / amp  # sin -> 1, cos -> i (the command is amp sin)
            w = np.array([omega])
            want = complex(actuator_path(model, ch, w)[0] * np.exp(1j * omega * model.hold_s)) * flap_authority()[ch] / (1j * omega)
            assert abs(measured) == pytest.approx(abs(want), rel=0.01), (ch, omega)
            assert math.degrees(abs(np.angle(measured / want))) < 1.0, (ch, omega)


@pytest.mark.parametrize("profile, comp", CASES)
def test_the_written_file_loads_and_validates(profile, comp, tmp_path):
    d = designed(profile, comp)
    f = tmp_path / "p.yaml"
    f.write_text(parameter_file(d, "heli-afsmc design (test)"))
    doc = yaml.safe_load(f.read_text())
    flat = load_node_parameters("heli_controller_node", f)
    assert set(flat) <= {s.name for s in controller_specs()}
    cfg = ControllerConfig.from_parameters(flat, strict=True)
    np.testing.assert_array_equal(cfg.c_attitude, d.gains.c_attitude)
    for law_name in ("smc", "afsmc", "ismc"):
        assert getattr(cfg, law_name).boundary_layer == d.gains.boundary_layer[law_name] > 0
    inverter = doc.get("heli_inverter_node")
    has_comp = comp and profile != "ideal"
    assert (inverter is not None) == has_comp and ("compensation.delay_s" in flat or not has_comp)
    if has_comp:
        assert set(doc["heli_inverter_node"]["ros__parameters"]) == {"lead", "limits"}
        inv_flat = load_node_parameters("heli_inverter_node", f)
        assert set(inv_flat) <= {s.name for s in INVERTER_SPECS}
        limits = load_limits(f)
        assert limits.b_s == PROFILES[profile].range[3] and limits.theta_m == PROFILES[profile].range[0]
        assert inv_flat["lead.tau_s"] == list(PROFILES[profile].tau_s)
    else:
        assert ControllerConfig.from_file(f).smc.boundary_layer == d.gains.boundary_layer["smc"]


def test_the_compensation_keys_are_the_nodes_parameters_and_the_file_writes_them(tmp_path):
    have = {"heli_controller_node": {s.name for s in controller_specs()}, "heli_inverter_node": {s.name for s in INVERTER_SPECS}}
    assert all(k in have[node] for node, keys in COMPENSATION_KEYS.items() for k in keys)
    f = tmp_path / "p.yaml"
    f.write_text(parameter_file(designed("ardupilot_sitl", True), "heli-afsmc design (test)"))
    for node, keys in COMPENSATION_KEYS.items():
        assert set(keys) <= set(load_node_parameters(node, f)), node


def test_servo_yaml_is_what_design_writes_for_the_servo_profile():
    """config/servo.yaml is `heli-afsmc design --scenario config/scenarios/servo.yaml --out config/servo.yaml`'s output."""
    args = build_parser().parse_args(SERVO_COMMAND)
    base = ControllerConfig.from_file()
    scenario = load_scenario(DEFAULT_PARAMS_FILE.parent / "scenarios" / "servo.yaml", base.rates)
    d = design_loops(scenario.actuators, scenario.rates, base, compensation=False)
    assert SERVO_PARAMS_FILE.read_text() == parameter_file(d, _design_command(args))


def test_one_law_writes_its_own_section_and_the_shared_gains(tmp_path, capsys):
    out = tmp_path / "afsmc.yaml"
    assert main(["design", "--scenario", str(DEFAULT_PARAMS_FILE.parent / "scenarios" / "digital_servo.yaml"), "--controller", "afsmc",
                 "--no-compensation", "--out", str(out)]) == 0
    sections = set(yaml.safe_load(out.read_text())["heli_controller_node"]["ros__parameters"])
    assert sections == {"shared", "afsmc"}
    table = capsys.readouterr().out
    assert "phi" in table and "separation" in table and f"wrote {out}" in table


@pytest.mark.parametrize("scenario, says", [
    ("actuators:\n  profile: nope\n", "heli-afsmc: error: scenario key 'actuators.profile': expected one of"),
    ("actuators:\n  profile: servo\n  delay_s: 3.0\n", "heli-afsmc: error: the phi loop meets phase margin >= 45 deg"),
])
def test_the_cli_refuses_in_one_line_and_writes_nothing(scenario, says, tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(scenario)
    out = tmp_path / "p.yaml"
    assert main(["design", "--scenario", str(f), "--no-compensation", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(says) and err.count("\n") == 1, err
    assert not out.exists()


def test_the_cli_refuses_pid_and_flight_options_without_flights(tmp_path, capsys):
    out = tmp_path / "p.yaml"
    assert main(["design", "--controller", "pid", "--out", str(out)]) == 2
    assert main(["design", "--duration", "20", "--out", str(out)]) == 2
    assert capsys.readouterr().err.count("\n") == 2 and not out.exists()
