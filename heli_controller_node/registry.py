"""The registry of control laws by name: the only list of laws every command takes.

Built-in laws (:data:`heli_controller_node.BUILTIN_LAWS`) and third-party ones, registered by
their package under the entry point group ``heli_afsmc.controllers``::

    [project.entry-points."heli_afsmc.controllers"]
    pd = "my_pd_law:PD"

A law is loaded when first named; one that cannot be loaded, or is no
:class:`~heli_controller_node.law.ControlLaw` of that name, is refused with one line
(:class:`~heli_controller_node.law.LawError`).
"""

from __future__ import annotations

import importlib
import sys
from importlib.metadata import entry_points

from heli_common.params import NOMINAL, HeliParams
from heli_common.paramspec import ParamSpec
from heli_controller_node import BUILTIN_LAWS, ENTRY_POINT_GROUP, law_names
from heli_controller_node.law import ControlLaw, LawError

_LOADED: dict[str, type[ControlLaw]] = {}
_BROKEN: dict[str, str] = {}


def _target(name: str) -> str:
    if name in BUILTIN_LAWS:
        return BUILTIN_LAWS[name]
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            return ep.value
    raise LawError(f"controller: unknown {name!r}; registered: {', '.join(law_names())}")


def law_class(name: str) -> type[ControlLaw]:
    """The law registered as ``name`` (LawError, one line, if there is none or it cannot be loaded)."""
    if name in _LOADED:
        return _LOADED[name]
    target = _target(name)
    module, _, attr = target.partition(":")
    try:
        importlib.invalidate_caches()  # a package installed while this process runs
        cls = getattr(importlib.import_module(module), attr)
    except Exception as exc:  # noqa: BLE001 - whatever a third-party import raises: one line
        raise LawError(f"controller {name}: cannot load {target}: {type(exc).__name__}: {exc}") from None
    if not (isinstance(cls, type) and issubclass(cls, ControlLaw)) or cls.name != name or cls.kernel is None:
        raise LawError(f"controller {name}: {target} is no ControlLaw named {name!r} with a compiled step (heli_controller_node.law)")
    bad = [] if name in BUILTIN_LAWS else [s.name for s in cls.SPECS if not s.name.startswith(name + ".")]  # AFSMC's sets are fuzzy.*
    if bad:
        raise LawError(f"controller {name}: its parameters must be named {name}.<parameter>, got {', '.join(bad)}")
    _LOADED[name] = cls
    return cls


def law_classes() -> dict[str, type[ControlLaw]]:
    """Every registered law that loads, by name; one that does not is reported once on stderr and left out."""
    out = {}
    for name in law_names():
        try:
            out[name] = law_class(name)
        except LawError as exc:
            if name not in _BROKEN:
                _BROKEN[name] = str(exc)
                print(exc, file=sys.stderr)
    return out


def law_specs() -> tuple[ParamSpec, ...]:
    """Every loaded law's parameter section, in registry order."""
    return tuple(spec for cls in law_classes().values() for spec in cls.SPECS)


def make_controller(config, name: str | None = None, params: HeliParams = NOMINAL) -> ControlLaw:
    """The law called ``name`` (default: ``config.controller``) under ``config``."""
    return law_class(name or config.controller)(config, params)


def reconfigured(controller: ControlLaw, config) -> ControlLaw:
    """``controller`` under ``config``, changed at run time (the node's parameters): new gains keep
    the law's state (:meth:`ControlLaw.retune`); another law, or a change the law can only take
    fresh (:meth:`ControlLaw.needs_fresh`), gives a new law object, which is returned instead."""
    if (config.controller != controller.name or controller.needs_fresh(config)
            or (config.compensation_delay_s, config.compensation_flapping_tau_s)
            != (controller.config.compensation_delay_s, controller.config.compensation_flapping_tau_s)):
        return make_controller(config)
    controller.retune(config)
    return controller
