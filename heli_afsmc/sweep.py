"""Monte Carlo sweeps: many sampled scenarios, each flown by every listed controller, on Dask.

A SPEC (YAML) gives the sample count, the seed, a base scenario, a distribution per dimension
and the controllers::

    samples: 200
    seed: 2026
    scenario: {wind: paper}            # the base scenario (a mapping, or a scenario file's path)
    dimensions:                        # dotted key paths into the scenario, list items by index
      plant_scale.m: {uniform: [0.8, 1.2]}
      initial_position.0: {uniform: [-3.5, 3.5]}
      initial_yaw: {normal: [0.0, 0.2], clip: [-0.5, 0.5]}
      wind: {choice: [paper, none]}
      duration_s: {grid: [60.0, 120.0]}
    controllers:                       # every sample is flown by each (a paired comparison)
      - {name: smc}
      - {name: afsmc, label: afsmc_stiff, params: my.yaml, overrides: {afsmc.gain_position: 90.0}}
    seed_keys: []                      # scenario key paths that take each sample's integer seed
    success: {max_error_after_15s_m: 1.0}   # optional bounds a successful flight meets

A sample is exactly a scenario: its dictionary is the base with the sampled values set at their
key paths, built and validated by :func:`heli_common.scenario.scenario_from_dict`, so any key a
scenario file accepts can be swept. Every sample's scenario is validated before anything flies.

Determinism: dimension ``path`` of sample ``i`` draws from
``np.random.default_rng([seed, i, crc32(path)])`` (a stream per sample and dimension, so adding a
dimension leaves the others' values as they were), the sample's integer seed is
``SeedSequence([seed, i]).generate_state(1)[0]``, and grid dimensions cycle through their
Cartesian product (sample ``i`` takes cell ``i mod G``, the last dimension fastest; ``samples``
must be a multiple of G). Rows are therefore the same whatever the number of workers and the
order in which flights complete; only ``wall_time_s`` differs between runs.

Engine: a ``distributed.Client`` on an embedded ``LocalCluster`` (processes, one thread each,
127.0.0.1, no dashboard) or on an existing scheduler. A worker plugin warms the compiled kernels
on every worker (also on one that joins or restarts later) before it flies. One task per batch
of (sample, controller) flights (:func:`batches`: guided sizes, large first and single flights
last, so that a worker's share of Dask's overhead stays small and no worker idles long at the
end); results stream back with ``as_completed`` and each row is appended to
``DIR/rows.jsonl`` as it arrives (the journal ``--resume`` reads); at the end the rows, sorted by
sample and controller, go to ``DIR/sweep.parquet`` and ``DIR/sweep.csv``, and the report to
``DIR/sweep.md`` with its figures.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import logging
import math
import os
import subprocess
import time
import traceback
import uuid
import zlib
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from copy import deepcopy
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from heli_common.files import read_yaml
from heli_common.imperfections import SEED_MAX, finite_float
from heli_common.scenario import Scenario, ScenarioError, scenario_from_dict

DISTRIBUTIONS = ("uniform", "normal", "choice", "grid")
SPEC_KEYS = ("samples", "seed", "scenario", "dimensions", "controllers", "seed_keys", "success")
CONTROLLER_KEYS = ("name", "label", "params", "overrides")
JOURNAL = "rows.jsonl"
META = "sweep.json"
PLUGIN_NAME = "heli-afsmc-warm-kernels"
ENGINE_ERROR = "engine"
"""``error_source`` of a row whose flight never returned (e.g. its worker died more often than Dask allows)."""


class SweepError(ValueError):
    """A sweep cannot run as asked: one line for the user."""


class SpecError(SweepError):
    """A SPEC is invalid; the message names the key."""


# -- the SPEC ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Dimension:
    """One swept scenario key and its distribution.

    ``values``: ``(low, high)`` for uniform, ``(mean, std)`` for normal, the candidates for
    choice and grid. ``clip``: optional ``(low, high)`` applied to a uniform or normal draw.
    """

    path: str
    kind: str
    values: tuple
    clip: tuple[float, float] | None = None

    def draw(self, rng: np.random.Generator) -> Any:
        """One value of a random dimension (not grid) from ``rng``."""
        if self.kind == "uniform":
            x = float(rng.uniform(*self.values))
        elif self.kind == "normal":
            x = float(rng.normal(*self.values))
        else:  # choice
            return deepcopy(self.values[int(rng.integers(len(self.values)))])
        if self.clip is not None:
            x = min(max(x, self.clip[0]), self.clip[1])
        return x


@dataclass(frozen=True)
class ControllerEntry:
    """A controller to fly: a law (``name``), its configuration, and the label its rows carry."""

    label: str
    name: str
    config: Any  # heli_controller_node.config.ControllerConfig
    limits: Any  # heli_inverter_node.inverter.ActuatorLimits
    lead: Any = None  # heli_inverter_node.lead.LeadConfig


@dataclass(frozen=True)
class SweepSpec:
    samples: int
    seed: int
    base: Mapping[str, Any]
    dimensions: tuple[Dimension, ...]
    controllers: tuple[ControllerEntry, ...]
    seed_keys: tuple[str, ...]
    success: Mapping[str, float]
    digest: str  # sha256 of the SPEC's data and the parameter files' contents
    source: str = "<spec>"

    @property
    def grid_cells(self) -> int:
        return math.prod(len(d.values) for d in self.dimensions if d.kind == "grid")


def _finite(key: str, v: Any) -> float:
    x = finite_float(v)
    if x is None:
        raise SpecError(f"SPEC key {key!r}: expected a finite number, got {v!r}")
    return x


def _pair(key: str, v: Any) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise SpecError(f"SPEC key {key!r}: expected [a, b], got {v!r}")
    return _finite(key, v[0]), _finite(key, v[1])


def _dimension(path: Any, d: Any) -> Dimension:
    key = f"dimensions.{path}"
    if not isinstance(path, str) or not path or any(not p for p in path.split(".")):
        raise SpecError(f"SPEC key 'dimensions': a dimension must be a dotted scenario key path, got {path!r}")
    if not isinstance(d, Mapping):
        raise SpecError(f"SPEC key {key!r}: expected a distribution, one of {', '.join(DISTRIBUTIONS)} (e.g. {{uniform: [0.8, 1.2]}}), got {d!r}")
    kinds = [k for k in d if k in DISTRIBUTIONS]
    extra = sorted(set(d) - set(DISTRIBUTIONS) - {"clip"})
    if len(kinds) != 1 or extra:
        raise SpecError(f"SPEC key {key!r}: expected exactly one of {', '.join(DISTRIBUTIONS)} (and optional clip), got {sorted(d)}")
    kind = kinds[0]
    raw = d[kind]
    clip = None
    if "clip" in d:
        if kind not in ("uniform", "normal"):
            raise SpecError(f"SPEC key '{key}.clip': applies to uniform and normal only")
        clip = _pair(f"{key}.clip", d["clip"])
        if clip[0] > clip[1]:
            raise SpecError(f"SPEC key '{key}.clip': low > high")
    if kind == "uniform":
        lo, hi = _pair(f"{key}.uniform", raw)
        if not lo < hi or not math.isfinite(hi - lo):  # the draw scales by hi - lo
            raise SpecError(f"SPEC key '{key}.uniform': expected [low, high] with low < high and a finite width, got {raw!r}")
        return Dimension(path, kind, (lo, hi), clip)
    if kind == "normal":
        mean, std = _pair(f"{key}.normal", raw)
        if std < 0:
            raise SpecError(f"SPEC key '{key}.normal': expected [mean, std] with std >= 0, got {raw!r}")
        return Dimension(path, kind, (mean, std), clip)
    if not isinstance(raw, (list, tuple)) or not raw:
        raise SpecError(f"SPEC key '{key}.{kind}': expected a non-empty list of values, got {raw!r}")
    return Dimension(path, kind, tuple(raw))


def _controllers(raw: Any, where: Path) -> tuple[tuple[ControllerEntry, ...], list]:
    from heli_controller_node import law_names
    from heli_controller_node.config import ControllerConfig
    from heli_inverter_node.config import load_lead, load_limits

    laws = law_names()

    if not isinstance(raw, list) or not raw:
        raise SpecError("SPEC key 'controllers': expected a non-empty list, e.g. [{name: smc}, {name: afsmc}]")
    entries, fingerprint, labels = [], [], set()
    for i, c in enumerate(raw):
        key = f"controllers[{i}]"
        if isinstance(c, str):
            c = {"name": c}
        if not isinstance(c, Mapping):
            raise SpecError(f"SPEC key {key!r}: expected {{name: smc|afsmc, label, params, overrides}}, got {c!r}")
        bad = sorted(set(c) - set(CONTROLLER_KEYS))
        if bad:
            raise SpecError(f"SPEC key '{key}.{bad[0]}': unknown; known: {', '.join(CONTROLLER_KEYS)}")
        name = c.get("name")
        if name not in laws:
            raise SpecError(f"SPEC key '{key}.name': expected one of {', '.join(laws)}, got {name!r}")
        label = c.get("label", name)
        if not isinstance(label, str) or not label or label in labels:
            raise SpecError(f"SPEC key '{key}.label': expected a label no other controller has, got {label!r}")
        labels.add(label)
        params = c.get("params")
        path = None
        if params is not None:
            if not isinstance(params, str):
                raise SpecError(f"SPEC key '{key}.params': expected a parameter file's path, got {params!r}")
            path = Path(params) if Path(params).is_absolute() else where / params
        overrides = c.get("overrides") or {}
        if not isinstance(overrides, Mapping) or not all(isinstance(k, str) for k in overrides):
            raise SpecError(f"SPEC key '{key}.overrides': expected a map of controller parameter names to values, got {overrides!r}")
        try:
            config = ControllerConfig.from_file(path, dict(overrides))
            limits = load_limits(path)
            lead = load_lead(path)
        except ValueError as exc:
            raise SpecError(f"SPEC key '{key}': {exc}") from exc
        entries.append(ControllerEntry(label, name, config, limits, lead))
        fingerprint.append([label, name, dict(overrides), None if path is None else hashlib.sha256(path.read_bytes()).hexdigest()])
    return tuple(entries), fingerprint


def spec_from_dict(data: Any, where: Path | str = ".", source: str = "<spec>") -> SweepSpec:
    """Check a SPEC's plain data (relative paths are taken from ``where``) and build the :class:`SweepSpec`."""
    where = Path(where)
    if not isinstance(data, Mapping):
        raise SpecError(f"a SPEC must be a mapping of keys to values, got {type(data).__name__}")
    bad = sorted(set(data) - set(SPEC_KEYS))
    if bad:
        raise SpecError(f"SPEC key {bad[0]!r}: unknown; known: {', '.join(SPEC_KEYS)}")
    for key in ("samples", "controllers"):
        if key not in data:
            raise SpecError(f"SPEC key {key!r}: missing")
    samples, seed = data["samples"], data.get("seed", 0)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise SpecError(f"SPEC key 'samples': expected a positive integer, got {samples!r}")
    if samples > MAX_SAMPLES:
        raise SpecError(f"SPEC key 'samples': {samples} is more than the {MAX_SAMPLES} a sweep takes "
                        f"(checking each sample's scenario alone would take {samples * SAMPLE_CHECK_S / 3600:.0f} h)")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SpecError(f"SPEC key 'seed': expected a non-negative integer, got {seed!r}")
    base = data.get("scenario")
    base = {} if base is None else base  # `scenario:` with nothing after it; an empty list is not a scenario
    if isinstance(base, str):
        p = Path(base) if Path(base).is_absolute() else where / base
        try:
            base = read_yaml(p, "scenario file", SpecError) or {}
        except SpecError as exc:
            raise SpecError(f"SPEC key 'scenario': {exc}") from None
    if not isinstance(base, Mapping):
        raise SpecError(f"SPEC key 'scenario': expected a scenario mapping or a scenario file's path, got {base!r}")
    dims = data.get("dimensions") or {}
    if not isinstance(dims, Mapping):
        raise SpecError(f"SPEC key 'dimensions': expected a map of scenario key paths to distributions, got {dims!r}")
    dimensions = tuple(_dimension(p, d) for p, d in dims.items())
    seed_keys = data.get("seed_keys") or []
    if not isinstance(seed_keys, list) or not all(isinstance(k, str) and k for k in seed_keys):
        raise SpecError(f"SPEC key 'seed_keys': expected a list of scenario key paths, got {seed_keys!r}")
    overlap = sorted(set(seed_keys) & {d.path for d in dimensions})
    if overlap:
        raise SpecError(f"SPEC key 'seed_keys': {overlap[0]!r} is also a dimension")
    success = data.get("success") or {}
    if not isinstance(success, Mapping):
        raise SpecError(f"SPEC key 'success': expected a map of metric names to upper bounds, got {success!r}")
    success = {str(k): _finite(f"success.{k}", v) for k, v in success.items()}
    for name in success:
        if name not in metric_names():
            close = difflib.get_close_matches(name, metric_names(), n=1)
            raise SpecError(f"SPEC key 'success': {name!r} names no metric of a flight"
                            + (f" (did you mean {close[0]!r}?)" if close else " (see a flight's metrics.json)"))
    controllers, fingerprint = _controllers(data["controllers"], where)
    spec_data = {"samples": samples, "seed": seed, "scenario": base, "dimensions": dims, "seed_keys": seed_keys,
                 "success": success, "controllers": fingerprint}
    digest = hashlib.sha256(json.dumps(spec_data, sort_keys=True, default=str).encode()).hexdigest()
    spec = SweepSpec(samples, seed, dict(base), dimensions, controllers, tuple(seed_keys), success, digest, source)
    if samples % spec.grid_cells:
        raise SpecError(f"SPEC key 'samples': {samples} is not a multiple of the {spec.grid_cells} grid cells")
    return spec


MAX_SAMPLES = 100_000
SAMPLE_CHECK_S = 0.0044  # drawing and checking one sample's scenario: 4.4 ms measured here (robustness.yaml, a loaded machine)


@lru_cache(maxsize=1)
def metric_names() -> frozenset[str]:
    """The names a sweep row's metrics have (the SPEC's ``success`` bounds name them): those of a
    0.05 s offline flight's metrics, flattened as in a row."""
    from heli_afsmc.analysis.metrics import compute_metrics
    from heli_afsmc.engines.offline import fly_scenario
    from heli_controller_node.config import ControllerConfig

    metrics = compute_metrics(fly_scenario(Scenario(duration_s=0.05), ControllerConfig.from_file(None), "smc").record)
    return frozenset(flatten(metrics | {"wall_time_s": 0.0}))


def load_spec(path: Path | str) -> SweepSpec:
    """Read a SPEC file (see the module doc); raises :class:`SpecError` naming the bad key."""
    path = Path(path)
    return spec_from_dict(read_yaml(path, "SPEC", SpecError), path.parent, str(path))


# -- samples -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Sample:
    """One sampled scenario: its index, integer seed, the drawn values by key path, and the scenario."""

    index: int
    seed: int
    values: Mapping[str, Any]
    scenario: Scenario


def _set_path(d: dict, path: str, value: Any, defaults: Mapping[str, Any]) -> None:
    """Set ``value`` at the dotted ``path`` of ``d``; maps are created, list items taken by index.

    A list the base does not have yet (``initial_position.0`` on an empty base) starts from the
    default scenario's list, so a per-component dimension changes only its component."""
    parts = path.split(".")
    node: Any = d
    default: Any = defaults
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise SpecError(f"SPEC key 'dimensions.{path}': {part!r} is not an index of the {len(node)}-item list at "
                                f"{'.'.join(parts[:i])!r}")
            part = int(part)
        elif not isinstance(node, dict):
            raise SpecError(f"SPEC key 'dimensions.{path}': {'.'.join(parts[:i])!r} holds a value, not a map or list")
        default = default[part] if isinstance(default, (dict, list)) and (isinstance(part, int) or part in default) else None
        if last:
            node[part] = value
            return
        nxt = node[part] if (isinstance(node, list) or part in node) else None
        if not isinstance(nxt, (dict, list)):
            if nxt is not None:
                raise SpecError(f"SPEC key 'dimensions.{path}': {'.'.join(parts[:i + 1])!r} holds a value, not a map or list")
            nxt = deepcopy(default) if isinstance(default, list) and parts[i + 1].isdigit() else {}
            node[part] = nxt
        node = nxt


@lru_cache(maxsize=1)
def _default_rates():
    """The default parameter file's rates: a sample's rates unless its scenario sets them."""
    from heli_controller_node.config import ControllerConfig

    return ControllerConfig.from_file(None).rates


def sample_seed(seed: int, index: int) -> int:
    """The integer seed of sample ``index`` (for ``seed_keys``), from the SPEC's seed alone: 31
    bits, the range a scenario's ``wind.seed`` and ``sensors.seed`` take."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0]) & SEED_MAX


def grid_cell(spec: SweepSpec, index: int) -> dict[str, Any]:
    """The grid dimensions' values of sample ``index`` (path -> value; empty without a grid)."""
    cell, values = index % spec.grid_cells, {}
    for d in reversed([d for d in spec.dimensions if d.kind == "grid"]):  # the last grid dimension varies fastest
        values[d.path] = deepcopy(d.values[cell % len(d.values)])
        cell //= len(d.values)
    return values


def draw_sample(spec: SweepSpec, index: int) -> Sample:
    """Sample ``index`` of ``spec``; the same whatever else is drawn, in whatever order."""
    values = grid_cell(spec, index)
    for d in spec.dimensions:
        if d.kind != "grid":
            values[d.path] = d.draw(np.random.default_rng([spec.seed, index, zlib.crc32(d.path.encode())]))
    values = {d.path: values[d.path] for d in spec.dimensions}
    seed = sample_seed(spec.seed, index)
    data = deepcopy(dict(spec.base))
    defaults = Scenario().to_dict()
    for path, v in values.items():
        _set_path(data, path, v, defaults)
    for path in spec.seed_keys:
        _set_path(data, path, seed, defaults)
    try:
        scenario = scenario_from_dict(data, _default_rates())
    except ScenarioError as exc:
        raise SpecError(f"SPEC {spec.source}, sample {index}: {exc}") from exc
    return Sample(index, seed, values, scenario)


def draw_samples(spec: SweepSpec) -> list[Sample]:
    """Every sample of ``spec``, each scenario validated (the first bad one raises :class:`SpecError`)."""
    return [draw_sample(spec, i) for i in range(spec.samples)]


# -- flights (these run on the workers) ----------------------------------------------------------

@dataclass(frozen=True)
class FlightTask:
    """One (sample, controller) flight, with everything a worker needs (no file is read there)."""

    sample: int
    sample_seed: int
    values: Mapping[str, Any]
    scenario: Scenario
    label: str
    controller: str
    config: Any
    limits: Any
    success: Mapping[str, float]
    lead: Any = None


def flight_tasks(spec: SweepSpec, samples: list[Sample]) -> list[FlightTask]:
    """The paired design: every sample with every controller, in (sample, controller) order."""
    return [FlightTask(s.index, s.seed, dict(s.values), s.scenario, c.label, c.name, c.config, c.limits, dict(spec.success), c.lead)
            for s in samples for c in spec.controllers]


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested maps and lists of numbers as one level of dotted keys (``chattering.hf_rms.theta_m``,
    ``chattering.range_after_15s.theta_t.0``): every cell of the table a scalar."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, name + "."))
        elif isinstance(v, (list, tuple)) and all(x is None or isinstance(x, (int, float)) for x in v):
            out.update({f"{name}.{i}": x for i, x in enumerate(v)})
        else:
            out[name] = v
    return out


@lru_cache(maxsize=1)
def provenance() -> tuple[str, str]:
    """(package version, git commit of the tree this code runs from; ``+dirty`` with local changes; ``unknown`` outside git)."""
    from heli_afsmc import __version__

    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True,
                               timeout=10, check=True).stdout.strip()
        commit += "+dirty" if dirty else ""
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return __version__, commit


def _row_head(task: FlightTask) -> dict[str, Any]:
    version, commit = provenance()
    row: dict[str, Any] = {"sample": task.sample, "controller": task.label, "controller_name": task.controller,
                           "sample_seed": task.sample_seed, "status": "error", "message": "", "error_source": "",
                           "success": False}
    row.update({f"sample.{k}": v for k, v in task.values.items()})
    row["scenario"] = json.dumps(task.scenario.to_dict(), sort_keys=True)
    row["package_version"], row["git_commit"] = version, commit
    return row


def succeeded(row: Mapping[str, Any], success: Mapping[str, float]) -> bool:
    """A flight succeeds when it did not diverge and meets every bound of the SPEC's ``success``."""
    if row["status"] != "ok":
        return False
    return all(isinstance(row.get(k), (int, float)) and row[k] <= bound for k, bound in success.items())


def fly_task(task: FlightTask) -> dict[str, Any]:
    """Fly one task and return its row; a flight that raises becomes an error row, never an exception."""
    from heli_afsmc.analysis.metrics import DIVERGENCE_M, ExitStatus, compute_metrics
    from heli_afsmc.engines.offline import fly_scenario

    row = _row_head(task)
    try:
        res = fly_scenario(task.scenario, task.config, task.controller, limits=task.limits, lead=task.lead)
        metrics = compute_metrics(res.record)
    except Exception as exc:  # noqa: BLE001 - any failure of one flight is that row's result
        last = traceback.extract_tb(exc.__traceback__)[-1]
        row.update(message=f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})".replace("\n", " "), error_source="flight")
        return row
    metrics.update(engine="offline", wall_time_s=res.wall_time_s)
    row["status"] = "diverged" if metrics["diverged"] else "ok"
    if metrics["diverged"]:
        row["message"] = res.status.value if res.status is not ExitStatus.COMPLETE else f"tracking error above {DIVERGENCE_M:g} m"
    row.update(flatten(metrics))
    row["success"] = succeeded(row, task.success)
    return row


def fly_batch(tasks: list[FlightTask]) -> list[dict[str, Any]]:
    """The rows of several flights flown one after another on one worker (one Dask task)."""
    return [fly_task(t) for t in tasks]


BATCHES_PER_WORKER = 4
"""Guided self-scheduling: each batch takes 1 / (BATCHES_PER_WORKER x workers) of the flights not yet batched."""
MAX_BATCH = 32
"""Flights in one batch at most (a sweep killed mid-batch flies that batch again on --resume)."""


def batches(tasks: list[FlightTask], workers: int, per_worker: int = BATCHES_PER_WORKER, largest: int = MAX_BATCH) -> list[list[FlightTask]]:
    """``tasks`` in order, cut into batches of guided sizes: ``ceil(remaining / (per_worker x
    workers))``, at most ``largest``, so sizes fall to 1 at the end. Early batches amortise the
    per-task cost (scheduling, pickling a config and a row, a journal write); the small last ones
    leave each worker at most about one flight of idle time at the end. A sweep of fewer than
    ``per_worker x workers + 1`` flights is one flight per task."""
    out, i, share = [], 0, max(1, per_worker * workers)
    while i < len(tasks):
        size = min(largest, -(-(len(tasks) - i) // share))
        out.append(tasks[i:i + size])
        i += size
    return out


def engine_error_row(task: FlightTask, exc: BaseException) -> dict[str, Any]:
    """The row of a task Dask could not complete (e.g. ``KilledWorker`` after its retries)."""
    row = _row_head(task)
    row.update(message=f"{type(exc).__name__}: {exc}".replace("\n", " ")[:500], error_source=ENGINE_ERROR)
    return row


def warm_up() -> float:
    """Import the flight code and compile or load from numba's cache every kernel a flight calls
    (0.05 s flights of every registered law); seconds taken, imports included."""
    start = time.perf_counter()
    from heli_afsmc.analysis.metrics import compute_metrics
    from heli_afsmc.engines.offline import fly_scenario
    from heli_controller_node import law_names
    from heli_controller_node.config import ControllerConfig

    config = ControllerConfig.from_file(None)
    for name in law_names():
        compute_metrics(fly_scenario(Scenario(duration_s=0.05), config, name).record)
    provenance()
    return time.perf_counter() - start


def _worker_plugin_class():
    from distributed import WorkerPlugin

    class WarmKernels(WorkerPlugin):
        """Warms the kernels on each worker when it joins, before it takes a flight; keeps the seconds taken."""

        name = PLUGIN_NAME

        def setup(self, worker) -> None:
            self.warm_s = warm_up()

    return WarmKernels


def worker_warm_times(client) -> dict[str, float]:
    """Seconds each worker took to warm its kernels (by worker address)."""
    def _get(dask_worker) -> float:
        return getattr(dask_worker.plugins.get(PLUGIN_NAME), "warm_s", float("nan"))

    return client.run(_get)


# -- the engine --------------------------------------------------------------------------------

@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, connect_timeout_s: float = 10.0) -> Iterator[Any]:
    """A ``distributed.Client``: on ``scheduler`` if given, else on an embedded LocalCluster of ``workers`` processes (default: one per core)."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=connect_timeout_s)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from exc
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


# -- running a sweep ---------------------------------------------------------------------------

@dataclass
class SweepRun:
    """What :func:`run_sweep` did: all rows (sorted), how many it flew now, and its timing."""

    rows: list[dict[str, Any]]
    flown: int
    wall_s: float
    workers: int
    warm_s: dict[str, float]


def read_journal(path: Path) -> list[dict[str, Any]]:
    """The rows of a journal; a torn last line (a sweep killed while writing it) is cut off the file."""
    if not path.exists():
        return []
    raw = path.read_bytes()
    rows, good = [], 0
    for line in raw.splitlines(keepends=True):
        if not line.endswith(b"\n"):
            break
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break
        good += len(line)
    if good != len(raw):
        with path.open("r+b") as f:
            f.truncate(good)
    return rows


def _journal_row(row: Any) -> bool:
    """A row as :func:`fly_task` writes it: what resuming reads of it is there."""
    return (isinstance(row, dict) and isinstance(row.get("sample"), int) and isinstance(row.get("controller"), str)
            and row.get("status") in ("ok", "diverged", "error"))


def sort_rows(rows: list[dict[str, Any]], spec: SweepSpec) -> list[dict[str, Any]]:
    order = {c.label: i for i, c in enumerate(spec.controllers)}
    return sorted(rows, key=lambda r: (r["sample"], order.get(r["controller"], len(order))))


def check_resume(spec: SweepSpec, out: Path, resume: bool) -> None:
    """Refuse to resume ``out`` when its rows come from another SPEC (or other parameter files)."""
    journal, meta = out / JOURNAL, out / META
    if not (resume and journal.exists()):
        return
    try:
        old = json.loads(meta.read_text()).get("digest")
    except (OSError, ValueError, AttributeError):
        old = None
    if old != spec.digest:
        raise SweepError(f"--resume: {out} holds the rows of another SPEC (or other parameter files); use another --out")


def run_sweep(spec: SweepSpec, out: Path | str, client, resume: bool = False,
              progress: Callable[[int, int, dict[str, int]], None] | None = None,
              on_row: Callable[[dict[str, Any]], None] | None = None) -> SweepRun:
    """Fly every (sample, controller) of ``spec`` not yet in ``out``'s journal on ``client``'s cluster.

    Parameters
    ----------
    resume : bool
        Keep the rows of an earlier run of the same SPEC (engine-error rows are flown again);
        without it the journal starts empty.
    progress : callable(done, total, counts by status) or None
    on_row : callable(row) or None
        Called after each row is written (tests interrupt a sweep from here).
    """
    samples = draw_samples(spec)  # validates every scenario before anything flies
    out = Path(out)
    journal, meta = out / JOURNAL, out / META
    check_resume(spec, out, resume)
    try:
        out.mkdir(parents=True, exist_ok=True)
        kept: list[dict[str, Any]] = []
        if resume and journal.exists():
            kept = read_journal(journal)
            foreign = next((r for r in kept if not _journal_row(r)), None)
            if foreign is not None:
                raise SweepError(f"--resume: {journal} holds a line that is no row of a sweep ({str(foreign)[:80]}); "
                                 "remove it or use another --out")
            kept = [r for r in kept if r.get("error_source") != ENGINE_ERROR]
        meta.write_text(json.dumps({"digest": spec.digest, "spec": spec.source, "samples": spec.samples,
                                    "controllers": [c.label for c in spec.controllers]}, indent=2) + "\n")
        with journal.open("w") as f:
            f.writelines(json.dumps(r) + "\n" for r in kept)
    except OSError as exc:
        raise SweepError(f"cannot write to {out}: {exc.strerror or exc}") from exc
    done = {(r["sample"], r["controller"]) for r in kept}
    tasks = [t for t in flight_tasks(spec, samples) if (t.sample, t.label) not in done]
    total = len(tasks) + len(kept)
    counts = {"ok": 0, "diverged": 0, "error": 0}
    for r in kept:
        counts[r["status"]] += 1
    from distributed import as_completed

    start = time.perf_counter()
    warm: dict[str, float] = {}
    if tasks:
        try:
            client.register_plugin(_worker_plugin_class()(), name=PLUGIN_NAME)  # returns once every current worker is warm
            warm = worker_warm_times(client)
        except Exception as exc:  # noqa: BLE001 - e.g. a remote worker without this package
            raise SweepError(f"the Dask workers cannot load the flight code: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from exc
    nonce = uuid.uuid4().hex[:8]
    workers = max(1, len(client.scheduler_info()["workers"]))
    by_key = {f"flights-{spec.digest[:10]}-{nonce}-{b[0].sample}-{b[0].label}-{len(b)}": b for b in batches(tasks, workers)}
    futures = [client.submit(fly_batch, b, key=k, pure=False, retries=0) for k, b in by_key.items()]
    rows = list(kept)
    if progress:
        progress(len(rows), total, counts)
    try:
        with journal.open("a") as f:
            for fut in as_completed(futures):
                try:
                    batch_rows = fut.result()
                except Exception as exc:  # noqa: BLE001 - the engine gave up on this task: an error row per flight
                    batch_rows = [engine_error_row(t, exc) for t in by_key[fut.key]]
                fut.release()
                for row in batch_rows:
                    f.write(json.dumps(row) + "\n")
                    f.flush()
                    rows.append(row)
                    counts[row["status"]] += 1
                    if progress:
                        progress(len(rows), total, counts)
                    if on_row:
                        on_row(row)
    finally:
        try:
            client.cancel([f for f in futures if not f.done()])
        except Exception:  # noqa: BLE001, S110 - a client that is already gone has nothing left to cancel
            pass
    wall = time.perf_counter() - start
    return SweepRun(sort_rows(rows, spec), len(tasks), wall, len(client.scheduler_info()["workers"]), warm)


# -- tables --------------------------------------------------------------------------------------

def _column_type(values: list[Any]):
    import pyarrow as pa

    present = [v for v in values if v is not None]
    if not present:
        return pa.float64(), values
    if all(isinstance(v, bool) for v in present):
        return pa.bool_(), values
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64(), values
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return pa.float64(), [None if v is None else float(v) for v in values]
    return pa.string(), [None if v is None else (v if isinstance(v, str) else json.dumps(v)) for v in values]


def rows_table(rows: list[dict[str, Any]]):
    """The rows as a pyarrow Table: columns in first-seen order, a missing value null, numbers float64 or int64."""
    import pyarrow as pa

    arrays, fields_ = [], []
    for n in dict.fromkeys(k for r in rows for k in r):
        typ, vals = _column_type([r.get(n) for r in rows])
        arrays.append(pa.array(vals, type=typ))
        fields_.append(pa.field(n, typ))
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields_))


def write_tables(rows: list[dict[str, Any]], out: Path) -> tuple[Path, Path]:
    """``out/sweep.parquet`` and ``out/sweep.csv`` of the (sorted) rows."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    table = rows_table(rows)
    parquet, csv = out / "sweep.parquet", out / "sweep.csv"
    pq.write_table(table, parquet)
    pcsv.write_csv(table, csv)
    return parquet, csv


def sweep(spec_path: Path | str, out: Path | str, scheduler: str | None = None, workers: int | None = None, resume: bool = False,
          progress: Callable | None = None, on_row: Callable | None = None) -> SweepRun:
    """The whole job of ``heli-afsmc sweep``: validate, fly on Dask, write the tables, the report and its figures."""
    from heli_afsmc.sweep_report import write_report

    spec = load_spec(spec_path)
    draw_samples(spec)  # refuse a bad SPEC before a cluster starts
    out = Path(out)
    check_resume(spec, out, resume)
    with dask_client(scheduler, workers) as client:
        run = run_sweep(spec, out, client, resume=resume, progress=progress, on_row=on_row)
    write_tables(run.rows, out)
    write_report(run.rows, spec, out, run)
    return run
