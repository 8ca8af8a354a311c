"""The recorder's writing, in its callbacks or on a thread of its own (pure: no ROS runtime needed).

Each message the recorder takes, ``(topic, data, stamp_ns)``, is written in order: into the bag,
then the scene derived from each ``/heli/pose`` (:mod:`heli_common.ros.scene`: ``/tf`` and, a
few times a second, the markers) right after it, a chunk flush every ``flush_ns`` of sim time
(where zstd compresses it), and every message written to the listeners. With ``threaded=False``
(the recorder node's default: its ``writer_thread`` is off) this runs in the caller, the node's
callback. With ``threaded`` the message is queued and a writer thread writes the queue in the
same order, so the bag is the same bytes. The queue is
bounded (``max_queued``): a writer that falls that far behind (a slow disk) holds the recorder's
callbacks until it catches up, so memory stays bounded. The thread wakes once ``batch`` messages
are queued, and within ``linger_s`` (wall) for fewer, so a live view and a crash-safe flush lag
the flight by at most that. It is not the default: the writing is Python and holds the GIL, so
the thread runs none of it beside the executor thread, and the hand-overs of the GIL made an
in-process tick about 1.5x as long (BENCHMARKS.md).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from functools import partial

from heli_bag_recorder.writer import BagWriteError, McapBagWriter
from heli_common.ros import topics
from heli_common.ros.cdr import CdrError
from heli_common.ros.scene import SceneDeriver

BATCH = 256  # about 20 ticks of the flight's 12 messages
MAX_QUEUED = 60_000  # about 10 s of the flight at 500 Hz: what a slow disk may lag by
LINGER_S = 0.05
YIELD_EVERY = 4
"""Messages written between two releases of the GIL: the executor thread, which carries the
flight, waits for the writer no longer than that (a few tens of us), instead of the interpreter's
switch interval (5 ms) that a thread writing a whole batch would hold it for."""


class QueuedRecording:
    """Writes queued messages into ``bag`` on a writer thread, with the scene and the flushes.

    Parameters
    ----------
    bag : McapBagWriter
        Owned from here on: closed by :meth:`close`.
    flush_ns : int
        Sim time between chunk flushes, ns.
    listeners : list
        Called with every message written, ``(topic, data, stamp_ns)``, on the writer thread
        (the list may grow while the thread runs).
    """

    def __init__(self, bag: McapBagWriter, flush_ns: int, listeners: list, batch: int = BATCH, max_queued: int = MAX_QUEUED,
                 linger_s: float = LINGER_S, threaded: bool = True) -> None:
        self.bag, self.flush_ns, self.listeners = bag, flush_ns, listeners
        self.batch, self.max_queued, self.linger_s = batch, max_queued, linger_s
        self.scene = SceneDeriver()
        self.error: str | None = None  # the first write that failed; nothing is written after it
        self._next_flush = flush_ns
        self._queue: deque = deque()
        self._cond = threading.Condition()
        self._idle = False
        self._closing = False
        self._writers: dict[str, Callable[[bytes, int | None], None]] = {}  # per topic taken
        self._derived_writers: dict[str, Callable[[bytes, int | None], None]] = {}  # per scene topic derived here
        self.threaded = threaded
        self._thread = threading.Thread(target=self._run, name="heli_bag_recorder writer", daemon=True)
        if threaded:
            self._thread.start()
        else:
            self.put = self._write  # raises BagWriteError, the caller's to record in :attr:`error`

    def put(self, topic: str, data: bytes, ns: int | None) -> None:
        """Queue a message; ``ns`` None: stamped with the newest sim time written before it.
        Inline (``threaded=False``) it is written now, and a failed write raises BagWriteError."""
        q = self._queue
        q.append((topic, data, ns))
        n = len(q)
        if n >= self.batch and self._idle or n > self.max_queued:
            with self._cond:
                self._cond.notify_all()
                while len(q) > self.max_queued and self._thread.is_alive():
                    self._cond.wait(timeout=self.linger_s)

    def _run(self) -> None:
        q = self._queue
        while True:
            with self._cond:
                if len(q) < self.batch and not self._closing:
                    self._idle = True
                    self._cond.wait(timeout=self.linger_s)
                    self._idle = False
                closing = self._closing
            try:
                while q:
                    for _ in range(min(len(q), YIELD_EVERY)):
                        self._write(*q.popleft())
                    time.sleep(0)  # hands the GIL back to the executor thread if it waits for it
            except BagWriteError as exc:
                self.error = str(exc)
                q.clear()
            except Exception as exc:  # a listener's or the writer's own bug: the bag would miss what follows, so it stops as a failed write does
                self.error = f"writing bag {self.bag.path} failed: {type(exc).__name__}: {exc}"
                q.clear()
            with self._cond:
                self._cond.notify_all()  # a put held back by a full queue
            if self.error or (closing and not q):
                return

    def writer(self, topic: str) -> Callable[[bytes, int | None], None]:
        """What takes ``topic``'s messages, ``(data, ns)`` as :meth:`put` takes them: inline, the
        write itself, made once per topic so that a message costs no lookup by its topic's name
        (the recorder's callbacks hold one each); threaded, :meth:`put` of the topic."""
        return partial(self.put, topic) if self.threaded else self._writer_of(topic)

    def _write(self, topic: str, data: bytes, ns: int | None) -> None:
        self._writer_of(topic)(data, ns)

    def _writer_of(self, topic: str, derived: bool = False) -> Callable[[bytes, int | None], None]:
        writers = self._derived_writers if derived else self._writers
        write = writers.get(topic)
        if write is None:
            write = writers[topic] = self._make_writer(topic, derived)
        return write

    def _make_writer(self, topic: str, derived: bool) -> Callable[[bytes, int | None], None]:
        """The write of one topic's messages: into the bag, to the listeners, then for a pose its
        scene right after it, then the flush every ``flush_ns``. A scene message (``derived``) is
        written within its pose's write, so the chunk's flush comes after the whole scene."""
        bag, listeners, add = self.bag, self.listeners, self.bag.message_writer(topic)
        derives = topic == topics.POSE and not derived

        def write(data: bytes, ns: int | None) -> None:
            if ns is None:
                ns = bag.last_ns
            try:
                add(ns, data)
            except OSError as exc:
                raise bag.write_error(exc) from exc
            for listener in listeners:
                listener(topic, data, ns)
            if derived:
                return
            if derives:
                self._write_scene(data)
            if ns >= self._next_flush:
                bag.flush()
                self._next_flush = ns + self.flush_ns

        return write

    def _write_scene(self, pose: bytes) -> None:
        try:
            scene = self.scene.from_pose(pose)
        except CdrError:
            return  # not a PoseStamped: recorded as it came, with no scene
        for topic, data, ns in scene:
            self._writer_of(topic, derived=True)(data, ns)

    def close(self) -> None:
        """Write what is queued, then finish the bag (:meth:`McapBagWriter.close`: raises
        BagWriteError if that fails; a write that failed before is in :attr:`error`)."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        if self._thread.is_alive():
            self._thread.join()
        self.bag.close()
