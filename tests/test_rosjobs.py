"""The ros2-CLI jobs: `heli-afsmc up` starts the graph by hand, `param` talks to a running node, `graph` lists it;
a bag of a graph started by hand knows what flew it, and run-time changes are logged and recorded."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from heli_afsmc.bag import flight_info, metrics_from_bag

CLI = str(Path(sys.executable).parent / "heli-afsmc")


def _run(args, env, timeout=60):
    return subprocess.run([CLI, *args], env=env, capture_output=True, text=True, timeout=timeout)


def test_up_param_and_graph_on_a_graph_started_by_hand(tmp_path, domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    bag = tmp_path / "by_hand.mcap"
    # Paced at 0.25, the 120 s flight would last 8 min: long enough to talk to it under any load. The
    # test stops it with Ctrl-C once done, as a user would (test_records: an interrupted flight's records).
    up = subprocess.Popen([CLI, "up", "--duration", "120", "--pace", "0.25", "--controller", "smc", "--record", str(bag)], env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60
        got = _run(["param", "get", "heli_controller_node", "controller", "--timeout", "2"], env)
        while got.returncode != 0:
            assert time.monotonic() < deadline and up.poll() is None, got.stderr
            got = _run(["param", "get", "heli_controller_node", "controller", "--timeout", "2"], env)
        assert got.stdout.strip() == "controller = 'smc'"
        # Discovery is eventually consistent (seconds on a busy machine): list until every node is seen.
        nodes = ("heli_sim_node", "trajectory_node", "heli_controller_node", "heli_inverter_node", "heli_bag_recorder")
        listing = _run(["graph"], env).stdout
        while not all(f"/{n}\n" in listing for n in nodes):
            assert time.monotonic() < deadline and up.poll() is None, listing
            listing = _run(["graph"], env).stdout
        assert "/heli/actuators [sensor_msgs/msg/JointState]" in listing
        assert "publishers: heli_inverter_node" in listing
        ok = _run(["param", "set", "heli_controller_node", "shared.k_position", "[2.0, 2.0, 2.5]"], env)
        assert ok.returncode == 0 and "set shared.k_position" in ok.stdout, ok.stderr
        bad = _run(["param", "set", "heli_controller_node", "shared.k_position", "[-1.0, 2.0, 2.5]"], env)
        assert bad.returncode == 2 and "outside" in bad.stderr and "Traceback" not in bad.stderr
        desc = _run(["param", "describe", "heli_controller_node", "smc.eta_position"], env)
        assert "SMC switching gain eta per axis" in desc.stdout
        none = _run(["param", "get", "trajectory_node", "rates.control_hz", "--timeout", "1"], env)
        assert none.returncode == 2 and "no parameter services" in none.stderr
        assert up.poll() is None, "the 8-minute flight ended early"
    finally:
        if up.poll() is None:  # Ctrl-C stops every node and finalises the bag
            up.send_signal(signal.SIGINT)
        log, _ = up.communicate(timeout=60)
    assert up.returncode == 130, log  # 128 + SIGINT, as a shell reports an interrupted command
    assert "[heli_sim_node]" in log and "[heli_controller_node]" in log  # every line says whose it is
    assert "parameter change: shared.k_position = [2.0, 2.0, 2.5]" in log
    # The bag knows what flew it from what the nodes announced, and keeps the run-time change.
    info = flight_info(bag)
    assert info["controller"] == "smc" and info["engine"] == "nodes" and info["scenario"]["duration_s"] == 120.0
    m = metrics_from_bag(bag)
    assert m["controller"] == "smc" and 0 < m["sim_time_s"] < 120.0 and m["interrupted"] and not m["diverged"]
    from mcap.reader import make_reader

    from heli_afsmc.bag import _ros_string

    with open(bag, "rb") as f:
        docs = [json.loads(_ros_string(m.data)) for _, _, m in make_reader(f).iter_messages(topics=["/heli/node_config"])]
    ctrl = [d for d in docs if d["node"] == "heli_controller_node"]
    assert ctrl[0]["reason"] == "start" and any(d["reason"] == "changed: shared.k_position" for d in ctrl)
    assert ctrl[-1]["parameters"]["shared.k_position"] == [2.0, 2.0, 2.5]


def test_a_misspelt_override_is_refused_naming_the_right_one(domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    exe = str(Path(sys.executable).parent / "heli_controller_node")
    run = subprocess.run([exe, "--ros-args", "-p", "controler:=smc"], env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert "'controler' (did you mean 'controller'?)" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.parametrize("argv, says", [(["param", "get", "bad name", "controller"], "is not a node name"),
                                        (["param", "get", "a//b", "controller"], "is not a node name"),
                                        (["param", "set", "heli_controller_node", "x", "{a: 1}", "--timeout", "1"], "is not a ROS parameter value"),
                                        (["param", "set", "heli_controller_node", "x", "[[1]]", "--timeout", "1"], "is not a ROS parameter value")])
def test_param_refuses_what_ros_cannot_take_in_one_line(domain_id, capsys, argv, says):
    from heli_afsmc.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0]
