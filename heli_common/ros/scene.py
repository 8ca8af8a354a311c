"""The flight as a 3D scene: ``/tf``, ``/heli/markers`` and ``/trajectory/path`` in CDR bytes.

What a Foxglove or Lichtblick 3D panel needs to show the vehicle with no set-up: the transform
``world -> base_link`` (tf2_msgs/TFMessage), a drawing of the helicopter in ``base_link``
(visualization_msgs/MarkerArray: fuselage, tail boom, main and tail rotor discs) and the whole
reference (nav_msgs/Path).

Who makes them: the transform and the markers are derived from ``/heli/pose`` bytes by the
consumer that shows or records the flight (the bag recorder, the offline engine's bag writer, the
Foxglove bridge), not published on the graph. The graph's tick is bound by messaging (BENCHMARKS.md:
about 500 of 600 us per tick), and a tenth topic at the control rate would add a publish and one
delivery per subscriber to every tick; deriving it costs the recorder one decode and one encode
(a few us) and the control loop nothing. The path is published by trajectory_node once, latched
(``qos.REFERENCE_PATH``): one message per flight.
"""

from __future__ import annotations

import numpy as np

from heli_common.params import NOMINAL
from heli_common.ros import cdr, topics

MARKER_PERIOD_NS = 200_000_000
"""The drawing is sent every 0.2 s of sim time (5 Hz): it is frame-locked to ``base_link``, so it
needs no higher rate to move; repeating it lets a bag opened at any time show it within 0.2 s."""

PATH_STEP_S = 0.05
"""Spacing of the reference path's samples, s: at the figure-8's top speed (about 5.5 m/s) a
segment is under 0.3 m, finer than the drawn line's kinks can be seen at the path's 40 m span."""

MAX_PATH_POSES = 10_000
"""Longer flights (the soak's 1800 s) space the path's samples wider, keeping the one latched
message under 1 MB (about 80 bytes a pose)."""

MAIN_ROTOR_RADIUS_M = 0.8
TAIL_ROTOR_RADIUS_M = 0.13
"""Display radii of the rotor discs (Table 2 has no rotor radius; the model does not use one)."""

_IDENTITY = (0.0, 0.0, 0.0, 1.0)
_TAIL_DISC = (0.7071067811865476, 0.0, 0.0, 0.7071067811865476)  # cylinder axis z -> body y (disc in the x-z plane)


def helicopter_markers() -> list[cdr.SceneMarker]:
    """The drawing in ``base_link`` (x forward, z up): hubs at Table 2's distances from the CG."""
    p = NOMINAL
    grey, blue, red = (0.6, 0.6, 0.65, 1.0), (0.2, 0.4, 0.9, 0.35), (0.9, 0.2, 0.2, 0.6)
    return [
        cdr.SceneMarker("heli", 0, 2, (0.0, 0.0, 0.0), _IDENTITY, (0.7, 0.25, 0.3), grey),  # fuselage (sphere)
        cdr.SceneMarker("heli", 1, 1, (-p.lt / 2, 0.0, 0.0), _IDENTITY, (p.lt, 0.04, 0.04), grey),  # tail boom (cube)
        cdr.SceneMarker("heli", 2, 3, (-p.lm, 0.0, p.hm), _IDENTITY, (2 * MAIN_ROTOR_RADIUS_M, 2 * MAIN_ROTOR_RADIUS_M, 0.01), blue),
        cdr.SceneMarker("heli", 3, 3, (-p.lt, 0.0, p.ht), _TAIL_DISC, (2 * TAIL_ROTOR_RADIUS_M, 2 * TAIL_ROTOR_RADIUS_M, 0.01), red),
    ]


class SceneDeriver:
    """Turns each ``/heli/pose`` message into the scene's messages.

    :meth:`from_pose` returns ``[(topic, data, stamp_ns), ...]``: the ``/tf`` of every pose, and
    the markers when :data:`MARKER_PERIOD_NS` of sim time have passed since the last ones (the
    first pose included). Raises :class:`cdr.CdrError` for a buffer that is not a PoseStamped.
    """

    def __init__(self) -> None:
        self._next_markers_ns: int | None = None
        self._markers = helicopter_markers()

    def from_pose(self, data: bytes) -> list[tuple[str, bytes, int]]:
        ns, frame, v = cdr.decode_stamped(data, 7)
        out = [(topics.TF, cdr.encode_tf(ns, frame or topics.WORLD_FRAME, topics.BODY_FRAME, v[0:3], v[3:7]), ns)]
        if self._next_markers_ns is None or ns >= self._next_markers_ns:
            out.append((topics.MARKERS, cdr.encode_marker_array(ns, topics.BODY_FRAME, self._markers), ns))
            self._next_markers_ns = ns + MARKER_PERIOD_NS
        return out


def path_message(positions: np.ndarray, stamps_ns: np.ndarray) -> bytes:
    """nav_msgs/Path in ``world``, stamped 0: ``positions`` (n, 3) m at ``stamps_ns`` (n,), yaw 0."""
    poses = np.zeros((len(positions), 7))
    poses[:, 0:3] = positions
    poses[:, 6] = 1.0
    return cdr.encode_path(0, topics.WORLD_FRAME, stamps_ns, poses)


def path_stamps_ns(duration_s: float) -> np.ndarray:
    """The path's sample times over a flight of ``duration_s``, ns: every PATH_STEP_S (wider for
    flights longer than MAX_PATH_POSES steps), from 0 to the last sample not after the end."""
    step_ns = int(round(max(PATH_STEP_S, duration_s / MAX_PATH_POSES) * 1e9))
    n = int(duration_s * 1e9) // step_ns
    return np.arange(n + 1, dtype=np.int64) * step_ns


def reference_path(trajectory, duration_s: float) -> bytes:
    """The latched ``/trajectory/path`` of a flight of ``duration_s``: ``trajectory``'s positions at :func:`path_stamps_ns`."""
    stamps = path_stamps_ns(duration_s)
    return path_message(trajectory(stamps / 1e9).position.T, stamps)
