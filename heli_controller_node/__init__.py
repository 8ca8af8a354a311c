"""heli_controller_node: the control laws behind one interface, and the node that runs one.

Interface: :mod:`.law` (the protocol every law implements), :mod:`.registry` (the laws by name:
the built-in ones below and third-party ones under the entry point group
``heli_afsmc.controllers``). Laws: :mod:`.smc`, :mod:`.afsmc`, :mod:`.ismc` (the sliding-mode
family of :mod:`.sliding`, compiled in :mod:`.kernel`), :mod:`.pid`; all end in the nominal
inversion of :mod:`.inversion`. Parts: :mod:`.config` (shared gains, rates), :mod:`.fuzzy`
(3.38-3.40), :mod:`.command_filter`; node: :mod:`.node`.
"""

from __future__ import annotations

import heli_common  # noqa: F401  (first: it points numba's cache at the sources' hash, see heli_common.numba_cache)

BUILTIN_LAWS: dict[str, str] = {
    "afsmc": "heli_controller_node.afsmc:AFSMC",
    "smc": "heli_controller_node.smc:SMC",
    "ismc": "heli_controller_node.ismc:ISMC",
    "pid": "heli_controller_node.pid:CascadedPID",
}
"""The laws this package implements, name -> ``module:class``."""
ENTRY_POINT_GROUP = "heli_afsmc.controllers"
"""The entry point group a third-party package registers its laws under (name = law name, value = ``module:class``)."""


def law_names() -> tuple[str, ...]:
    """Every registered law's name: the built-in ones, then the entry points' (sorted). Reads
    package metadata only (no numpy), so that the CLI's parser has them cheaply; read again at
    each call, so that a law installed while a process runs is seen."""
    from importlib.metadata import entry_points

    extra = sorted({ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)} - set(BUILTIN_LAWS))
    return tuple(BUILTIN_LAWS) + tuple(extra)
