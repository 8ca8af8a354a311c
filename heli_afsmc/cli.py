"""``heli-afsmc``: fly, compare, inspect and plot flights.

Sub-commands: ``fly`` (one flight, any engine), ``compare`` (SMC and AFSMC side by side, with
comparison.md and the figures), ``sweep SPEC`` (a Monte Carlo
study on Dask), ``metrics BAG`` (metrics.json from a bag alone), ``plot BAG...``
(Figs 6-9 from bags), ``export BAG`` (one CSV or Parquet table per topic), ``recover BAG``,
``study actuators|robustness|front`` (servo actuators; turbulence and noise; each controller over
switching-gain scales and an ensemble of plants),
``bounds`` (the model-mismatch bounds behind the switching gains), ``design`` (the sliding laws' loop
gains from the actuators, as a parameter file), and the ros2-CLI jobs: ``up``
(start the graph), ``param get|set|describe|list|dump|load``, ``graph``, ``bag info|echo|hz|play``.
Run ``heli-afsmc COMMAND --help`` for each one's options.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from heli_afsmc import stopping
from heli_afsmc.stopping import Terminated
from heli_common.ros.rosenv import EXECUTORS, apply_network_defaults, domain_id, parse_domain
from heli_controller_node import law_names
from heli_foxglove_bridge.live import DEFAULT_PORT as LIVE_PORT

ENGINES = ("offline", "graph", "processes")


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


@contextmanager
def _as_cli_error(*types: type[BaseException]):
    """Any of ``types`` raised inside becomes a :class:`CliError` with its message."""
    try:
        yield
    except types as exc:
        raise CliError(str(exc)) from exc


def _write_json(path: Path, data: dict) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
        tmp.replace(path)
    except OSError as exc:
        raise CliError(f"cannot write {path}: {exc.strerror or exc}") from exc


# Measured on the paper's flight (offline engine, /usr/bin/time): peak RSS 250 MB for 60 s, 342 MB for
# 240 s, i.e. about 513 bytes per physics step on top of the process (the record and the compiled
# loop's per-tick logs). A graph flight's bag took 10.7 MB for 20 s uncompressed and takes 5.0 MB
# with zstd: the uncompressed 0.54 MB per sim second stays as the upper figure of the disk check.
OFFLINE_BYTES_PER_PHYSICS_STEP = 520
BAG_BYTES_PER_SIM_S = 0.54e6


def _check_resources(scenario, engine: str, out: Path) -> None:
    """Refuse a flight this machine cannot hold, with the estimate, before anything starts."""
    import shutil

    import psutil

    need = scenario.duration_s * scenario.rates.physics_hz * OFFLINE_BYTES_PER_PHYSICS_STEP
    have = psutil.virtual_memory().available
    if need > 0.8 * have:
        raise CliError(f"a {scenario.duration_s:g} s flight at {scenario.rates.physics_hz} Hz needs about {need / 2**30:.1f} GiB of memory "
                       f"for its record; {have / 2**30:.1f} GiB are available: fly a shorter --duration")
    if engine != "offline":
        bag = scenario.duration_s * BAG_BYTES_PER_SIM_S
        free = shutil.disk_usage(out if out.exists() else out.parent if out.parent.exists() else Path(".")).free
        if bag > 0.9 * free:
            raise CliError(f"a {scenario.duration_s:g} s graph flight writes a bag of about {bag / 2**30:.1f} GiB; "
                           f"{free / 2**30:.1f} GiB are free under {out}: fly a shorter --duration or choose another --out")


def _prepare_out(out: Path) -> Path:
    """The output directory, created and shown writable, or one clear line."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".heli-afsmc-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise CliError(f"cannot write to {out}: {exc.strerror or exc}; choose another --out") from None
    return out


def _summary(out: Path, metrics: dict) -> str:
    """The one line a finished flight ends with."""
    mae = metrics.get("mae_after_15s_m")
    rt = (metrics.get("realtime") or {}).get("realtime_factor")
    if rt is None and metrics.get("wall_time_s"):
        rt = metrics["sim_time_s"] / metrics["wall_time_s"]
    parts = [f"wrote {out / 'metrics.json'}" + (f" and {out / 'flight.mcap'}" if (out / "flight.mcap").exists() else ""),
             "mae after 15 s " + ("n/a (shorter flight)" if mae is None else f"{mae * 1000:.2f} mm"),
             _diverged_words(metrics)]
    changes = metrics.get("parameter_changes")
    if changes:
        parts.append(f"{len(changes)} run-time parameter change(s) from t = {changes[0]['t_s']:.3f} s (metrics.json: segments)")
    if metrics.get("interrupted"):
        parts.append("INTERRUPTED")
    if rt:
        parts.append(f"{rt:.2f}x real time")
    return ", ".join(parts)


def _diverged_words(metrics: dict) -> str:
    if not metrics.get("diverged"):
        return "not diverged"
    duration = (metrics.get("scenario") or {}).get("duration_s")
    t = metrics.get("sim_time_s")
    stopped = f" (the flight diverged: stopped at t = {t:.3f} s of {duration:g} s)" if t is not None and duration and t < duration - 1e-9 else ""
    return "DIVERGED" + stopped


def _load(args):
    from heli_common.scenario import ScenarioError, load_scenario
    from heli_controller_node.config import ControllerConfig

    with _as_cli_error(ScenarioError, ValueError):
        config = ControllerConfig.from_file(args.params)
        return config, load_scenario(args.scenario, config.rates).with_duration(args.duration)


def _controller(args, config) -> str:
    """The control law a flight flies. A parameter file given with ``--params`` that names one
    (``heli_controller_node: controller``) decides; ``--controller`` naming another is refused
    (one flight, one stated law); without either, the default file's (afsmc)."""
    from heli_common.paramspec import load_node_parameters
    from heli_controller_node.config import NODE_NAME

    in_file = None
    if args.params is not None and not getattr(args, "for_compare", False):  # compare flies both laws whatever the file says
        with _as_cli_error(ValueError):
            in_file = load_node_parameters(NODE_NAME, args.params).get("controller")
    if args.controller and in_file and args.controller != in_file:
        raise CliError(f"--controller {args.controller} conflicts with {args.params}, which names controller: {in_file}; "
                       "drop --controller (the file decides) or change the file")
    return args.controller or in_file or config.controller


def _check_engine_options(args) -> None:
    """Refuse ``--executor`` and ``--pace`` where they do not apply."""
    if args.engine != "graph" and args.executor:
        raise CliError("--executor applies to the in-process graph (--engine graph) only")
    if args.engine == "offline" and args.pace:
        raise CliError("--pace applies to the graph engines only")


def _flight_domains(args, count: int = 1) -> list[int]:
    """The ROS domain(s) of graph flights, each checked empty (one graph per domain): ``--domain N``
    (default ROS_DOMAIN_ID) and for more than one flight the next free ones after it;
    ``--domain free``: the first free ones from ROS_DOMAIN_ID on."""
    from heli_afsmc.rosjobs import RosJobError, check_domain_free, free_domains

    with _as_cli_error(ValueError, RosJobError):
        if args.domain == "free":
            return free_domains(domain_id(), count)
        base = domain_id() if args.domain is None else parse_domain(args.domain)
        check_domain_free(base)
        return [base, *free_domains(base, count - 1, skip=(base,))]


def _use_domain(args) -> int:
    """Check (or choose) the one domain of a graph flight and fly in it: ROS_DOMAIN_ID is set for the nodes."""
    import os

    (d,) = _flight_domains(args)
    if args.domain == "free":
        print(f"heli-afsmc: ROS_DOMAIN_ID {d} (the first free one from {domain_id()})", file=sys.stderr)
    os.environ["ROS_DOMAIN_ID"] = str(d)
    return d


def _fifo_priority(args) -> int:
    """``--fifo-priority``, checked: it applies to paced graph flights."""
    from heli_common.scheduling import DEFAULT_FIFO_PRIORITY, parse_priority

    if args.fifo_priority is None:
        return DEFAULT_FIFO_PRIORITY
    if args.engine == "offline" or not args.pace:
        raise CliError("--fifo-priority applies to paced flights of the graph engines (--pace > 0)")
    try:
        return parse_priority(args.fifo_priority)
    except ValueError as exc:
        raise CliError(f"--fifo-priority: {args.fifo_priority} is not 0 (off) or 1-99") from exc


def fly(args) -> dict:
    """Fly one scenario and write ``OUT/metrics.json`` (and, for graph engines, the bag)."""
    from heli_afsmc.analysis.metrics import compute_metrics
    from heli_afsmc.progress import Progress

    config, scenario = _load(args)
    args.controller = _controller(args, config)
    _check_engine_options(args)
    fifo_priority = _fifo_priority(args)
    if args.live is not None and args.engine == "offline":
        raise CliError("--live applies to the graph engines (the offline engine has no graph to watch; open its --bag instead)")
    if args.live is not None and not 0 <= args.live <= 65535:
        raise CliError(f"--live: port {args.live} is not in 0..65535")
    if args.bag and args.engine != "offline":
        raise CliError("--bag applies to the offline engine (the graph engines always write OUT/flight.mcap)")
    if args.domain is not None and args.engine == "offline":
        raise CliError("--domain applies to the graph engines (the offline engine uses no ROS domain)")
    out = _prepare_out(Path(args.out))
    _check_resources(scenario, args.engine, out)
    if args.engine != "offline":
        _use_domain(args)
    progress = Progress(f"{args.controller}/{args.engine}", scenario.duration_s, file=args.progress_file, pace=args.pace)
    if args.engine == "offline":
        from heli_afsmc.engines.offline import fly_scenario
        from heli_inverter_node.config import load_lead, load_limits

        with _as_cli_error(ValueError):
            limits, lead = load_limits(args.params), load_lead(args.params)
        with _as_cli_error(ValueError, ArithmeticError):  # a plant the scenario's checks let through that cannot be built
            res = fly_scenario(scenario, config, args.controller, progress=progress.update, limits=limits, lead=lead)
        record, wall = res.record, res.wall_time_s
        if res.refusal:
            print(f"heli-afsmc: {res.refusal}", file=sys.stderr)
        if res.interrupt is not None:
            record.duration_s = None  # what was flown, not a flight that stopped early by itself
        if args.bag:
            from heli_afsmc.offline_bag import write_offline_bag
            from heli_bag_recorder.writer import BagWriteError

            with _as_cli_error(ValueError, BagWriteError):
                write_offline_bag(out / "flight.mcap", record, scenario, args.controller, args.params,
                                  interrupted=res.interrupt is not None)
    else:
        from heli_afsmc.engines.graph import FlightStalledError, fly_graph

        try:
            with _as_cli_error(OSError, ValueError, ArithmeticError):
                res = fly_graph(scenario, args.controller, out, params_file=args.params, pace=args.pace,
                                processes=args.engine == "processes", progress=progress.update, executor=args.executor,
                                live_port=args.live, fifo_priority=fifo_priority)
        except FlightStalledError as exc:  # its nodes were stopped and the bag finalised: keep what was flown, say so
            progress.done()
            metrics = _metrics_of_interrupted(out, scenario.rates.control_hz, exc.stall.to_dict(), quiet=True)
            rt = ((metrics or {}).get("realtime") or {}).get("realtime_factor")
            raise CliError(str(exc) + (f"; {rt:.2f}x real time over the whole flight" if rt is not None else "")
                           + (f"; wrote {out / 'metrics.json'}" if metrics else "")) from None
        except RuntimeError as exc:
            raise CliError(str(exc)) from exc
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the bag was finalised; keep what was flown
            progress.done()
            _metrics_of_interrupted(out, scenario.rates.control_hz)
            raise
        progress.done()
        from heli_afsmc.bag import flight_info, metrics_from_bag

        # Exactly what `heli-afsmc metrics BAG` computes (the record was just read from the bag).
        metrics = metrics_from_bag(res.bag_path, (res.record, flight_info(res.bag_path)))
        _whole_flight_realtime(out, metrics, scenario.rates.control_hz)
        metrics["wall_time_s"] = res.wall_time_s
        if res.memory:
            metrics["memory"] = res.memory
        _write_json(out / "metrics.json", metrics)
        from heli_sim_node.lockstep import behind

        late = behind(metrics.get("realtime") or {})
        if late:
            print(f"heli-afsmc: warning: {late}", file=sys.stderr)
        lost = metrics.get("bag_lost_messages")
        if lost:
            print(f"heli-afsmc: warning: the bag lacks {sum(lost.values())} messages of the flight "
                  f"({', '.join(f'{t} {k}' for t, k in lost.items())}): lost on their way to the recorder, a process starved "
                  "of the CPU; the figures are of what it kept (metrics.json bag_lost_messages)", file=sys.stderr)
        print(_summary(out, metrics))
        return metrics
    progress.done()
    metrics = compute_metrics(record)
    from heli_afsmc.bag import node_config_summary
    from heli_afsmc.offline_bag import offline_node_configs

    metrics.update(controller=args.controller, engine=args.engine, wall_time_s=wall, scenario=scenario.to_dict(),
                   node_config=node_config_summary({d["node"]: d for d in offline_node_configs(scenario, args.controller, args.params)}))
    if res.interrupt is not None:
        metrics["interrupted"] = True
    if args.controller == "afsmc":
        metrics["adaptation"] = _adaptation(record, config, scenario, metrics["rise_time_s"])
    _write_json(out / "metrics.json", metrics)
    print(_summary(out, metrics))
    if res.interrupt is not None:
        raise res.interrupt
    return metrics


def _metrics_of_interrupted(out: Path, control_hz: int, stalled: dict | None = None, quiet: bool = False) -> dict | None:
    """metrics.json from the bag of an interrupted (or, with ``stalled``, a stalled) graph flight,
    marked ``interrupted``, its real-time figures over its whole wall time up to now; None if it has
    no flight yet. ``quiet``: no summary line (the caller says what happened)."""
    from heli_afsmc.bag import BagError, load_flight, metrics_from_bag

    end_ns = time.monotonic_ns()
    bag = out / "flight.mcap"
    try:
        record, info = load_flight(bag)
    except BagError:
        return None
    record.duration_s = None  # what was flown, not a flight that stopped early by itself
    metrics = metrics_from_bag(bag, (record, info)) | {"interrupted": True}
    _whole_flight_realtime(out, metrics, control_hz, end_ns, stalled)
    _write_json(out / "metrics.json", metrics)
    if not quiet:
        print(_summary(out, metrics))
    return metrics


def _whole_flight_realtime(out: Path, metrics: dict, control_hz: int, end_ns: int | None = None, stalled: dict | None = None) -> None:
    """``metrics["realtime"]`` over the flight's whole wall time, from the plant's progress board:
    first step to last for a flight that ended by itself, to ``end_ns`` for one that was stopped (a
    stalled or interrupted flight never reads as keeping time); ``stalled`` goes in as ``realtime.stalled``."""
    from heli_afsmc.engines.graph import PROGRESS_FILE
    from heli_common.flightwatch import ProgressBoard, whole_flight_timing

    realtime = metrics.get("realtime")
    path = out / PROGRESS_FILE
    if realtime is None or not path.exists() or path.stat().st_size == 0:
        return
    board = ProgressBoard(path)
    try:
        figures = whole_flight_timing(board.read(), control_hz, end_ns or time.monotonic_ns())
    finally:
        board.close()
    # A finished flight's own figures (the plant's, in the bag) already span its first to its last
    # step; only a flight stopped before its end needs the supervisor's span, up to the stop.
    if figures is not None and not figures["finished"]:
        realtime.update(ticks=figures["ticks"], sim_time_s=figures["sim_time_s"], wall_time_s=figures["wall_time_s"],
                        realtime_factor=figures["realtime_factor"])
    if stalled is not None:
        realtime["stalled"] = stalled


def _adaptation(record, config, scenario, rise_time_s) -> dict:
    from heli_afsmc.analysis.metrics import adaptation_metrics

    return adaptation_metrics(record.t_command, record.f_hat, config.afsmc.theta_max_position, rise_time_s, scenario.wind)


def _offline_adaptation(scenario_dict: dict | None, params) -> dict:
    """AFSMC's f_hat figures from an offline flight of the same scenario: bags do not carry f_hat,
    and the offline engine flies the graph's flight bit for bit (tests/test_graph.py)."""
    from heli_afsmc.analysis.metrics import compute_metrics
    from heli_afsmc.engines.offline import fly_scenario
    from heli_common.scenario import scenario_from_dict
    from heli_controller_node.config import ControllerConfig
    from heli_inverter_node.config import load_lead, load_limits

    config = ControllerConfig.from_file(params)
    scenario = scenario_from_dict(scenario_dict or {}, config.rates)
    record = fly_scenario(scenario, config, "afsmc", limits=load_limits(params), lead=load_lead(params)).record
    return _adaptation(record, config, scenario, compute_metrics(record)["rise_time_s"])


def compare(args) -> dict:
    """Fly every registered law in parallel (one process each, own ROS domain), then report from the bags."""
    import os
    import subprocess

    from heli_afsmc.progress import watch

    _, scenario = _load(args)  # refuse bad input before starting anything (the two flights would each say it)
    _check_engine_options(args)
    _fifo_priority(args)
    from heli_inverter_node.config import load_lead, load_limits

    with _as_cli_error(ValueError):
        load_limits(args.params)
        load_lead(args.params)
    final = _prepare_out(Path(args.out))
    _check_resources(scenario, args.engine, final)
    laws = law_names()
    if args.engine == "offline":
        if args.domain is not None:
            raise CliError("--domain applies to the graph engines (the offline engine uses no ROS domain)")
        domains = [None] * len(laws)
    else:
        domains = _flight_domains(args, len(laws))
        print("compare: " + ", ".join(f"{n} in ROS_DOMAIN_ID {d}" for n, d in zip(laws, domains)), file=sys.stderr, flush=True)
    # Flown and reported in a fresh directory beside OUT, moved into OUT once complete: an
    # interrupted or failed compare leaves OUT as it was.
    import tempfile

    out = Path(tempfile.mkdtemp(prefix=f".{final.resolve().name}.", suffix=".partial", dir=final.resolve().parent))
    procs, files = [], {}
    for name, dom in zip(laws, domains):
        cmd = [sys.executable, "-m", "heli_afsmc.cli", "fly", "--engine", args.engine, "--controller", name, "--for-compare",
               "--out", str(out / name), "--progress-file", str(out / f".{name}.progress")]
        if args.engine == "offline":
            cmd.append("--bag")  # the figures are drawn from bags
        for flag, val in (("--scenario", args.scenario), ("--duration", args.duration), ("--params", args.params), ("--pace", args.pace),
                          ("--executor", args.executor if args.engine == "graph" else None),
                          ("--fifo-priority", args.fifo_priority)):
            if val or (val == 0 and flag == "--fifo-priority"):  # 0 turns it off: passed on
                cmd += [flag, str(val)]
        if dom is not None:
            cmd += ["--domain", str(dom)]
        env = apply_network_defaults(dict(os.environ))
        files[name] = out / f".{name}.progress"
        procs.append(subprocess.Popen(cmd, env=env))
    try:
        watch(files, procs)
    except KeyboardInterrupt:
        print(f"compare: interrupted; {final} is unchanged, what was flown is in {out}", file=sys.stderr)
        raise
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
            p.wait()
    for f in files.values():
        f.unlink(missing_ok=True)
    failed = [n for n, p in zip(laws, procs) if p.returncode != 0]
    if failed:
        raise CliError(f"flight(s) failed: {', '.join(failed)}; {final} is unchanged, what was flown is in {out}")
    metrics = report(out, args.engine, args.params, laws, studies_dir=final)
    moved = _move_into(out, final)
    print(f"moved {', '.join(moved)} into {final}")
    return metrics


def _move_into(work: Path, final: Path) -> list[str]:
    """Every entry of the complete ``work`` directory into ``final``, each replacing the one of its
    name (renames on one file system); ``work`` is removed."""
    import shutil

    old = work.with_suffix(".old")
    old.mkdir()
    names = sorted(p.name for p in work.iterdir())
    try:
        for name in names:
            if (final / name).exists():
                (final / name).rename(old / name)
            (work / name).rename(final / name)
    except OSError as exc:
        raise CliError(f"cannot move the comparison into {final}: {exc.strerror or exc}; it is complete in {work}") from exc
    shutil.rmtree(old, ignore_errors=True)
    work.rmdir()
    for path in final.glob("*/metrics.json"):  # each names its bag: where it is now
        m = json.loads(path.read_text())
        if isinstance(m.get("bag"), str) and m["bag"].startswith(str(work)):
            m["bag"] = str(final / Path(m["bag"]).relative_to(work))
            _write_json(path, m)
    return names


def report(out: Path, engine: str, params: Path | None = None, laws: tuple[str, ...] | None = None,
           studies_dir: Path | None = None) -> dict:
    """comparison.md (and the figures, from the bags) for out/<law> of every law flown (default: every registered law)."""
    from heli_afsmc.bag import load_flight, metrics_from_bag
    from heli_afsmc.report import write_comparison

    metrics, records = {}, {}
    for name in laws or law_names():
        bag, m = out / name / "flight.mcap", json.loads((out / name / "metrics.json").read_text())
        if engine != "offline" or bag.exists():
            loaded = load_flight(bag)
            records[name] = loaded[0]
            if engine != "offline":  # recomputed from the bag, as `heli-afsmc metrics BAG` does
                m = metrics_from_bag(bag, loaded) | {"wall_time_s": m.get("wall_time_s")}
        metrics[name] = m
    afsmc = metrics.get("afsmc")
    adaptation = afsmc and (afsmc.get("adaptation") or _offline_adaptation(afsmc.get("scenario"), params))
    write_comparison(metrics, out, adaptation, studies_dir=studies_dir)
    if records:
        from heli_afsmc.figures import plot_all

        plot_all(records, out)
    print(f"wrote {out / 'comparison.md'}" + (" and figures" if records else " (no bags, no figures)"))
    return metrics


def sweep_cmd(args):
    """A Monte Carlo sweep on Dask: DIR/sweep.parquet, sweep.csv, sweep.md and its figures."""
    from heli_afsmc.progress import TaskProgress
    from heli_afsmc.sweep import SweepError, sweep

    progress = TaskProgress("sweep")
    try:
        with _as_cli_error(SweepError):
            run = sweep(args.spec, args.out, scheduler=args.scheduler, workers=args.workers, resume=args.resume, progress=progress.update)
    finally:
        progress.done()
    print(f"wrote {Path(args.out) / 'sweep.md'}, sweep.parquet, sweep.csv and figures ({len(run.rows)} rows, {run.flown} flown now)")
    return run


def _path(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty string")
    return Path(text)


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (the usage stays behind ``--help``)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _int_at_least(minimum: int, what: str):
    """An argparse type: an integer >= ``minimum``, else one line naming ``what`` it expects."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            n = minimum - 1
        if n < minimum:
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {text!r}")
        return n

    return parse


_positive_int = _int_at_least(1, "positive")
_non_negative_int = _int_at_least(0, "non-negative")


def metrics_cmd(args) -> dict:
    """Recompute metrics.json from a bag alone."""
    from heli_afsmc.bag import BagError, metrics_from_bag

    with _as_cli_error(BagError):
        m = metrics_from_bag(args.bag)
    if args.out:
        _write_json(Path(args.out), m)
    else:
        print(json.dumps(m, indent=2, sort_keys=True))
    return m


def plot_cmd(args) -> list:
    """Draw Figs 6-9 from one or more bags (labelled by the controller each bag records)."""
    from heli_afsmc.bag import BagError, load_flight
    from heli_afsmc.figures import plot_all

    if args.label and len(args.label) != len(args.bags):
        raise CliError(f"--label: give one per bag ({len(args.bags)} bags, {len(args.label)} labels)")
    zoom = None
    if args.zoom:
        try:
            t0, t1 = (float(v) for v in args.zoom.split(":"))
        except ValueError:
            raise CliError(f"--zoom: expected T0:T1 in seconds, got {args.zoom!r}") from None
        if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
            raise CliError(f"--zoom: expected finite T0 < T1, got {args.zoom!r}")
        zoom = (t0, t1)
    if args.tmax is not None and not (math.isfinite(args.tmax) and args.tmax > 0):
        raise CliError(f"--tmax: expected a positive time in seconds, got {args.tmax!r}")
    records, laws = {}, {}
    for i, bag in enumerate(args.bags):
        with _as_cli_error(BagError):
            record, info = load_flight(bag)
        label = args.label[i] if args.label else _bag_label(Path(bag), info)
        while label in records:  # never merge two bags: the second of a name gets its position
            label = f"{label} #{i + 1}"
        records[label] = record
        laws[label] = info.get("controller") or label
    note = duration_note(records, args.tmax)
    if note:
        print(note)
    _prepare_out(Path(args.out))
    paths = plot_all(records, Path(args.out), zoom=zoom, fmt=args.format, tmax=args.tmax, laws=laws)
    for p in paths:
        print(p)
    return paths


def duration_note(records: dict, tmax: float | None = None) -> str | None:
    """A line saying that the bags drawn together differ in duration (each drawn over its own
    length), or None when they agree within one state tick (or ``tmax`` cuts them all to one length)."""
    ends = {label: float(rec.t[-1]) if len(rec.t) else 0.0 for label, rec in records.items()}
    if tmax is not None:
        ends = {label: min(end, tmax) for label, end in ends.items()}
    tick = max((float(rec.t[-1] - rec.t[0]) / (len(rec.t) - 1) for rec in records.values() if len(rec.t) > 1), default=0.0)
    if len(ends) < 2 or max(ends.values()) - min(ends.values()) <= tick + 1e-9:
        return None
    return ("note: the bags differ in duration (" + ", ".join(f"{label} {end:.1f} s" for label, end in ends.items())
            + "); each is drawn over its own length, --tmax cuts them all")


def _bag_label(bag: Path, info: dict) -> str:
    """A bag's line in the figures: its controller and where it lies (``SMC (out/smc)``), or its path for a foreign bag."""
    name = {"smc": "SMC", "afsmc": "AFSMC"}.get(info.get("controller") or "", info.get("controller"))
    where = bag.parent.name if bag.stem == "flight" else bag.stem
    return f"{name} ({where})" if name else str(bag)


def export_cmd(args) -> dict:
    """One table per topic of a bag, CSV or Parquet."""
    from heli_afsmc.bag import BagError, check_bag
    from heli_afsmc.export import export_bag

    try:
        check_bag(args.bag)
        written = export_bag(args.bag, args.out, args.format)
    except BagError as exc:
        raise CliError(str(exc)) from None
    except (OSError, ValueError) as exc:
        raise CliError(f"cannot export {args.bag}: {exc}") from None
    for topic, (path, rows) in written.items():
        print(f"{topic}: {rows} rows -> {path}")
    return {t: str(p) for t, (p, _n) in written.items()}


def recover_cmd(args) -> dict:
    """Rebuild a readable bag from one whose recorder was killed."""
    from heli_afsmc.bag import BagError, check_bag, topic_summary
    from heli_afsmc.recover import recover

    bag = Path(args.bag)
    out = Path(args.out) if args.out else bag.with_name(bag.stem + ".recovered.mcap")
    try:
        check_bag(bag)
        _types, counts = topic_summary(bag)
    except (BagError, ValueError, OSError):
        pass  # damaged: recovered below
    else:
        print(f"{bag} is complete (footer and summary intact, {sum(counts.values())} messages): nothing to recover, nothing written")
        return {"messages": sum(counts.values()), "out": None}
    try:
        rep = recover(bag, out)
    except (OSError, ValueError) as exc:
        raise CliError(f"cannot recover {bag}: {exc}") from exc
    t = "none" if rep.last_log_time_ns is None else f"{rep.last_log_time_ns / 1e9:.3f} s"
    print(f"recovered {rep.messages} messages up to t = {t} into {rep.out}" + (" (the damaged end was dropped)" if rep.truncated else ""))
    return {"messages": rep.messages, "out": str(rep.out)}


def bounds(args) -> dict:
    """Fly every plant of the design class with each controller and check eta >= bound + D.

    The procedure is :mod:`heli_afsmc.analysis.bounds`; ``--design`` runs its fixed-point
    iteration instead and prints the eta each controller's rule gives."""

    from heli_afsmc.analysis.bounds import CHANNELS, DESIGN_MARGIN, DESIGN_STEP, TILT_LIMITED_WARN, design, design_corners, evaluate
    from heli_afsmc.analysis.metrics import HIGHPASS_HZ
    from heli_inverter_node.config import load_lead, load_limits

    _after_the_transient(args, "bounds")
    config, scenario = _load(args)
    with _as_cli_error(ValueError):
        limits, lead = load_limits(args.params), load_lead(args.params)
    corners = design_corners(config.design_uncertainty)
    from heli_controller_node.config import SwitchingGains

    names = [n for n in law_names() if isinstance(config.sections.get(n), SwitchingGains) and args.controller in (None, n)]
    if not names:
        raise CliError(f"bounds: {args.controller} has no switching gains (the procedure sets eta of the sliding-mode laws)")
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if args.verbose else None
    print(f"design class: nominal and {len(corners) - 1} corners at +-{config.design_uncertainty:g} "
          f"({', '.join(c for c in corners if c != 'nominal')}); t >= 15 s of each plant's own flight")
    result: dict = {"scenario": scenario.to_dict(), "corners": corners, "design_margin": DESIGN_MARGIN, "design_step": DESIGN_STEP}
    failed = []
    for name in names:
        if args.design:
            rounds = design(scenario, config, name, corners, limits=limits, progress=say, lead=lead)
            b = rounds[-1]
            result[name] = b.to_dict() | {"design_rounds": [r.eta.round(4).tolist() for r in rounds]}
        else:
            b = evaluate(scenario, config, name, corners, limits=limits, progress=say, lead=lead)
            result[name] = b.to_dict()
        plain, with_clip = b.over_class("plain"), b.over_class("with_clip")
        print(f"\n{name.upper()}, {result[name]['rho']}\n  bound = max LP(-sign(S) (rho - clip)), LP {HIGHPASS_HZ:g} Hz over the whole record, "
              "clip = the tilt limiter's on x, y; beside it the bound with the clip and the plain max |LP r|, "
              f"r = {'f - f_nominal' if name == 'smc' else 'f - f_nominal - f_hat'} alone\n"
              "  channel   bound     D     eta   margin  pass | with clip  pass | plain |LP r| | bound set by")
        for i, ch in enumerate(CHANNELS):
            print(f"  {ch:7s} {b.bound[i]:7.3f} {b.d[i]:5.2f} {b.eta[i]:7.3f} {b.margin[i]:+8.3f}  {'pass' if b.passed[i] else 'FAIL'} |"
                  f" {with_clip[i]:9.3f}  {'pass' if b.eta[i] >= with_clip[i] + b.d[i] else 'FAIL'} | {plain[i]:12.3f} | {b.worst_corner[i]}")
        tilt, at = b.tilt_limited
        if tilt is not None:
            print(f"  desired force on the tilt limit: at most {100 * tilt:.1f} % of the ticks after 15 s ({at})"
                  + (f"; WARNING: above {100 * TILT_LIMITED_WARN:g} %, the position loop rides the tilt limiter at these gains"
                     if tilt > TILT_LIMITED_WARN else ""))
        if args.design:
            print(f"  rounds (eta flown): {result[name]['design_rounds']}")
        failed += [f"{name} {ch}" for ch, ok in zip(CHANNELS, b.passed) if not ok]
    if args.json:
        _write_json(Path(args.json), result)
    if failed and not args.design:
        raise CliError(f"configured eta below bound + D: {', '.join(failed)}")
    return result


def _design_command(args) -> str:
    """The command line that makes ``args``' file, as the file's header states it."""
    parts = ["heli-afsmc design"]
    for flag, value in (("--scenario", args.scenario), ("--params", args.params), ("--controller", args.controller)):
        if value is not None:
            parts.append(f"{flag} {value}")
    if args.no_compensation:
        parts.append("--no-compensation")
    if args.switching != "configured":
        parts.append(f"--switching {args.switching}")
        if args.duration is not None:
            parts.append(f"--duration {args.duration:g}")
        if args.rounds != DESIGN_ROUNDS:
            parts.append(f"--rounds {args.rounds}")
    return " ".join(parts + [f"--out {args.out}"])


DESIGN_ROUNDS = 12
"""``design --switching bound``'s default number of rounds of the bound procedure (bounds.design's)."""


def design_cmd(args) -> dict:
    """Design the sliding laws' loop gains from the scenario's actuators and write them as a parameter file.

    The design is :mod:`heli_afsmc.analysis.loop_design` (no flights); ``--switching bound`` then
    flies the bound procedure (:func:`heli_afsmc.analysis.bounds.design`) at the designed gains for
    the switching gains, and designs again with them."""
    from heli_afsmc.analysis.loop_design import (
        SLIDING_LAWS,
        DesignError,
        controller_values,
        design_loops,
        design_table,
        parameter_file,
    )

    if args.controller is not None and args.controller not in SLIDING_LAWS:
        raise CliError(f"design: {args.controller} has no sliding loop; the design sets {', '.join(SLIDING_LAWS)}")
    if args.switching == "bound":
        _after_the_transient(args, "design --switching bound")
    elif args.duration is not None or args.rounds != DESIGN_ROUNDS:
        raise CliError("--duration and --rounds apply to --switching bound (the configured design flies nothing)")
    config, scenario = _load(args)
    written = (args.controller,) if args.controller else SLIDING_LAWS
    compensation = not args.no_compensation
    with _as_cli_error(DesignError):
        d = design_loops(scenario.actuators, scenario.rates, config, compensation)
    if args.switching == "bound":
        d = _bound_switching(args, scenario, config, d, written, controller_values)
    print(f"{scenario.actuators.profile} actuators, compensation {'on' if compensation else 'off'}, control {scenario.rates.control_hz} Hz; "
          f"every loop of {', '.join(d.laws)}: stable, phase margin >= 45 deg, gain margin >= 2 at every operating point")
    print(design_table(d))
    out = Path(args.out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(parameter_file(d, _design_command(args), written))
        tmp.replace(out)
    except OSError as exc:
        raise CliError(f"cannot write {out}: {exc.strerror or exc}") from exc
    print(f"wrote {out}")
    return {"out": str(out), "separation": d.separation}


def _bound_switching(args, scenario, config, d, written, controller_values):
    """The bound procedure's switching gains for the laws ``written``, flown at the gains of ``d``;
    then the design again with them (the boundary layers follow the new etas, rule 3)."""
    from heli_afsmc.analysis.bounds import design, design_corners
    from heli_afsmc.analysis.loop_design import DesignError, design_loops
    from heli_controller_node.config import ControllerConfig
    from heli_inverter_node.config import load_limits

    values = {k: v for k, v in controller_values(d).items() if not k.startswith("compensation.")}
    with _as_cli_error(ValueError):
        cfg = ControllerConfig.from_file(args.params, overrides=values)
        limits = load_limits(args.params)
    corners = design_corners(cfg.design_uncertainty)
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if args.verbose else None
    etas, rules = {}, {}
    for law in written:
        rounds = design(scenario, cfg, law, corners, max_rounds=args.rounds, limits=limits, progress=say)
        b = rounds[-1]
        lost = [c.name for c in b.corners if c.status != "complete"]
        if lost:
            raise CliError(f"design --switching bound: {law}'s flights did not complete on {len(lost)} of {len(b.corners)} plants "
                           f"({', '.join(lost)}) at the designed gains: no bound; keep --switching configured")
        held = bool(b.passed.all())
        etas[law] = b.eta.tolist()
        rules[law] = (f"the bound procedure's ({len(rounds)} rounds over the +-{cfg.design_uncertainty:g} class, "
                      f"{scenario.duration_s:g} s flights at these gains): eta >= bound + D "
                      + ("on every channel" if held else "NOT on " + ", ".join(ch for ch, ok in zip("x y z phi theta psi".split(), b.passed) if not ok)))
    with _as_cli_error(DesignError):
        return design_loops(scenario.actuators, scenario.rates, config, d.model.compensation, etas=etas, eta_rule=rules)


def up_cmd(args) -> int:
    """Start the whole graph as processes (a launch file), logs prefixed by node name, until the flight ends or Ctrl-C."""
    from heli_afsmc.engines.graph import paced_fifo_priority
    from heli_afsmc.rosjobs import RosJobError, up
    from heli_common.paramspec import DEFAULT_PARAMS_FILE
    from heli_common.scenario import scenario_to_parameters
    from heli_common.scheduling import DEFAULT_FIFO_PRIORITY

    config, scenario = _load(args)
    controller = _controller(args, config)
    if scenario.suite is not None:
        raise CliError(f"scenario key 'sensors.suite': up starts no estimator yet for {scenario.suite.name}; "
                       "fly it with `fly --engine processes` (or graph, offline)")
    _use_domain(args)
    sim = scenario_to_parameters(scenario) | {"pace": float(args.pace)}
    overrides = {"heli_sim_node": sim, "trajectory_node": {"scenario.trajectory": scenario.trajectory},
                 "heli_controller_node": {"controller": controller}}
    record = None
    if args.record:
        if Path(args.record).is_dir():  # the recorder would fail only once every node is starting
            raise CliError(f"--record: {args.record} is a directory; give the bag's file name (e.g. {Path(args.record) / 'flight.mcap'})")
        record = _prepare_out(Path(args.record).parent) / Path(args.record).name
        overrides["heli_bag_recorder"] = {"output": str(record), "end_s": float(scenario.duration_s)}
        sim |= {"min_state_subscribers": 2, "wait_for_recorder": True}
    with _as_cli_error(RosJobError):
        code = up(Path(args.params) if args.params else DEFAULT_PARAMS_FILE, overrides, record,
                  fifo_priority=paced_fifo_priority(DEFAULT_FIFO_PRIORITY, args.pace))
    if code == 130:
        raise KeyboardInterrupt
    if code:
        raise CliError(f"heli_sim_node ended with status {code} (its log lines above say why)")
    return code


def param_cmd(args) -> list:
    from heli_afsmc.rosjobs import RosJobError, param

    if args.action in ("get", "set") and not args.name:
        raise CliError(f"param {args.action} needs NODE and NAME")
    if args.action == "set" and args.value is None:
        raise CliError("param set needs NODE NAME VALUE")
    if args.action == "load" and not args.name:
        raise CliError("param load needs NODE FILE (a parameter file, e.g. one `param dump NODE FILE` wrote)")
    if args.action in ("list", "dump") and args.value is not None:
        raise CliError(f"param {args.action} takes NODE" + (" [FILE]" if args.action == "dump" else ""))
    if args.action == "dump":  # `param dump NODE FILE`: the file is the second word
        args.name, args.value = None, args.name
    with _as_cli_error(RosJobError):
        lines = param(args.action, args.node, args.name, args.value, args.timeout)
    print("\n".join(lines))
    return lines


def bag_cmd(args):
    """``bag info|echo|hz|play``: :mod:`heli_afsmc.bagtools`."""
    from heli_afsmc import bagtools
    from heli_afsmc.bag import BagError

    if args.action in ("echo", "hz") and not args.topic:
        raise CliError(f"bag {args.action} needs BAG TOPIC")
    if args.action in ("info", "play") and args.topic:
        raise CliError(f"bag {args.action} takes BAG only" + (" (choose topics with --topics)" if args.action == "play" else ""))
    if args.action != "play" and (args.topics or args.live is not None or args.rate != 1.0):
        raise CliError("--rate, --topics and --live apply to bag play")
    if args.action != "echo" and args.limit is not None:
        raise CliError("--limit applies to bag echo")
    with _as_cli_error(BagError, ValueError, OSError):
        if args.action == "info":
            lines = bagtools.info(args.bag)
            print("\n".join(lines))
            return lines
        if args.action == "hz":
            line = bagtools.hz(args.bag, args.topic)
            print(line)
            return line
        if args.action == "echo":
            for doc in bagtools.echo(args.bag, args.topic, args.limit):
                print(doc)
            return None
        if args.live is not None and not 0 <= args.live <= 65535:
            raise CliError(f"--live: port {args.live} is not in 0..65535")
        n = bagtools.play(args.bag, args.rate, args.topics, args.live, say=lambda line: print(line, file=sys.stderr, flush=True))
    print(f"played {n} messages")
    return n


def setpoint_cmd(args) -> str:
    from heli_afsmc.rosjobs import RosJobError, setpoint

    with _as_cli_error(RosJobError):
        line = setpoint((args.x, args.y, args.z), args.yaw, args.timeout)
    print(line)
    return line


def graph_cmd(args) -> list:
    from heli_afsmc.rosjobs import RosJobError, graph

    with _as_cli_error(RosJobError):
        lines = graph(args.settle, args.wait)
    print("\n".join(lines))
    return lines


def _after_the_transient(args, what: str) -> None:
    """Refuse a ``--duration`` that leaves nothing to measure: ``what`` reports figures after 15 s."""
    from heli_afsmc.analysis.metrics import AFTER_S

    if args.duration is not None and args.duration < AFTER_S + 1.0:
        raise CliError(f"--duration: {what} measures after t = {AFTER_S:g} s; give at least {AFTER_S + 1.0:g} s")


FRONT_OPTIONS = ("scenario", "plants", "scales", "workers", "scheduler", "seed", "resume")
ACTUATOR_OPTIONS = ("plants", "workers", "scheduler", "seed")
"""The front's options that study actuators takes too (its ensemble, on the same Dask machinery)."""


def study_cmd(args) -> dict:
    """Fly a study (offline) into OUT: ``actuators`` (its figures, actuators.md, actuators.json),
    ``robustness`` (robustness.md: turbulence and sensor noise) or ``front`` (front.parquet,
    front.md, fig12_front.png); compare's comparison.md includes them (the front's verdict first)."""
    _after_the_transient(args, f"the {args.study} study")
    if args.study == "front":
        return _front_cmd(args)
    takes = ACTUATOR_OPTIONS if args.study == "actuators" else ()
    given = [o for o in FRONT_OPTIONS if o not in takes and getattr(args, o) not in (None, False)]
    if given:
        raise CliError(f"--{given[0]} applies to study front" + (" and study actuators" if given[0] in ACTUATOR_OPTIONS else ""))
    if args.study == "robustness":
        from heli_afsmc.robustness_report import write_robustness

        _prepare_out(Path(args.out))
        path = write_robustness(Path(args.out), soak=args.soak, duration_s=args.duration)
        print(f"wrote {path}")
        return {"robustness": str(path)}
    from heli_afsmc.study import DEFAULT_PLANTS, ROWS_PARQUET, run_actuator_study

    if args.soak:
        raise CliError("--soak applies to study robustness")
    for flag, path in (("--params", args.params), ("--smooth-params", args.smooth_params)):
        if path is not None and not Path(path).is_file():
            raise CliError(f"{flag}: no such file {path}")
    with _as_cli_error(ValueError, OSError):  # FrontError, SweepError: ValueErrors
        summary = run_actuator_study(Path(args.out), args.params, args.smooth_params, args.duration, plants=args.plants or DEFAULT_PLANTS,
                                     workers=args.workers, scheduler=args.scheduler, seed=args.seed)
    ens = summary["ensemble"]
    print(f"wrote {Path(args.out) / 'actuators.md'}, actuators.json, {ROWS_PARQUET}, fig10_actuator_lag.png and fig11_control_servo.png "
          f"({ens['flights']} flights, {ens['wall_s']:g} s on {ens['workers']} worker(s))")
    return summary


def _front_cmd(args) -> dict:
    from heli_afsmc.front import DEFAULT_PLANTS, DEFAULT_SCALES, FIGURE, FRONT_PARQUET, FrontError, front
    from heli_afsmc.progress import TaskProgress
    from heli_afsmc.report import FRONT_MD
    from heli_afsmc.sweep import SweepError

    if args.smooth_params is not None or args.soak:
        raise CliError(f"--{'smooth-params' if args.smooth_params is not None else 'soak'} does not apply to study front "
                       "(give the smooth laws' file as --params)")
    for flag, path in (("--params", args.params), ("--scenario", args.scenario)):
        if path is not None and not Path(path).is_file():
            raise CliError(f"{flag}: no such file {path}")
    out = _prepare_out(Path(args.out))
    progress = TaskProgress("front")
    try:
        with _as_cli_error(FrontError, SweepError):
            run = front(out, scheduler=args.scheduler, workers=args.workers, plants=args.plants or DEFAULT_PLANTS,
                        scales=args.scales or DEFAULT_SCALES, params=args.params, scenario=args.scenario, duration_s=args.duration,
                        seed=args.seed, resume=args.resume, progress=progress.update)
    finally:
        progress.done()
    print(f"wrote {out / FRONT_MD}, {FRONT_PARQUET} and {FIGURE} ({len(run.rows)} flights, {run.flown} flown now, "
          f"{run.wall_s:.1f} s on {run.workers} worker(s))")
    return {"front": str(out / FRONT_MD), "flights": len(run.rows), "wall_s": run.wall_s}


def _scale(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"expected a positive finite factor, got {text!r}")
    return x


def build_parser() -> argparse.ArgumentParser:
    laws = law_names()  # every registered law, entry points included
    parser = _Parser(prog="heli-afsmc", description=__doc__.split("\n\n")[0])
    parser.add_argument("--version", action=_Version, nargs=0, help="show the version (and the git commit of a checkout) and exit")
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p):
        p.add_argument("--scenario", type=_path, default=None, help="scenario YAML (default: the paper's)")
        p.add_argument("--duration", type=float, default=None, help="flight length, s (overrides the scenario)")
        p.add_argument("--params", type=_path, default=None, help="parameter file (default: config/heli_afsmc.yaml)")

    def graph_engine(p):
        p.add_argument("--domain", default=None, metavar="ID|free",
                       help="graph engines: the ROS domain to fly in, checked empty first (default ROS_DOMAIN_ID); free: the first free one")
        p.add_argument("--pace", type=float, default=0.0, help="wall-clock pacing factor (graph engines; 1 = real time; 0 = lockstep)")
        p.add_argument("--executor", choices=EXECUTORS, default=None,
                       help="in-process graph executor: EventsExecutor (default) or SingleThreadedExecutor")
        p.add_argument("--fifo-priority", type=int, default=None, metavar="N",
                       help="paced graph flights: SCHED_FIFO priority of the tick's nodes (default 10; 0: the default scheduler)")

    p = sub.add_parser("fly", help="fly one flight and write OUT/metrics.json")
    p.add_argument("--engine", choices=ENGINES, default="offline")
    p.add_argument("--controller", choices=laws, default=None,
                   help="the control law (default: the --params file's, else afsmc; one naming another than the file is refused)")
    p.add_argument("--out", type=_path, required=True)
    graph_engine(p)
    p.add_argument("--progress-file", type=_path, default=None, help=argparse.SUPPRESS)
    p.add_argument("--for-compare", action="store_true", help=argparse.SUPPRESS)  # compare's flights: --controller over the file
    p.add_argument("--live", type=int, nargs="?", const=LIVE_PORT, default=None, metavar="PORT",
                   help=f"graph engines: serve the flight to Foxglove at ws://127.0.0.1:PORT (default {LIVE_PORT})")
    p.add_argument("--bag", action="store_true",
                   help="offline engine: also write OUT/flight.mcap, the graph's topics at the control rate (for metrics, plot, export)")
    common(p)
    p.set_defaults(func=fly)

    p = sub.add_parser("compare", help="fly SMC and AFSMC, write OUT/comparison.md, figures, bags and metrics")
    p.add_argument("--engine", choices=ENGINES, default="graph")
    graph_engine(p)
    p.add_argument("--out", type=_path, required=True)
    common(p)
    p.set_defaults(func=compare)

    p = sub.add_parser("sweep", help="a Monte Carlo study on Dask: every sample of SPEC flown by every controller")
    p.add_argument("spec", type=_path, help="sweep SPEC (YAML; see config/sweeps/robustness.yaml)")
    p.add_argument("--out", type=_path, required=True)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, help="an existing Dask scheduler, tcp://HOST:PORT (default: an embedded LocalCluster)")
    where.add_argument("--workers", type=_positive_int, default=None, help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--resume", action="store_true", help="keep the rows OUT already has for this SPEC, fly the rest")
    p.set_defaults(func=sweep_cmd)

    p = sub.add_parser("metrics", help="recompute metrics.json from a recorded bag")
    p.add_argument("bag", type=_path)
    p.add_argument("--out", type=_path, default=None, help="write here instead of printing")
    p.set_defaults(func=metrics_cmd)

    p = sub.add_parser("plot", help="draw the paper-style figures from bags, one line per bag")
    p.add_argument("bags", type=_path, nargs="+")
    p.add_argument("--out", type=_path, required=True)
    p.add_argument("--label", action="append", default=None, help="a bag's label in the figures (once per bag, in order)")
    p.add_argument("--format", choices=("png", "pdf", "svg"), default="png")
    p.add_argument("--tmax", type=float, default=None, help="draw up to this time, s")
    p.add_argument("--zoom", default=None, help="Fig. 9's zoom window T0:T1, s (default 60:61, or the last second of a shorter flight)")
    p.set_defaults(func=plot_cmd)

    p = sub.add_parser("export", help="write one table per topic of a bag (CSV or Parquet; t = header stamp in s)")
    p.add_argument("bag", type=_path)
    p.add_argument("--format", choices=("csv", "parquet"), default="parquet")
    p.add_argument("--out", type=_path, required=True, help="directory for the tables (TOPIC.csv / TOPIC.parquet)")
    p.set_defaults(func=export_cmd)

    p = sub.add_parser("recover", help="rebuild a readable bag from one whose recorder was killed")
    p.add_argument("bag", type=_path)
    p.add_argument("--out", type=_path, default=None, help="default: BAG.recovered.mcap beside it")
    p.set_defaults(func=recover_cmd)

    p = sub.add_parser("up", help="start the whole graph as processes (the launch file), logs prefixed by node name, until Ctrl-C")
    p.add_argument("--pace", type=float, default=0.0, help="wall-clock pacing factor (1 = real time; 0 = lockstep)")
    p.add_argument("--record", type=_path, default=None, help="also start heli_bag_recorder, writing this bag")
    p.add_argument("--controller", choices=laws, default=None,
                   help="the control law (default: the --params file's, else afsmc; one naming another than the file is refused)")
    p.add_argument("--domain", default=None, metavar="ID|free",
                   help="the ROS domain to start the graph in, checked empty first (default ROS_DOMAIN_ID); free: the first free one")
    common(p)
    p.set_defaults(func=up_cmd)

    p = sub.add_parser("param", help="a running node's parameters: get, set, describe, list, dump (a params file), load one (ros2 param)")
    p.add_argument("action", choices=("get", "set", "describe", "list", "dump", "load"))
    p.add_argument("node", help="the node's name, with or without the leading / (as `graph` prints it)")
    p.add_argument("name", nargs="?", default=None, help="the parameter (get, set, describe), or the file (dump: written, else printed; load: read)")
    p.add_argument("value", nargs="?", default=None, help="for set: a YAML value, e.g. 0.5 or '[1.0, 2.0, 3.0]'")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the node's parameter services (discovery)")
    p.set_defaults(func=param_cmd)

    p = sub.add_parser("setpoint", help="send a running graph's trajectory_node a point to move to (/heli/setpoint)")
    for axis in "xyz":
        p.add_argument(axis, type=float, help=f"{axis}, m (world frame, z up)")
    p.add_argument("--yaw", type=float, default=0.0, help="yaw, rad (default 0)")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for trajectory_node")
    p.set_defaults(func=setpoint_cmd)
    p = sub.add_parser("bag", help="a recorded bag: info (topics, counts, rates, duration), echo TOPIC (YAML), hz TOPIC, play (ros2 bag)")
    p.add_argument("action", choices=("info", "echo", "hz", "play"))
    p.add_argument("bag", type=_path)
    p.add_argument("topic", nargs="?", default=None, help="echo, hz: the topic")
    p.add_argument("--limit", type=_positive_int, default=None, help="echo: at most this many messages")
    p.add_argument("--rate", type=float, default=1.0, help="play: times real time of the log times (0: as fast as possible)")
    p.add_argument("--topics", nargs="+", default=None, help="play: only these topics (default: every one)")
    p.add_argument("--live", type=int, nargs="?", const=LIVE_PORT, default=None, metavar="PORT",
                   help=f"play: to a Foxglove live view at ws://127.0.0.1:PORT (default {LIVE_PORT}) instead of the ROS graph")
    p.set_defaults(func=bag_cmd)

    p = sub.add_parser("graph", help="list the running graph's nodes, topics, types, publishers and subscribers (ros2 node/topic list)")
    p.add_argument("--settle", type=float, default=2.0, help="list once the discovered nodes and endpoints stayed the same this long (s)")
    p.add_argument("--wait", type=float, default=10.0, help="list at the latest after this long (s), with what was discovered")
    p.set_defaults(func=graph_cmd)

    p = sub.add_parser("study", help="offline studies: actuators (servo lags, the servo profile), robustness (turbulence, sensor "
                       "noise), front (each controller at several switching-gain scales over an ensemble of plants)")
    p.add_argument("study", choices=("actuators", "robustness", "front"))
    p.add_argument("--out", type=_path, required=True)
    p.add_argument("--duration", type=float, default=None, help="flight length, s (default: the paper's 120 s)")
    p.add_argument("--params", type=_path, default=None, help="parameter file of the sign(S) laws (default: config/heli_afsmc.yaml)")
    p.add_argument("--smooth-params", type=_path, default=None, help="parameter file of the smooth laws (default: config/servo.yaml)")
    p.add_argument("--soak", action="store_true", help="robustness: also the 30-minute soak flight's adaptation under noise (about 4 min)")
    p.add_argument("--scenario", type=_path, default=None, help="front: the base scenario (default: the paper's); plants and starts are drawn")
    p.add_argument("--plants", type=_positive_int, default=None, help="front, actuators: plants of the ensemble (default 50; actuators: 8 per row)")
    p.add_argument("--scales", type=_scale, nargs="+", default=None, metavar="S",
                   help="front: factors on the switching gains (default: 9 on a log grid from 1/32 to 8)")
    p.add_argument("--seed", type=_non_negative_int, default=None, help="front, actuators: the ensemble's seed (default: config/sweeps/robustness.yaml's)")
    p.add_argument("--resume", action="store_true", help="front: keep the flights OUT already has for this front, fly the rest")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, help="front, actuators: an existing Dask scheduler, tcp://HOST:PORT (default: an embedded LocalCluster)")
    where.add_argument("--workers", type=_positive_int, default=None, help="front, actuators: LocalCluster worker processes (default: one per core)")
    p.set_defaults(func=study_cmd)

    p = sub.add_parser("design", help="the sliding laws' loop gains from the scenario's actuators (margins, separation) as a parameter file")
    p.add_argument("--controller", choices=laws, default=None,
                   help="write only this law's section (default: every sliding law; the shared gains keep every law's margins)")
    p.add_argument("--out", type=_path, required=True, help="the parameter file to write (ROS params YAML)")
    p.add_argument("--no-compensation", action="store_true",
                   help="design for the actuators as they are (default: with the compensation: the controller's predictor and "
                   "rate-damping term, the inverter's lead)")
    p.add_argument("--switching", choices=("configured", "bound"), default="configured",
                   help="switching gains: the --params file's (default) or the bound procedure's, flown at the designed gains (slow)")
    p.add_argument("--rounds", type=_positive_int, default=DESIGN_ROUNDS, help="--switching bound: at most this many rounds of the bound procedure")
    p.add_argument("--verbose", action="store_true", help="--switching bound: print each flight's bound to stderr")
    common(p)
    p.set_defaults(func=design_cmd)

    p = sub.add_parser("bounds", help="check each switching gain against its mismatch bound over the design class")
    p.add_argument("--json", type=_path, default=None, help="write bound, D, eta, margin and pass per controller and channel here")
    p.add_argument("--controller", choices=laws, default=None, help="only this law (default: every law with switching gains)")
    p.add_argument("--design", action="store_true", help="run the fixed-point design of eta instead of checking the configured one")
    p.add_argument("--verbose", action="store_true", help="print each flight's bound to stderr")
    common(p)
    p.set_defaults(func=bounds)
    return parser


class _Version(argparse.Action):
    """``--version``, looked up only when asked for (it may run git)."""

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog} {_version()}")  # on stdout, as `ros2 --version` and argparse's own version action
        parser.exit(0)


def _version() -> str:
    """The installed package's version, and the commit of the source tree it runs from when that is a git checkout."""
    import subprocess
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = version("heli-afsmc")
    except PackageNotFoundError:
        v = "(not installed)"
    try:
        commit = subprocess.run(["git", "-C", str(Path(__file__).resolve().parent), "describe", "--always", "--dirty"],
                                capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return v + (f" (git {commit})" if commit else "")


def _on_sigterm(signum, frame) -> None:
    stopping.stop(signal.SIGTERM)


def _on_sigint(signum, frame) -> None:
    stopping.stop(signal.SIGINT)


def main(argv: list[str] | None = None) -> int:
    apply_network_defaults()
    args = build_parser().parse_args(argv)
    if getattr(args, "duration", None) is not None and not args.duration > 0:
        print("heli-afsmc: error: --duration must be positive", file=sys.stderr)
        return 2
    stopping.signalled.clear()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if threading.current_thread() is threading.main_thread() else None
    previous_int = None
    if previous is not None and signal.getsignal(signal.SIGINT) in (signal.SIG_IGN, signal.default_int_handler):
        # A shell starts a background job (`heli-afsmc up &` in a script) with SIGINT ignored:
        # SIGINT stops a flight there as it does in the foreground, and as SIGTERM does.
        previous_int = signal.signal(signal.SIGINT, _on_sigint)
    try:
        args.func(args)
    except CliError as exc:
        print(f"heli-afsmc: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader of our output went away (`| head`): nothing more to say
        sys.stdout = None
        return 0
    except Terminated:
        print("heli-afsmc: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("heli-afsmc: interrupted", file=sys.stderr)
        return 130
    except Exception:
        if not stopping.signalled:
            raise
        # The signal arrived inside a library's import or set-up, which re-raised it as an error of its
        # own (rclpy's import: an ImportError with its troubleshooting text): a stop all the same.
        terminated = stopping.signalled[-1] == signal.SIGTERM
        print("heli-afsmc: terminated" if terminated else "heli-afsmc: interrupted", file=sys.stderr)
        return 143 if terminated else 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if previous_int is not None:
            signal.signal(signal.SIGINT, previous_int)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
