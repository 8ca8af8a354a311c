"""Named QoS profiles: the one place where the graph's QoS is chosen."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from heli_common.ros import topics

# Flight data: every message matters (the recorder keeps all of them), so reliable, with a
# history of 1 s at the default control rate: a consumer stalled for less than that (a process
# starting up next to it on 2 cores, say) loses nothing. Consumers that want only the newest
# sample skip the backlog themselves (see heli_controller_node.ticks.MAX_LAG_TICKS).
FLIGHT_DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=500, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# /clock: reliable and volatile like rclpy's TimeSource subscription, same history as the data.
CLOCK = FLIGHT_DATA
# Readiness flags: late joiners must still see the last one.
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# A subscriber of latched topics that keeps every publisher's last message (the recorder of /heli/node_config).
LATCHED_HISTORY = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The reference path: one message per flight, kept for late joiners (the recorder, a live view).
REFERENCE_PATH = LATCHED
# Setpoints commanded at run time (/heli/setpoint): each one matters, none is replayed to a late joiner.
SETPOINT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
# Diagnostics: latest state is enough.
DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)


def for_topic(topic: str) -> QoSProfile:
    """The profile of one of the graph's recorded topics (``heli_common.ros.topics``)."""
    return {topics.CLOCK: CLOCK, topics.DIAGNOSTICS: DIAGNOSTICS, topics.NODE_CONFIG: LATCHED_HISTORY}.get(topic, FLIGHT_DATA)


def publisher_events():
    """No default QoS-event handlers on the hot path.

    rclpy gives every publisher and subscription default event handlers (incompatible QoS),
    each a waitable the executor re-adds to its wait set on every spin: measured here as the
    largest single cost of the in-process graph. The graph's own QoS is fixed above, so these
    warnings are given up on its topics.
    """
    from rclpy.event_handler import PublisherEventCallbacks

    return PublisherEventCallbacks(use_default_callbacks=False)


def subscription_events():
    from rclpy.event_handler import SubscriptionEventCallbacks

    return SubscriptionEventCallbacks(use_default_callbacks=False)
