"""Issue 22's bad input and signals: one line and a non-zero exit each; SIGINT and SIGTERM stop
`up` and `fly` alike, in the foreground and in a script's background job, nodes still starting included."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from heli_afsmc import sweep as sw
from heli_afsmc.cli import main

CLI = str(Path(sys.executable).parent / "heli-afsmc")


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in err and lines[0].startswith("heli-afsmc: error: "), err
    return lines[0]


@pytest.mark.parametrize("argv,says", [
    (["graph", "--settle", "-1"], "--settle: expected a finite number of seconds >= 0, got -1.0"),
    (["graph", "--wait", "inf"], "--wait: expected a finite number of seconds > 0, got inf"),
    (["param", "get", "heli_controller_node", "controller", "--timeout", "inf"], "--timeout: expected a finite number of seconds > 0"),
    (["param", "get", "heli_controller_node", "controller", "--timeout", "nan"], "--timeout: expected a finite number of seconds > 0"),
])
def test_discovery_times_must_be_finite(capsys, argv, says):
    assert main(argv) == 2
    assert says in _one_line(capsys)


def test_a_fifo_given_as_a_file_is_refused_at_once(tmp_path, capsys):
    fifo = tmp_path / "scenario.yaml"
    os.mkfifo(fifo)  # reading it would wait for a writer forever
    start = time.monotonic()
    assert main(["fly", "--scenario", str(fifo), "--out", str(tmp_path / "o")]) == 2
    assert "not a regular file" in _one_line(capsys)
    assert main(["metrics", str(fifo)]) == 2
    assert "is not a regular file" in _one_line(capsys)
    assert main(["sweep", str(fifo), "--out", str(tmp_path / "s")]) == 2
    assert "not a regular file" in _one_line(capsys)
    assert time.monotonic() - start < 60


SPEC = {"samples": 2, "scenario": {"duration_s": 16.0}, "controllers": ["smc"]}


@pytest.mark.parametrize("change,says", [
    ({"success": {"max_eror_after_15s_m": 1.0}}, "'max_eror_after_15s_m' names no metric of a flight (did you mean 'max_error_after_15s_m'?)"),
    ({"success": {"speed": 1.0}}, "'speed' names no metric of a flight"),
    ({"scenario": []}, "SPEC key 'scenario': expected a scenario mapping or a scenario file's path, got []"),
    ({"samples": 10**8}, f"SPEC key 'samples': 100000000 is more than the {sw.MAX_SAMPLES} a sweep takes"),
])
def test_spec_mistakes_are_refused_before_anything_is_drawn(change, says):
    start = time.monotonic()
    with pytest.raises(sw.SpecError) as exc:
        sw.spec_from_dict(SPEC | change)
    assert says in str(exc.value)
    assert time.monotonic() - start < 60  # 1e8 samples: refused before the hours their checks would take


def test_a_success_bound_on_a_real_metric_is_taken():
    assert sw.spec_from_dict(SPEC | {"success": {"max_error_after_15s_m": 1.0}}).success == {"max_error_after_15s_m": 1.0}


def _left(tag: str) -> list[str]:
    """heli processes whose environment or command line says they belong to this test."""
    found = []
    for p in psutil.process_iter(["cmdline", "pid"]):
        try:
            if p.pid != os.getpid() and (tag in " ".join(p.info["cmdline"] or ()) or p.environ().get("HELI_TEST_TAG") == tag):
                found.append(" ".join(p.info["cmdline"][:2]))
        except psutil.Error:
            pass
    return found


@pytest.mark.parametrize("job", ["up", "fly"])
@pytest.mark.parametrize("sig,code", [("INT", 130), ("TERM", 143)])
def test_a_background_job_stops_on_sigint_and_sigterm_with_its_nodes(tmp_path, domain_id, job, sig, code):
    """`heli-afsmc up &` in a script starts with SIGINT ignored; kill -INT stops it as kill -TERM
    does. The signal comes 4 s in: some nodes are still importing (no KeyboardInterrupt traceback)."""
    tag = f"{tmp_path}-{job}-{sig}"
    cmd = {"up": f"{CLI} up --pace 1.0 --duration 60",
           "fly": f"{CLI} fly --engine processes --pace 1.0 --duration 60 --out {tmp_path / 'fly'}"}[job]
    script = f"{cmd} > {tmp_path / 'out.log'} 2>&1 &\npid=$!\nsleep 4\nkill -{sig} $pid\nwait $pid\necho rc=$?\n"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), HELI_TEST_TAG=tag)
    run = subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True, timeout=120)
    log = (tmp_path / "out.log").read_text()
    assert run.stdout.strip() == f"rc={code}", (run.stdout, log)
    assert "Traceback" not in log and "KeyboardInterrupt" not in log, log
    assert log.strip().splitlines()[-1] == ("heli-afsmc: interrupted" if sig == "INT" else "heli-afsmc: terminated"), log
    deadline = time.monotonic() + 15
    while _left(tag) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _left(tag)


@pytest.mark.parametrize("handler, rc, word", [("_on_sigterm", 143, "terminated"), ("_on_sigint", 130, "interrupted")])
def test_a_stop_signal_that_a_library_re_raises_as_its_own_error_is_still_a_stop(monkeypatch, capsys, handler, rc, word):
    """A signal landing inside rclpy's import comes back as an ImportError (seen: SIGTERM to a `fly`
    still importing on a loaded machine exited 1 with a traceback); it is a stop, said in one line."""
    import argparse
    import signal

    from heli_afsmc import cli

    def importing(args):
        try:
            getattr(cli, handler)(signal.SIGTERM, None)
        except KeyboardInterrupt as exc:
            raise ImportError("the library's own words") from exc

    class Parser:
        def parse_args(self, argv):
            return argparse.Namespace(func=importing)

    monkeypatch.setattr(cli, "build_parser", Parser)
    assert main([]) == rc
    assert capsys.readouterr().err == f"heli-afsmc: {word}\n"

    def failing(args):
        raise ImportError("not a stop")

    monkeypatch.setattr(Parser, "parse_args", lambda self, argv: argparse.Namespace(func=failing))
    with pytest.raises(ImportError):  # without a signal, an error stays an error
        main([])


@pytest.mark.parametrize("handler, raised", [("_on_sigterm", "Terminated"), ("_on_sigint", "KeyboardInterrupt")])
def test_a_stop_signal_a_library_swallowed_is_raised_again_by_the_supervisor(handler, raised):
    """Raised inside a ctypes callback (numba loading its cache: "Exception ignored on calling ctypes
    callback function"), the handler's exception is dropped; the supervising loops of up and the
    processes engine raise it again (seen: `up &` given SIGTERM 4 s in flew its whole 60 s, rc 0)."""
    import signal

    from heli_afsmc import cli, stopping

    stopping.signalled.clear()
    try:
        getattr(cli, handler)(signal.SIGTERM, None)
    except KeyboardInterrupt:
        pass  # what ctypes does with an exception raised in its callback
    with pytest.raises(KeyboardInterrupt) as exc:
        stopping.raise_if_pending()
    assert type(exc.value).__name__ == raised
    stopping.signalled.clear()
    stopping.raise_if_pending()  # nothing pending: nothing raised
