"""Dryden turbulence and sensor errors: statistics, determinism, the plant's use of them, scenario keys."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal, stats

from heli_common.imperfections import FT_M, KNOT_MPS, Sensors, Turbulence, low_altitude_dryden
from heli_common.params import NOMINAL
from heli_common.scenario import Scenario, ScenarioError, scenario_from_dict, scenario_from_parameters, scenario_to_parameters
from heli_sim_node.actuators import ideal_arguments
from heli_sim_node.dynamics import pack, rk4_steps
from heli_sim_node.sensors import SensorModel
from heli_sim_node.simulator import Simulator
from heli_sim_node.turbulence import DrydenGenerator
from heli_sim_node.wind import WIND_CODES, wind_acceleration
from tests.reference_plant import HelicopterPlant

# -- Dryden spectra ---------------------------------------------------------------------------

FS = 200  # Hz: the discretisation is exact at any step, and a low rate keeps the sample short
PSD_T = Turbulence(sigma_mps=(1.5, 0.8, 0.8), length_m=(2.5, 2.5, 1.0), airspeed_mps=5.0, seed=7)
NPERSEG = 10_000  # 50 s segments: 0.02 Hz bins, the corner frequencies V / (2 pi L) are 0.32 and 0.8 Hz
SEGMENTS = 200


def dryden_psd(f_hz: np.ndarray, sigma_mps: float, length_m: float, airspeed_mps: float, longitudinal: bool) -> np.ndarray:
    """Analytic one-sided Dryden PSD (m/s)^2/Hz at frequencies ``f_hz`` (n,) Hz."""
    x = (2.0 * math.pi * np.asarray(f_hz, dtype=float) * length_m / airspeed_mps) ** 2
    if longitudinal:
        return sigma_mps**2 * (4.0 * length_m / airspeed_mps) / (1.0 + x)
    return sigma_mps**2 * (2.0 * length_m / airspeed_mps) * (1.0 + 3.0 * x) / (1.0 + x) ** 2


@pytest.fixture(scope="module")
def long_gust():
    return DrydenGenerator(PSD_T, FS).gust(0, NPERSEG * SEGMENTS).copy()


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_dryden_psd_matches_the_analytic_spectrum(long_gust, axis):
    # Welch, Hann window, no overlap, no detrending: each bin averages SEGMENTS independent
    # periodograms, so for a Gaussian process estimate / true ~ chi2(2 K) / (2 K), K = SEGMENTS.
    f, p = signal.welch(long_gust[:, axis], fs=FS, window="hann", nperseg=NPERSEG, noverlap=0, detrend=False)
    # Band: from the 5th bin (Hann leakage from the lowest bins is negligible there) to FS / 20,
    # where aliasing of the continuous spectrum adds under 1 % (sum over k != 0 of S(f + k FS) / S(f)
    # <= 3.3 (f / FS)^2 for a spectrum falling as 1 / f^2); the samples follow the aliased
    # spectrum exactly (exact discretisation), so 2 % covers the model-side bias.
    band = (f >= 5 * FS / NPERSEG) & (f <= FS / 20)
    ratio = p[band] / dryden_psd(f[band], PSD_T.sigma_mps[axis], PSD_T.length_m[axis], PSD_T.airspeed_mps, axis == 0)
    k2 = 2 * SEGMENTS
    alpha = 1e-6 / band.sum()  # Bonferroni: a correct generator fails this with probability < 1e-6 for any seed
    lo, hi = stats.chi2.ppf(alpha / 2, k2) / k2, stats.chi2.ppf(1 - alpha / 2, k2) / k2
    assert lo / 1.02 < ratio.min() and ratio.max() < hi * 1.02, (ratio.min(), ratio.max())
    # Per octave, the mean ratio: adjacent Hann bins correlate (periodogram correlation 4/9 for the
    # neighbour, 1/36 for the next), so var(mean of M bins) ~ (1 + 8/9 + 1/18) / (K M); 6 sigma + 2 %.
    fb = f[band]
    for f0 in 2.0 ** np.arange(math.floor(math.log2(fb[0])), math.log2(fb[-1])):
        sel = (fb >= f0) & (fb < 2 * f0)
        if sel.sum() < 8:
            continue
        sd = math.sqrt((1 + 8 / 9 + 1 / 18) / (SEGMENTS * sel.sum()))
        assert abs(ratio[sel].mean() - 1.0) < 6 * sd + 0.02, (f0, ratio[sel].mean(), sd)


def test_stationary_variance_is_sigma_squared(long_gust):
    # 10^4 s of a process with correlation time <= 2 L / V = 1 s: the relative error of the sample
    # variance is about sqrt(2 * 2 s / 10^4 s) = 2 %; 5 sigma.
    np.testing.assert_allclose(long_gust.var(axis=0), np.square(PSD_T.sigma_mps), rtol=0.1)


def test_low_altitude_intensities_and_scales():
    # MIL-F-8785C: sigma_w = 0.1 W20 at any altitude, with W20 = 15 / 30 / 45 kt.
    for name, w20 in (("light", 15.0), ("moderate", 30.0), ("severe", 45.0)):
        sigma, length = low_altitude_dryden(name, 10.0)
        assert sigma[2] == pytest.approx(0.1 * w20 * KNOT_MPS, rel=1e-12)
        assert length[2] == pytest.approx(10.0, rel=1e-12)  # L_w = h
        assert sigma[0] == sigma[1] > sigma[2] and length[0] == length[1] > length[2]  # horizontal: larger, longer
    # At 1000 ft the low-altitude model meets the isotropic one: all three sigmas and scales equal (0.177 + 0.823 = 1).
    sigma, length = low_altitude_dryden("moderate", 1000 * FT_M)
    np.testing.assert_allclose(sigma, sigma[2], rtol=1e-12)
    np.testing.assert_allclose(length, 1000 * FT_M, rtol=1e-12)


def test_same_seed_gives_the_same_stream_whatever_the_chunks():
    t = Turbulence(sigma_mps=(1.0, 2.0, 0.5), length_m=(60.0, 60.0, 10.0), seed=11)
    whole = DrydenGenerator(t, 1000).acceleration(0, 5000).copy()
    g = DrydenGenerator(t, 1000)
    parts, step = [], 0
    for n in (1, 2, 997, 3, 2001, 1996):
        parts.append(g.acceleration(step, n).copy())
        step += n
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    other = DrydenGenerator(Turbulence(sigma_mps=(1.0, 2.0, 0.5), length_m=(60.0, 60.0, 10.0), seed=12), 1000)
    assert not np.array_equal(other.acceleration(0, 5000), whole)
    with pytest.raises(ValueError, match="already consumed"):
        g.acceleration(10, 1)


def test_turbulence_enters_the_plant_as_drag_times_air_velocity():
    """The compiled plant with turbulence is bit for bit the oracle fed eq 5.50 plus ``drag * (mean + gust)`` held per step."""
    t = Turbulence(sigma_mps=(1.0, 1.0, 0.5), length_m=(20.0, 20.0, 5.0), mean_mps=(2.0, -1.0, 0.0), drag_per_s=(0.1, 0.2, 0.3), seed=3)
    gen = DrydenGenerator(t, 1000)
    gust = gen.gust(39700, 600).copy()
    extra = gen.acceleration(39700, 600).copy()
    np.testing.assert_array_equal(extra, np.array(t.drag_per_s) * (np.array(t.mean_mps) + gust))
    plant = HelicopterPlant(NOMINAL)
    ua = (0.95, 2.0, 0.05, -0.03)
    s0 = [3, -2, 0, 1.0, -0.5, 0.2, 0.1, -0.1, 0.3, 1.0, -0.7, 0.5]
    ref = [list(s0)]
    for i in range(600):
        row = extra[i]
        ref.append(plant.step(ref[-1], ua, lambda tt, row=row: [a + b for a, b in zip(wind_acceleration(tt), row)], (39700 + i) / 1000))
    s = np.array(s0, dtype=float)
    out = np.empty((600, 12))
    rk4_steps(s, np.array(ua), 600, 39700, 1000, pack(NOMINAL), WIND_CODES["paper"], out, extra, *ideal_arguments())
    np.testing.assert_array_equal(out, np.array(ref[1:]))


def test_simulator_publishes_the_total_disturbance_of_the_next_step():
    sc = scenario_from_dict({"wind": {"model": "dryden", "intensity": "light", "seed": 5}})
    sim, twin = Simulator(sc), DrydenGenerator(sc.turbulence, sc.rates.physics_hz)
    sim.advance(41_000)  # into eq 5.50's wind
    expected = np.array(wind_acceleration(sim.t)) + twin.acceleration(41_000, 1)[0]
    np.testing.assert_array_equal(sim.wind(), expected)


# -- sensors ----------------------------------------------------------------------------------

NOISY = Sensors(position_sigma_m=0.05, velocity_sigma_mps=0.1, attitude_sigma_rad=0.01, rate_sigma_radps=0.02,
                position_bias_m=(0.1, -0.2, 0.3), velocity_bias_mps=(0.0, 0.05, 0.0), attitude_bias_rad=(0.01, 0.0, -0.02),
                rate_bias_radps=(0.0, 0.0, 0.005), seed=4)


def test_sensor_noise_mean_and_std():
    n = 40_000
    model = SensorModel(NOISY, 500)
    truth = np.linspace(-1.0, 1.0, 12)
    err = np.array([model.reading(k, truth) for k in range(n)]) - truth
    sigma = np.repeat([NOISY.position_sigma_m, NOISY.velocity_sigma_mps, NOISY.attitude_sigma_rad, NOISY.rate_sigma_radps], 3)
    bias = np.concatenate([NOISY.position_bias_m, NOISY.velocity_bias_mps, NOISY.attitude_bias_rad, NOISY.rate_bias_radps])
    # Independent normal draws: the sample mean has std sigma / sqrt(n), the sample std about
    # sigma / sqrt(2 n); 5 sigma each (Bonferroni over 24 checks leaves a false failure below 1e-5).
    assert np.all(np.abs(err.mean(axis=0) - bias) < 5 * sigma / math.sqrt(n))
    assert np.all(np.abs(err.std(axis=0, ddof=1) - sigma) < 5 * sigma / math.sqrt(2 * n))


def test_sensor_latency_by_cross_correlation():
    control_hz, lag = 500, 7
    spec = Sensors(position_sigma_m=0.2, latency_s=lag / control_hz, seed=9)
    model = SensorModel(spec, control_hz)
    truth = np.cumsum(np.random.default_rng(1).standard_normal(4000))  # a random walk: no periodicity to alias the lag
    states = np.zeros((len(truth), 12))
    states[:, 0] = truth
    meas = np.array([model.reading(k, s) for k, s in enumerate(states)])[:, 0]
    d_true, d_meas = np.diff(truth), np.diff(meas)
    xc = signal.correlate(d_meas - d_meas.mean(), d_true - d_true.mean(), mode="full")
    lags = signal.correlation_lags(len(d_meas), len(d_true), mode="full")
    assert lags[np.argmax(xc)] == lag
    np.testing.assert_array_equal(meas[:lag + 1], meas[0])  # before the first delayed reading: the first one


def test_sensor_rate_is_sample_and_hold():
    model = SensorModel(Sensors(position_sigma_m=1.0, rate_hz=100, seed=2), 500)
    meas = np.array([model.reading(k, np.zeros(12))[0] for k in range(50)])
    changes = np.flatnonzero(np.diff(meas)) + 1
    np.testing.assert_array_equal(changes, np.arange(5, 50, 5))  # a new reading every 500 / 100 ticks


def test_sensors_same_seed_same_readings_and_the_true_state_without_sensors():
    a, b = SensorModel(NOISY, 500), SensorModel(NOISY, 500)
    x = np.arange(12.0)
    np.testing.assert_array_equal([a.reading(k, x) for k in range(100)], [b.reading(k, x) for k in range(100)])
    sim = Simulator(Scenario())
    assert sim.sensed_state() is sim.state


# -- scenario keys ----------------------------------------------------------------------------

TURBULENT = {"wind": {"model": "dryden", "intensity": "moderate", "mean_mps": [1.0, 0.0, 0.0], "seed": 3},
             "sensors": {"position_sigma_m": 0.02, "velocity_sigma_mps": 0.05, "attitude_sigma_rad": 0.005,
                         "rate_sigma_radps": 0.01, "bias": {"position_m": [0.01, 0.0, -0.01]}, "rate_hz": 250,
                         "latency_s": 0.004, "seed": 8}}


def test_scenario_round_trips_through_files_and_ros_parameters():
    sc = scenario_from_dict(TURBULENT)
    assert sc.wind == "paper" and sc.turbulence.intensity == "moderate" and sc.sensors.rate_hz == 250
    assert scenario_from_dict(sc.to_dict()) == sc
    assert scenario_from_parameters(scenario_to_parameters(sc)) == sc
    from heli_common.paramspec import validate
    from heli_common.scenario import scenario_specs

    validate(scenario_specs(), scenario_to_parameters(sc))  # every value within its ParamSpec
    calm = scenario_from_dict({"wind": {"model": "dryden", "sigma_mps": 0.5, "length_m": [30, 30, 5], "paper": False}})
    assert calm.wind == "none" and calm.turbulence.sigma_mps == (0.5, 0.5, 0.5) and calm.turbulence.intensity is None
    assert Scenario().to_dict()["wind"] == "paper" and "sensors" not in Scenario().to_dict()


@pytest.mark.parametrize("data,key", [
    ({"wind": {"model": "karman"}}, "wind.model"),
    ({"wind": {"model": "dryden"}}, "wind.intensity"),
    ({"wind": {"model": "dryden", "intensity": "strong"}}, "wind.intensity"),
    ({"wind": {"model": "dryden", "intensity": "light", "gusts": 1}}, "wind.gusts"),
    ({"wind": {"model": "dryden", "sigma_mps": -1.0}}, "wind.sigma_mps"),
    ({"wind": {"model": "dryden", "sigma_mps": [1, 2]}}, "wind.sigma_mps"),
    ({"wind": {"model": "dryden", "intensity": "light", "length_m": 0}}, "wind.length_m"),
    ({"wind": {"model": "dryden", "intensity": "light", "altitude_m": 1.0}}, "wind.altitude_m"),
    ({"wind": {"model": "dryden", "intensity": "light", "airspeed_mps": 0}}, "wind.airspeed_mps"),
    ({"wind": {"model": "dryden", "intensity": "light", "seed": -1}}, "wind.seed"),
    ({"wind": {"model": "dryden", "intensity": "light", "seed": 1.5}}, "wind.seed"),
    ({"wind": {"model": "dryden", "intensity": "light", "paper": "yes"}}, "wind.paper"),
    ({"wind": {"model": "dryden", "intensity": "light", "mean_mps": [1, "x", 0]}}, "wind.mean_mps"),
    ({"sensors": 3}, "sensors"),
    ({"sensors": {"position_sigma_m": -0.1}}, "sensors.position_sigma_m"),
    ({"sensors": {"noise": 1}}, "sensors.noise"),
    ({"sensors": {"bias": {"position_m": [0, 0]}}}, "sensors.bias.position_m"),
    ({"sensors": {"bias": {"heading": 1}}}, "sensors.bias.heading"),
    ({"sensors": {"rate_hz": 300}}, "sensors.rate_hz"),  # does not divide 500 Hz
    ({"sensors": {"latency_s": 0.003}}, "sensors.latency_s"),  # 1.5 control periods
    ({"sensors": {"seed": "a"}}, "sensors.seed"),
])
def test_bad_values_are_refused_naming_the_key(data, key):
    with pytest.raises(ScenarioError, match=f"'{key}'"):
        scenario_from_dict(data)


# -- both engines -----------------------------------------------------------------------------

SHORT_NOISY = scenario_from_dict(TURBULENT | {"duration_s": 2.0})


@pytest.fixture(scope="module")
def noisy_graph_flights(tmp_path_factory):
    import os

    from heli_afsmc.engines.graph import fly_graph

    base = int(os.environ["ROS_DOMAIN_ID"])
    return [fly_graph(SHORT_NOISY, "afsmc", tmp_path_factory.mktemp(f"noisy{i}"), domain_id=(base + 60 + i) % 100 + 1) for i in range(2)]


def _payloads(bag) -> dict[str, list[bytes]]:
    from mcap.reader import make_reader

    out: dict[str, list[bytes]] = {}
    with open(bag, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages():
            out.setdefault(channel.topic, []).append(msg.data)
    return out


def test_graph_equals_offline_with_turbulence_and_noise(noisy_graph_flights):
    from heli_afsmc.engines.offline import fly_scenario
    from heli_common.ros import topics
    from heli_common.ros.messages import pose_values
    from heli_controller_node.config import ControllerConfig

    g = noisy_graph_flights[0]
    sc = SHORT_NOISY
    off = fly_scenario(sc, ControllerConfig.from_file(), "afsmc")
    sub = sc.rates.substeps
    # The record's pose is the ground truth; the commands depend on every noisy reading.
    np.testing.assert_array_equal(g.record.position, off.record.position[::sub])
    np.testing.assert_array_equal(g.record.actuators, off.record.actuators)
    # The bag holds what the controller read: the same sensor model replayed on the true states.
    raw = _payloads(g.bag_path)
    measured = np.array([pose_values(d)[1][0] for d in raw[topics.POSE]])
    truth = np.array([pose_values(d)[1][0] for d in raw[topics.GROUND_TRUTH_POSE]])
    replay = SensorModel(sc.sensors, sc.rates.control_hz)
    expected = np.array([replay.reading(k, s)[0:3] for k, s in enumerate(off.record.states[::sub])])
    np.testing.assert_array_equal(measured, expected)
    np.testing.assert_array_equal(truth, off.record.position[::sub])
    assert not np.array_equal(measured, truth)


def test_same_seed_gives_the_same_bag(noisy_graph_flights):
    from heli_common.ros import topics

    a, b = (_payloads(g.bag_path) for g in noisy_graph_flights)
    assert set(a) == set(b)
    for topic in topics.FLIGHT_TOPICS:
        assert a[topic] == b[topic], topic


def test_cli_refuses_a_bad_turbulence_key_in_one_line(tmp_path, capsys):
    from heli_afsmc.cli import main

    sc = tmp_path / "s.yaml"
    sc.write_text("wind: {model: dryden, intensity: strong}\n")
    assert main(["fly", "--engine", "offline", "--scenario", str(sc), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "'wind.intensity'" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
