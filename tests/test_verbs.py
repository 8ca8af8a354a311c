"""The ros2-style verbs, as the README shows them: bag info|echo|hz|play, param list|dump|load
with node names as `graph` prints them, the closest name for a misspelt parameter, --version."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from heli_afsmc.bag import iter_raw, topic_summary
from heli_afsmc.cli import main
from heli_common.ros import cdr, topics

CLI = str(Path(sys.executable).parent / "heli-afsmc")


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("bag")
    assert main(["fly", "--bag", "--duration", "2", "--out", str(out)]) == 0
    return out / "flight.mcap"


def _run(args, env=None, timeout=120):
    return subprocess.run([CLI, *args], env=env, capture_output=True, text=True, timeout=timeout)


def test_bag_info_echo_and_hz(bag):
    _types, counts = topic_summary(bag)
    info = _run(["bag", "info", str(bag)])
    assert info.returncode == 0, info.stderr
    assert "duration:    2.000 s" in info.stdout and "flight:      controller afsmc, engine offline" in info.stdout
    (line,) = [x for x in info.stdout.splitlines() if x.strip().startswith(topics.POSE + " ")]
    assert f"{counts[topics.POSE]:8d} msgs" in line and f"{counts[topics.POSE] / 2.0:9.1f} Hz" in line and "geometry_msgs/msg/PoseStamped" in line

    echo = _run(["bag", "echo", str(bag), topics.POSE, "--limit", "2"])
    assert echo.returncode == 0, echo.stderr
    docs = [d for d in yaml.safe_load_all(echo.stdout) if d is not None]
    first = [data for _t, _ns, data in iter_raw(bag, [topics.POSE])][:2]
    assert len(docs) == 2
    for doc, data in zip(docs, first):
        ns, _frame, values = cdr.decode_stamped(data, 7)
        assert doc["header"]["stamp"]["sec"] * 10**9 + doc["header"]["stamp"]["nanosec"] == ns
        p = doc["pose"]["position"]
        assert (p["x"], p["y"], p["z"]) == tuple(values[:3])

    hz = _run(["bag", "hz", str(bag), topics.POSE])
    assert hz.returncode == 0 and f"{topics.POSE}: average rate 500.000 Hz over 2.000 s" in hz.stdout, hz.stderr

    wrong = _run(["bag", "echo", str(bag), "/heli/pos"])
    assert wrong.returncode == 2 and wrong.stderr.strip().endswith("has no topic /heli/pos (did you mean /heli/pose?)")


def test_bag_play_into_a_running_graph(bag, domain_id):
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from heli_common.ros import qos

    sent = [data for _t, _ns, data in iter_raw(bag, [topics.POSE])]
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("listener", context=ctx)
    got = []
    node.create_subscription(PoseStamped, topics.POSE, got.append, qos.FLIGHT_DATA, raw=True)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    play = subprocess.Popen([CLI, "bag", "play", str(bag), "--rate", "1", "--topics", topics.POSE],
                            env=dict(os.environ, ROS_DOMAIN_ID=str(domain_id)), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(got) < len(sent) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        out, err = play.communicate(timeout=60)
    finally:
        if play.poll() is None:
            play.kill()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert play.returncode == 0, err
    assert f"played {len(sent)} messages" in out and f"at 1x into ROS_DOMAIN_ID {domain_id}" in err
    assert got == sent  # every message, in order, byte for byte


def test_bag_play_to_the_live_view(bag):
    import socket

    from tests.test_live import Client, _connect

    with socket.socket() as s:  # a free port for the player's server
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sent = [data for _t, _ns, data in iter_raw(bag, [topics.POSE])]
    play = subprocess.Popen([CLI, "bag", "play", str(bag), "--live", str(port), "--topics", topics.POSE], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                ws = _connect(f"ws://127.0.0.1:{port}")
                break
            except OSError:
                assert time.monotonic() < deadline and play.poll() is None, "the player's live view never came up"
                time.sleep(0.2)  # the player process is starting its server
        with ws:
            client = Client(ws)
            client.handshake(topics.BAG_TYPES)
            client.subscribe_all()
            client.drain(lambda: len([m for m in client.messages if m[0] == topics.POSE]) >= len(sent), 60.0)
        out, _err = play.communicate(timeout=60)
    finally:
        if play.poll() is None:
            play.kill()
    assert play.returncode == 0 and "played" in out
    assert [d for t, _ts, d in client.messages if t == topics.POSE] == sent


def test_param_list_dump_load_with_either_node_name(tmp_path, domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    node = subprocess.Popen([str(Path(sys.executable).parent / "heli_controller_node")], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        listed = _run(["param", "list", "/heli_controller_node", "--timeout", "2"], env)
        while listed.returncode != 0:
            assert time.monotonic() < deadline and node.poll() is None, listed.stderr
            listed = _run(["param", "list", "/heli_controller_node", "--timeout", "2"], env)
        names = listed.stdout.split()
        assert "controller" in names and "shared.k_position" in names
        dump = tmp_path / "ctrl.yaml"
        assert _run(["param", "dump", "heli_controller_node", str(dump)], env).returncode == 0
        typo = _run(["param", "get", "/heli_controller_node", "controler"], env)
        assert typo.returncode == 2 and "has no parameter 'controler' (did you mean 'controller'?)" in typo.stderr
        typo = _run(["param", "set", "heli_controller_node", "shared.k_positon", "[1.0, 1.0, 1.0]"], env)
        assert typo.returncode == 2 and "(did you mean 'shared.k_position'?)" in typo.stderr
        assert _run(["param", "set", "heli_controller_node", "controller", "smc"], env).returncode == 0
        loaded = _run(["param", "load", "/heli_controller_node", str(dump)], env)
        assert loaded.returncode == 0 and "set controller = 'afsmc' on heli_controller_node" in loaded.stdout, loaded.stderr
        assert _run(["param", "get", "heli_controller_node", "controller"], env).stdout.strip() == "controller = 'afsmc'"
    finally:
        node.terminate()
        node.communicate(timeout=30)
    # What dump wrote, --params takes back: the same controller configuration as the file it started from.
    from heli_controller_node.config import ControllerConfig

    assert repr(ControllerConfig.from_file(dump)) == repr(ControllerConfig.from_file())
    assert main(["fly", "--params", str(dump), "--duration", "1", "--out", str(tmp_path / "f")]) == 0


def test_version():
    run = _run(["--version"])
    assert run.returncode == 0 and run.stdout.startswith("heli-afsmc 0.1.0")
