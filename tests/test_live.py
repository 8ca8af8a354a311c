"""The live view: a WebSocket client offering foxglove.sdk.v1 receives serverInfo, an advertise
for every recorded topic (cdr, ros2msg, the bag's schema texts), subscribes and decodes the
flight's messages: a pose it receives equals the bag's at that stamp."""

import json
import struct
import threading
import time

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from heli_common.ros import topics
from heli_common.ros.msgdefs import message_definition

SUBPROTOCOL = "foxglove.sdk.v1"


class Client:
    """A minimal Foxglove WebSocket protocol client: JSON ops as text, message data as binary
    frames (opcode 1, subscription id u32, timestamp u64, payload)."""

    def __init__(self, ws) -> None:
        self.ws = ws
        self.server_info = None
        self.channels: dict[int, dict] = {}
        self.messages: list[tuple[str, int, bytes]] = []
        self.times: list[int] = []
        self._sub_topic: dict[int, str] = {}
        self.closed = False

    def handshake(self, expected_topics, timeout_s: float = 10.0) -> None:
        deadline = time.monotonic() + timeout_s
        while (self.server_info is None or {c["topic"] for c in self.channels.values()} < set(expected_topics)):
            assert time.monotonic() < deadline, "no serverInfo/advertise in time"
            self._receive(timeout=1.0)

    def subscribe_all(self) -> None:
        subs = []
        for k, (cid, ch) in enumerate(sorted(self.channels.items()), start=1):
            subs.append({"id": k, "channelId": cid})
            self._sub_topic[k] = ch["topic"]
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def _receive(self, timeout: float) -> bool:
        try:
            frame = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return False
        except ConnectionClosed:  # the server stopped (the flight ended)
            self.closed = True
            return False
        if isinstance(frame, str):
            op = json.loads(frame)
            if op["op"] == "serverInfo":
                self.server_info = op
            elif op["op"] == "advertise":
                self.channels.update({c["id"]: c for c in op["channels"]})
        elif frame[0] == 0x01:
            sub, ts = struct.unpack_from("<IQ", frame, 1)
            self.messages.append((self._sub_topic[sub], ts, bytes(frame[13:])))
        elif frame[0] == 0x02:
            self.times.append(struct.unpack_from("<Q", frame, 1)[0])
        return True

    def drain(self, until, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not until() and not self.closed and time.monotonic() < deadline:
            self._receive(timeout=0.2)



def _connect(url: str):
    return connect(url, subprotocols=[SUBPROTOCOL], open_timeout=10)


def _check_advertised(client: Client) -> None:

    by_topic = {c["topic"]: c for c in client.channels.values()}
    assert set(by_topic) == set(topics.BAG_TYPES) and "/diagnostics" in by_topic
    for topic, ch in by_topic.items():
        assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == ("cdr", "ros2msg", topics.BAG_TYPES[topic])
        assert ch["schema"] == message_definition(topics.BAG_TYPES[topic])  # what the recorder writes in the bag
    assert "time" in client.server_info["capabilities"]


def test_live_view_serves_logged_messages_to_a_subscribed_client():
    from heli_common.ros import messages
    from heli_foxglove_bridge.live import LiveView

    view = LiveView(0)
    try:
        with _connect(view.url) as ws:
            client = Client(ws)
            client.handshake(topics.BAG_TYPES)
            _check_advertised(client)
            view.log(topics.PATH, b"\x00\x01\x00\x00path", 0)  # before anyone subscribed: kept (latched)
            client.subscribe_all()
            time.sleep(0.3)  # the server registers the subscriptions
            sent = [messages.pose(k * 2_000_000, (k * 0.5, 1.0, 2.0), (0.0, 0.0, 0.1)) for k in range(50)]
            for k, data in enumerate(sent):
                view.log(topics.POSE, data, k * 2_000_000)
            client.drain(lambda: len([m for m in client.messages if m[0] == topics.POSE]) >= 50, 10.0)
    finally:
        view.stop()
    poses = [(ts, d) for t, ts, d in client.messages if t == topics.POSE]
    assert poses == [(k * 2_000_000, d) for k, d in enumerate(sent)]
    assert (topics.PATH, 0, b"\x00\x01\x00\x00path") in client.messages  # sent again on subscription
    assert client.times and client.times[-1] <= 49 * 2_000_000


@pytest.mark.timeout(120)
def test_a_client_receives_a_live_graph_flight_whose_poses_equal_the_bag(tmp_path, domain_id):
    from mcap.reader import make_reader

    from heli_afsmc.engines.graph import fly_graph
    from heli_common.scenario import Scenario

    ready = threading.Event()
    result = {}

    def watch(port_box):
        while "port" not in port_box:
            time.sleep(0.01)
        with _connect(f"ws://127.0.0.1:{port_box['port']}") as ws:
            client = Client(ws)
            client.handshake(topics.BAG_TYPES)
            client.subscribe_all()
            time.sleep(0.3)
            ready.set()
            client.drain(lambda: "done" in port_box, 60.0)
            client.drain(lambda: False, 0.5)  # what was still on the way
            result["client"] = client

    box: dict = {}
    thread = threading.Thread(target=watch, args=(box,), daemon=True)
    thread.start()

    def hold_until_subscribed(nodes, ex):  # the flight waits (lockstep) until the client is in
        ready.wait(timeout=20)

    g = fly_graph(Scenario(duration_s=2.0), "afsmc", tmp_path, domain_id=domain_id, fault=hold_until_subscribed,
                  live_port=0, on_live=lambda view: box.update(port=view.port))
    box["done"] = True
    thread.join(timeout=30)
    client = result["client"]
    _check_advertised(client)
    with open(g.bag_path, "rb") as f:
        bag = {(ch.topic, m.log_time): m.data for _, ch, m in make_reader(f).iter_messages()}
    received = [(t, ts, d) for t, ts, d in client.messages]
    poses = [(ts, d) for t, ts, d in received if t == topics.POSE]
    assert len(poses) >= 500  # at least the second half of the 2 s flight at 500 Hz
    for ts, d in poses:
        assert bag[(topics.POSE, ts)] == d
    got = {t for t, _, _ in received}
    assert got >= set(topics.BAG_TYPES)  # the scene and the latched path included (/diagnostics among them)
    at_stamp: dict = {}
    with open(g.bag_path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages():
            at_stamp.setdefault((ch.topic, m.log_time), []).append(m.data)
    for t, ts, d in received:
        if t in topics.BAG_TYPES:  # several nodes' configurations and diagnostics can share a stamp
            assert d in at_stamp[(t, ts)], t


def test_bridge_node_serves_a_hand_started_graph(domain_id):
    """heli_foxglove_bridge subscribes to the graph's topics, serves them and the scene it derives."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from heli_common.ros import messages, qos
    from heli_common.ros.scene import path_message, path_stamps_ns
    from heli_foxglove_bridge.node import HeliFoxgloveBridge

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    bridge = HeliFoxgloveBridge(context=ctx, cli_args=["--ros-args", "-p", "port:=0"])
    pub_node = rclpy.create_node("fake_graph", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(bridge)
    ex.add_node(pub_node)
    try:
        stamps = path_stamps_ns(1.0)
        path = path_message([[0.0, 0.0, float(k)] for k in range(len(stamps))], stamps)
        pub_node.create_publisher(PathMsg, topics.PATH, qos.REFERENCE_PATH).publish(path)  # latched, before anyone listens
        pub = pub_node.create_publisher(PoseStamped, topics.POSE, qos.FLIGHT_DATA)
        with _connect(bridge.live.url) as ws:
            client = Client(ws)
            client.handshake(topics.BAG_TYPES)
            _check_advertised(client)
            client.subscribe_all()
            deadline = time.monotonic() + 10
            while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            time.sleep(0.3)
            sent = [messages.pose(k * 2_000_000, (k * 0.1, 0.0, 1.0), (0.0, 0.0, 0.0)) for k in range(20)]
            for data in sent:
                pub.publish(data)
            deadline = time.monotonic() + 10
            while len([m for m in client.messages if m[0] == topics.TF]) < 20 and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.02)
                client.drain(lambda: False, 0.05)
        assert [d for t, _, d in client.messages if t == topics.POSE] == sent
        tfs = [ts for t, ts, _ in client.messages if t == topics.TF]
        assert tfs == [k * 2_000_000 for k in range(20)]
        assert [t for t, _, _ in client.messages].count(topics.MARKERS) == 1  # 38 ms of sim time: one drawing
        assert (topics.PATH, 0, path) in client.messages
    finally:
        bridge.destroy_node()
        pub_node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_the_shipped_layout_is_the_built_one_and_names_served_topics():
    from heli_foxglove_bridge.layout import ERROR_TOPIC, LAYOUT_FILE, layout_json

    assert LAYOUT_FILE.read_text() == layout_json()  # regenerate: python -m heli_foxglove_bridge.layout
    doc = json.loads(LAYOUT_FILE.read_text())
    text = json.dumps(doc)
    scene = doc["content"]["items"][0]["content"]
    assert scene["panelType"] == "ThreeDee" and scene["config"]["followTf"] == topics.BODY_FRAME
    assert set(scene["config"]["topics"]) == {topics.MARKERS, topics.PATH}
    plotted = [p["value"].split(".")[0] for item in doc["content"]["items"][1]["content"]["items"]
               for p in item["content"]["config"].get("paths", [])]
    assert set(plotted) == {ERROR_TOPIC, topics.ACTUATORS}
    script = doc["userScripts"]["position_error"]["sourceCode"]
    assert f'"{topics.POSE}"' in script and f'"{topics.REF_POSE}"' in script and ERROR_TOPIC in script
    assert "/diagnostics" in text and all(t in topics.BAG_TYPES for t in (topics.MARKERS, topics.PATH, topics.ACTUATORS, "/diagnostics"))


def test_the_clients_clock_follows_sim_time_only():
    """A node's wall-clock-stamped /diagnostics and an unstamped topic's bytes never move the time
    the server sends: the time frames are the flight's sim stamps, 20 ms apart."""
    from heli_common.ros import messages
    from heli_foxglove_bridge.live import TIME_PERIOD_NS, LiveView

    view = LiveView(0)
    try:
        with _connect(view.url) as ws:
            client = Client(ws)
            client.handshake(topics.BAG_TYPES)
            client.subscribe_all()
            time.sleep(0.3)  # the server registers the subscriptions
            view.log(topics.DIAGNOSTICS, b"\x00\x01\x00\x00", 1_765_000_000 * 10**9)  # a wall-clock stamp
            view.log(topics.NODE_CONFIG, b"\x00\x01\x00\x00{}", 0)
            for k in range(100):
                if k % 10 == 0 and k:  # the next tick's reference comes before a time frame's pose (another node's, across processes)
                    view.log(topics.REF_POSE, messages.pose((k + 1) * 2_000_000, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)), (k + 1) * 2_000_000)
                view.log(topics.POSE, messages.pose(k * 2_000_000, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)), k * 2_000_000)
            client.drain(lambda: len([m for m in client.messages if m[0] == topics.POSE]) >= 100 and len(client.times) >= 10, 10.0)
    finally:
        view.stop()
    assert client.times == list(range(0, 100 * 2_000_000, TIME_PERIOD_NS))  # on the 20 ms grid, whichever topic came first


@pytest.mark.parametrize("stamps_ms, missed", [
    ([0, 2, 4, 6], 0), ([0, 2, 8, 10], 2), ([0, 10], 4),
    ([0, 0, 2], 0), ([10, 2, 12], 0),  # a repeat, an older stamp: nothing missed
])
def test_the_bridge_counts_poses_that_never_came(stamps_ms, missed):
    from heli_foxglove_bridge.live import StampGaps

    gaps = StampGaps(2_000_000)
    for ms in stamps_ms:
        gaps.seen(ms * 1_000_000)
    assert (gaps.missed, gaps.count) == (missed, len(stamps_ms))


def _free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now (the processes engine takes a fixed
    port: its bridge is another process, whose port 0 the engine could not tell the client)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_processes_live_view_sends_every_pose_and_tf_from_its_first_and_the_time(tmp_path, domain_id):
    """heli_foxglove_bridge as a process of the processes engine: from the first pose a client
    gets, it gets every pose of the bag up to the last one, a /tf per pose at its stamp, and time
    frames at the flight's sim stamps. The lockstep plant waits for the bridge's progress
    (/heli/reader_progress) as for the recorder's: before it did, such a client missed 91-264 of a
    6 s flight's 3001 poses beside a CPU-bound job."""
    from mcap.reader import make_reader

    from heli_afsmc.engines.graph import fly_graph
    from heli_common.scenario import Scenario
    from heli_foxglove_bridge.live import TIME_PERIOD_NS

    port, box = _free_port(), {}

    def watch():
        deadline = time.monotonic() + 60.0
        while True:  # the bridge is the first process the engine starts: connect once it listens
            try:
                ws = _connect(f"ws://127.0.0.1:{port}")
                break
            except OSError:
                if time.monotonic() > deadline:
                    return
                time.sleep(0.05)
        with ws:
            client = Client(ws)
            client.handshake(topics.BAG_TYPES)
            client.subscribe_all()
            client.drain(lambda: False, 120.0)  # until the server stops with the flight
            box["client"] = client

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    g = fly_graph(Scenario(duration_s=6.0), "smc", tmp_path, processes=True, domain_id=domain_id, live_port=port)
    thread.join(timeout=30)
    client = box["client"]
    with open(g.bag_path, "rb") as f:
        bag = sorted((m.log_time, m.data) for _, ch, m in make_reader(f).iter_messages() if ch.topic == topics.POSE)
    poses = [(ts, d) for t, ts, d in client.messages if t == topics.POSE]
    assert poses, "the client received no pose"
    first = bag.index(poses[0])
    assert poses == bag[first:], "a pose was lost between the client's first and the flight's last"
    assert len(poses) >= 500  # at least the last second of the 6 s flight at 500 Hz (the start-up takes a few seconds)
    assert [ts for t, ts, _ in client.messages if t == topics.TF] == [ts for ts, _ in poses]
    times = client.times
    assert times and all(ts % TIME_PERIOD_NS == 0 for ts in times) and times == sorted(times) and times[-1] >= bag[-1][0] - TIME_PERIOD_NS
