"""One graph per ROS domain: a second graph stops both flights with one line; fly, up and compare
check their domain first (--domain N|free); compare flies in the domain it was given and the next free ones."""

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from heli_common.ros.domain_guard import foreign_publishers
from heli_common.ros.rosenv import domains_from, parse_domain

CLI = str(Path(sys.executable).parent / "heli-afsmc")


def test_foreign_publishers_are_those_of_other_node_names():
    own = "/heli_sim_node"
    assert foreign_publishers(own, {"/clock": [own], "/heli/pose": [own]}) == []
    # A node of the same name is the heartbeat's to find (the graph also lists a killed node's ghost until its lease ends, 2.8 s here).
    assert foreign_publishers(own, {"/heli/pose": [own, own]}) == []
    assert foreign_publishers(own, {"/heli/pose": [own, "_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_"]}) == []  # named later
    assert foreign_publishers(own, {"/heli/pose": [own, "/intruder", "/intruder"], "/clock": ["/ns/bag_play", own]}) == [
        ("/clock", "/ns/bag_play"), ("/heli/pose", "/intruder")]


def test_a_flight_that_ends_while_its_guard_lingers_is_not_a_clean_flight():
    """A short in-process flight can end inside the guard's linger after it heard a second graph:
    the spin loop's check (error, after the linger) has not fired, the end-of-flight one must."""
    from types import SimpleNamespace

    from heli_common.ros.domain_guard import raise_if_foreign
    from heli_common.ros.node_main import FatalNodeError

    line = "ROS_DOMAIN_ID 7 holds a second graph: another node /heli_sim_node is running in it (pid 1 on h)"
    lingering = SimpleNamespace(domain_guard=SimpleNamespace(reason=line, error=None))
    raise_if_foreign(lingering)  # still lingering: the flight goes on
    with pytest.raises(FatalNodeError, match=re.escape(line)):
        raise_if_foreign(lingering, ended=True)
    raise_if_foreign(SimpleNamespace(domain_guard=SimpleNamespace(reason=None, error=None)), ended=True)  # alone in its domain


def test_domain_ids_are_parsed_and_searched_in_the_safe_ranges():
    assert parse_domain("226") == 226
    for bad in ("233", "-1", "two"):
        with pytest.raises(ValueError, match="--domain"):
            parse_domain(bad)
    assert list(domains_from(226)) == [226, 227, 228, 229, 230, 231, 232]  # never (226 + 1) % 100 + 1 = 28
    after_100 = list(domains_from(100))
    assert after_100[:3] == [100, 101, 215] and after_100[-1] == 232


GRAPH_NODE = "/(heli_[a-z_]+|trajectory_node)"  # any node of the graph: whichever one hears the other graph first


def test_compare_flies_in_the_domain_it_was_given_and_the_next_free_ones(monkeypatch, tmp_path, capsys):
    from heli_afsmc import cli, rosjobs

    busy = {227: ["/heli_sim_node"]}
    asked = []
    monkeypatch.setattr(rosjobs, "domain_nodes", lambda d, wait_s=0: asked.append(d) or busy.get(d, []))
    started = []

    class Flight:
        returncode = 1

        def __init__(self, cmd, env):
            started.append(cmd)

        def poll(self):
            return 1

        def wait(self):
            return 1

    monkeypatch.setattr(subprocess, "Popen", Flight)
    monkeypatch.setattr("heli_afsmc.progress.watch", lambda files, procs: None)
    assert cli.main(["compare", "--domain", "226", "--duration", "16", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    # One flight per registered law, in the registry's order: the given domain, then the free ones after it.
    from heli_controller_node import law_names

    laws = law_names()
    domains = [226] + [228 + i for i in range(len(laws) - 1)]
    assert "compare: " + ", ".join(f"{n} in ROS_DOMAIN_ID {d}" for n, d in zip(laws, domains)) in err
    assert asked == [226, 227] + domains[1:]
    assert [c[c.index("--domain") + 1] for c in started] == [str(d) for d in domains]
    busy[226] = ["/heli_controller_node"]
    assert cli.main(["compare", "--domain", "226", "--duration", "16", "--out", str(tmp_path)]) == 2
    assert "ROS_DOMAIN_ID 226 is in use (/heli_controller_node)" in capsys.readouterr().err


def test_two_graph_flights_in_one_domain(tmp_path, domain_id, capfd):
    """The reproduction: a second graph flight in a domain with one flying. The CLI refuses to
    start it; started anyway (the engine, as two flights starting at once would), both stop with one
    line naming the domain and the other node."""
    from heli_afsmc.cli import main
    from heli_afsmc.engines.graph import fly_graph
    from heli_afsmc.rosjobs import domain_nodes
    from heli_common.scenario import Scenario

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    first = subprocess.Popen([CLI, "fly", "--engine", "graph", "--pace", "1", "--duration", "60", "--out", str(tmp_path / "a")],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300  # a Python process starting five nodes: minutes on a machine loaded 20-fold
        while "/heli_sim_node" not in domain_nodes(domain_id, wait_s=0.5):
            assert time.monotonic() < deadline and first.poll() is None, "the first flight's graph never appeared"
        assert main(["fly", "--engine", "graph", "--duration", "5", "--domain", str(domain_id), "--out", str(tmp_path / "b")]) == 2
        err = capfd.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"ROS_DOMAIN_ID {domain_id} is in use (" in err[0] and "/heli_sim_node" in err[0]
        with pytest.raises(RuntimeError, match=f"ROS_DOMAIN_ID {domain_id} holds a second graph: another node {GRAPH_NODE}.*[(]pid "):
            fly_graph(Scenario(duration_s=5.0), "smc", tmp_path / "c", domain_id=domain_id)
        _out, first_err = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.kill()
            first.communicate()
    # The first flight stops too if it heard the second before that stopped; if not, it flew alone.
    if first.returncode == 0:
        from heli_afsmc.bag import iter_raw

        stamps = [ns for _t, ns, _d in iter_raw(tmp_path / "a" / "flight.mcap", ["/heli/actuators"])]
        assert len(stamps) == len(set(stamps)) > 0, "a second inverter answered the first flight's plant"
    else:
        assert first.returncode == 2, first_err
        last = first_err.strip().splitlines()[-1]
        assert re.match(f"heli-afsmc: error: ROS_DOMAIN_ID {domain_id} holds a second graph: another node {GRAPH_NODE} ", last), first_err
        assert "(pid " in last  # the foreign node, named


def test_an_intruder_publishing_a_flight_topic_stops_the_flight_naming_it(tmp_path, domain_id):
    import rclpy
    from geometry_msgs.msg import PoseStamped

    from heli_afsmc.engines.graph import fly_graph
    from heli_common.ros import topics
    from heli_common.scenario import Scenario

    seen = {}

    def intrude(nodes, ex):
        if "node" not in seen:
            seen["node"] = rclpy.create_node("intruder", context=nodes["heli_sim_node"].context)
            seen["node"].create_publisher(PoseStamped, topics.POSE, 10)

    # The flight's context goes down with the flight, and the intruder with it.
    with pytest.raises(RuntimeError, match=f"ROS_DOMAIN_ID {domain_id} holds a second graph: /intruder publishes /heli/pose "
                                           r"\(owned by /heli_sim_node\)"):
        fly_graph(Scenario(duration_s=30.0), "afsmc", tmp_path, pace=1.0, domain_id=domain_id, fault=intrude)


def test_a_silent_node_of_the_same_name_is_foreign_once_listed_longer_than_a_ghost(domain_id, monkeypatch):
    """A node of our name that never announces itself (an older heli-afsmc, another tool): found once
    the graph has listed it longer than a SIGKILLed node stays listed (GHOST_S; shortened here)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from heli_common.ros import domain_guard
    from heli_controller_node.node import HeliControllerNode

    monkeypatch.setattr(domain_guard, "GHOST_S", 1.0)
    ctxs = [Context(), Context()]
    for c in ctxs:
        rclpy.init(context=c, domain_id=domain_id)
    ours = HeliControllerNode(context=ctxs[0])
    silent = rclpy.create_node("heli_controller_node", context=ctxs[1])  # no guard: it never announces itself
    ex = SingleThreadedExecutor(context=ctxs[0])
    ex.add_node(ours)
    try:
        deadline = time.monotonic() + 60
        while ours.domain_guard.reason is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        assert ours.domain_guard.reason == (
            f"ROS_DOMAIN_ID {domain_id} holds a second graph: another node /heli_controller_node has been listed in it for 1 s "
            "without announcing itself (a graph of another heli-afsmc version, or another tool); the flight stops "
            "(one graph per domain: give each flight its own, e.g. --domain free)")
    finally:
        ours.destroy_node()
        silent.destroy_node()
        for c in ctxs:
            rclpy.try_shutdown(context=c)


def test_the_fast_dds_profile_is_well_formed_and_sets_the_lease_and_the_sender_thread():
    """What heli_common/config/fastdds.xml's comment says it sets (Fast DDS's own parser is more lenient than XML)."""
    import xml.etree.ElementTree as ET

    from heli_common.ros.rosenv import FASTDDS_PROFILE

    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    rtps = ET.parse(FASTDDS_PROFILE).getroot().find("d:profiles/d:participant/d:rtps", ns)
    discovery = rtps.find("d:builtin/d:discovery_config", ns)
    assert discovery.find("d:leaseDuration/d:sec", ns).text == "3"
    assert discovery.find("d:leaseAnnouncement/d:nanosec", ns).text == "500000000"
    assert rtps.find("d:builtin_controllers_sender_thread/d:scheduling_policy", ns).text == "0"


def test_a_killed_node_leaves_the_graph_within_its_lease(domain_id):
    """A SIGKILLed node's readers cost their writers a shared-memory port per write until its lease ends
    (heli_common/config/fastdds.xml), so the lease is short: the graph drops the node 2.8 s after the kill here."""
    import signal

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from heli_common.ros.rosenv import apply_network_defaults

    env = apply_network_defaults() | {"ROS_DOMAIN_ID": str(domain_id)}  # this process's watcher loads the same profile
    probe = subprocess.Popen([sys.executable, "-c", "import rclpy; rclpy.init(); n = rclpy.create_node('lease_probe')\n"
                              "while True: rclpy.spin_once(n, timeout_sec=0.1)"], env=env)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("lease_watcher", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        deadline = time.monotonic() + 60.0
        while "lease_probe" not in node.get_node_names() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert "lease_probe" in node.get_node_names()
        probe.send_signal(signal.SIGKILL)
        probe.wait()
        killed = time.monotonic()
        while "lease_probe" in node.get_node_names() and time.monotonic() < killed + 30.0:
            ex.spin_once(timeout_sec=0.05)
        gone_s = time.monotonic() - killed
        # The 3 s lease, plus the lease check's own period, late on a loaded machine; Fast DDS's default 20 s fails this.
        assert gone_s < 6.0, f"a killed node stayed listed {gone_s:.1f} s"
    finally:
        if probe.poll() is None:
            probe.kill()
        ex.shutdown(timeout_sec=0)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
