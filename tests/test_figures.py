"""Figures a reviewer can read: one colour per law everywhere, each law in its own Fig. 9 column."""

import subprocess
import sys

import numpy as np
import pytest

from heli_afsmc.palette import FALLBACK_COLORS, LAW_COLORS, law_color, law_label, series_styles


def test_every_known_law_has_its_own_colour_and_unknown_ones_a_fixed_fallback():
    assert len(set(LAW_COLORS.values())) == len(LAW_COLORS)
    assert not set(LAW_COLORS.values()) & set(FALLBACK_COLORS)
    assert law_color("AFSMC") == law_color("afsmc") == LAW_COLORS["afsmc"]
    # The fallback is a function of the name alone: the same in another process (str hash is salted per process).
    code = "from heli_afsmc.palette import law_color; print(law_color('thirdparty_mpc'), law_color('ismc'))"
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env={"PYTHONHASHSEED": "123"}).stdout.split()
    assert other == [law_color("thirdparty_mpc"), LAW_COLORS["ismc"]] and other[0] in FALLBACK_COLORS
    assert law_label("smc") == "SMC" and law_label("my_law") == "my_law"


def test_two_lines_of_one_law_keep_its_colour_and_differ_in_style():
    styles = series_styles([("AFSMC (a)", "afsmc"), ("SMC (b)", "smc"), ("AFSMC (c)", "afsmc")])
    assert styles["AFSMC (a)"][0] == styles["AFSMC (c)"][0] == LAW_COLORS["afsmc"]
    assert styles["AFSMC (a)"][1] != styles["AFSMC (c)"][1] and styles["SMC (b)"] == (LAW_COLORS["smc"], "-")


def test_the_band_holds_every_sample_and_the_mean_of_each_bucket():
    from heli_afsmc.figures import _band

    t = np.arange(60_001) / 500.0  # 120 s at 500 Hz
    y = np.where(np.arange(len(t)) % 2, 1.0, -1.0) + 0.01 * t  # chattering every tick around a slow drift
    mid, low, mean, high = _band(t, y, 600)
    assert len(mid) == 600 and np.all(low <= mean) and np.all(mean <= high)
    assert low.min() == y.min() and high.max() == y.max()
    np.testing.assert_allclose(high - low, 2.0, atol=0.01 * 0.2 + 1e-12)  # the chattering's range, plus the drift over one 0.2 s bucket
    np.testing.assert_allclose(mean, 0.01 * mid, atol=0.02)  # the drift: +-1 averages out within a bucket (1/100 samples off)


@pytest.fixture(scope="module")
def offline_flights():
    from heli_afsmc.engines.offline import fly_scenario
    from heli_common.scenario import Scenario
    from heli_controller_node.config import ControllerConfig

    cfg = ControllerConfig.from_file()
    return {c: fly_scenario(Scenario(duration_s=3.0), cfg, c).record for c in ("smc", "afsmc")}


def test_fig9_gives_each_law_its_own_column_in_its_colour_and_a_zoom_of_countable_ticks(offline_flights, tmp_path):
    import matplotlib.pyplot as plt

    from heli_afsmc import figures

    saved = {}
    real = figures.save_figure

    def keep(fig, path, **kw):
        saved[path.name] = fig
        return real(fig, path, **kw)

    figures.save_figure, orig = keep, figures.save_figure
    try:
        paths = figures.plot_all(offline_flights, tmp_path, laws={"smc": "smc", "afsmc": "afsmc"})
    finally:
        figures.save_figure = orig
    assert [p.name for p in paths] == ["fig6_position.png", "fig7_path3d.png", "fig8_error.png", "fig9_control.png"]
    fig = saved["fig9_control.png"]
    axes = fig.axes
    assert len(axes) == 4 * 3  # 4 actuators x (SMC, AFSMC, zoom)
    titles = [ax.get_title() for ax in axes[:3]] + [axes[2].get_title()]
    assert "SMC" in titles and "AFSMC" in titles
    for ax in axes:
        if ax.get_title() in ("SMC", "AFSMC"):
            law = ax.get_title().lower()
            assert ax.title.get_color() == LAW_COLORS[law]
            assert {line.get_color() for line in ax.get_lines()} == {LAW_COLORS[law]}  # that law only
    zoom = next(ax for ax in axes if ax.get_title().startswith("zoom"))
    lo, hi = (float(v) for v in zoom.get_title()[len("zoom "):-2].split("-"))
    assert hi - lo == pytest.approx(figures.ZOOM_S)
    for line in zoom.get_lines():  # one dot per tick, at most 51 in the window: steps a reader can count
        assert len(line.get_xdata()) <= 51
    legend = fig.legends[0]
    assert legend is not None and all(ax.get_legend() is None for ax in axes)  # outside the data, above the panels
    plt.close("all")
