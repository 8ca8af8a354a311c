"""The CLI's stop signals (SIGTERM, and SIGINT), and the ones a library swallowed.

The CLI's handlers raise :class:`Terminated` (SIGTERM) or KeyboardInterrupt (SIGINT) wherever the
main thread is. Raised inside a ctypes callback (numba loading its cache at an import: "Exception
ignored on calling ctypes callback function"), the exception is printed and dropped, and the
command would fly on to its end. So every stop is also noted here, and the supervising loops of
``up`` and the processes engine call :func:`raise_if_pending` on each round.
"""

from __future__ import annotations

import signal


class Terminated(KeyboardInterrupt):
    """SIGTERM, turned into an exception so that a flight ends like on Ctrl-C: nodes destroyed, bag finalised."""


signalled: list[int] = []
"""The stop signals that arrived during this command (the CLI's main clears it)."""


def stop(signum: int) -> None:
    """Note ``signum`` and raise its exception (a handler's body)."""
    signalled.append(signum)
    raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt


def raise_if_pending() -> None:
    """Raise the last stop signal's exception again if one arrived (it may have been swallowed)."""
    if signalled:
        stop(signalled.pop())
