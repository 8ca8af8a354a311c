"""``heli-afsmc``: fly, compare, inspect and plot flights.

Sub-commands: ``fly`` (one flight, any engine), ``bounds`` (the model-mismatch bounds behind the
switching gains). Run ``heli-afsmc COMMAND --help`` for each one's options.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from heli_common.rosenv import apply_network_defaults

ENGINES = ("offline", "graph", "processes")


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def _write_json(path: Path, data: dict) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
        tmp.replace(path)
    except OSError as exc:
        raise CliError(f"cannot write {path}: {exc.strerror or exc}") from exc


def _load(args):
    from heli_common.scenario import ScenarioError, load_scenario
    from heli_controller_node.config import ControllerConfig

    try:
        config = ControllerConfig.from_file(args.params)
        scenario = load_scenario(args.scenario, config.rates).with_duration(args.duration)
    except (ScenarioError, ValueError) as exc:
        raise CliError(str(exc)) from exc
    return config, scenario


def _progress(label: str, duration: float):
    from heli_afsmc.progress import Progress

    return Progress(label, duration)


def fly(args) -> dict:
    """Fly one scenario and write ``OUT/metrics.json`` (and, for graph engines, the bag)."""
    from heli_common.metrics import compute_metrics

    config, scenario = _load(args)
    out = Path(args.out)
    progress = _progress(f"{args.controller}/{args.engine}", scenario.duration_s)
    if args.engine == "offline":
        from heli_afsmc.engines.offline import fly_offline

        if args.pace:
            raise CliError("--pace applies to the graph engines only")
        res = fly_offline(scenario, config, args.controller, progress=progress.update)
        record, wall = res.record, res.wall_time_s
        extra: dict = {}
    else:
        from heli_afsmc.engines.graph import fly_graph

        try:
            res = fly_graph(scenario, args.controller, out, params_file=args.params, pace=args.pace,
                            processes=args.engine == "processes", progress=progress.update)
        except (RuntimeError, OSError) as exc:
            raise CliError(str(exc)) from exc
        record, wall = res.record, res.wall_time_s
        extra = {"bag": str(res.bag_path)}
    progress.done()
    metrics = compute_metrics(record)
    metrics.update(controller=args.controller, engine=args.engine, wall_time_s=wall,
                   scenario=scenario.to_dict(), **extra)
    _write_json(out / "metrics.json", metrics)
    return metrics


def bounds(args) -> dict:
    """Fly the paper's scenario with both controllers and print the mismatch bounds."""
    import numpy as np
    from scipy.ndimage import uniform_filter1d

    from heli_afsmc.engines.offline import fly_offline
    from heli_controller_node.bounds import CHANNELS, model_mismatch, uncertainty_corners

    config, scenario = _load(args)
    window = int(round(0.2 * scenario.rates.control_hz))
    result: dict = {}
    for name in ("smc", "afsmc"):
        rec = fly_offline(scenario, config, name).record
        states = rec.states[:-1:scenario.rates.substeps]
        after = rec.t_command >= 15.0
        for corner, plant in uncertainty_corners(config.design_uncertainty).items():
            mm = model_mismatch(states, rec.actuators, plant)
            low = uniform_filter1d(mm, window, axis=0)[after]
            res = uniform_filter1d(mm - rec.f_hat, window, axis=0)[after]
            result[f"{name}/{corner}"] = {
                "B": dict(zip(CHANNELS, np.abs(low).max(axis=0).round(3).tolist())),
                "eps_N": dict(zip(CHANNELS, np.abs(res).max(axis=0).round(3).tolist())),
            }
    print(json.dumps(result, indent=2))
    return result


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="heli-afsmc", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p):
        p.add_argument("--scenario", type=Path, default=None, help="scenario YAML (default: the paper's)")
        p.add_argument("--duration", type=float, default=None, help="flight length, s (overrides the scenario)")
        p.add_argument("--params", type=Path, default=None, help="parameter file (default: config/heli_afsmc.yaml)")

    p = sub.add_parser("fly", help="fly one flight and write OUT/metrics.json")
    p.add_argument("--engine", choices=ENGINES, default="offline")
    p.add_argument("--controller", choices=("afsmc", "smc"), default="afsmc")
    p.add_argument("--pace", type=float, default=0.0, help="wall-clock pacing factor (1 = real time; 0 = lockstep)")
    p.add_argument("--out", type=Path, required=True)
    common(p)
    p.set_defaults(func=fly)

    p = sub.add_parser("bounds", help="print the model-mismatch bounds behind the switching gains")
    common(p)
    p.set_defaults(func=bounds)
    return parser


def main(argv: list[str] | None = None) -> int:
    apply_network_defaults()
    args = build_parser().parse_args(argv)
    if getattr(args, "duration", None) is not None and not args.duration > 0:
        print("heli-afsmc: error: --duration must be positive", file=sys.stderr)
        return 2
    try:
        args.func(args)
    except CliError as exc:
        print(f"heli-afsmc: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("heli-afsmc: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
