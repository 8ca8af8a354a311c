"""The Monte Carlo sweep on Dask: SPEC checks, deterministic samples, and the same rows from a
2-worker LocalCluster, a 1-worker one, a real `dask scheduler` with two `dask worker` processes,
a resumed sweep and a sweep that lost a worker. Flights are 16 s (so that the after-15 s
metrics exist) of 3 samples x 2 controllers."""

from __future__ import annotations

import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.csv as pcsv
import pyarrow.parquet as pq
import pytest
import yaml

from heli_afsmc import sweep as sw
from heli_afsmc.analysis.metrics import compute_metrics
from heli_afsmc.cli import main
from heli_afsmc.engines.offline import fly_scenario
from heli_afsmc.progress import TaskProgress
from heli_afsmc.sweep_report import paired, wilson
from heli_common.scenario import scenario_from_dict
from heli_controller_node.config import ControllerConfig

ROOT = Path(__file__).resolve().parent.parent
SPEC = {
    "samples": 3,
    "seed": 11,
    "scenario": {"duration_s": 16.0},
    "dimensions": {
        "plant_scale.m": {"uniform": [0.8, 1.2]},
        "plant_scale.Cm1": {"normal": [1.0, 0.1], "clip": [0.8, 1.2]},
        "initial_position.1": {"uniform": [-3.0, 3.0]},
        "wind": {"choice": ["paper", "none"]},
    },
    "controllers": [{"name": "smc"}, {"name": "afsmc"}],
}
VARYING = {"wall_time_s"}  # the one column that differs between runs of the same SPEC


def write_spec(tmp_path: Path, data: dict, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def comparable(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in VARYING} for r in rows]


def journal_rows(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / sw.JOURNAL).read_text().splitlines()]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The SPEC through the CLI on a 2-worker LocalCluster: (out dir, sorted rows)."""
    tmp = tmp_path_factory.mktemp("sweep_ref")
    out = tmp / "out"
    assert main(["sweep", str(write_spec(tmp, SPEC)), "--out", str(out), "--workers", "2"]) == 0
    return out, sw.sort_rows(journal_rows(out), sw.load_spec(tmp / "spec.yaml"))


def test_local_cluster_sweep_writes_rows_tables_and_report(reference):
    out, rows = reference
    assert [(r["sample"], r["controller"]) for r in rows] == [(s, c) for s in range(3) for c in ("smc", "afsmc")]
    assert all(r["status"] == "ok" and r["error_source"] == "" for r in rows)
    table = pq.read_table(out / "sweep.parquet").to_pylist()
    assert comparable(table) == comparable(rows)  # Parquet holds exactly the streamed rows, sorted
    assert pcsv.read_csv(out / "sweep.csv").num_rows == len(rows)
    for name in ("sweep.md", "sweep_cdf.png", "sweep_sensitivity.png"):
        assert (out / name).stat().st_size > 0
    # a row is the flight of its scenario: recompute one per controller in this process
    config = ControllerConfig.from_file(None)
    for row in rows[:2]:
        scenario = scenario_from_dict(json.loads(row["scenario"]))
        assert scenario.plant_scale["m"] == row["sample.plant_scale.m"]
        assert scenario.initial_position[1] == row["sample.initial_position.1"]
        assert scenario.wind == row["sample.wind"]
        expected = sw.flatten(compute_metrics(fly_scenario(scenario, config, row["controller_name"]).record))
        assert {k: row[k] for k in expected} == expected
    md = (out / "sweep.md").read_text()
    for r in rows:  # the report's success counts are the rows'
        assert r["success"] is True
    assert "| smc | 3 | 3 | 100.0 %" in md and "| afsmc | 3 | 3 | 100.0 %" in md


def test_one_worker_gives_the_same_rows(reference, tmp_path):
    _, rows = reference
    out = tmp_path / "out"
    assert main(["sweep", str(write_spec(tmp_path, SPEC)), "--out", str(out), "--workers", "1"]) == 0
    assert comparable(pq.read_table(out / "sweep.parquet").to_pylist()) == comparable(rows)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_dask_scheduler_and_two_workers_give_the_same_rows(reference, tmp_path):
    _, rows = reference
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    dask = [sys.executable, "-m", "dask"]
    procs = [subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(dask + ["worker", address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                                                  "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        out = tmp_path / "out"
        assert main(["sweep", str(write_spec(tmp_path, SPEC)), "--out", str(out), "--scheduler", address]) == 0
        assert comparable(pq.read_table(out / "sweep.parquet").to_pylist()) == comparable(rows)
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGINT)
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_resume_after_an_interrupted_sweep(reference, tmp_path):
    _, rows = reference
    spec, out = sw.load_spec(write_spec(tmp_path, SPEC)), tmp_path / "out"

    def interrupt_after_three(row):
        if len(journal_rows(out)) == 3:
            raise KeyboardInterrupt

    with sw.dask_client(workers=2) as client:
        with pytest.raises(KeyboardInterrupt):
            sw.run_sweep(spec, out, client, on_row=interrupt_after_three)
        first = journal_rows(out)
        assert len(first) == 3
        with (out / sw.JOURNAL).open("a") as f:
            f.write('{"sample": 2, "contr')  # a row torn by the interruption
        run = sw.run_sweep(spec, out, client, resume=True)
    assert run.flown == 3  # only the missing rows flew again
    assert comparable(run.rows) == comparable(rows)
    assert len(journal_rows(out)) == 6  # the torn line was cut, not kept beside its row
    kept = {(r["sample"], r["controller"]): r["wall_time_s"] for r in first}
    assert {(r["sample"], r["controller"]): r["wall_time_s"] for r in run.rows if (r["sample"], r["controller"]) in kept} == kept


def test_resume_refuses_another_spec(reference, tmp_path, capsys):
    out, _ = reference
    other = write_spec(tmp_path, dict(SPEC, seed=12))
    assert main(["sweep", str(other), "--out", str(out), "--resume"]) == 2
    assert "another SPEC" in capsys.readouterr().err


@pytest.mark.parametrize("line", ["[1]", '{"sample": 0, "controller": "smc", "status": "weird"}'])
def test_resume_refuses_a_journal_line_that_is_no_row(reference, tmp_path, capsys, line):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(reference[0], out)
    with (out / sw.JOURNAL).open("a") as f:
        f.write(line + "\n")
    assert main(["sweep", str(reference[0].parent / "spec.yaml"), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no row of a sweep" in err[0]


def test_a_killed_worker_costs_only_its_tasks(tmp_path):
    # 60 s flights (about 0.2 s each here) so that the other flights are still running when the first row is in
    spec = sw.load_spec(write_spec(tmp_path, dict(SPEC, scenario={"duration_s": 60.0})))
    killed = []

    def kill_a_busy_worker(row):
        if killed:
            return
        pids = client.run(os.getpid)
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy, "no flight was running when the first row came back"
        os.kill(pids[busy[0]], signal.SIGKILL)
        killed.append(busy[0])

    with sw.dask_client(workers=2) as client:
        run = sw.run_sweep(spec, tmp_path / "out", client, on_row=kill_a_busy_worker)
        deadline = time.monotonic() + 30
        while killed[0] in client.scheduler_info()["workers"] and time.monotonic() < deadline:
            time.sleep(0.2)
        assert killed[0] not in client.scheduler_info()["workers"]  # it did die
    assert all(r["status"] == "ok" for r in run.rows)
    serial = [sw.fly_task(t) for t in sw.flight_tasks(spec, sw.draw_samples(spec))]  # the same flights in this process
    assert comparable(run.rows) == comparable(serial)


BAD_SPECS = [
    ({"samples": 0}, "'samples'"),
    ({"seed": -1}, "'seed'"),
    ({"colour": "red"}, "'colour'"),
    ({"dimensions": {"plant_scale.m": {"lognormal": [0, 1]}}}, "dimensions.plant_scale.m"),
    ({"dimensions": {"plant_scale.m": {"uniform": [1.2, 0.8]}}}, "dimensions.plant_scale.m.uniform"),
    ({"dimensions": {"plant_scale.m": {"choice": []}}}, "dimensions.plant_scale.m.choice"),
    ({"dimensions": {"plant_scale.mass": {"uniform": [0.8, 1.2]}}}, "'plant_scale.mass'"),
    ({"dimensions": {"plant_scale.m": {"normal": [-1.0, 0.1]}}}, "'plant_scale.m'"),  # draws factors <= 0
    ({"dimensions": {"initial_position.3": {"uniform": [0, 1]}}}, "dimensions.initial_position.3"),
    ({"dimensions": {"wind": {"choice": ["paper", "gale"]}}}, "'wind'"),
    ({"dimensions": {"actuators.delay_s": {"uniform": [0, 0.01]}}}, "'actuators.delay_s'"),  # only with profile servo
    ({"dimensions": {"duration_s": {"grid": [16.0, 20.0]}}}, "'samples'"),  # 3 samples over 2 grid cells
    ({"controllers": [{"name": "lqr"}]}, "controllers[0].name"),
    ({"controllers": [{"name": "smc"}, {"name": "smc"}]}, "controllers[1].label"),
    ({"controllers": [{"name": "smc", "overrides": {"smc.eta_position": [1.0, -1.0, 1.0]}}]}, "smc.eta_position"),
    ({"controllers": [{"name": "smc", "params": "missing.yaml"}]}, "controllers[0]"),
]


@pytest.mark.parametrize("change, names", BAD_SPECS)
def test_bad_specs_are_refused_naming_the_key(tmp_path, capsys, change, names):
    spec = dict(SPEC, dimensions=dict(SPEC["dimensions"]))
    if "dimensions" in change:
        spec["dimensions"].update(change["dimensions"])
        change = {k: v for k, v in change.items() if k != "dimensions"}
    spec.update(change)
    out = tmp_path / "out"
    assert main(["sweep", str(write_spec(tmp_path, spec)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and names in err
    assert not out.exists()  # refused before anything ran


def test_unreadable_specs_are_refused(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("samples: [1,\n")
    for path in (bad, tmp_path / "missing.yaml"):
        assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and str(path) in err


def test_samples_depend_on_seed_and_index_only(tmp_path):
    spec = sw.spec_from_dict(dict(SPEC, samples=40))
    forward = [sw.draw_sample(spec, i) for i in range(40)]
    backward = [sw.draw_sample(spec, i) for i in reversed(range(40))][::-1]
    assert [s.values for s in forward] == [s.values for s in backward]
    m = np.array([s.values["plant_scale.m"] for s in forward])
    cm1 = np.array([s.values["plant_scale.Cm1"] for s in forward])
    assert m.min() >= 0.8 and m.max() <= 1.2 and len(set(m)) == 40
    assert cm1.min() >= 0.8 and cm1.max() <= 1.2
    assert {s.values["wind"] for s in forward} == {"paper", "none"}
    # a sample is the base scenario with its values set: the components not swept keep the defaults
    assert all(s.scenario.initial_position[0] == 3.0 and s.scenario.initial_position[2] == 0.0 for s in forward)
    assert all(s.scenario.initial_position[1] == s.values["initial_position.1"] for s in forward)
    # a dimension added leaves the others' values where they were
    more = sw.spec_from_dict(dict(SPEC, samples=40, dimensions=dict(SPEC["dimensions"], initial_yaw={"uniform": [-0.1, 0.1]})))
    assert all({k: v for k, v in sw.draw_sample(more, i).values.items() if k != "initial_yaw"} == forward[i].values for i in range(40))
    other = sw.spec_from_dict(dict(SPEC, samples=40, seed=12))
    assert sw.draw_sample(other, 0).values != forward[0].values


def test_grid_dimensions_cycle_through_their_product():
    spec = sw.spec_from_dict(dict(SPEC, samples=12, dimensions={"wind": {"grid": ["paper", "none"]}, "duration_s": {"grid": [16.0, 17.0, 18.0]}}))
    cells = [(s.values["wind"], s.values["duration_s"]) for s in sw.draw_samples(spec)]
    assert cells[:6] == [(w, d) for w in ("paper", "none") for d in (16.0, 17.0, 18.0)]
    assert cells[6:] == cells[:6]


def test_the_report_breaks_a_grid_down_per_cell():
    """config/sweeps/suites.yaml's shape: a grid over the sensor suites; the report's per-cell table
    counts each cell's own samples (made-up rows: no flights)."""
    from heli_afsmc.sweep_report import sweep_markdown

    spec = sw.load_spec(ROOT / "config" / "sweeps" / "suites.yaml")
    assert spec.grid_cells == 3 and spec.seed_keys == ("sensors.seed",)
    rows = [{"sample": i, "controller": c.label, "status": "diverged" if (i % 3 == 2 and c.label == "pid") else "ok",
             "success": not (i % 3 == 2 and c.label == "pid"), "mae_after_15s_m": 0.001 * (1 + i % 3)}
            for i in range(spec.samples) for c in spec.controllers]
    md = sweep_markdown(rows, spec)
    per = spec.samples // 3
    assert f'| sensors = {{"suite": "gps_ins"}} | pid | {per} | 0 |' in md
    assert f'| sensors = {{"suite": "mocap"}} | afsmc | {per} | {per} |' in md and "| 0.001 |" in md


def test_seed_keys_take_the_sample_seed():
    spec = sw.spec_from_dict(dict(SPEC, seed_keys=["initial_yaw"]))
    s = sw.draw_sample(spec, 1)
    assert s.seed == sw.sample_seed(11, 1) and s.scenario.initial_yaw == float(s.seed)


def test_a_flight_that_raises_is_an_error_row():
    spec = sw.spec_from_dict(SPEC)
    task = sw.flight_tasks(spec, [sw.draw_sample(spec, 0)])[0]
    row = sw.fly_task(sw.FlightTask(**{**task.__dict__, "config": None}))
    assert row["status"] == "error" and row["error_source"] == "flight" and row["message"].startswith("AttributeError")
    assert row["success"] is False and row["sample"] == 0


@pytest.mark.parametrize("k, n, lo, hi", [
    (0, 10, 0.0, 0.27753279),   # Wilson 95 % bounds, z = 1.959964; k = 0: hi = z^2 / (n + z^2) in closed form
    (10, 10, 0.72246721, 1.0),
    (5, 10, 0.23659309, 0.76340691),
])
def test_wilson_interval(k, n, lo, hi):
    np.testing.assert_allclose(wilson(k, n), (lo, hi), atol=1e-7)


def test_paired_win_rate_counts_failures_and_ties():
    def r(s, c, status, mae, success=None):
        return {"sample": s, "controller": c, "status": status, "mae_after_15s_m": mae, "success": status == "ok" if success is None else success}

    rows = [r(0, "a", "ok", 0.1), r(0, "b", "ok", 0.2),        # a wins on error
            r(1, "a", "ok", 0.3), r(1, "b", "diverged", None),  # a wins: b failed
            r(2, "a", "diverged", None), r(2, "b", "ok", 0.1),  # a loses
            r(3, "a", "diverged", None), r(3, "b", "diverged", None),  # tie
            r(4, "a", "error", None), r(4, "b", "ok", 0.1)]     # not counted
    p = paired(rows, "a", "b")
    assert (p["wins"], p["losses"], p["ties"]) == (2, 1, 1)
    assert p["rate"] == pytest.approx(2 / 3)


class _Tty(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


def test_progress_bar_on_a_terminal_only():
    shown, quiet = TaskProgress("sweep", stream=_Tty(True)), TaskProgress("sweep", stream=_Tty(False))
    for p in (shown, quiet):
        p.update(2, 10, {"ok": 2, "diverged": 0, "error": 0})  # two rows kept from an earlier run
        p.update(6, 10, {"ok": 5, "diverged": 1, "error": 0})
        p.done()
    text = shown.stream.getvalue()
    assert text.startswith("\rsweep: [") and "6/10" in text and "ok 5 diverged 1 error 0" in text and text.endswith("\n")
    assert quiet.stream.getvalue() == ""


def test_seed_keys_seed_the_turbulence_and_the_sensors_of_every_sample():
    base = {"wind": {"model": "dryden", "intensity": "light"}, "sensors": {"position_sigma_m": 0.01}}
    dims = {k: v for k, v in SPEC["dimensions"].items() if k != "wind"}  # the wind is the turbulence here
    spec = sw.spec_from_dict(dict(SPEC, samples=12, scenario=base, dimensions=dims, seed_keys=["wind.seed", "sensors.seed"]))
    samples = sw.draw_samples(spec)  # each seed in the scenarios' range (a 32-bit seed was refused for half of them)
    assert all(s.scenario.turbulence.seed == s.scenario.sensors.seed == s.seed for s in samples)
    assert len({s.seed for s in samples}) == len(samples)


@pytest.mark.parametrize("n, workers", [(6, 2), (112, 2), (900, 2), (900, 1), (50, 7)])
def test_batches_are_guided_and_keep_the_order(n, workers):
    tasks = list(range(n))
    got = sw.batches(tasks, workers)
    assert [t for b in got for t in b] == tasks
    sizes = [len(b) for b in got]
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] == 1 and max(sizes) <= sw.MAX_BATCH
    share = sw.BATCHES_PER_WORKER * workers
    done = 0
    for s in sizes:  # each batch is its share of what was left
        assert s == min(sw.MAX_BATCH, -(-(n - done) // share))
        done += s
    if n <= share:
        assert sizes == [1] * n  # a small sweep: one flight per task, as before
