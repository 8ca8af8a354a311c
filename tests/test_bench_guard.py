"""The bench guard's verdict on issue 26's target: the graph against floors flown right beside it."""

import pytest

from benchmarks.bench import (
    PAIRED_ROUNDS,
    PAIRED_STEPS,
    guard_report,
    history_row,
    paired_rounds,
    read_history,
    history_report,
    target_met,
)


def _floor(us):
    return {"us_per_tick": us, "ticks": 10000}


def _graph(us):
    return {"us_per_tick": us, "cpu_us_per_tick": us, "wall_s": 1.0, "rtf": 1.0}


def test_each_flight_is_held_against_the_floors_right_before_and_after_it():
    # A machine that slows down half way: floors 200, 200, 300, 300; flights 350, 500, 520.
    paired = paired_rounds([_floor(x) for x in (200, 200, 300, 300)], [_graph(x) for x in (350, 500, 520)])
    assert [r["x_floor"] for r in paired["rounds"]] == pytest.approx([350 / 200, 500 / 250, 520 / 300])
    assert paired["median_x_floor"] == pytest.approx(1.75)  # the middle of 1.733, 1.75, 2.0
    assert (paired["min_x_floor"], paired["max_x_floor"]) == pytest.approx((520 / 300, 2.0))


def test_a_round_without_its_two_floors_is_refused():
    with pytest.raises(ValueError, match="3 flights need 4 floors, got 3"):
        paired_rounds([_floor(200)] * 3, [_graph(300)] * 3)


def test_the_steps_alternate_floor_and_flight_starting_and_ending_with_a_floor():
    kinds = [kind for _key, kind, _args in PAIRED_STEPS]
    assert kinds == ["pattern"] + ["graph", "pattern"] * PAIRED_ROUNDS
    assert len({key for key, _kind, _args in PAIRED_STEPS}) == len(PAIRED_STEPS)


@pytest.mark.parametrize("tick, median, met", [(300.0, 1.74, True), (300.0, 1.76, False), (510.0, 1.5, False), (500.0, 1.75, True)])
def test_the_target_is_the_tick_and_the_paired_median(tick, median, met):
    assert target_met(tick, median) is met


def test_the_guard_judges_by_the_paired_rounds_and_shows_the_bracket_too(tmp_path):
    # The 120 s flight's two floors a minute apart fell in different spells (182, 272): its ratio
    # over their mean is 1.94, while each round's flight against its own floors is about 1.6.
    r = {"machine": {"date": "2026-12-24 23:00 UTC", "commit": "abc1234", "cores": 2}, "load_before": (0.3, 0, 0), "load_after": (1.4, 0, 0),
         "graph_afsmc": _graph(441.0), "processes_lockstep": {"wall_s": 18.9},
         "pattern_events": {"us_per_tick": 227.0, "ticks": 120000, "before_us_per_tick": 182.0, "after_us_per_tick": 272.0},
         "paired": paired_rounds([_floor(x) for x in (270, 275, 265, 280, 270, 272)], [_graph(x) for x in (440, 430, 445, 450, 435)])}
    row = history_row(r)
    text = guard_report(r, row, None)
    assert "the 120 s flight over its two floors 1.94" in text
    assert "Target met in this run: the 120 s flight's tick 441 us (<= 500), the paired rounds' median 1.61x the floor (<= 1.75)." in text
    assert row["x floor"] == "1.94 (paired rounds: median 1.61)"
    path = tmp_path / "BENCHMARKS.md"
    path.write_text(history_report([row]))
    assert read_history(path) == [row]  # the history keeps the row whole, its note included
