"""Declare :class:`ParamSpec`s as ROS parameters with descriptors, and validate every set."""

from __future__ import annotations

import difflib
import json
import sys
from collections.abc import Callable, Iterable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node

from heli_common.paramspec import ROS_BUILTIN, ParamSpec, config_document
from heli_common.ros import qos, topics

SHARED_PREFIXES = ("rates.", "qos_overrides.")
"""Overrides any node may receive without declaring them: the ``/**`` section's rates, rclpy's QoS overrides."""

_TYPES = {
    "float": ParameterType.PARAMETER_DOUBLE,
    "int": ParameterType.PARAMETER_INTEGER,
    "str": ParameterType.PARAMETER_STRING,
    "bool": ParameterType.PARAMETER_BOOL,
    "float[]": ParameterType.PARAMETER_DOUBLE_ARRAY,
}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(name=spec.name, type=_TYPES[spec.kind], description=spec.description, read_only=spec.read_only)
    extra = []
    if spec.choices:
        extra.append(f"one of: {', '.join(spec.choices)}")
    if spec.length:
        extra.append(f"{spec.length} values")
    if spec.kind == "float" and spec.low is not None and spec.high is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    elif spec.kind == "int" and spec.low is not None and spec.high is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    elif spec.kind == "float[]" and spec.low is not None:
        extra.append(f"each in [{spec.low}, {spec.high}]")
    if extra:
        d.additional_constraints = "; ".join(extra)
    return d


def declare(node: Node, specs: Iterable[ParamSpec], on_change: Callable[[dict], None] | None = None,
            check: Callable[[dict], None] | None = None) -> dict:
    """Declare ``specs`` on ``node`` and return their validated values.

    Every later set is validated with the spec (type, range, length, choices) and then with
    ``check(new_values)`` (cross-parameter rules); a failure rejects the whole set with the
    reason and changes nothing. Accepted sets are passed to ``on_change``.
    """
    specs = list(specs)
    by_name = {s.name: s for s in specs}
    _refuse_undeclared(node, by_name)
    values = {}
    for s in specs:
        default = [float(v) for v in s.default] if s.kind == "float[]" else s.default
        try:
            p = node.declare_parameter(s.name, default, descriptor(s))
            values[s.name] = s.check(p.value)
        except (ValueError, InvalidParameterValueException, InvalidParameterTypeException) as exc:
            raise ValueError(f"{node.get_name()}: invalid parameter {s.name}: {exc}") from exc
    if check:
        check(dict(values))
    announce = ConfigAnnouncer(node)
    announce(values, "start")

    def _on_set(params) -> SetParametersResult:
        new = dict(values)
        try:
            for p in params:
                if p.name in by_name:
                    new[p.name] = by_name[p.name].check(p.value)
            if check:
                check(new)
        except ValueError as exc:
            node.get_logger().warning(f"parameter change refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        changed = sorted(k for k in new if new[k] != values[k])
        values.update(new)
        if changed:
            node.get_logger().info("parameter change: " + ", ".join(f"{k} = {values[k]!r}" for k in changed))
            announce(values, "changed: " + ", ".join(changed))
        if on_change:
            on_change(dict(values))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(_on_set)
    return values


def _refuse_undeclared(node: Node, by_name: dict) -> None:
    """An override this node does not declare is a mistake (a misspelt ``-p`` or params-file key):
    rclpy would ignore it without a word, so it is refused, naming the closest declared name."""
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy keeps no public view of them
    unknown = sorted(k for k in overrides if k not in by_name and k not in ROS_BUILTIN and not k.startswith(SHARED_PREFIXES))
    if unknown:
        hints = []
        for k in unknown:
            close = difflib.get_close_matches(k, list(by_name), n=1)
            hints.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise ValueError(f"unknown parameter(s) {', '.join(hints)} for {node.get_name()}; `heli-afsmc param describe {node.get_name()}` "
                         "or the parameter file's comments list what it takes")


class ConfigAnnouncer:
    """Publishes a node's parameter values, latched, on ``/heli/node_config`` (std_msgs/String, JSON),
    at start and after every accepted change, so that a bag knows what flew it and when it changed."""

    def __init__(self, node: Node) -> None:
        from std_msgs.msg import String

        self.node = node
        self._string = String
        self.pub = node.create_publisher(String, topics.NODE_CONFIG, qos.LATCHED)

    def __call__(self, values: dict, reason: str) -> None:
        files = [sys.argv[i + 1] for i, a in enumerate(sys.argv[:-1]) if a == "--params-file"]
        self.pub.publish(self._string(data=json.dumps(config_document(self.node.get_name(), values, reason, files))))
