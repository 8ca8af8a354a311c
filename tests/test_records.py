"""Records that say what happened: interrupted is not diverged in any reader, run-time changes
are in the metrics, --controller and a params file's controller never disagree silently,
recover leaves a healthy bag alone, export keeps /diagnostics' key/values, and compare
replaces its output only once complete."""

import json
import subprocess
from pathlib import Path

import pytest

from heli_afsmc.bag import metrics_from_bag
from heli_afsmc.cli import main
from heli_common.scenario import Scenario


def _smc_params(tmp_path: Path) -> Path:
    path = tmp_path / "smc.yaml"
    path.write_text("heli_controller_node:\n  ros__parameters:\n    controller: smc\n")
    return path


def test_an_interrupted_graph_flight_is_interrupted_not_diverged_in_every_reader(tmp_path, domain_id, capfd):
    from heli_afsmc.engines.graph import fly_graph

    def interrupt(nodes, ex):
        if nodes["heli_sim_node"].flight.tick >= 1500:  # 3 s of a 10 s flight
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fly_graph(Scenario(duration_s=10.0), "afsmc", tmp_path, domain_id=domain_id, fault=interrupt)
    bag = tmp_path / "flight.mcap"
    m = metrics_from_bag(bag)
    # Interrupted at t = 3 s: what the recorder had by then (the last few ticks may still have been on the wire).
    assert m["interrupted"] is True and m["diverged"] is False and 2.0 <= m["sim_time_s"] < 10.0
    assert main(["metrics", str(bag)]) == 0
    printed = json.loads(capfd.readouterr().out)
    assert printed["interrupted"] is True and printed["diverged"] is False


def test_an_interrupted_offline_flight_s_bag_says_so(tmp_path):
    from heli_afsmc.engines.offline import fly_scenario
    from heli_afsmc.offline_bag import write_offline_bag
    from heli_controller_node.config import ControllerConfig

    def interrupt_at_3s(t_sim, wall):
        if t_sim >= 3.0:
            raise KeyboardInterrupt

    scenario = Scenario(duration_s=10.0)
    res = fly_scenario(scenario, ControllerConfig.from_file(), "smc", progress=interrupt_at_3s)
    bag = write_offline_bag(tmp_path / "f.mcap", res.record, scenario, "smc", interrupted=True)
    m = metrics_from_bag(bag)
    assert m["interrupted"] is True and m["diverged"] is False and m["sim_time_s"] < 10.0


def test_a_run_time_controller_change_is_in_the_metrics_and_diagnostics_export_as_columns(tmp_path, domain_id):
    from rclpy.parameter import Parameter

    from heli_afsmc.engines.graph import fly_graph

    done = {}

    def switch(nodes, ex):
        if "at" not in done and nodes["heli_sim_node"].flight.tick >= 1000:  # t = 2 s
            result = nodes["heli_controller_node"].set_parameters([Parameter("controller", value="smc")])
            assert result[0].successful, result[0].reason
            done["at"] = nodes["heli_sim_node"].flight.tick / 500

    fly_graph(Scenario(duration_s=4.0), "afsmc", tmp_path, domain_id=domain_id, fault=switch)
    bag = tmp_path / "flight.mcap"
    m = metrics_from_bag(bag)
    assert m["flight_end"] == "complete" and "interrupted" not in m
    (change,) = m["parameter_changes"]
    assert change["node"] == "heli_controller_node" and change["parameters"] == {"controller": "smc"}
    # Recorded at the newest sim time the recorder had seen when the change arrived: at or after the switch's tick.
    assert done["at"] <= change["t_s"] < 4.0
    first, second = m["segments"]
    assert (first["controller"], second["controller"]) == ("afsmc", "smc")
    assert first["from_s"] == 0.0 and second["from_s"] == change["t_s"] and second["to_s"] == 4.0
    assert first["samples"] + second["samples"] == 4 * 500 + 1 and first["mae_m"] > 0 and second["mae_m"] > 0

    import pyarrow.csv as pacsv

    assert main(["export", str(bag), "--format", "csv", "--out", str(tmp_path / "tables")]) == 0
    diag = pacsv.read_csv(tmp_path / "tables" / "diagnostics.csv").to_pydict()
    ticks = [v for name, v in zip(diag["status.name"], diag["status.values.ticks"]) if name == "heli_sim_node: timekeeping"]
    assert ticks[-1] == 4 * 500  # a number (pandas and pyarrow read it as one), the plant's last report
    assert "status.values.latency_p99_ms" in diag


def test_controller_flag_and_params_file_never_disagree_silently(tmp_path, capfd):
    smc = _smc_params(tmp_path)
    for engine in ("offline", "graph", "processes"):
        assert main(["fly", "--engine", engine, "--controller", "afsmc", "--params", str(smc), "--duration", "1",
                     "--out", str(tmp_path / engine)]) == 2
        err = capfd.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"--controller afsmc conflicts with {smc}, which names controller: smc" in err[0]
    # Without --controller the file decides; the same --controller as the file's is no conflict.
    assert main(["fly", "--params", str(smc), "--duration", "1", "--out", str(tmp_path / "a")]) == 0
    assert json.loads((tmp_path / "a" / "metrics.json").read_text())["controller"] == "smc"
    assert main(["fly", "--params", str(smc), "--controller", "smc", "--duration", "1", "--out", str(tmp_path / "b")]) == 0


def test_the_params_file_s_controller_flies_the_graph(tmp_path, domain_id, monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    assert main(["fly", "--engine", "graph", "--params", str(_smc_params(tmp_path)), "--duration", "1", "--out", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "metrics.json").read_text())["controller"] == "smc"
    assert metrics_from_bag(tmp_path / "flight.mcap")["controller"] == "smc"


def test_recover_leaves_a_healthy_bag_alone(tmp_path, capsys):
    from mcap.reader import make_reader

    assert main(["fly", "--bag", "--duration", "1", "--out", str(tmp_path)]) == 0
    bag = tmp_path / "flight.mcap"
    before = bag.read_bytes()
    capsys.readouterr()
    assert main(["recover", str(bag)]) == 0
    said = capsys.readouterr().out
    assert "is complete" in said and "nothing to recover" in said
    assert bag.read_bytes() == before and not (tmp_path / "flight.recovered.mcap").exists()
    # A bag without its footer is still recovered, each channel once (the summary repeats them).
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(before[:-8])
    assert main(["recover", str(torn), "--out", str(tmp_path / "r.mcap")]) == 0
    with open(tmp_path / "r.mcap", "rb") as f, open(bag, "rb") as g:
        assert len(make_reader(f).get_summary().channels) == len(make_reader(g).get_summary().channels)


def test_compare_replaces_its_output_only_once_complete(tmp_path, monkeypatch, capsys):
    out = tmp_path / "paper"
    out.mkdir()
    (out / "comparison.md").write_text("the old comparison\n")
    (out / "actuators.md").write_text("## The actuator study\n")  # a study compare includes and keeps

    class FailingFlight:
        returncode = 1

        def __init__(self, cmd, env):
            Path(cmd[cmd.index("--out") + 1]).mkdir(parents=True)

        def poll(self):
            return 1

        def wait(self):
            return 1

    with monkeypatch.context() as m:
        m.setattr(subprocess, "Popen", FailingFlight)
        m.setattr("heli_afsmc.progress.watch", lambda files, procs: None)
        assert main(["compare", "--engine", "offline", "--duration", "16", "--out", str(out)]) == 2
    assert "is unchanged" in capsys.readouterr().err
    assert (out / "comparison.md").read_text() == "the old comparison\n" and not (out / "smc").exists()
    assert main(["compare", "--engine", "offline", "--duration", "16", "--out", str(out)]) == 0
    text = (out / "comparison.md").read_text()
    assert "the old comparison" not in text and "The actuator study" in text
    assert (out / "smc" / "metrics.json").exists() and (out / "afsmc" / "flight.mcap").exists() and (out / "actuators.md").exists()
    # What is left beside it: the failed compare's flights (it said where), nothing of the complete one.
    (left,) = [p for p in tmp_path.iterdir() if p.name != "paper"]
    assert left.name.startswith(".paper.") and left.name.endswith(".partial")
