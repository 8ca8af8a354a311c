"""``heli-afsmc bag info|echo|hz|play``: the ros2 bag / topic verbs on a recorded MCAP bag.

``info``: duration, start and end, size, and per topic its type, message count and rate.
``echo``: one topic's messages as YAML documents (``---`` between them), as ``ros2 topic echo`` prints.
``hz``: one topic's rate over the bag's log times (sim time), with the spread of its intervals.
``play``: the bag's messages back onto the ROS graph (raw CDR, each topic's type and QoS) or to
the Foxglove live view, paced by their log times at ``rate`` times real time. Played into a
flying graph, the flight's own topics stop it (one graph per domain: :mod:`heli_common.ros.domain_guard`).
"""

from __future__ import annotations

import contextlib
import io
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import yaml

from heli_afsmc.bag import _summary, check_bag, flight_info, iter_raw, reading_damage

PLAYER_NODE = "heli_afsmc_bag_play"


def _checked_summary(path: Path):
    check_bag(path)
    with reading_damage(path), open(path, "rb") as f:
        return _summary(f)


def _topics(summary) -> dict[str, tuple[str, int]]:
    """``{topic: (type, message count)}`` from a bag's summary."""
    out: dict[str, tuple[str, int]] = {}
    for cid, ch in summary.channels.items():
        schema = summary.schemas.get(ch.schema_id)
        n = summary.statistics.channel_message_counts.get(cid, 0)
        typ = schema.name if schema else ""
        out[ch.topic] = (typ, out.get(ch.topic, ("", 0))[1] + n)
    return out


def _unknown_topic(path: Path, topic: str, known) -> ValueError:
    import difflib

    close = difflib.get_close_matches(topic, list(known), n=1)
    return ValueError(f"{path} has no topic {topic}" + (f" (did you mean {close[0]}?)" if close else f"; it has {', '.join(sorted(known))}"))


def info(path: Path) -> list[str]:
    """The lines of ``bag info``."""
    summary = _checked_summary(path)
    stats = summary.statistics
    duration = (stats.message_end_time - stats.message_start_time) / 1e9 if stats.message_count else 0.0
    topics = _topics(summary)
    flight = flight_info(path)
    lines = [f"file:        {path}",
             f"size:        {Path(path).stat().st_size / 2**20:.1f} MiB",
             f"duration:    {duration:.3f} s (log time = sim time of each message)",
             f"start, end:  {stats.message_start_time / 1e9:.3f} s, {stats.message_end_time / 1e9:.3f} s",
             f"messages:    {stats.message_count}",
             f"chunks:      {stats.chunk_count}" + (f" ({', '.join(sorted({c.compression or 'none' for c in summary.chunk_indexes}))})"
                                                     if summary.chunk_indexes else "")]
    if flight:
        lines.append("flight:      " + ", ".join(f"{k} {flight[k]}" for k in ("controller", "engine", "pace") if k in flight))
    width = max((len(t) for t in topics), default=5)
    lines.append("topics:")
    for topic, (typ, n) in sorted(topics.items()):
        rate = f"{n / duration:9.1f} Hz" if duration > 0 and n > 1 else "        -   "
        lines.append(f"  {topic:{width}s}  {n:8d} msgs  {rate}  {typ}")
    return lines


def _plain(value):
    """A decoded ROS message (mcap_ros2's objects) as plain YAML-ready values, fields in message order."""
    if hasattr(value, "__slots__"):
        return {name: _plain(getattr(value, name)) for name in value.__slots__}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _decoder(summary, topic: str):
    from mcap_ros2.decoder import DecoderFactory

    for ch in summary.channels.values():
        if ch.topic == topic:
            schema = summary.schemas.get(ch.schema_id)
            if schema is None:
                raise ValueError(f"{topic} has no schema in the bag: it cannot be decoded")
            with contextlib.redirect_stderr(io.StringIO()):  # its parser prints what it cannot parse
                return DecoderFactory().decoder_for(ch.message_encoding, schema)
    raise KeyError(topic)


def echo(path: Path, topic: str, limit: int | None = None) -> Iterator[str]:
    """``topic``'s messages as YAML documents, at most ``limit`` of them."""
    summary = _checked_summary(path)
    topics = _topics(summary)
    if topic not in topics:
        raise _unknown_topic(path, topic, topics)
    decode = _decoder(summary, topic)
    with reading_damage(path):
        for i, (_t, _ns, data) in enumerate(iter_raw(path, [topic])):
            if limit is not None and i >= limit:
                return
            yield yaml.safe_dump(_plain(decode(data)), sort_keys=False, default_flow_style=None).rstrip() + "\n---"


def hz(path: Path, topic: str) -> str:
    """``topic``'s rate over the bag's log times: the line of ``bag hz``."""
    summary = _checked_summary(path)
    topics = _topics(summary)
    if topic not in topics:
        raise _unknown_topic(path, topic, topics)
    with reading_damage(path):
        ns = np.array([t for _topic, t, _d in iter_raw(path, [topic])], dtype=np.int64)
    if len(ns) < 2:
        return f"{topic}: {len(ns)} message(s), no rate"
    dt = np.diff(np.sort(ns)) / 1e9
    span = (ns.max() - ns.min()) / 1e9
    rate = (len(ns) - 1) / span if span > 0 else float("inf")
    return (f"{topic}: average rate {rate:.3f} Hz over {span:.3f} s of log time ({len(ns)} messages); "
            f"interval min {dt.min():.6f} s, max {dt.max():.6f} s, std dev {dt.std():.6f} s")


def _schedule(path: Path, topics: list[str]) -> Iterator[tuple[str, int, bytes]]:
    """The messages of ``topics`` in log-time order (a bag is written in that order, chunk by chunk)."""
    with reading_damage(path):
        yield from iter_raw(path, topics)


LIVE_LINGER_S = 10.0
"""How long ``bag play --live`` keeps its server up after the last message while a client is subscribed."""


def play(path: Path, rate: float = 1.0, topics: list[str] | None = None, live_port: int | None = None, say=print) -> int:
    """Publish the bag's messages paced by their log times at ``rate`` x real time (0: as fast as
    possible), to the ROS graph, or with ``live_port`` to a Foxglove live view on that port.
    Returns the number of messages played."""
    summary = _checked_summary(path)
    known = _topics(summary)
    chosen = sorted(known) if not topics else topics
    for t in chosen:
        if t not in known:
            raise _unknown_topic(path, t, known)
    if not rate >= 0 or rate == float("inf"):
        raise ValueError(f"--rate: expected a finite factor >= 0, got {rate}")
    if live_port is not None:
        from heli_foxglove_bridge.live import LiveView

        view = LiveView(live_port)
        say(f"live view: {view.url} (Foxglove: Open connection -> Foxglove WebSocket); playing once a client subscribes")
        try:
            while not any(ch.has_sinks() for ch in view.channels.values()):
                time.sleep(0.1)  # waiting for a person to connect a viewer, not in any control path
            n = _paced(path, chosen, rate, view.log)
            # Stopping the server drops what its send queues still hold: the last messages reach a
            # client only if the server stays up until the client has them and leaves (or LIVE_LINGER_S).
            deadline = time.monotonic() + LIVE_LINGER_S
            while any(ch.has_sinks() for ch in view.channels.values()) and time.monotonic() < deadline:
                time.sleep(0.1)
            return n
        finally:
            view.stop()
    return _play_ros(path, chosen, known, rate, say)


def _paced(path: Path, topics: list[str], rate: float, send, spin=None) -> int:
    """Send each message at its log time / ``rate`` after the first (``spin(timeout)`` waits, else time.sleep)."""
    wait = spin or time.sleep
    start_wall, start_log, n = None, None, 0
    for topic, ns, data in _schedule(path, topics):
        if start_wall is None:
            start_wall, start_log = time.monotonic(), ns
        if rate > 0:
            due = start_wall + (ns - start_log) / 1e9 / rate
            while (left := due - time.monotonic()) > 0:
                wait(min(left, 0.1))
        send(topic, data, ns)
        n += 1
    return n


PLAY_SETTLE_S = 1.0
PLAY_WAIT_S = 10.0


def _await_subscribers(pubs: dict, spin, settle_s: float = PLAY_SETTLE_S, wait_s: float = PLAY_WAIT_S) -> dict[str, int]:
    """Discovery before the first message (a subscriber not yet matched misses it): wait until every
    publisher has a subscriber and the counts have stayed the same for ``settle_s``, or ``wait_s``
    at most (a topic nobody subscribes to is played anyway). Returns each topic's subscriber count."""
    start = time.monotonic()
    seen, since = None, start
    while True:
        counts = {t: p.get_subscription_count() for t, p in pubs.items()}
        now = time.monotonic()
        if counts != seen:
            seen, since = counts, now
        if (all(counts.values()) and now - since >= settle_s) or now - start >= wait_s:
            return counts
        spin(0.1)


def _play_ros(path: Path, topics: list[str], known: dict, rate: float, say) -> int:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from heli_common.ros import qos
    from heli_common.ros.msgdefs import message_class
    from heli_common.ros.rosenv import apply_network_defaults, domain_id

    apply_network_defaults()
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id())
    node = rclpy.create_node(PLAYER_NODE, context=ctx, start_parameter_services=False)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        pubs = {}
        for t in topics:
            try:
                pubs[t] = node.create_publisher(message_class(known[t][0]), t, qos.for_topic(t))
            except (ImportError, AttributeError, ValueError):
                say(f"not played: {t} ({known[t][0]} has no Python message package here)")
        topics = [t for t in topics if t in pubs]
        matched = _await_subscribers(pubs, lambda s: ex.spin_once(timeout_sec=s))
        silent = [t for t, n in matched.items() if not n]
        say(f"playing {len(topics)} topic(s) of {path} at {rate:g}x into ROS_DOMAIN_ID {domain_id()}"
            + (f"; no subscriber of {', '.join(silent)} within {PLAY_WAIT_S:g} s (played to nobody)" if silent else ""))
        n = _paced(path, topics, rate, lambda t, data, _ns: pubs[t].publish(data), spin=lambda s: ex.spin_once(timeout_sec=s))
        for p in pubs.values():  # reliable topics: every subscriber has them before the player goes
            p.wait_for_all_acked()
        return n
    finally:
        ex.shutdown(timeout_sec=0)  # releases the entities its wait generator holds (rosjobs._Client.__exit__)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
