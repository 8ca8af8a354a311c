"""``make bench``: speed and memory of the engines, the messaging floor, controller step times.

Prints the figures and writes BENCHMARKS.md. Each measurement runs in a fresh subprocess so its
peak RSS is its own. Nothing here asserts a time: these are measurements, not tests.
"""

from __future__ import annotations

import json
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from heli_common.rosenv import apply_network_defaults

ROOT = Path(__file__).resolve().parent.parent


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _offline(controller: str, duration: float) -> dict:
    from heli_afsmc.engines.offline import fly_offline
    from heli_common.scenario import Scenario
    from heli_controller_node.config import ControllerConfig

    cfg = ControllerConfig.from_file()
    fly_offline(Scenario(duration_s=0.1), cfg, controller)  # load the compiled kernel from its cache
    res = fly_offline(Scenario(duration_s=duration), cfg, controller)
    return {"wall_s": res.wall_time_s, "rtf": duration / res.wall_time_s, "maxrss_mb": _maxrss_mb()}


def _controller_steps(controller: str) -> dict:
    """Time every control-loop call of a 20 s offline flight (all three loops included when due)."""
    import numpy as np

    from heli_afsmc.engines.offline import fly_offline
    from heli_common.scenario import Scenario
    from heli_controller_node import sliding
    from heli_controller_node.config import ControllerConfig

    times = []
    orig = sliding.SlidingController.step

    def timed(self, x, ref, loops=sliding.ALL_LOOPS):
        t0 = time.perf_counter_ns()
        out = orig(self, x, ref, loops)
        times.append(time.perf_counter_ns() - t0)
        return out

    sliding.SlidingController.step = timed
    fly_offline(Scenario(duration_s=20.0), ControllerConfig.from_file(), controller)
    a = np.array(times[500:]) / 1e3  # skip the first second (warm-up)
    return {"median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99)), "n": int(a.size)}


def _graph(controller: str, duration: float, split: bool, executor: str = "single") -> dict:
    """In-process graph flight; with ``split``, time spent in each part of a step."""
    from heli_afsmc import recorder as rec_mod
    from heli_afsmc.engines.graph import fly_graph
    from heli_common.scenario import Scenario
    from heli_controller_node import sliding
    from heli_inverter_node import node as inv_node
    from heli_sim_node import simulator

    acc = {"physics": 0, "controller": 0, "inverter": 0, "recording": 0}

    def wrap(owner, name, key):
        orig = getattr(owner, name)

        def timed(*a, **k):
            t0 = time.perf_counter_ns()
            try:
                return orig(*a, **k)
            finally:
                acc[key] += time.perf_counter_ns() - t0

        setattr(owner, name, timed)

    if split:
        wrap(simulator.Simulator, "advance", "physics")
        wrap(sliding.SlidingController, "step", "controller")
        wrap(inv_node, "invert", "inverter")
        wrap(rec_mod.HeliBagRecorder, "_on_raw", "recording")
    with tempfile.TemporaryDirectory() as d:
        res = fly_graph(Scenario(duration_s=duration), controller, Path(d), executor=executor)
    out = {"wall_s": res.wall_time_s, "rtf": duration / res.wall_time_s, "maxrss_mb": _maxrss_mb(), "memory": res.memory}
    if split:
        ticks = int(duration * 500)
        parts = {k: v / 1e3 / ticks for k, v in acc.items()}
        parts["messaging and executor"] = res.wall_time_s * 1e6 / ticks - sum(parts.values())
        out["per_tick_us"] = parts
    return out


def _floor(n: int = 3000) -> dict:
    """A bare publish -> callback -> publish -> callback round trip on one SingleThreadedExecutor."""
    import numpy as np
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from heli_common import qos

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    a = rclpy.create_node("bench_ping", context=ctx)
    b = rclpy.create_node("bench_pong", context=ctx)
    pub_a = a.create_publisher(WrenchStamped, "/bench/ping", qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
    pub_b = b.create_publisher(WrenchStamped, "/bench/pong", qos.FLIGHT_DATA, event_callbacks=qos.publisher_events())
    b.create_subscription(WrenchStamped, "/bench/ping", pub_b.publish, qos.FLIGHT_DATA, event_callbacks=qos.subscription_events())
    got = []
    a.create_subscription(WrenchStamped, "/bench/pong", lambda m: got.append(time.perf_counter_ns()), qos.FLIGHT_DATA,
                          event_callbacks=qos.subscription_events())
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(a)
    ex.add_node(b)
    while pub_a.get_subscription_count() < 1 or pub_b.get_subscription_count() < 1:
        ex.spin_once(timeout_sec=0.05)
    rtt = []
    msg = WrenchStamped()
    for _ in range(n):
        before = len(got)
        t0 = time.perf_counter_ns()
        pub_a.publish(msg)
        while len(got) == before:
            ex.spin_once(timeout_sec=1.0)
        rtt.append(got[-1] - t0)
    a.destroy_node()
    b.destroy_node()
    rclpy.try_shutdown(context=ctx)
    r = np.array(rtt[200:]) / 1e3
    return {"median_us": float(np.median(r)), "p99_us": float(np.percentile(r, 99))}


def _processes(duration: float, pace: float) -> dict:
    from heli_afsmc.engines.graph import fly_graph
    from heli_common.scenario import Scenario

    with tempfile.TemporaryDirectory() as d:
        res = fly_graph(Scenario(duration_s=duration), "afsmc", Path(d), pace=pace, processes=True)
        log = (Path(d) / "heli_sim_node.log").read_text()
    m = re.search(r"median ([\d.]+) ms, p99 ([\d.]+) ms", log)
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    return {"wall_s": res.wall_time_s, "rtf": duration / res.wall_time_s,
            "latency_median_ms": float(m.group(1)) if m else None, "latency_p99_ms": float(m.group(2)) if m else None,
            "largest_node_maxrss_mb": children}


def _run(kind: str, *args: str) -> dict:
    env = apply_network_defaults(dict(os.environ))
    out = subprocess.run([sys.executable, "-m", "heli_afsmc.bench", "_" + kind, *args], env=env, capture_output=True, text=True,
                         cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"benchmark {kind} {args} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gib": round(mem, 1), "python": platform.python_version(),
            "commit": commit + (" (with uncommitted changes)" if dirty else ""), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1].startswith("_"):
        kind, args = sys.argv[1][1:], sys.argv[2:]
        funcs = {
            "offline": lambda: _offline(args[0], float(args[1])),
            "steps": lambda: _controller_steps(args[0]),
            "graph": lambda: _graph(args[0], float(args[1]), args[2] == "split", args[3] if len(args) > 3 else "single"),
            "floor": _floor,
            "processes": lambda: _processes(float(args[0]), float(args[1])),
        }
        print(json.dumps(funcs[kind]()))
        return 0
    apply_network_defaults()
    results: dict = {"machine": _machine()}
    steps = [
        ("offline_afsmc", "offline", ("afsmc", "120")), ("offline_smc", "offline", ("smc", "120")),
        ("steps_afsmc", "steps", ("afsmc",)), ("steps_smc", "steps", ("smc",)),
        ("floor", "floor", ()),
        ("graph_split", "graph", ("afsmc", "20", "split")),
        ("graph_afsmc", "graph", ("afsmc", "120", "plain")), ("graph_smc", "graph", ("smc", "120", "plain")),
        ("graph_events_afsmc", "graph", ("afsmc", "120", "plain", "events")),
        ("processes_lockstep", "processes", ("20", "0")), ("processes_paced", "processes", ("20", "0.5")),
    ]
    for key, kind, args in steps:
        print(f"bench: {key} ...", file=sys.stderr, flush=True)
        results[key] = _run(kind, *args)
        print(f"  {json.dumps(results[key])}", file=sys.stderr, flush=True)
    text = report(results)
    print(text)
    (ROOT / "BENCHMARKS.md").write_text(text)
    (ROOT / "out").mkdir(exist_ok=True)
    (ROOT / "out" / "bench.json").write_text(json.dumps(results, indent=2))
    return 0


def report(r: dict) -> str:
    m = r["machine"]
    g, f = r["graph_split"], r["floor"]
    tick_us = g["wall_s"] * 1e6 / (20 * 500)
    lines = [
        "# Benchmarks", "",
        f"Measured by `make bench` on {m['date']}, commit {m['commit']}: {m['cpu']}, {m['cores']} cores, "
        f"{m['memory_gib']} GiB, Python {m['python']}. Default rates: physics 1000 Hz, control 500 Hz, "
        "approximation 250 Hz, adaptation 100 Hz. The paper's scenario; each row is one run in a fresh process "
        "(peak RSS is that process's).", "",
        "| what | wall (s) | sim s per wall s | peak RSS (MB) |", "|---|---|---|---|",
    ]
    for key, label in (("offline_afsmc", "offline engine, AFSMC, 120 s"), ("offline_smc", "offline engine, SMC, 120 s"),
                       ("graph_afsmc", "in-process graph, AFSMC, 120 s"), ("graph_smc", "in-process graph, SMC, 120 s"),
                       ("graph_events_afsmc", "in-process graph, EventsExecutor, AFSMC, 120 s"),
                       ("processes_lockstep", "processes engine, lockstep, AFSMC, 20 s"),
                       ("processes_paced", "processes engine, paced 0.5, AFSMC, 20 s")):
        x = r[key]
        rss = x.get("maxrss_mb", x.get("largest_node_maxrss_mb"))
        note = " (largest node process)" if "largest_node_maxrss_mb" in x else ""
        lines.append(f"| {label} | {x['wall_s']:.2f} | {x['rtf']:.2f} | {rss:.0f}{note} |")
    lines += ["", "Graph rows include the set-up (node creation, DDS discovery: about 1 s in-process, 5-10 s for the "
              "processes engine, whose rows also include shutting the processes down); the paced row is bounded by its "
              "pace (0.5). The in-process graph's RSS during its flight, ten samples: "
              + ", ".join(f"{v:.0f}" for v in (r["graph_afsmc"].get("memory") or {}).get("rss_tenths_mb", [])) + " MB.",
              "", "## Controller step (one call of the control loop, with the adaptation and approximation loops when due)", "",
              "| controller | median (us) | p99 (us) |", "|---|---|---|"]
    for key, label in (("steps_smc", "SMC"), ("steps_afsmc", "AFSMC")):
        lines.append(f"| {label} | {r[key]['median_us']:.1f} | {r[key]['p99_us']:.1f} |")
    lines += ["", "## Where an in-process graph tick goes (AFSMC, 20 s, 10 000 ticks)", "",
              "| part | us per tick |", "|---|---|"]
    for k, v in g["per_tick_us"].items():
        lines.append(f"| {k} | {v:.1f} |")
    lines += ["", f"Messaging floor, same executor (SingleThreadedExecutor, two nodes, WrenchStamped, reliable): a "
              f"publish -> callback -> publish -> callback round trip takes {f['median_us']:.0f} us median "
              f"({f['p99_us']:.0f} us p99). One graph tick costs {tick_us:.0f} us = {tick_us / f['median_us']:.1f} such round "
              "trips; a tick carries 9 messages to 20 subscriptions (the recorder takes all 9).", "",
              "## Processes engine, state -> actuator latency (wall clock, from the plant's log)", "",
              "| mode | median (ms) | p99 (ms) |", "|---|---|---|"]
    for key, label in (("processes_lockstep", "lockstep"), ("processes_paced", "paced 0.5")):
        x = r[key]
        lines.append(f"| {label} | {x['latency_median_ms']} | {x['latency_p99_ms']} |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
