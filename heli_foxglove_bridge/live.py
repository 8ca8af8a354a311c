"""The Foxglove WebSocket server of a flight: every recorded topic as a channel (pure: no rclpy).

:class:`LiveView` starts a foxglove-sdk WebSocket server (bound to 127.0.0.1 by default) with
one channel per topic of a bag (:data:`heli_common.ros.topics.BAG_TYPES`, ``/diagnostics``
among them): message encoding ``cdr``, schema encoding ``ros2msg`` with the same schema texts the recorder writes, so a
Foxglove or Lichtblick client decodes them as it decodes the bag. :meth:`LiveView.log` takes
the raw CDR bytes and their sim-time stamp; the server sends them to subscribed clients from
its own threads, and a channel nobody subscribes to costs one check. The server's time
(capability ``time``) is sim time (:data:`SIM_CLOCKED`), broadcast every :data:`TIME_PERIOD_NS`, so the app's
playback clock follows the flight. ``/trajectory/path`` is latched: it is sent again to a
client that subscribes later.

Who feeds it: in an in-process flight (``heli-afsmc fly --live``), the recorder passes every
message it writes (scene included), so the control path gets no extra subscription; for a graph
started by hand, the ``heli_foxglove_bridge`` node (:mod:`heli_foxglove_bridge.node`)
subscribes and derives the scene from ``/heli/pose`` as the recorder does.
"""

from __future__ import annotations

import threading

from heli_common.ros import topics
from heli_common.ros.msgdefs import message_definition

DEFAULT_PORT = 8765
HOST = "127.0.0.1"
TIME_PERIOD_NS = 20_000_000
"""Sim time sent to clients every 20 ms of sim time (50 Hz: smooth enough for a playback clock)."""
SIM_CLOCKED = frozenset(topics.FLIGHT_TOPICS)
"""The topics whose stamps set the server's time: the flight's sim-time data. /diagnostics can be
stamped by a node's wall clock, and an unstamped topic has no time of its own, so neither moves
(or, far ahead, stops) the clients' clock."""
BACKLOG_MESSAGES = 65_536
"""Messages the server queues per client before it drops the oldest (foxglove-sdk's send_lossy).
Its default, 1024, is 0.2 s of a flight's ~5000 messages per second of sim time, and a Python
client beside a processes flight on 2 cores fell that far behind (the SDK's "outbox for client
... full"); this is about 13 s of the flight."""
LATCHED = (topics.PATH, topics.NODE_CONFIG)  # sent once, kept for clients that come later (the last node configuration only)


class LiveView:
    """A running Foxglove WebSocket server with one channel per recorded topic.

    Parameters
    ----------
    port : int
        TCP port on ``host``; 0 picks a free one (read it back from :attr:`port`).
    host : str
        Address to bind; loopback by default (the live view is for this machine).
    """

    def __init__(self, port: int = DEFAULT_PORT, host: str = HOST, name: str = "heli-afsmc") -> None:
        import foxglove
        from foxglove.websocket import Capability, ServerListener

        view = self

        class _Listener(ServerListener):
            def on_subscribe(self, client, channel) -> None:
                if channel.topic in LATCHED:
                    view._resend.set()

        self._context = foxglove.Context()
        self.channels = {}
        for topic, type_name in topics.BAG_TYPES.items():
            schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=message_definition(type_name).encode())
            self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr", context=self._context)
        self._latched: dict[str, tuple[bytes, int]] = {}
        self._resend = threading.Event()
        self._next_time_ns = 0
        self._listener = _Listener()
        self.server = foxglove.start_server(name=name, host=host, port=port, context=self._context,
                                            capabilities=[Capability.Time], server_listener=self._listener,
                                            message_backlog_size=BACKLOG_MESSAGES)

    @property
    def port(self) -> int:
        return self.server.port

    @property
    def url(self) -> str:
        return f"ws://{HOST}:{self.port}"

    def log(self, topic: str, data: bytes, stamp_ns: int) -> None:
        """Send one message (raw CDR) stamped ``stamp_ns`` (sim time) to the clients subscribed to ``topic``."""
        if topic in LATCHED:
            self._latched[topic] = (data, stamp_ns)
        if self._resend.is_set():
            self._resend.clear()
            for t, (d, ns) in self._latched.items():
                self.channels[t].log(d, log_time=ns)
        channel = self.channels.get(topic)
        if channel is not None and channel.has_sinks():
            channel.log(data, log_time=stamp_ns)
        if topic in SIM_CLOCKED and stamp_ns >= self._next_time_ns:  # on the 20 ms grid: topics may come out of stamp order
            now_ns = stamp_ns - stamp_ns % TIME_PERIOD_NS
            self.server.broadcast_time(now_ns)
            self._next_time_ns = now_ns + TIME_PERIOD_NS

    def stop(self) -> None:
        self.server.stop()
        for channel in self.channels.values():
            channel.close()


class StampGaps:
    """Counts the messages of a topic stamped every ``period_ns`` that never came (gaps in the stamps)."""

    def __init__(self, period_ns: int) -> None:
        self.period_ns, self.count, self.missed, self.last_ns = period_ns, 0, 0, None

    def seen(self, ns: int) -> None:
        if self.last_ns is not None and ns > self.last_ns:
            self.missed += max(0, (ns - self.last_ns) // self.period_ns - 1)
        self.last_ns = ns if self.last_ns is None else max(ns, self.last_ns)
        self.count += 1
