"""The CLI answers bad input with one line and a non-zero exit, never a traceback, and says what it did."""

import json
import os

import numpy as np
import pytest

from heli_afsmc.analysis.metrics import ExitStatus
from heli_afsmc.cli import main
from heli_afsmc.engines.offline import fly_scenario
from heli_common.scenario import Scenario
from heli_controller_node.config import ControllerConfig

MCAP_MAGIC = b"\x89MCAP0\r\n"


def _damaged_files(tmp_path):
    rng = np.random.default_rng(17)
    files = {"empty": b"", "random": rng.bytes(4096), "text": b"this is not a bag\n",
             "magic only": MCAP_MAGIC, "truncated": MCAP_MAGIC + rng.bytes(2000), "both magics": MCAP_MAGIC + rng.bytes(300) + MCAP_MAGIC}
    paths = {}
    for name, data in files.items():
        p = tmp_path / (name.replace(" ", "_") + ".mcap")
        p.write_bytes(data)
        paths[name] = p
    return paths


def _one_clear_line(capsys):
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in err and lines[0].startswith("heli-afsmc: error: "), err
    return lines[0]


@pytest.mark.parametrize("command", ["metrics", "plot", "recover"])
def test_damaged_bags_get_one_clear_line(tmp_path, capsys, command):
    for name, path in _damaged_files(tmp_path).items():
        argv = [command, str(path)] + (["--out", str(tmp_path / f"o_{name}")] if command != "metrics" else [])
        assert main(argv) == 2, name
        line = _one_clear_line(capsys)
        assert str(path) in line, line
        assert not (tmp_path / f"o_{name}").is_file() or command != "recover"


def test_a_bag_without_footer_points_to_recover(tmp_path, capsys):
    bag = tmp_path / "killed.mcap"
    bag.write_bytes(MCAP_MAGIC + b"\x01" * 100)
    assert main(["metrics", str(bag)]) == 2
    assert "heli-afsmc recover" in _one_clear_line(capsys)


BIG = "1" + "0" * 400  # an integer YAML reads exactly and no float holds


@pytest.mark.parametrize("content", ["", "::: not yaml", "[1, 2]", "wind: [1]\n", "duration_s: -1\n", "rates: {control_hz: 0}\n",
                                     "\x00\x01\x02", "\xff\xfe\x00", "plant_scale: {m: .nan}\n",
                                     # plants and buffers the scenario must refuse before the simulator is built
                                     "plant_scale: {Ixz: 5}\n", "plant_scale: {Ixx: 0.01}\n", "plant_scale: {m: 1.0e-300}\n",
                                     "plant_scale: {m: 1.0e+300}\n", "actuators: {profile: servo, delay_s: 1.0e+6}\n",
                                     "sensors: {latency_s: 1000000}\n", f"initial_yaw: {BIG}\n", f"duration_s: {BIG}\n",
                                     "wind: {model: dryden, intensity: light, airspeed_mps: 1.0e-300}\n",
                                     "wind: {model: dryden, intensity: light, length_m: 1.0e+300}\n",
                                     # commands: a missing or bad waypoint file (beside the scenario), a bad setpoint
                                     "trajectory: {waypoints: missing.csv}\n", "trajectory: {waypoints: s.yaml}\n",
                                     "setpoints: [{t_s: 1, position: [0, 0]}]\n"])
def test_bad_scenario_files_get_one_clear_line(tmp_path, capsys, content):
    sc = tmp_path / "s.yaml"
    sc.write_bytes(content.encode("latin-1"))
    code = main(["fly", "--scenario", str(sc), "--duration", "0.05", "--out", str(tmp_path / "o")])
    if content == "":
        assert code == 0  # an empty file is the paper's scenario
        capsys.readouterr()
        return
    assert code == 2
    _one_clear_line(capsys)


@pytest.mark.parametrize("command", ["fly", "compare"])
def test_an_unwritable_out_is_one_clear_line(tmp_path, capsys, command):
    target = "/sys/heli-afsmc-test" if os.access("/sys", os.W_OK) is False else "/proc/heli-afsmc-test"
    assert main([command, "--engine", "offline", "--duration", "0.1", "--out", target]) == 2
    assert "cannot write to" in _one_clear_line(capsys)


def test_a_flight_the_machine_cannot_hold_is_refused_with_the_estimate(tmp_path, capsys):
    assert main(["fly", "--engine", "offline", "--duration", "1e7", "--out", str(tmp_path / "o")]) == 2
    line = _one_clear_line(capsys)
    assert "GiB of memory" in line and "--duration" in line


def test_fly_ends_with_one_summary_line(tmp_path, capsys):
    assert main(["fly", "--engine", "offline", "--duration", "16", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert len(out) == 1 and str(tmp_path / "o" / "metrics.json") in out[0]
    assert f"mae after 15 s {m['mae_after_15s_m'] * 1000:.2f} mm" in out[0] and "not diverged" in out[0]


def test_an_interrupted_offline_flight_keeps_what_was_flown():
    def interrupt_at_3s(t_sim, wall):
        if t_sim >= 3.0:
            raise KeyboardInterrupt

    res = fly_scenario(Scenario(duration_s=10.0), ControllerConfig.from_file(), "afsmc", progress=interrupt_at_3s)
    assert isinstance(res.interrupt, KeyboardInterrupt) and res.status is ExitStatus.INTERRUPTED
    assert len(res.record.t_command) == 3 * 500 and res.record.t[-1] == pytest.approx(3.0)
    assert np.all(np.isfinite(res.record.position))


@pytest.mark.parametrize("content", ["[1, 2]\n", "heli_controller_node: 3\n",
                                     f"heli_controller_node: {{ros__parameters: {{shared: {{filter_omega: {BIG}}}}}}}\n",
                                     "heli_controller_node: {ros__parameters: [1]}\n", "\xff\xfe",
                                     "heli_controller_node: {ros__parameters: {controler: smc}}\n",
                                     # a misspelt section, or a scenario file given as a parameter file: not the defaults in silence
                                     "heli_controler_node: {ros__parameters: {shared: {c_position: [-1, -1, -1]}}}\n",
                                     "plant_scale: {m: 1.2}\n"])
def test_bad_parameter_files_get_one_clear_line(tmp_path, capsys, content):
    params = tmp_path / "p.yaml"
    params.write_bytes(content.encode("latin-1"))
    assert main(["fly", "--params", str(params), "--duration", "0.05", "--out", str(tmp_path / "o")]) == 2
    _one_clear_line(capsys)


@pytest.mark.parametrize("content", ["", "::: not yaml", "[1, 2]\n", "\xff\xfe\x00", "samples: 2\nseed: 1\nscenario: nofile.yaml\ncontrollers: [afsmc]\n",
                                     "samples: 2\nseed: 1\nscenario: binary.yaml\ncontrollers: [afsmc]\n",
                                     "samples: 1\ncontrollers: [{name: smc, overrides: {1: 2}}]\n",
                                     "samples: 1\ndimensions: {initial_yaw: {uniform: [-1.0e+308, 1.0e+308]}}\ncontrollers: [smc]\n",
                                     f"samples: 1\ndimensions: {{initial_yaw: {{uniform: [0, {BIG}]}}}}\ncontrollers: [smc]\n"])
def test_bad_sweep_specs_get_one_clear_line(tmp_path, capsys, content):
    (tmp_path / "binary.yaml").write_bytes(b"\xff\xfe\x00\x01")
    spec = tmp_path / "spec.yaml"
    spec.write_bytes(content.encode("latin-1"))
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "1"]) == 2
    _one_clear_line(capsys)


@pytest.mark.parametrize("argv", [["fly", "--out", ""], ["fly", "--engine", "x", "--out", "o"], ["metrics"],
                                  ["sweep", "s.yaml", "--workers", "0", "--out", "o"], ["export", "b.mcap", "--out", " "]])
def test_argument_errors_are_one_line_naming_the_help(argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert exit_.value.code == 2 and len(err) == 1 and err[0].startswith("heli-afsmc ") and err[0].endswith("--help)")


@pytest.mark.parametrize("argv, says", [(["bounds", "--duration", "10"], "give at least 16 s"),
                                        (["study", "actuators", "--out", "OUT", "--duration", "10"], "give at least 16 s"),
                                        (["plot", "BAG", "--out", "OUT", "--tmax=-1"], "--tmax"),
                                        (["plot", "BAG", "--out", "OUT", "--zoom", "nan:1"], "--zoom")])
def test_options_that_leave_nothing_to_measure_or_draw_are_refused(tmp_path, capsys, argv, says):
    """Refused before any work: these ran their flights, then failed without writing anything."""
    argv = [str(tmp_path / a) if a in ("OUT", "BAG") else a for a in argv]
    assert main(argv) == 2
    assert says in _one_clear_line(capsys)


@pytest.mark.parametrize("extra, says", [(["--pace", "1"], "--pace applies to the graph engines"),
                                         (["--params", "LIMITS"], "limits.theta_m")])
def test_compare_refuses_before_starting_its_two_flights(tmp_path, capsys, extra, says):
    """Not twice (once per flight) and then a third line: once, before anything flies."""
    limits = tmp_path / "limits.yaml"
    limits.write_text("heli_inverter_node: {ros__parameters: {limits: {theta_m: [2.0, -1.0]}}}\n")
    extra = [str(limits) if a == "LIMITS" else a for a in extra]
    assert main(["compare", "--engine", "offline", "--duration", "0.1", "--out", str(tmp_path / "o"), *extra]) == 2
    assert says in _one_clear_line(capsys)
    assert not (tmp_path / "o" / "smc").exists()


def test_up_refuses_a_directory_as_its_bag_before_starting_nodes(tmp_path, capsys):
    assert main(["up", "--record", str(tmp_path), "--duration", "0.05"]) == 2
    assert "is a directory" in _one_clear_line(capsys)
