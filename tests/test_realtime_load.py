"""A paced flight beside other flights (issue 22): it ends by itself, says how it kept time, and
leaves no process behind.

Beside two lockstep in-process flights (what `make demo` runs) in domains of their own, the
paced processes flight's SCHED_FIFO nodes once livelocked: Fast DDS's sender threads spun on
SCHED_FIFO and the flight never ended (heli_common/config/fastdds.xml). Slow: about a minute.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from heli_common.ros.rosenv import sibling_domain_id

CLI = str(Path(sys.executable).parent / "heli-afsmc")
DURATION_S, PACE = 15.0, 1.0
GRACE_S = 30.0  # the bound: a paced flight ends within duration / pace + 30 s (start-up, the bag, the metrics)


def _processes_of(tag: str) -> list[psutil.Process]:
    """Every live process whose command line names ``tag`` (a flight's directory)."""
    found = []
    for p in psutil.process_iter(["cmdline"]):
        try:
            if any(tag in a for a in p.info["cmdline"] or ()):
                found.append(p)
        except psutil.Error:
            pass
    return found


def _kill_all(tag: str) -> None:
    """Off SCHED_FIFO first (a spinner would keep this process from the CPU), then SIGKILL."""
    procs = _processes_of(tag)
    for p in procs:
        for t in p.threads() if p.is_running() else ():
            try:
                os.sched_setscheduler(t.id, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass
    for p in procs:
        try:
            p.kill()
        except psutil.Error:
            pass


@pytest.mark.slow
def test_a_paced_flight_beside_two_lockstep_flights_ends_in_time_and_says_how_it_kept_time(tmp_path, domain_id):
    beside = []
    for i in range(2):
        env = dict(os.environ, ROS_DOMAIN_ID=str(sibling_domain_id(domain_id, 50 + i)))
        beside.append(subprocess.Popen([CLI, "fly", "--engine", "graph", "--controller", "smc", "--duration", "60",
                                        "--out", str(tmp_path / f"beside{i}")], env=env, start_new_session=True,
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    paced_out = tmp_path / "paced"
    limit = DURATION_S / PACE + GRACE_S
    try:
        start = time.monotonic()
        try:
            run = subprocess.run([CLI, "fly", "--engine", "processes", "--pace", str(PACE), "--controller", "afsmc",
                                  "--duration", str(DURATION_S), "--out", str(paced_out)],
                                 env=dict(os.environ, ROS_DOMAIN_ID=str(domain_id)), capture_output=True, text=True, timeout=limit)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the paced flight did not end within {limit:g} s (duration / pace + {GRACE_S:g} s)")
        elapsed = time.monotonic() - start
        # Ended by itself, in time: kept time, fell behind (a warning) or stalled (one error line): each says so.
        lines = run.stderr.strip().splitlines()
        assert run.returncode in (0, 2) and "Traceback" not in run.stderr, run.stderr
        if run.returncode == 2:
            assert len(lines) == 1 and lines[0].startswith("heli-afsmc: error: flight stalled at t = "), run.stderr
        realtime = json.loads((paced_out / "metrics.json").read_text())["realtime"]
        # The real-time factor covers the flight's whole wall time, which lies within the command's.
        assert 0 < realtime["wall_time_s"] <= elapsed
        assert realtime["realtime_factor"] == pytest.approx(realtime["sim_time_s"] / realtime["wall_time_s"])
        if run.returncode == 0:
            assert realtime["sim_time_s"] == DURATION_S and realtime["stalled"] is None
            rtf = realtime["realtime_factor"]
            assert f"{rtf:.2f}x real time" in run.stdout, run.stdout
            # Below the target (0.99 of the pace) the flight says so in one warning line, with its figure.
            if rtf < 0.99 * PACE:
                warned = [ln for ln in lines if ln.startswith("heli-afsmc: warning: the flight fell behind its timekeeping targets: ")]
                assert len(warned) == 1 and f"{rtf:.3f}x real time at pace {PACE:g}" in warned[0], run.stderr
        # No process of the paced flight is left: every node was stopped, the guard ended.
        deadline = time.monotonic() + 10
        while _processes_of(str(paced_out)) and time.monotonic() < deadline:
            time.sleep(0.2)  # a node process that is exiting
        left = [" ".join(p.cmdline()[:2]) for p in _processes_of(str(paced_out))]
        assert not left, left
    finally:
        _kill_all(str(paced_out))
        for p in beside:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in beside:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
