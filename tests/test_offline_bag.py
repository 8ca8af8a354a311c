"""Offline flights as bags: the graph's topics and encoders, read back by metrics (no ROS graph)."""

import json

import pytest

from heli_afsmc.cli import main
from heli_common.scenario import Scenario

from .scene_checks import check_scene_bag


@pytest.fixture(scope="module")
def offline_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("off")
    assert main(["fly", "--engine", "offline", "--controller", "afsmc", "--duration", "20", "--bag", "--out", str(out)]) == 0
    return out


def test_offline_bag_opens_as_a_3d_scene(offline_bag):
    rates = Scenario().rates
    check_scene_bag(offline_bag / "flight.mcap", 20.0, rates.control_hz)


def test_metrics_of_the_offline_bag_match_the_flight_within_the_sampling_note(offline_bag, capsys):
    flown = json.loads((offline_bag / "metrics.json").read_text())
    capsys.readouterr()
    assert main(["metrics", str(offline_bag / "flight.mcap")]) == 0
    from_bag = json.loads(capsys.readouterr().out)
    assert (from_bag["controller"], from_bag["engine"], from_bag["scenario"]) == ("afsmc", "offline", flown["scenario"])
    # The bag samples e at the control rate (every state), the flight at the physics rate: the README's
    # 0.1 % sampling note; the rise time can move by one control period (2 ms); the command
    # sequence is the same at either rate, so the chattering figures are equal.
    for key in ("mse_m2", "mae_m", "iae_m_s", "iae_paper", "mae_after_15s_m", "max_error_after_15s_m"):
        assert from_bag[key] == pytest.approx(flown[key], rel=1e-3), key
    assert abs(from_bag["rise_time_s"] - flown["rise_time_s"]) <= 0.002 + 1e-9
    assert from_bag["chattering"] == flown["chattering"]
    # The same commands and demanded forces at the same ticks, the limits from the bag's node
    # configurations: the saturation figures are equal, and the bag says what flew it as the flight does.
    assert from_bag["saturation"] == flown["saturation"]
    assert flown["saturation"]["tilt_limited_fraction"] is not None and flown["saturation"]["at_limit_fraction"]["a_s"]["inverter"] is not None
    assert from_bag["node_config"] == flown["node_config"]
    assert from_bag["diverged"] is False


def test_bag_flag_is_refused_for_graph_engines(tmp_path, capsys):
    assert main(["fly", "--engine", "graph", "--bag", "--duration", "1", "--out", str(tmp_path)]) == 2
    assert "--bag applies to the offline engine" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--engine", "offline", "--live"], "--live applies to the graph engines"),
    (["--engine", "graph", "--live", "70000"], "--live: port 70000 is not in 0..65535"),
])
def test_live_flag_is_refused_where_it_does_not_apply(tmp_path, capsys, argv, message):
    assert main(["fly", *argv, "--duration", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_offline_compare_draws_its_figures_from_the_bags(tmp_path, capsys):
    assert main(["compare", "--engine", "offline", "--duration", "2", "--out", str(tmp_path)]) == 0
    assert "and figures" in capsys.readouterr().out
    for name in ("smc", "afsmc"):
        assert (tmp_path / name / "flight.mcap").stat().st_size > 0
    for fig in ("fig6_position", "fig7_path3d", "fig8_error", "fig9_control"):
        assert (tmp_path / f"{fig}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_offline_bag_of_a_waypoint_flight_carries_the_reference_yaw(tmp_path):
    """Waypoint yaws vary per tick: the bag's /trajectory/pose holds each tick's, as trajectory_node sends it."""
    import numpy as np
    from mcap.reader import make_reader

    from heli_common.ros import messages, topics
    from heli_common.scenario import load_scenario
    from trajectory_node.commanded import commanded_reference

    scenario_file = tmp_path / "s.yaml"
    (tmp_path / "w.csv").write_text("t_s,x_m,y_m,z_m,yaw_rad\n0,0,0,0,0\n1,0,0,1,0.5\n")
    scenario_file.write_text("trajectory: {waypoints: w.csv}\nduration_s: 1.5\n")
    assert main(["fly", "--engine", "offline", "--bag", "--scenario", str(scenario_file), "--out", str(tmp_path / "o")]) == 0
    with open(tmp_path / "o" / "flight.mcap", "rb") as f:
        yaws = {m.log_time: messages.pose_values(m.data)[1][1][2] for _, ch, m in make_reader(f).iter_messages() if ch.topic == topics.REF_POSE}
    s = load_scenario(scenario_file)
    ref = commanded_reference(s.trajectory, s.waypoints, s.setpoints, s.rates.control_period_ns)
    for ns in (0, 500_000_000, 1_000_000_000, 1_500_000_000):
        assert yaws[ns] == pytest.approx(float(ref(ns / 1e9).yaw), abs=1e-12)  # through a float64 quaternion
    assert np.ptp(list(yaws.values())) == pytest.approx(0.5)
