"""Commanding the vehicle: waypoint files and setpoints (scripted and on /heli/setpoint)."""

import math

import numpy as np
import pytest

from heli_common.commands import Setpoint, load_waypoints
from heli_common.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict, scenario_from_parameters, scenario_to_parameters
from trajectory_node.commanded import MAX_ACCEL, MAX_SPEED, MAX_YAW_RATE, Commanded, Transition, WaypointTrajectory, commanded_reference
from trajectory_node.reference import Figure8, Hover

PERIOD_NS = 2_000_000  # 500 Hz

WAYPOINTS = "t_s,x_m,y_m,z_m,yaw_rad\n0,0,0,0,0\n8,0,0,10,0\n16,8,4,10,0.8\n24,16,0,12,3.0\n30,16,-6,12,-2.8\n"


def _file(tmp_path, text, name="w.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _fd(f, t, h=1e-4):
    """Central differences of position and velocity: O(h^2) error, ~1e-8 for these O(1)-per-second signals."""
    a, b = f(t - h), f(t + h)
    return (b.position - a.position) / (2 * h), (b.velocity - a.velocity) / (2 * h)


def test_waypoints_are_passed_at_their_times_with_continuous_acceleration(tmp_path):
    wp = load_waypoints(_file(tmp_path, WAYPOINTS))
    f = WaypointTrajectory(wp)
    for t, p, y in zip(wp.t_s, wp.position, np.unwrap(wp.yaw)):
        r = f(t)
        np.testing.assert_allclose(r.position, p, atol=1e-12)
        assert float(r.yaw) == pytest.approx(y, abs=1e-12)
    # Derivatives are the spline's own: central differences agree everywhere, knots included (where
    # the jerk jumps by some m/s^3, the difference of velocities is off by jump * h / 4 ~ 1e-4 at most).
    for t in np.linspace(0.01, 29.99, 41).tolist() + [8.0, 16.0, 24.0]:
        dv, da = _fd(f, t)
        np.testing.assert_allclose(f(t).velocity, dv, atol=1e-6)
        np.testing.assert_allclose(f(t).acceleration, da, atol=1e-4)
    # Continuous acceleration across every knot and into the holds before and after the file.
    for t in (0.0, 8.0, 16.0, 24.0, 30.0):
        np.testing.assert_allclose(f(t - 1e-7).acceleration, f(t + 1e-7).acceleration, atol=1e-5)
    r = f(np.array([-5.0, 40.0]))
    np.testing.assert_allclose(r.position.T, [wp.position[0], wp.position[-1]])
    assert np.all(r.velocity == 0.0) and np.all(r.acceleration == 0.0)
    # A yaw of -2.8 after 3.0 is 0.48 rad on, not 5.8 back: the file's yaws are unwrapped.
    assert float(f(30.0).yaw) == pytest.approx(-2.8 + 2 * math.pi)


def test_vectorised_equals_scalar_bit_for_bit(tmp_path):
    """The offline engine evaluates every tick at once, trajectory_node one at a time: the same floats."""
    wp = load_waypoints(_file(tmp_path, WAYPOINTS))
    ref = Commanded(WaypointTrajectory(wp), PERIOD_NS, [Setpoint(12.3, (1.0, 2.0, 9.0), 1.0), Setpoint(20.0, (0.0, 0.0, 5.0))])
    t = np.arange(0, 15_000, 37) * PERIOD_NS / 1e9
    every = ref(t)
    for i in range(0, len(t), 13):
        one = ref(float(t[i]))
        assert np.array_equal(every.position[:, i], one.position) and np.array_equal(every.velocity[:, i], one.velocity)
        assert np.array_equal(every.acceleration[:, i], one.acceleration) and every.yaw[i] == one.yaw


@pytest.mark.parametrize("base,setpoint", [
    (Figure8(), Setpoint(40.0, (0.0, 0.0, 12.0), 1.5)),  # leaves the figure-8 at speed
    (Hover((0.0, 0.0, 10.0)), Setpoint(5.0, (30.0, -20.0, 15.0), -2.0)),  # a long move from rest
    (Hover((0.0, 0.0, 10.0)), Setpoint(5.0, (0.0, 0.0, 10.0), 0.0)),  # where it already is
])
def test_a_setpoint_is_reached_smoothly_and_within_the_bounds(base, setpoint):
    ref = Commanded(base, PERIOD_NS, [setpoint])
    tr = ref.transitions[0]
    k0 = math.ceil(setpoint.t_s * 1e9 / PERIOD_NS)
    assert tr.t0 == k0 * PERIOD_NS / 1e9  # the first control tick at or after t_s, as the engines stamp it
    before, after = ref(tr.t0 - 1e-9), base(tr.t0 - 1e-9)
    np.testing.assert_array_equal(before.position, after.position)  # the trajectory until then
    start = base(tr.t0)
    s = ref(tr.t0)
    np.testing.assert_allclose(s.position, start.position, atol=1e-12)  # no jump in position, velocity, acceleration
    np.testing.assert_allclose(s.velocity, start.velocity, atol=1e-12)
    np.testing.assert_allclose(s.acceleration, start.acceleration, atol=1e-12)
    t = tr.t0 + np.linspace(0.0, tr.duration, 2001)
    r = ref(t)
    speed0, accel0 = np.linalg.norm(start.velocity), np.linalg.norm(start.acceleration)
    # Bounds hold at 2001 points (the design checks 64); 1 % covers the peaks between those 64.
    assert np.linalg.norm(r.velocity, axis=0).max() <= 1.01 * max(MAX_SPEED, speed0)
    assert np.linalg.norm(r.acceleration, axis=0).max() <= 1.01 * max(MAX_ACCEL, accel0)
    assert np.abs(np.diff(r.yaw) / np.diff(t)).max() <= 1.01 * MAX_YAW_RATE
    end = ref(tr.t0 + tr.duration + 5.0)
    np.testing.assert_allclose(end.position, setpoint.position, atol=1e-9)
    assert float(end.yaw) == pytest.approx(setpoint.yaw, abs=1e-9) and np.all(end.velocity == 0)
    for tt in (tr.t0 + 0.3 * tr.duration, tr.t0 + tr.duration):  # derivatives are the polynomial's
        dv, da = _fd(ref, tt if tt < tr.t0 + tr.duration else tt - 1e-3)
        np.testing.assert_allclose(ref(tt if tt < tr.t0 + tr.duration else tt - 1e-3).velocity, dv, atol=1e-6)


def test_a_run_time_setpoint_leaves_the_reference_where_it_is_and_must_not_go_back_in_time():
    ref = Commanded(Figure8(), PERIOD_NS)
    first = ref.command(30.0, Setpoint(0.0, (5.0, 5.0, 10.0)))
    second = ref.command(31.0, Setpoint(0.0, (0.0, 0.0, 10.0)))  # mid-transition: from the first move's state
    mid = Transition(30.0, Figure8()(30.0), Setpoint(0.0, (5.0, 5.0, 10.0)))(np.asarray(31.0))
    np.testing.assert_allclose(ref(31.0).position, mid[0], atol=1e-12)
    assert second.t0 == 31.0 and first.duration > 1.0
    with pytest.raises(ValueError, match="before the last"):
        ref.command(30.5, Setpoint(0.0, (0.0, 0.0, 0.0)))


def test_scenario_keys_round_trip_through_the_node_parameters(tmp_path):
    _file(tmp_path, WAYPOINTS, "route.csv")
    scen = tmp_path / "s.yaml"
    scen.write_text("trajectory: {waypoints: route.csv}\nsetpoints:\n  - {t_s: 12, position: [1, 2, 3], yaw: 0.5}\n")
    s = load_scenario(scen)  # the file's path is read beside the scenario file
    assert s.trajectory == "waypoints" and s.waypoints.path == str((tmp_path / "route.csv").resolve())
    assert s.setpoints == (Setpoint(12.0, (1.0, 2.0, 3.0), 0.5),)
    assert scenario_from_parameters(scenario_to_parameters(s)) == s
    assert scenario_from_dict(s.to_dict()) == s
    ref = commanded_reference(s.trajectory, s.waypoints, s.setpoints, PERIOD_NS)
    assert isinstance(ref.base, WaypointTrajectory) and len(ref.transitions) == 1
    assert scenario_from_parameters(scenario_to_parameters(Scenario())) == Scenario()


@pytest.mark.parametrize("text,why", [
    ("", "empty"),
    ("t,x,y,z\n0,0,0,0\n1,0,0,1\n", "expected the header"),
    ("t_s,x_m,y_m,z_m\n0,0,0,0\n", "expected 2 to"),
    ("t_s,x_m,y_m,z_m\n0,0,0,0\n0,0,0,1\n", ":3: t_s must increase strictly"),
    ("t_s,x_m,y_m,z_m\n0,0,0,0\n1,0,nan,1\n", ":3: y_m: expected a finite number"),
    ("t_s,x_m,y_m,z_m\n0,0,0,0\n1,0,0\n", ":3: expected 4 values"),
    ("t_s,x_m,y_m,z_m\n-1,0,0,0\n1,0,0,1\n", "t_s must be >= 0"),
])
def test_bad_waypoint_files_are_refused_with_one_line(tmp_path, text, why):
    path = _file(tmp_path, text)
    with pytest.raises(ScenarioError, match="waypoint file") as exc:
        scenario_from_dict({"trajectory": {"waypoints": str(path)}})
    assert why in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("data,why", [
    ({"trajectory": {"waypoints": "nope.csv"}}, "cannot read it"),
    ({"trajectory": {"waypoint": "x.csv"}}, "'trajectory.waypoint': unknown"),
    ({"trajectory": {"waypoints": 3}}, "expected the path of a CSV file"),
    ({"trajectory": "circle"}, "or {waypoints: FILE.csv}"),
    ({"setpoints": {"t_s": 1}}, "expected a list"),
    ({"setpoints": [{"t_s": 1, "position": [0, 0]}]}, "'setpoints[0].position'"),
    ({"setpoints": [{"t_s": 1}]}, "needs t_s and position"),
    ({"setpoints": [{"t_s": 1, "position": [0, 0, 1], "roll": 1}]}, "'setpoints[0].roll': unknown"),
    ({"setpoints": [{"t_s": 2, "position": [0, 0, 1]}, {"t_s": 1, "position": [0, 0, 1]}]}, "must increase strictly"),
    ({"setpoints": [{"t_s": -1, "position": [0, 0, 1]}]}, "'setpoints[0].t_s': must be >= 0"),
])
def test_bad_command_keys_are_refused_with_one_line(tmp_path, monkeypatch, data, why):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(data)
    assert why in str(exc.value) and "\n" not in str(exc.value)


def test_waypoints_that_hold_a_coordinate_level_are_not_overshot(tmp_path):
    """The box of config/scenarios/waypoints.csv: x holds 10 m from 20 to 30 s, y 10 m from 30 to 40 s."""
    from heli_common.paramspec import DEFAULT_PARAMS_FILE

    wp = load_waypoints(DEFAULT_PARAMS_FILE.parent / "scenarios" / "waypoints.csv")
    f = WaypointTrajectory(wp)
    r = f(np.linspace(0.0, 60.0, 6001))
    p = np.asarray(wp.position)
    assert np.all(r.position.T >= p.min(axis=0) - 1e-9) and np.all(r.position.T <= p.max(axis=0) + 1e-9)
    np.testing.assert_allclose(f(np.linspace(20.0, 30.0, 11)).position[0], 10.0, atol=1e-12)


@pytest.mark.parametrize("base", [Figure8(), Hover((1.0, 2.0, 10.0))], ids=["figure8", "hover"])
def test_the_tick_table_is_the_reference_at_every_tick_across_blocks_and_setpoints(base):
    """trajectory_node reads the reference from blocks of ticks: every tick's floats are the
    reference's own at ``k period_ns / 1e9``, across block edges and after a run-time setpoint
    that lands mid-block (the table must not keep the old block)."""
    from trajectory_node.commanded import TickReference

    table = TickReference(Commanded(base, PERIOD_NS), PERIOD_NS, block_ticks=64)
    oracle = Commanded(base, PERIOD_NS)
    for k in range(0, 300):
        if k == 150:
            sp = Setpoint(0.0, (3.0, -1.0, 12.0), 0.7)
            table.command(k * PERIOD_NS / 1e9, sp)
            oracle.command(k * PERIOD_NS / 1e9, sp)
        one = oracle(k * PERIOD_NS / 1e9)
        position, velocity, acceleration, yaw = table.at(k)
        assert position == one.position.tolist() and velocity == one.velocity.tolist()
        assert acceleration == one.acceleration.tolist() and yaw == float(one.yaw)
    assert table.at(151)[0] != Commanded(base, PERIOD_NS)(151 * PERIOD_NS / 1e9).position.tolist()  # the setpoint took effect
