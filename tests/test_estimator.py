"""The sensor suites and the EKF: scenario keys, consistency (NEES), exact delay handling, the gate."""

import math
from dataclasses import replace

import numpy as np
import pytest

from heli_common.imperfections import ScenarioError
from heli_common.rotations import quat_multiply, quaternion_from_euler
from heli_common.scenario import SUITE_DEFAULTS, Scenario, scenario_from_dict
from heli_estimator_node.ekf import (
    I_ACCEPTED,
    I_GATED,
    I_NONFINITE,
    MOCAP,
    Estimator,
    chi2_quantile,
)
from heli_sim_node.sensor_suite import S_ACCEL_BIAS, S_GYRO_BIAS, SuiteSensors, sample_steps

G = 9.81
PHYSICS_HZ = 1000


def _truth(seconds: float, hz: int = PHYSICS_HZ) -> np.ndarray:
    """A state history (n + 1, 12) whose body rates are constant and whose Euler angles are their
    exact integral (constant roll 0.1 rad, yaw rate 0.3 rad/s), on a climbing circle: the strapdown
    sees no model error beyond its own O(dt^3) position step."""
    t = np.arange(int(seconds * hz) + 1) / hz
    s = np.zeros((len(t), 12))
    radius, w = 4.0, 0.5
    s[:, 0], s[:, 1], s[:, 2] = radius * np.cos(w * t), radius * np.sin(w * t), 0.2 * t
    s[:, 3], s[:, 4], s[:, 5] = -radius * w * np.sin(w * t), radius * w * np.cos(w * t), 0.2
    phi, yaw_rate = 0.1, 0.3
    s[:, 6], s[:, 8] = phi, yaw_rate * t
    s[:, 10], s[:, 11] = math.sin(phi) * yaw_rate, math.cos(phi) * yaw_rate
    return s


def _fly_filter(suite, truth, seed, on_step=None, tamper=None):
    """Run ``suite``'s sensors over ``truth`` into a filter; ``on_step(step, est, sensors)`` after each
    IMU step's estimate; ``tamper(row)`` may change a reading before the filter gets it."""
    sensors = SuiteSensors(replace(suite, seed=seed), PHYSICS_HZ, G)
    est = Estimator(sensors.suite, G, truth[0])
    every = PHYSICS_HZ // suite.imu.rate_hz
    imu_out, meas_out, counts = sensors.outboxes(every)
    for j0 in range(0, len(truth) - every, every):
        sample_steps(truth, j0, j0 + every, sensors.cfg, sensors.state, sensors.normals(every), j0 + 1, imu_out, meas_out, counts, 0)
        for r in range(counts[0]):
            est.push_imu(imu_out[r])
        for r in range(counts[1]):
            row = meas_out[r].copy()
            if tamper is not None:
                tamper(row)
            est.push_measurement(row)
        x = est.estimate()
        if on_step is not None:
            on_step((j0 + every) // every, est, sensors, x)
    return est


def _error_state(est, truth_row, sensors) -> np.ndarray:
    """The filter's horizon error (15,) against the truth: [dp, dv, dtheta, dbg, dba]."""
    nom = est.nom
    q_true = np.array(quaternion_from_euler(*truth_row[6:9]))
    q_inv = np.array([-nom[6], -nom[7], -nom[8], nom[9]])
    dq = np.empty(4)
    quat_multiply(q_inv, q_true, dq)
    dtheta = 2.0 * np.sign(dq[3]) * dq[:3]
    return np.concatenate([truth_row[0:3] - nom[0:3], truth_row[3:6] - nom[3:6], dtheta,
                           sensors.state[S_GYRO_BIAS:S_GYRO_BIAS + 3] - nom[10:13],
                           sensors.state[S_ACCEL_BIAS:S_ACCEL_BIAS + 3] - nom[13:16]])


# -- scenario keys ----------------------------------------------------------------------------

def test_perfect_is_the_paper_scenario_and_the_suites_parse():
    assert scenario_from_dict({"sensors": {"suite": "perfect"}}) == Scenario()
    sc = scenario_from_dict({"sensors": {"suite": "gps_ins", "gnss": {"latency_s": 0.2}, "barometer": None, "seed": 4}})
    assert sc.suite.gnss.latency_s == 0.2 and sc.suite.barometer is None and sc.suite.seed == 4
    assert sc.suite.gnss.horizontal_sigma_m == SUITE_DEFAULTS["gps_ins"].gnss.horizontal_sigma_m
    assert scenario_from_dict(sc.to_dict()) == sc  # a suite round-trips through its file form


@pytest.mark.parametrize("sensors, key", [
    ({"suite": "lidar"}, "sensors.suite"),
    ({"suite": "mocap", "position_sigma_m": 0.1}, "sensors.position_sigma_m"),  # a legacy key beside a suite
    ({"suite": "mocap", "mocap": {"noise": 1}}, "sensors.mocap.noise"),
    ({"suite": "mocap", "mocap": {"rate_hz": 300}}, "sensors.mocap.rate_hz"),  # does not divide the IMU's 1 kHz
    ({"suite": "mocap", "mocap": {"latency_s": 0.0105}}, "sensors.mocap.latency_s"),  # 10.5 IMU periods
    ({"suite": "mocap", "mocap": {"position_sigma_m": -1}}, "sensors.mocap.position_sigma_m"),
    ({"suite": "mocap", "imu": {"rate_hz": 400}}, "sensors.imu.rate_hz"),  # not a multiple of the 500 Hz control rate
    ({"suite": "mocap", "mocap": None}, "sensors"),  # no position fix left
    ({"suite": "perfect", "imu": {}}, "sensors.imu"),
    ({"suite": "mocap", "seed": -1}, "sensors.seed"),
])
def test_bad_suite_keys_are_refused_with_one_line_naming_the_key(sensors, key):
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict({"sensors": sensors})
    msg = str(exc.value)
    assert f"'{key}" in msg and "\n" not in msg


def test_the_gate_quantiles():
    # chi-square quantiles of tables (Abramowitz and Stegun 26.4): 0.999 at 1, 3, 6 dof
    for dof, q in ((1, 10.828), (3, 16.266), (6, 22.458)):
        assert chi2_quantile(0.999, dof) == pytest.approx(q, abs=1e-3)


# -- consistency --------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["mocap", "rtk_gps_ins"])
def test_nees_over_seeded_runs_is_inside_its_chi_square_interval(name):
    """The filter's error, normalised by its own covariance, is chi-square with 15 dof when the
    sensors' errors are white (both suites here: the RTK error is white). Averaged over ``runs``
    seeded runs at each check time, ``runs * mean NEES`` is chi-square with 15 runs dof: it must lie
    in the two-sided 99 % interval at every check (a failing filter misses it by factors)."""
    suite = SUITE_DEFAULTS[name]
    truth = _truth(4.0)
    checks = {1000, 2000, 3000, 4000 - 200}  # IMU steps at the horizon (the last clear of the end)
    runs = 12
    nees = {c: [] for c in checks}

    def on_step(step, est, sensors, x):
        h = int(est.ist[0])
        if h in checks and len(nees[h]) < on_step.run + 1:
            e = _error_state(est, truth[h * (PHYSICS_HZ // suite.imu.rate_hz)], sensors)
            nees[h].append(float(e @ np.linalg.solve(est.P, e)))

    for run in range(runs):
        on_step.run = run
        _fly_filter(suite, truth, seed=100 + run, on_step=on_step)
    dof = 15 * runs
    lo, hi = chi2_quantile(0.005, dof) / runs, chi2_quantile(0.995, dof) / runs
    for c in sorted(checks):
        assert len(nees[c]) == runs
        assert lo <= np.mean(nees[c]) <= hi, (c, np.mean(nees[c]), lo, hi)


# -- delays ---------------------------------------------------------------------------------------

def test_a_delayed_fix_fused_at_its_stamp_equals_an_undelayed_fix_at_that_stamp():
    """Two filters see the same IMU samples and the same mocap fixes; one gets each fix 15 ms after
    its stamp, the other at once. The delayed filter's state and covariance at each stamp (its
    horizon, 15 ms behind) equal the undelayed filter's at that stamp to rounding: the same
    operations on the same numbers in the same order (a few ulps of the state)."""
    base = SUITE_DEFAULTS["mocap"]
    truth = _truth(1.0)
    at = {}
    for label, latency in (("late", 0.015), ("now", 0.0)):
        suite = replace(base, mocap=replace(base.mocap, latency_s=latency))
        at[label] = {}

        def keep(step, est, s, x, out=at[label]):
            out[int(est.ist[0])] = (est.nom[:16].copy(), est.P.copy())  # the horizon state

        _fly_filter(suite, truth, seed=7, on_step=keep)
    stamps = sorted(set(at["late"]) & set(at["now"]))
    assert len(stamps) > 900 and at["now"][stamps[-1]][0][0] != at["now"][stamps[0]][0][0]
    for h in stamps[1:]:
        np.testing.assert_allclose(at["late"][h][0], at["now"][h][0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(at["late"][h][1], at["now"][h][1], rtol=1e-9, atol=1e-18)


# -- the gate -------------------------------------------------------------------------------------

def test_nan_inf_and_a_ten_sigma_outlier_are_refused_counted_and_change_nothing():
    suite = SUITE_DEFAULTS["mocap"]
    truth = _truth(1.0)
    sigma = suite.mocap.position_sigma_m
    bad = {0.5: math.nan, 0.6: math.inf, 0.7: 10.0 * sigma}  # time of the fix -> what it gets

    def tamper(row):
        for t, v in bad.items():
            if int(row[0]) == MOCAP and int(row[1]) == round(t * suite.imu.rate_hz):
                row[3] = v if not math.isfinite(v) else row[3] + v

    clean = _fly_filter(suite, truth, seed=3)
    dirty = _fly_filter(suite, truth, seed=3, tamper=tamper)
    assert dirty.ist[I_NONFINITE + MOCAP] == 2 and dirty.ist[I_GATED + MOCAP] == 1
    assert clean.ist[I_NONFINITE + MOCAP] == 0 and clean.ist[I_GATED + MOCAP] == 0
    assert dirty.ist[I_ACCEPTED + MOCAP] == clean.ist[I_ACCEPTED + MOCAP] - 3
    x = dirty.estimate()
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(dirty.P))
    # The refused fixes left the filter where it was: one fix fewer each moves it by far less than sigma.
    assert np.abs(x[:3] - clean.estimate()[:3]).max() < sigma


def test_up_refuses_a_suite_in_one_line(tmp_path):
    """``up`` starts no estimator node: a suite would silently fly on the true state there."""
    import subprocess
    import sys

    scenario = tmp_path / "s.yaml"
    scenario.write_text("duration_s: 1\nsensors: {suite: mocap}\n")
    run = subprocess.run([sys.executable, "-m", "heli_afsmc.cli", "up", "--scenario", str(scenario)], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode != 0 and "sensors.suite" in run.stderr and "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("euler", [(0.3, -0.2, 1.1), (-1.0, 0.7, -2.5), (0.0, 0.0, 0.0)])
def test_the_quaternion_rotation_is_the_plants_zyx_matrix(euler):
    from heli_common.rotations import quat_exp, quat_rotation

    phi, theta, psi = euler
    c, s = np.cos, np.sin
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    r = np.empty((3, 3))
    quat_rotation(np.array(quaternion_from_euler(phi, theta, psi)), r)
    np.testing.assert_allclose(r, rz @ ry @ rx, atol=1e-15 * 8)  # a few ulps of unit entries
    # q exp(w dt) turns by the body-frame rotation vector: R(q exp(r)) = R(q) R(exp(r)), exp(r) about z = Rz(angle)
    dq, q2, r2 = np.empty(4), np.empty(4), np.empty((3, 3))
    quat_exp(0.0, 0.0, 0.4, dq)
    quat_multiply(np.array(quaternion_from_euler(phi, theta, psi)), dq, q2)
    quat_rotation(q2, r2)
    np.testing.assert_allclose(r2, rz @ ry @ rx @ np.array([[c(0.4), -s(0.4), 0], [s(0.4), c(0.4), 0], [0, 0, 1]]), atol=1e-15 * 8)


# -- the estimator node's data path, without ROS ------------------------------------------------

@pytest.mark.parametrize("name", ["mocap", "rtk_gps_ins", "gps_ins"])
def test_the_wire_and_the_node_ticks_give_the_offline_engines_estimate_bit_for_bit(name):
    """Replay an offline flight's commands through the plant node's simulator; its sensor rows go
    through the standard messages (sensor_wire: encoded, then decoded from the bytes) into the
    estimator node's tick assembly, each tick's messages in a shuffled order (an executor
    guarantees none). Every tick's estimate equals the one the offline engine's controller read."""
    from heli_afsmc.engines.offline import fly_scenario
    from heli_common.params import NOMINAL
    from heli_common.ros import topics
    from heli_common.ros.messages import clock, clock_ns
    from heli_common.ros.sensor_wire import IMU_KIND, SensorWire
    from heli_controller_node.config import ControllerConfig
    from heli_estimator_node.fusion import FusionTicks
    from heli_sim_node.simulator import Simulator

    scenario = scenario_from_dict({"duration_s": 0.5, "sensors": {"suite": name, "seed": 11}})
    off = fly_scenario(scenario, ControllerConfig.from_file(), "afsmc")
    sim = Simulator(scenario, NOMINAL)
    wire = SensorWire(scenario.suite)
    fusion = FusionTicks(scenario.suite, scenario.rates, NOMINAL.g, sim.state)
    period = scenario.rates.control_period_ns
    rng = np.random.default_rng(0)
    estimates = []
    for k in range(len(off.record.actuators) + 1):
        if k:
            sim.set_command(off.record.actuators[k - 1])
            sim.advance(scenario.rates.substeps)
        inbox = [(topics.CLOCK, clock(k * period))] + [(topics.IMU, wire.imu_message(r)) for r in sim.imu_samples]
        inbox += [wire.reading_message(r) for r in sim.arrived]
        got = []
        for i in rng.permutation(len(inbox)):
            topic, data = inbox[i]
            if topic == topics.CLOCK:
                got += fusion.clock(clock_ns(data) // period)
                continue
            kind, decode = wire.decoders[topic]
            ns, values = decode(data)
            got += fusion.imu(wire.step_of(ns), values) if kind == IMU_KIND else fusion.reading(kind, wire.step_of(ns), values)
        assert [e.k for e in got] == [k]  # complete once the last of its messages is in, and not before
        estimates.append(got[0].state)
    n = len(off.record.measured)
    assert n == int(0.5 * scenario.rates.control_hz)
    np.testing.assert_array_equal(np.array(estimates[:n]), off.record.measured)
    counts = fusion.counters()
    for sensor in scenario.suite.AIDING:
        assert (counts[f"{sensor}_accepted"] > 0) == (getattr(scenario.suite, sensor) is not None), sensor
    assert sum(v for k, v in counts.items() if not k.endswith("_accepted")) == 0
