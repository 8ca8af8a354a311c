"""The bench guard's verdict on issue 26's target: the graph against floors flown right beside it."""

import pytest

from benchmarks.bench import (
    PAIRED_ROUNDS,
    PAIRED_STEPS,
    guard_report,
    history_report,
    history_row,
    paired_rounds,
    percentile,
    read_history,
    target_verdict,
)


def _floor(us, stretches=None):
    return {"us_per_tick": us, "ticks": 10000, "us_per_tick_by_chunk": stretches or [us] * 19}


def _graph(us, seconds=None):
    return {"us_per_tick": us, "cpu_us_per_tick": us, "wall_s": 1.0, "rtf": 1.0, "us_per_tick_by_second": seconds or [us] * 19}


def test_each_flight_is_held_against_the_floors_right_before_and_after_it():
    # A machine that slows down half way: floors 200, 200, 300, 300; flights 350, 500, 520.
    paired = paired_rounds([_floor(x) for x in (200, 200, 300, 300)], [_graph(x) for x in (350, 500, 520)])
    assert [r["x_floor"] for r in paired["rounds"]] == pytest.approx([350 / 200, 500 / 250, 520 / 300])
    assert paired["median_x_floor"] == pytest.approx(1.75)  # the middle of 1.733, 1.75, 2.0
    assert (paired["min_x_floor"], paired["max_x_floor"]) == pytest.approx((520 / 300, 2.0))


def test_the_quiet_ratio_holds_the_fast_stretches_of_both_against_each_other():
    # Two speeds 1.5x apart: the floor 180 or 270 us per tick, the graph 300 or 450, switching
    # within a run; every round's ratio mixes them, the quiet figures do not.
    fast_floor, slow_floor = [180.0] * 6, [270.0] * 13
    fast_graph, slow_graph = [300.0] * 5, [450.0] * 14
    floors = [_floor(250, fast_floor + slow_floor), _floor(180, fast_floor * 3 + [180.0]), _floor(270, slow_floor + slow_floor[:6])]
    graphs = [_graph(420, slow_graph + fast_graph), _graph(430, fast_graph + slow_graph)]
    paired = paired_rounds(floors, graphs)
    assert paired["quiet_floor_us_per_tick"] == 180.0 and paired["quiet_graph_us_per_tick"] == 300.0  # the 10th percentile: fast
    assert paired["quiet_x_floor"] == pytest.approx(300 / 180)
    assert paired["median_x_floor"] == pytest.approx((420 / 215 + 430 / 225) / 2)  # each round against its floors' mean


def test_the_percentile_is_numpys_linear_one():
    np = pytest.importorskip("numpy")
    rng = np.random.default_rng(7)
    for n in (1, 2, 19, 114):
        xs = list(rng.normal(200.0, 40.0, n))
        for q in (0, 10, 50, 90, 100):
            assert percentile(xs, q) == pytest.approx(np.percentile(xs, q), rel=1e-12)  # float rounding only


def test_a_round_without_its_two_floors_is_refused():
    with pytest.raises(ValueError, match="3 flights need 4 floors, got 3"):
        paired_rounds([_floor(200)] * 3, [_graph(300)] * 3)


def test_the_steps_alternate_floor_and_flight_starting_and_ending_with_a_floor():
    kinds = [kind for _key, kind, _args in PAIRED_STEPS]
    assert kinds == ["pattern"] + ["graph", "pattern"] * PAIRED_ROUNDS
    assert len({key for key, _kind, _args in PAIRED_STEPS}) == len(PAIRED_STEPS)


@pytest.mark.parametrize("tick, quiet, median, verdict", [
    (300.0, 1.74, 1.70, "met"), (500.0, 1.75, 1.75, "met"), (300.0, 1.76, 1.80, "not met"), (510.0, 1.5, 1.5, "not met"),
    (300.0, 2.46, 1.64, "undecided"), (300.0, 1.70, 1.80, "undecided")])
def test_the_target_needs_the_tick_and_both_ratios(tick, quiet, median, verdict):
    assert target_verdict(tick, quiet, median) == verdict


def test_the_guard_judges_by_the_quiet_ratio_and_shows_the_others_too(tmp_path):
    # The 120 s flight's two floors a minute apart fell in different speeds (182, 272): its ratio
    # over their mean is 1.94; the quiet stretches of the rounds say 1.70.
    floors = [_floor(x, [170.0] * 4 + [x] * 15) for x in (270, 275, 265, 280, 270, 272)]
    graphs = [_graph(x, [289.0] * 4 + [x] * 15) for x in (440, 430, 445, 450, 435)]
    r = {"machine": {"date": "2026-12-24 23:00 UTC", "commit": "abc1234", "cores": 2}, "load_before": (0.3, 0, 0), "load_after": (1.4, 0, 0),
         "graph_afsmc": _graph(441.0), "processes_lockstep": {"wall_s": 18.9},
         "pattern_events": {"us_per_tick": 227.0, "ticks": 120000, "before_us_per_tick": 182.0, "after_us_per_tick": 272.0},
         "paired": paired_rounds(floors, graphs)}
    row = history_row(r)
    text = guard_report(r, row, None)
    assert "quiet 1.70; per round median 1.61 (1.59 to 1.64); the 120 s flight over its two floors 1.94." in text
    assert ("Target met in this run: the 120 s flight's tick 441 us (<= 500); the graph over its floor 1.70 on the quiet machine "
            "and 1.61 per round (both must be <= 1.75 for met, both above for not met).") in text
    assert row["x floor"] == "1.94 (paired rounds, quiet: 1.70)"
    path = tmp_path / "BENCHMARKS.md"
    path.write_text(history_report([row]))
    assert read_history(path) == [row]  # the history keeps the row whole, its note included
