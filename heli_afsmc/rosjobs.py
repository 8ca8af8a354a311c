"""The jobs of the ros2 CLI that the PyPI wheels lack: start the graph (a launch file), parameters, the graph's shape.

``heli-afsmc up`` starts every node as its own process (as ``ros2 launch`` would) with each log
line prefixed by the node's name, until the flight ends or Ctrl-C (SIGINT or SIGTERM) stops them all;
``heli-afsmc param get|set|describe|list|dump|load`` calls a running node's parameter services;
``heli-afsmc graph`` lists the nodes, topics, types, publishers and subscribers it discovers.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

from heli_common.ros.rosenv import apply_network_defaults

NODES_IN_START_ORDER = ("heli_bag_recorder", "trajectory_node", "heli_inverter_node", "heli_controller_node", "heli_sim_node")
NO_PARAMETER_SERVICES = ("trajectory_node", "heli_bag_recorder")  # their parameters are read-only for a flight


class RosJobError(Exception):
    """A user-facing failure of a ros job: one line, exit 2."""


def _pump(name: str, stream, out) -> None:
    for line in iter(stream.readline, ""):
        out.write(f"[{name}] {line}")
        out.flush()


def up(params: Path, overrides: dict[str, dict], record: Path | None, out=None, fifo_priority: int = 0) -> int:
    """Start the graph; return the plant's exit status. Ctrl-C (and the CLI's SIGTERM, a
    KeyboardInterrupt) propagates once every node is stopped: the caller says which it was.

    ``overrides`` maps node names to parameters layered over ``params`` (a flight's own params
    file is written for them, as a user would pass ``-p``); ``fifo_priority``: the SCHED_FIFO
    priority of the tick's nodes (0: the default scheduler; :mod:`heli_common.scheduling`)."""
    from heli_afsmc.engines.graph import (  # here: param and graph need none of it, and start faster without
        NODE_PROCESS_GROUP,
        PROGRESS_FILE,
        RECORDER_DONE_FILE,
        FlightStalledError,
        PacedWatch,
        console_script,
        node_fifo_priority,
        node_process_env,
        stall_timeout,
        stop_processes,
        wait_for_recorder,
    )
    from heli_afsmc.stopping import raise_if_pending
    from heli_common.flightwatch import STALLED_EXIT, demote
    from heli_common.scheduling import hasten_start

    out = out or sys.stdout
    env = apply_network_defaults(dict(os.environ))
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)  # each child sets up its own library path
    flight = Path(tempfile.mkdtemp(prefix="heli-afsmc-up-")) / "up_params.yaml"
    sim_params = overrides.setdefault("heli_sim_node", {})
    sim_params["progress_file"] = str(flight.parent / PROGRESS_FILE)
    if record is not None:
        overrides.setdefault("heli_bag_recorder", {})["done_file"] = str(flight.parent / RECORDER_DONE_FILE)
    watch = PacedWatch(flight.parent / PROGRESS_FILE, float(sim_params.get("pace", 0.0)), int(sim_params.get("rates.control_hz", 500)),
                       stall_timeout(params, overrides), fifo_priority)
    flight.write_text(yaml.safe_dump({node: {"ros__parameters": p} for node, p in overrides.items()}, sort_keys=False))
    args = ["--ros-args", "--params-file", str(params), "--params-file", str(flight)]
    names = [n for n in NODES_IN_START_ORDER if record is not None or n != "heli_bag_recorder"]
    procs: dict[str, subprocess.Popen] = {}
    pumps = []
    try:
        for name in names:
            procs[name] = subprocess.Popen([*console_script(name), *args], env=node_process_env(env, name, fifo_priority),
                                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **NODE_PROCESS_GROUP)
            if node_fifo_priority(name, fifo_priority):
                hasten_start(procs[name].pid)
            t = threading.Thread(target=_pump, args=(name, procs[name].stdout, out), daemon=True)
            t.start()
            pumps.append(t)
        watch.guard([p.pid for n, p in procs.items() if node_fifo_priority(n, fifo_priority)], watch.watch.stall_s)
        sim = procs["heli_sim_node"]
        while sim.poll() is None:
            raise_if_pending()  # a stop signal a library swallowed (stopping's docstring)
            watch.poll()
            for name, p in procs.items():
                if p.poll() is not None and name != "heli_sim_node":
                    raise RosJobError(f"{name} exited with status {p.returncode} (its log lines above say why)")
            time.sleep(0.1)  # supervising processes, not the control path
        code = sim.returncode
        if code == STALLED_EXIT:
            watch.plant_stalled()
        if code == 0 and record is not None:
            wait_for_recorder(procs["heli_bag_recorder"], flight.parent / RECORDER_DONE_FILE, None)
        return code
    except FlightStalledError as exc:
        raise RosJobError(str(exc)) from None
    except RuntimeError as exc:  # a console script that is not installed
        raise RosJobError(str(exc)) from None
    finally:
        demote(p.pid for p in procs.values())  # off SCHED_FIFO before they are stopped
        stop_processes(procs.values())
        watch.close()
        for t in pumps:
            t.join(timeout=2)


CLIENT_PREFIX = "heli_afsmc_cli_"  # the CLI's own short-lived nodes: not a graph


class _Client:
    """A short-lived rclpy node in a context of its own, for the param and graph jobs (in ``domain``, default ROS_DOMAIN_ID)."""

    def __init__(self, domain: int | None = None) -> None:
        self.domain = domain

    def __enter__(self):
        import rclpy
        from rclpy.context import Context

        apply_network_defaults()
        self.rclpy = rclpy
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=self.domain)
        self.node = rclpy.create_node(f"{CLIENT_PREFIX}{os.getpid()}", context=self.ctx, start_parameter_services=False)
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        return self

    def call(self, srv_type, name: str, request, timeout_s: float):
        """The response, or None if none came within ``timeout_s``.

        A service is discovered before it has matched this new client's response reader, and a
        request sent then gets no answer (seen under load): unanswered requests are sent again
        after 0.5, 1, 2, ... s (the parameter services' requests are idempotent)."""
        deadline = time.monotonic() + timeout_s
        client = self.node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout_s):
            return None
        patience = 0.5
        while (left := deadline - time.monotonic()) > 0:
            future = client.call_async(request)
            self.executor.spin_until_future_complete(future, timeout_sec=min(left, patience))
            if future.done():
                return future.result()
            client.remove_pending_request(future)
            patience *= 2
        return None

    def __exit__(self, *exc):
        # The executor first: between two spin_once calls its wait generator still holds the
        # node's entities in use, and destroying the node under it was seen to spin the main thread
        # at 80 % CPU inside Node.destroy_node for minutes (py-spy: destroy_when_not_in_use;
        # 11 voluntary context switches in 3.5 min) after the graph it asked had gone.
        self.executor.shutdown(timeout_sec=0)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


def _shape(node) -> tuple:
    """What a client has discovered: the other nodes, and each topic's publishers and subscribers."""
    me = node.get_name()
    nodes = tuple(sorted((n, ns) for n, ns in node.get_node_names_and_namespaces() if n != me))
    endpoints = tuple((t, tuple(sorted(i.node_name for i in node.get_publishers_info_by_topic(t) if i.node_name != me)),
                       tuple(sorted(i.node_name for i in node.get_subscriptions_info_by_topic(t) if i.node_name != me)))
                      for t, _types in sorted(node.get_topic_names_and_types()))
    return nodes, endpoints


# How long a domain is listened to before it is called empty. A busy process answers a newcomer by
# its next discovery announcement, every 0.5 s in the project's Fast DDS profile
# (heli_common/config/fastdds.xml; Fast DDS's default is 3 s): 40 probes of a lockstep graph beside
# two CPU hogs (load average 4-9) listed its first node after 0.39 s median, 0.92 s at most
# (with 3 s announcements: 1.95 s at most, 3.4 s seen under heavier load).
DOMAIN_PROBE_S = 1.5


def domain_nodes(domain: int, wait_s: float = DOMAIN_PROBE_S) -> list[str]:
    """The nodes running in ``domain`` (fully qualified names, the CLI's own clients left out),
    after listening up to ``wait_s`` (less once one is found)."""
    with _Client(domain) as c:
        deadline = time.monotonic() + wait_s
        found: list[str] = []
        while not found and time.monotonic() < deadline:
            c.executor.spin_once(timeout_sec=0.05)
            found = sorted(f"{ns.rstrip('/')}/{n}" for n, ns in c.node.get_node_names_and_namespaces() if not n.startswith(CLIENT_PREFIX))
        return found


def free_domains(start: int, count: int, skip: tuple[int, ...] = (), wait_s: float = DOMAIN_PROBE_S) -> list[int]:
    """The first ``count`` domains from ``start`` on (``start`` included, ``skip`` not) with no node running in them."""
    from heli_common.ros.rosenv import domains_from

    free: list[int] = []
    if count < 1:
        return free
    for d in domains_from(start):
        if d not in skip and not domain_nodes(d, wait_s):
            free.append(d)
            if len(free) == count:
                return free
    raise RosJobError(f"no {count} free ROS domains from {start} on (every one up to 232 has nodes running)")


def check_domain_free(domain: int) -> None:
    """RosJobError naming what runs in ``domain``, if anything does."""
    nodes = domain_nodes(domain)
    if nodes:
        shown = ", ".join(nodes[:5]) + (f" and {len(nodes) - 5} more" if len(nodes) > 5 else "")
        raise RosJobError(f"ROS_DOMAIN_ID {domain} is in use ({shown}): one graph per domain; stop it, or choose "
                          "another with --domain N or --domain free (the first free one from it on). A node killed "
                          "with SIGKILL stays listed for about 3 s")


def _unavailable(node: str) -> RosJobError:
    if node in NO_PARAMETER_SERVICES:
        return RosJobError(f"{node} offers no parameter services: its parameters are read-only for a flight (see the parameter file)")
    return RosJobError(f"no parameter services of {node} answered: is the graph running in this ROS_DOMAIN_ID "
                       f"({os.environ.get('ROS_DOMAIN_ID', 'unset')})?")


ROS_NODE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # what a node name may be (no namespace)


def node_name(node: str) -> str:
    """A node's name as ``graph`` prints it (``/heli_controller_node``) or bare; RosJobError for anything else."""
    bare = node[1:] if node.startswith("/") else node
    if not ROS_NODE_NAME.fullmatch(bare):
        raise RosJobError(f"{node!r} is not a node name (letters, digits and _, with or without a leading /, e.g. heli_controller_node)")
    return bare


def _ros_value(name: str, value):
    """A YAML value as a ROS parameter message of ``name``; RosJobError for what a parameter cannot hold."""
    from rclpy.parameter import Parameter

    if isinstance(value, list):
        value = [float(v) for v in value] if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value) else value
    try:
        return Parameter(name, value=value).to_parameter_msg()
    except TypeError:  # what a ROS parameter cannot hold: a map, a nested or mixed list, a date
        raise RosJobError(f"{name}: {value!r} is not a ROS parameter value (a number, string, bool or a list of one kind)") from None


def _list(c, node: str, timeout_s: float) -> list[str]:
    from rcl_interfaces.srv import ListParameters

    listed = c.call(ListParameters, f"/{node}/list_parameters", ListParameters.Request(), timeout_s)
    if listed is None:
        raise _unavailable(node)
    return sorted(listed.result.names)


def _no_such(node: str, name: str, names: list[str]) -> RosJobError:
    import difflib

    close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
    return RosJobError(f"{node} has no parameter {name!r}" + (f" (did you mean {close[0]!r}?)" if close else
                       f"; `heli-afsmc param list {node}` lists its {len(names)}"))


def _values(c, node: str, names: list[str], timeout_s: float) -> dict:
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    res = c.call(GetParameters, f"/{node}/get_parameters", GetParameters.Request(names=names), timeout_s)
    if res is None:
        raise _unavailable(node)
    return {n: parameter_value_to_python(v) for n, v in zip(names, res.values) if v.type != 0}


def _set(c, node: str, values: dict, timeout_s: float) -> list[str]:
    """Set ``values`` on ``node`` one by one, each checked against its names first; the lines to print."""
    from rcl_interfaces.srv import SetParameters

    msgs = [_ros_value(n, v) for n, v in values.items()]
    names = _list(c, node, timeout_s)
    for name in values:
        if name not in names:
            raise _no_such(node, name, names)
    lines = []
    for (name, value), msg in zip(values.items(), msgs):
        res = c.call(SetParameters, f"/{node}/set_parameters", SetParameters.Request(parameters=[msg]), timeout_s)
        if res is None:
            raise _unavailable(node)
        if not res.results[0].successful:
            raise RosJobError(f"{node} refused {name} = {value!r}: {res.results[0].reason}" + (f" ({len(lines)} set before it)" if lines else ""))
        lines.append(f"set {name} = {value!r} on {node}")
    return lines


def _nested(flat: dict) -> dict:
    """Dotted names as the nested mapping a parameter file holds (``shared.k_position`` -> shared: {k_position})."""
    out: dict = {}
    for name, value in flat.items():
        *path, leaf = name.split(".")
        d = out
        for part in path:
            d = d.setdefault(part, {})
        d[leaf] = value
    return out


def param(action: str, node: str, name: str | None, value: str | None, timeout_s: float = 5.0) -> list[str]:
    """``get`` / ``set`` / ``describe`` one parameter (``describe`` without a name: all of them),
    ``list`` the names, ``dump`` every value as a parameter file (``value``: its path, else the
    lines), ``load`` a parameter file's values for the node (``name``: its path). Returns the lines to print."""
    from rcl_interfaces.srv import DescribeParameters

    node = node_name(node)
    _seconds("--timeout", timeout_s)  # the services' discovery waits this long: never forever
    with _Client() as c:
        if action == "list":
            return _list(c, node, timeout_s)
        if action == "dump":
            names = _list(c, node, timeout_s)
            doc = yaml.safe_dump({node: {"ros__parameters": _nested(_values(c, node, names, timeout_s))}}, sort_keys=False)
            if value is None:
                return doc.rstrip().splitlines()
            try:
                Path(value).write_text(doc)
            except OSError as exc:
                raise RosJobError(f"cannot write {value}: {exc.strerror or exc}") from None
            return [f"wrote {len(names)} parameters of {node} to {value} (give it back with --params {value})"]
        if action == "load":
            from heli_common.paramspec import load_node_parameters

            try:
                values = load_node_parameters(node, name)
            except (ValueError, OSError) as exc:
                raise RosJobError(str(exc)) from None
            if not values:
                raise RosJobError(f"{name} holds no parameters for {node} (no {node} or /** section)")
            names = _list(c, node, timeout_s)
            for n in values:
                if n not in names:
                    raise _no_such(node, n, names)
            # Only what differs is set: a read-only parameter at its value is no change (and no refusal).
            current = _values(c, node, list(values), timeout_s)
            changed = {n: v for n, v in values.items() if _ros_value(n, v) != _ros_value(n, current.get(n))}
            lines = _set(c, node, changed, timeout_s) if changed else []
            return lines + [f"{len(values) - len(changed)} of {len(values)} parameters in {name} already had their value on {node}"]
        if action == "get":
            got = _values(c, node, [name], timeout_s)
            if name not in got:
                raise _no_such(node, name, _list(c, node, timeout_s))
            return [f"{name} = {got[name]!r}"]
        if action == "set":
            try:
                parsed = yaml.safe_load(value)
            except yaml.YAMLError:
                parsed = value
            return _set(c, node, {name: parsed}, timeout_s)
        all_names = _list(c, node, timeout_s)
        names = [name] if name else all_names
        if name and name not in all_names:
            raise _no_such(node, name, all_names)
        res = c.call(DescribeParameters, f"/{node}/describe_parameters", DescribeParameters.Request(names=names), timeout_s)
        if res is None:
            raise _unavailable(node)
        lines = []
        for d in res.descriptors:
            ranges = [f"[{r.from_value}, {r.to_value}]" for r in (*d.floating_point_range, *d.integer_range)]
            extra = "; ".join(filter(None, [*ranges, d.additional_constraints, "read-only" if d.read_only else ""]))
            lines.append(f"{d.name}: {d.description or '(no description)'}" + (f" ({extra})" if extra else ""))
        return lines


def _seconds(flag: str, value: float, allow_zero: bool = False) -> float:
    """A time option, checked: finite, positive (or zero where it may be)."""
    if not (math.isfinite(value) and (value > 0 or (allow_zero and value == 0))):
        raise RosJobError(f"{flag}: expected a finite number of seconds{' >= 0' if allow_zero else ' > 0'}, got {value!r}")
    return value


def graph(settle_s: float = 2.0, wait_s: float = 10.0) -> list[str]:
    """Nodes, and per topic its type, publishers and subscribers, once the discovered graph is stable.

    Each call is a new DDS participant, which discovers the running graph over seconds on a loaded
    machine: it lists once at least one node is discovered, every endpoint is named, and the
    nodes and endpoints have stayed the same for ``settle_s``, or at ``wait_s`` with what it has."""
    _seconds("--settle", settle_s, allow_zero=True)
    _seconds("--wait", wait_s)
    with _Client() as c:
        start = time.monotonic()
        seen, stable_since = None, start
        while time.monotonic() - start < wait_s:
            c.executor.spin_once(timeout_sec=0.1)
            shape = _shape(c.node)
            if shape != seen:
                seen, stable_since = shape, time.monotonic()
            nodes, endpoints = shape
            named = not any(n == "_NODE_NAME_UNKNOWN_" for _t, pubs, subs in endpoints for n in (*pubs, *subs))
            if nodes and named and time.monotonic() - stable_since >= settle_s:
                break
        me = c.node.get_name()
        nodes = sorted(f"{ns.rstrip('/')}/{n}" for n, ns in c.node.get_node_names_and_namespaces() if n != me)
        lines = [f"nodes ({len(nodes)}):", *(f"  {n}" for n in nodes), "topics:"]
        for topic, types in sorted(c.node.get_topic_names_and_types()):
            pubs = sorted({i.node_name for i in c.node.get_publishers_info_by_topic(topic) if i.node_name != me})
            subs = sorted({i.node_name for i in c.node.get_subscriptions_info_by_topic(topic) if i.node_name != me})
            if not pubs and not subs:
                continue
            lines.append(f"  {topic} [{', '.join(types)}]")
            lines.append(f"    publishers: {', '.join(pubs) or '-'}")
            lines.append(f"    subscribers: {', '.join(subs) or '-'}")
        return lines


def setpoint(position, yaw: float, timeout_s: float = 10.0) -> str:
    """Send one ``/heli/setpoint`` (world position m, yaw rad) to a running graph's trajectory_node:
    wait for it to match, publish, wait for the delivery to be acknowledged. Returns the line to print."""
    import math

    from geometry_msgs.msg import PoseStamped
    from rclpy.duration import Duration

    from heli_common.ros import messages, qos, topics
    from heli_common.validation import POSITION_MAX_M

    values = [float(v) for v in position] + [float(yaw)]
    if not all(math.isfinite(v) for v in values) or max(abs(v) for v in values[:3]) > POSITION_MAX_M:
        raise RosJobError(f"setpoint: expected a finite position within {POSITION_MAX_M:g} m and a finite yaw, got {values!r}")
    with _Client() as c:
        pub = c.node.create_publisher(PoseStamped, topics.SETPOINT, qos.SETPOINT)
        deadline = time.monotonic() + timeout_s
        while pub.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                raise RosJobError(f"no trajectory_node subscribes to {topics.SETPOINT} within {timeout_s:g} s: is the graph running in "
                                  f"this ROS_DOMAIN_ID ({os.environ.get('ROS_DOMAIN_ID', 'unset')})?")
            c.executor.spin_once(timeout_sec=0.05)
        pub.publish(messages.pose(0, values[:3], (0.0, 0.0, values[3])))
        if not pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9))):
            raise RosJobError(f"the setpoint was sent, but its delivery was not acknowledged within {timeout_s:g} s")
    return f"sent {topics.SETPOINT}: position {values[:3]} m, yaw {values[3]:g} rad (trajectory_node moves there from its next tick)"
