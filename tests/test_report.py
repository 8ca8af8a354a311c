"""compare / metrics / plot: the report agrees with the bags, figures are drawn, progress behaves."""

import io
import json
import re

import pytest

from heli_afsmc.cli import main
from heli_afsmc.progress import Progress
from heli_controller_node import law_names


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["compare", "--engine", "graph", "--duration", "2", "--out", str(out)]) == 0
    return out


def test_comparison_agrees_with_metrics_recomputed_from_the_bags(compared, capsys):
    md = (compared / "comparison.md").read_text()
    for name in law_names():
        capsys.readouterr()
        assert main(["metrics", str(compared / name / "flight.mcap")]) == 0
        again = json.loads(capsys.readouterr().out)
        saved = json.loads((compared / name / "metrics.json").read_text())
        saved.pop("wall_time_s")
        saved.pop("memory", None)  # measured by the flight, not derivable from the bag
        assert again == saved
        assert again["controller"] == name and again["engine"] == "graph"
        row = next(line for line in md.splitlines() if line.startswith(f"| {name.upper()} | measured"))
        cells = [c.strip() for c in row.split("|")[1:-1]]
        assert float(cells[2]) == pytest.approx(again["mse_m2"], rel=1e-3)  # 4 significant digits in the table
        assert float(cells[3]) == pytest.approx(again["mae_m"], rel=1e-3)
        assert int(cells[4]) == round(again["iae_paper"])
    assert "| SMC | paper | 0.0378 | 0.0927 | 2256 |" in md and "| AFSMC | paper | 0.0209 | 0.0072 | 859 |" in md
    assert "## Definitions" in md and "differ from the paper" in md


def test_figures_are_drawn_from_the_bags(compared, tmp_path):
    for fig in ("fig6_position", "fig7_path3d", "fig8_error", "fig9_control"):
        data = (compared / f"{fig}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, fig
    assert main(["plot", str(compared / "smc" / "flight.mcap"), "--out", str(tmp_path)]) == 0
    assert len(list(tmp_path.glob("fig*.png"))) == 4


def test_metrics_of_a_missing_bag_is_one_clear_error(tmp_path, capsys):
    assert main(["metrics", str(tmp_path / "nope.mcap")]) == 2
    assert "cannot read" in capsys.readouterr().err


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_on_a_terminal_and_quiet_elsewhere(tmp_path):
    tty = _Tty()
    p = Progress("afsmc/graph", 120.0, stream=tty)
    p.update(30.0, 15.0)
    p.done()
    line = tty.getvalue()
    assert re.search(r"t = +30\.0 / 120\.0 s +2\.0x real time +ETA +45\.0 s", line)
    quiet = io.StringIO()
    q = Progress("x", 10.0, stream=quiet, file=tmp_path / "p.json")
    q.update(5.0, 1.0)
    q.done()
    assert quiet.getvalue() == ""
    assert json.loads((tmp_path / "p.json").read_text())["t_sim"] == 5.0


def test_plot_never_merges_bags_and_labels_each(compared, tmp_path, monkeypatch):
    import heli_afsmc.figures as figures

    seen = {}
    real = figures.plot_all

    def spy(records, out, **kw):
        seen.update(records)
        seen_kw.update(kw)
        return real(records, out, **kw)

    seen_kw = {}

    monkeypatch.setattr(figures, "plot_all", spy)
    bag = str(compared / "afsmc" / "flight.mcap")
    assert main(["plot", bag, bag, "--out", str(tmp_path / "two")]) == 0
    assert list(seen) == ["AFSMC (afsmc)", "AFSMC (afsmc) #2"]
    seen.clear()
    assert main(["plot", bag, str(compared / "smc" / "flight.mcap"), "--label", "mine", "--label", "theirs", "--out", str(tmp_path / "l"),
                 "--format", "svg", "--tmax", "1.5", "--zoom", "0.5:1.0"]) == 0
    assert list(seen) == ["mine", "theirs"] and seen_kw == {"zoom": (0.5, 1.0), "fmt": "svg", "tmax": 1.5,
                                                            "laws": {"mine": "afsmc", "theirs": "smc"}}
    cut = figures._until(seen["mine"], 1.5)
    assert cut.t[-1] == pytest.approx(1.5) and cut.t_command[-1] <= 1.5 and len(cut.actuators) == len(cut.t_command)
    svgs = sorted(p.name for p in (tmp_path / "l").iterdir())
    assert svgs == ["fig6_position.svg", "fig7_path3d.svg", "fig8_error.svg", "fig9_control.svg"]
    assert (tmp_path / "l" / "fig8_error.svg").read_text().lstrip().startswith("<?xml")


@pytest.mark.parametrize("argv,why", [(["--zoom", "2:1"], "--zoom"), (["--zoom", "x"], "--zoom"), (["--label", "a", "--label", "b"], "--label")])
def test_plot_options_are_checked(compared, tmp_path, capsys, argv, why):
    assert main(["plot", str(compared / "smc" / "flight.mcap"), "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err
    assert why in err and "Traceback" not in err


def test_plot_says_when_the_bags_differ_in_duration():
    from types import SimpleNamespace

    import numpy as np

    from heli_afsmc.cli import duration_note

    def rec(seconds):
        return SimpleNamespace(t=np.arange(0, int(seconds * 500) + 1) / 500)

    note = duration_note({"SMC (a)": rec(30.0), "AFSMC (b)": rec(120.0)})
    assert note == "note: the bags differ in duration (SMC (a) 30.0 s, AFSMC (b) 120.0 s); each is drawn over its own length, --tmax cuts them all"
    assert duration_note({"a": rec(30.0), "b": rec(30.002)}) is None  # one state tick apart: the same flight length
    assert duration_note({"a": rec(30.0), "b": rec(120.0)}, tmax=20.0) is None
    assert duration_note({"a": rec(30.0)}) is None


def test_report_shows_saturation_beside_the_chattering_and_names_the_limiter_bias():
    import numpy as np

    from heli_afsmc.analysis.metrics import saturation
    from heli_afsmc.report import comparison_markdown

    # Two ticks after 15 s, the second leaning 60 deg against a 35 deg limit: half the ticks limited.
    t = np.array([15.0, 15.002])
    force = np.array([[0.0, 0.0, 100.0], [0.0, 100.0 * np.sin(np.radians(60)), 100.0 * np.cos(np.radians(60))]])
    sat = saturation(t, np.zeros((2, 4)), force, 35.0, np.array([[-1.0, 2.0]] * 4), None, mass_kg=10.0)
    chat = {k: dict.fromkeys(("theta_m", "theta_t", "a_s", "b_s"), 0.0) for k in ("tv_per_s", "hf_rms")}
    m = {"mae_after_15s_m": 0.01, "max_error_after_15s_m": 0.02, "diverged": False, "chattering": chat, "saturation": sat,
         "mse_m2": 0.1, "mae_m": 0.1, "iae_paper": 1.0, "iae_m_s": 1.0, "rise_time_s": 1.0, "overshoot_pct": 0.0}
    adaptation = {"mean_after_15s": {"x": 0.1, "y": 4.0, "z": 0.0}, "std_after_15s": {"x": 0.1, "y": 0.1, "z": 0.1}}
    md = comparison_markdown({"smc": m, "afsmc": m}, adaptation)
    assert md.index("## Chattering") < md.index("### Saturation (t >= 15 s)")
    row = next(line for line in md.splitlines() if line.startswith("| AFSMC | 0.500 |"))
    bias_y = sat["limiter_bias_m_s2"]["y"]
    assert f"+0.00, {bias_y:+.2f}" in row and "0.000 / n/a" in row
    assert f"its clip adds +0.00 (x) and {bias_y:+.2f} (y) m/s^2" in md
