"""Declarative parameter specifications shared by the nodes and the offline engine.

A :class:`ParamSpec` names a parameter (ROS dotted name, e.g. ``shared.c_position``), its type,
default, description and allowed range. Nodes turn specs into ``ParameterDescriptor``s; the
offline engine validates the same YAML values with :func:`validate` so both see one truth.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Any

from heli_common.files import read_yaml

DEFAULT_PARAMS_FILE = Path(str(files("heli_common").joinpath("config", "heli_afsmc.yaml")))
"""The one parameter file, as package data: found the same way in a pip, an editable and a colcon
install (``config/`` at the top of the source tree links to it; a colcon install also puts a copy in
``share/heli_afsmc/config`` for ``ros2 run ... --params-file``)."""


FLIGHT_NODES = ("heli_sim_node", "trajectory_node", "heli_controller_node", "heli_inverter_node", "heli_bag_recorder")
"""The nodes of a flight, the plant first and the recorder last (the graph engines' order)."""
ESTIMATOR_NODE = "heli_estimator_node"
"""The node a flight with a sensor suite adds, after the plant."""
GRAPH_NODES = FLIGHT_NODES + (ESTIMATOR_NODE, "heli_foxglove_bridge")
"""The nodes a parameter file configures: its sections are these names (or ``/**``, for every node)."""


ROS_BUILTIN = frozenset({"use_sim_time", "start_type_description_service"})
"""Parameters every rclpy node has; a params file may set them for any node."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``kind`` is ``float``, ``int``, ``str``, ``float[]`` or ``bool``."""

    name: str
    kind: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    length: int | None = None  # for float[]: required length
    choices: tuple[str, ...] | None = None
    read_only: bool = False

    def check(self, value: Any) -> Any:
        """Return ``value`` normalised to the spec's type, or raise ValueError naming the parameter."""
        n = self.name
        if self.kind == "str":
            if not isinstance(value, str):
                raise ValueError(f"{n}: expected a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise ValueError(f"{n}: {value!r} is not one of {', '.join(self.choices)}")
            return value
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"{n}: expected true or false, got {value!r}")
            return value
        if self.kind == "float[]":
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
                raise ValueError(f"{n}: expected a list of numbers, got {value!r}")
            vals = [self._number(v, float) for v in value]
            if self.length is not None and len(vals) != self.length:
                raise ValueError(f"{n}: expected {self.length} values, got {len(vals)}")
            for v in vals:
                self._range(v)
            return vals
        v = self._number(value, int if self.kind == "int" else float)
        self._range(v)
        return v

    def _number(self, value: Any, typ: type) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{self.name}: expected a number, got {value!r}")
        if typ is int:
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(f"{self.name}: expected an integer, got {value!r}")
            return int(value)
        try:
            value = float(value)
        except OverflowError:
            raise ValueError(f"{self.name}: must be finite, got an integer beyond any float") from None
        if not math.isfinite(value):
            raise ValueError(f"{self.name}: must be finite, got {value!r}")
        return value

    def _range(self, v: float) -> None:
        if (self.low is not None and v < self.low) or (self.high is not None and v > self.high):
            raise ValueError(f"{self.name}: {v!r} is outside [{self.low}, {self.high}]")


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{'a': {'b': 1}}`` -> ``{'a.b': 1}``, the way ROS reads nested parameter YAML."""
    out: dict[str, Any] = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def load_node_parameters(node_name: str, path: Path | str | None = None) -> dict[str, Any]:
    """Flat parameters a node named ``node_name`` gets from a params file (``/**`` then its own section)."""
    path = Path(path) if path is not None else DEFAULT_PARAMS_FILE
    doc = read_yaml(path, "parameter file") or {}
    if not isinstance(doc, Mapping):
        raise ValueError(f"parameter file {path}: expected node names mapped to ros__parameters, got {type(doc).__name__}")
    for key in doc:
        if key != "/**" and str(key).lstrip("/") not in GRAPH_NODES:
            close = difflib.get_close_matches(str(key).lstrip("/"), GRAPH_NODES, n=1)
            raise ValueError(f"parameter file {path}: section {key!r} names no node of the graph"
                             + (f" (did you mean {close[0]!r}?)" if close else f"; the nodes: {', '.join(GRAPH_NODES)}, or /** for all"))
    out: dict[str, Any] = {}
    for key in ("/**", node_name, f"/{node_name}"):  # later sections override earlier ones
        section = doc.get(key)
        if section is None:
            continue
        params = section.get("ros__parameters", {}) if isinstance(section, Mapping) else None
        if not isinstance(params, Mapping):
            raise ValueError(f"parameter file {path}: section {key!r} must hold a ros__parameters mapping")
        out.update(flatten(params))
    return out


def validate(specs: Iterable[ParamSpec], values: Mapping[str, Any], strict: bool = True) -> dict[str, Any]:
    """Defaults overridden by ``values``, each checked; unknown names raise when ``strict``."""
    specs = list(specs)
    known = {s.name: s for s in specs}
    if strict:
        unknown = sorted(set(values) - set(known) - ROS_BUILTIN)
        if unknown:
            raise ValueError(f"unknown parameter(s): {', '.join(unknown)}")
    return {s.name: s.check(values.get(s.name, s.default)) for s in specs}


def config_document(node: str, values: Mapping[str, Any], reason: str, params_files: list[str]) -> dict:
    """What a node announces on ``/heli/node_config`` (JSON): its name, why (``start`` or the change),
    a digest of its parameter values (the first 16 hex digits of the SHA-256 of their sorted JSON),
    the params files it was given and the values themselves."""
    params = {k: values[k] for k in sorted(values)}
    digest = hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:16]
    return {"node": node, "reason": reason, "parameters_sha256": digest, "params_files": list(params_files), "parameters": params}
