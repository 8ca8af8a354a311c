"""The README's generated sections match what they cite: the topic registry, the outputs of make
demo, make sweep, make bench and make gains (tracked copies in docs/results)."""

import json
import re
import shutil

import numpy as np
import pytest

from heli_afsmc import readme_tables
from heli_afsmc.readme_tables import README, RESULTS, SECTIONS, TARGETS, SourceError, plan, render, sections, stale, target_files, tracked, update

from .actuator_summary import synthetic_summary

COMMIT = "abc1234"  # the commit a refreshed section's marker names (update's commit argument)


def test_every_generated_section_of_the_readme_matches_what_it_cites():
    assert set(sections(README.read_text())) == set(SECTIONS)  # every section is in the README once
    assert stale() == []  # refresh: python -m heli_afsmc.readme_tables --update [--from out/paper ...]


def test_the_topic_table_lists_every_topic_of_the_registry():
    from heli_common.ros import topics

    body = sections(README.read_text())["topics"][1]
    listed = [line.split("|")[1].strip() for line in body.splitlines()[2:]]
    assert listed == list(topics.TYPES | topics.SUITE_TYPES | topics.SCENE_TYPES | topics.OTHER_TYPES)
    for t in (topics.ACTUATORS_APPLIED, topics.PUBLISHER_MATCHES, topics.RECORDER_READY, topics.SETPOINT):
        assert t in listed


def test_a_cited_section_names_its_file_command_and_commit_or_that_it_was_never_made():
    for name, (note, _body) in sections(README.read_text()).items():
        sec = SECTIONS[name]
        if not sec.outputs:
            continue
        assert all(f"{tracked(RESULTS, sec.target).relative_to(README.parent) / f}" in note for f in sec.outputs), name
        assert f"`{sec.command}`" in note, name
        made = all((tracked(RESULTS, sec.target) / f).is_file() for f in sec.outputs)
        assert ("at commit " in note) == made and ("(not made yet)" in note) != made, name


def test_every_cited_file_belongs_to_one_make_target_and_its_directory():
    for sec in SECTIONS.values():
        assert (sec.target is None) == (not sec.outputs)
        assert sec.target is None or sec.target in TARGETS
    assert target_files("make demo") == ("actuators.json", "comparison.md", "robustness.md")
    assert [target_files(t) for t in ("make sweep", "make bench", "make gains", "make study")] == [
        ("sweep.md",), ("bench.json",), ("bounds.json",), ("front.md",)]
    assert tracked(RESULTS, "make study") == RESULTS / "study" and tracked(RESULTS, "make demo") == RESULTS


@pytest.fixture
def copy(tmp_path):
    """README and its tracked outputs copied, actuators.json a synthetic summary of the study's
    layout (:mod:`tests.actuator_summary`) and the copy's sections rendered from it."""
    readme = tmp_path / "README.md"
    shutil.copyfile(README, readme)
    results = tmp_path / "docs" / "results"
    shutil.copytree(RESULTS, results)
    (results / "actuators.json").write_text(json.dumps(synthetic_summary(lambda c, law, case: law == "smooth" and case == "servo")))
    update(readme, results)
    return readme, results


def demo_run(results, where):
    """``where`` holding a copy of make demo's tracked outputs (an unchanged run)."""
    where.mkdir(parents=True)
    for f in target_files("make demo"):
        shutil.copyfile(results / f, where / f)
    return where


def note(readme, name):
    return sections(readme.read_text())[name][0]


def test_a_changed_output_makes_its_section_stale_and_update_from_a_run_refreshes_it(copy, tmp_path):
    readme, results = copy
    run = demo_run(results, tmp_path / "out" / "paper")
    tracked = (results / "actuators.json").read_text()
    summary = json.loads(tracked)
    row = next(r for r in summary["rows"] if r["held"] == r["plants"])
    row["held"] -= 1  # a new run with other numbers: a row that lost a plant
    (run / "actuators.json").write_text(json.dumps(summary))
    assert stale(readme, results) == []
    before = note(readme, "verdict")
    shutil.copyfile(run / "actuators.json", results / "actuators.json")
    problems = stale(readme, results)
    assert len(problems) == 2 and all("does not match" in p for p in problems)  # the table and the findings
    (results / "actuators.json").write_text(tracked)  # back to the tracked copy: the run is new
    assert sorted(update(readme, results, [run], commit=COMMIT)) == ["actuator-findings", "actuators"]
    assert stale(readme, results) == []
    assert f"| {row['held']}/{row['plants']} (" in sections(readme.read_text())["actuators"][1]
    # actuators.json changed: its sections name the commit given; comparison.md did not: its sections keep theirs
    assert note(readme, "actuators").endswith(f"at commit {COMMIT}") and note(readme, "verdict") == before


def test_the_robustness_and_saturation_sections_follow_their_files(copy, tmp_path):
    readme, results = copy
    run = demo_run(results, tmp_path / "paper")
    body = sections(readme.read_text())["robustness"][1]
    assert body.startswith("| flight | controller | MSE (m^2) |") and "| turbulence + noise | AFSMC |" in body
    robustness = (run / "robustness.md").read_text()
    row = next(line for line in robustness.splitlines() if line.startswith("| turbulence + noise | SMC |"))
    (run / "robustness.md").write_text(robustness.replace(row, row.replace("| SMC |", "| SMC | 9.99 |", 1)))
    comparison = (run / "comparison.md").read_text()
    assert comparison.count("### Saturation (t >= 15 s)") == 1
    (run / "comparison.md").write_text(comparison.replace("(n/a: the ideal profile has none)", "(n/a: none)"))
    for f in ("robustness.md", "comparison.md"):
        shutil.copyfile(run / f, results / f)
    assert sorted(p.split("'")[1] for p in stale(readme, results)) == ["robustness", "saturation"]
    assert sorted(update(readme, results, [run], commit=COMMIT)) == ["robustness", "saturation"]
    assert "| SMC | 9.99 |" in sections(readme.read_text())["robustness"][1]
    assert sections(readme.read_text())["saturation"][1].rstrip().endswith("(n/a: none).")


def sweep_report(where):
    """make sweep's sweep.md of four samples flown by two laws, written by the sweep's own report."""
    from heli_afsmc.sweep import spec_from_dict
    from heli_afsmc.sweep_report import sweep_markdown

    spec = spec_from_dict({"samples": 4, "seed": 7, "scenario": {"duration_s": 20.0}, "dimensions": {"plant_scale.m": {"uniform": [0.8, 1.2]}},
                           "controllers": [{"name": "smc"}, {"name": "afsmc"}]}, source="fixture.yaml")
    rows = [{"sample": i, "controller": c, "controller_name": c, "status": "diverged" if (i, c) == (3, "smc") else "ok",
             "success": (i, c) != (3, "smc"), "mae_after_15s_m": 0.01 * (i + 1) / (j + 1), "chattering.hf_rms_u.Tm_N": 10.0 + i + j,
             "sample.plant_scale.m": 0.8 + 0.1 * i, "git_commit": "feed123", "package_version": "0.1.0"}
            for i in range(4) for j, c in enumerate(("smc", "afsmc"))]

    class Run:
        flown, workers, wall_s, warm_s = 8, 2, 3.5, {"w": 1.5}

    where.mkdir(parents=True, exist_ok=True)
    (where / "sweep.md").write_text(sweep_markdown(rows, spec, Run()))
    return where


def test_the_sweep_section_is_sweep_mds_tables_without_its_timing(copy, tmp_path):
    readme, results = copy
    run = sweep_report(tmp_path / "out" / "sweep")
    results.joinpath("sweep.md").unlink(missing_ok=True)
    update(readme, results)
    assert sections(readme.read_text())["sweep"][1] == "Not measured yet: run `make sweep`, then `make readme`.\n"
    assert update(readme, results, [run], commit=COMMIT) == ["sweep"]
    body = sections(readme.read_text())["sweep"][1]
    text = (run / "sweep.md").read_text()
    table = next(line for line in text.splitlines() if line.startswith("| smc | 4 | 3 |"))  # 3 of 4 succeeded, 1 diverged
    pair = next(line for line in text.splitlines() if line.startswith("| smc | afsmc |"))
    assert table in body and pair in body and "| afsmc | Tm_N |" in body and "commit feed123" in body
    assert "### Success and tracking error after 15 s" in body and "### Paired: " in body and "### Chattering (`chattering.hf_rms_u" in body
    assert "Run: " not in body and "flights/s" not in body and "Sensitivity" not in body  # the run's timing and the rest stay in sweep.md
    assert note(readme, "sweep").endswith(f"made by `{SECTIONS['sweep'].command}` at commit {COMMIT}")
    assert stale(readme, results) == []
    (results / "sweep.md").write_text(text.replace(table, table.replace("| 4 | 3 |", "| 4 | 4 |")))
    assert stale(readme, results) == ["README.md: section 'sweep' does not match what it cites; run python -m heli_afsmc.readme_tables --update"]


BENCH = {"machine": {"cpu": "Xeon", "cores": 2, "commit": "feed123", "date": "2026-12-18 10:00 UTC", "bench_wall_min": 42.0},
         "load_before": [1.0, 1.0, 1.0], "load_after": [2.0, 1.5, 1.0],
         "offline_afsmc": {"wall_s": 0.18, "rtf": 664.3}, "offline_smc": {"wall_s": 0.15, "rtf": 788.1},
         "steps_afsmc": {"median_us": 3.4, "p99_us": 11.6}, "steps_smc": {"median_us": 1.7, "p99_us": 2.9},
         "graph_afsmc": {"wall_s": 48.0, "rtf": 2.5, "us_per_tick": 785.0}, "pattern_events": {"us_per_tick": 287.0},
         "processes_lockstep": {"wall_s": 31.8, "rtf": 0.63, "latency_median_ms": 1.355, "latency_p99_ms": None},
         "realtime_processes_500": {"control_hz": 500, "mae_after_15s_m": 0.0056, "lockstep_mae_after_15s_m": 0.0049,
                                    "realtime": {"realtime_factor": 0.999, "latency_p99_ms": 2.28, "ticks": 60000, "ticks_commanded": 59964,
                                                 "failsafe_hold_events": 0, "failsafe_trim_events": 0}},
         "live_off": {"wall_us_per_tick": 800.0, "cpu_us_per_tick": 790.0}}
"""A bench.json with the keys and layout benchmarks/bench.py writes, some of its rows left out."""


def test_the_speed_section_says_not_measured_until_a_bench_run_and_then_renders_its_figures(copy, tmp_path):
    readme, results = copy
    results.joinpath("bench.json").unlink(missing_ok=True)
    update(readme, results)
    assert sections(readme.read_text())["speed"][1] == "Not measured yet: run `make bench`, then `make readme`.\n"
    assert note(readme, "speed").endswith("(not made yet)") and stale(readme, results) == []
    run = tmp_path / "out" / "bench"
    run.mkdir(parents=True)
    (run / "bench.json").write_text(json.dumps(BENCH))
    assert update(readme, results, [run], commit=COMMIT) == ["speed"]
    body = sections(readme.read_text())["speed"][1]
    rows = dict(tuple(c.strip() for c in line.strip("|").split(" | ")) for line in body.splitlines()[4:])
    assert body.startswith("`make bench` on 2026-12-18 10:00 UTC, commit feed123: Xeon, 2 cores")
    assert rows["offline engine, AFSMC, 120 s"] == "0.18 s wall, 664 sim s per wall s"
    assert rows["in-process graph, EventsExecutor (the default), AFSMC, 120 s"].startswith("785 us per tick")
    assert rows["in-process graph, SingleThreadedExecutor, AFSMC, 120 s"] == "not measured"
    assert rows["its floor: the graph's message pattern with no work in it, per tick"] == "EventsExecutor 287 us, SingleThreadedExecutor not measured"
    assert rows["processes engine, lockstep, AFSMC, 20 s"].endswith("state -> actuator latency not measured")  # no latency in the plant's log
    assert rows["controller step, median (one call of the control loop)"] == "AFSMC 3.4 us, SMC 1.7 us"
    assert rows["processes engine, pace 1.0, 500 Hz"].startswith("real-time factor 0.999, latency p99 2.28 ms, 99.94 % of ticks commanded")
    assert rows["processes engine, pace 1.0, 100 Hz"] == "not measured"
    assert rows["live view, in-process lockstep AFSMC 10 s: no live view"] == "800 us per tick wall, 790 us CPU"
    assert stale(readme, results) == []
    (results / "bench.json").write_text(json.dumps(BENCH | {"offline_smc": {"wall_s": 0.3, "rtf": 400.0}}))
    assert stale(readme, results) == ["README.md: section 'speed' does not match what it cites; run python -m heli_afsmc.readme_tables --update"]


def bounds_json(where, tilt: float = 0.995):
    """make gains' bounds.json for SMC and AFSMC, written by the code bounds --design --json runs:
    each law's ControllerBounds.to_dict of two plants, with its rounds, through the CLI's writer."""
    from heli_afsmc.analysis.bounds import DESIGN_MARGIN, DESIGN_STEP, ControllerBounds, CornerFlight
    from heli_afsmc.cli import _write_json

    def law(name, eta, bound):
        b = ControllerBounds(name, np.array(eta), np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]))
        bound = np.array(bound)
        b.corners += [CornerFlight("nominal", {}, 0.8 * bound, 0.9 * bound, 0.5 * bound, "complete", 0.004, 0.9 * tilt),
                      CornerFlight("m+ rotor-", {"m": 1.2}, bound, bound + [4.0, 4.0, 0, 0, 0, 0], 0.6 * bound, "complete", 0.005, tilt)]
        return b.to_dict() | {"design_rounds": [[1.1] * 6, list(eta)]}

    where.mkdir(parents=True, exist_ok=True)
    _write_json(where / "bounds.json", {"scenario": {}, "corners": {"nominal": {}, "m+ rotor-": {"m": 1.2}}, "design_margin": DESIGN_MARGIN,
                                        "design_step": DESIGN_STEP,
                                        "smc": law("smc", [11.0, 13.6, 11.6, 18.0, 12.9, 9.0], [8.99, 11.32, 9.2, 15.95, 10.85, 7.12]),
                                        "afsmc": law("afsmc", [10.1, 14.6, 5.7, 16.0, 12.0, 2.4], [8.04, 12.04, 4.39, 13.79, 11.11, 2.15])})
    return where


def test_the_gains_section_is_the_design_table_of_bounds_json(copy, tmp_path):
    from heli_afsmc.analysis.bounds import CHANNELS

    readme, results = copy
    results.joinpath("bounds.json").unlink(missing_ok=True)
    run = bounds_json(tmp_path / "out" / "gains")
    assert "gains" in update(readme, results, [run], commit=COMMIT)
    body = sections(readme.read_text())["gains"][1]
    rows = [line.split(" | ") for line in body.splitlines() if line.startswith("| SMC |") or line.startswith("| AFSMC |")]
    assert [(r[0][2:], r[1]) for r in rows] == [(law, ch) for law in ("AFSMC", "SMC") for ch in CHANNELS]  # JSON keys sorted, rows not
    smc_x = next(r for r in rows if r[0] == "| SMC" and r[1] == "x")
    # bound 8.99 + D 1 against eta 11.0: margin 1.01, 10.1 % of 9.99; the clip adds 4 on x, y; plain is 0.6 x the bound
    assert smc_x[2:] == ["8.99", "1", "11.0", "+1.01 (10.1 %)", "12.99", "5.39", "m+ rotor- |"]
    assert "- SMC: 2 design rounds; eta >= bound + D on every channel; with the clip it fails on x, y; desired force on the " \
           "tilt limit on at most 99.5 % of the ticks after 15 s (m+ rotor-), above the 5 % at which bounds warns." in body
    assert "The rule's margin: 10 % of bound + D" in body
    assert stale(readme, results) == []
    bounds_json(run, tilt=0.02)
    shutil.copyfile(run / "bounds.json", results / "bounds.json")
    assert stale(readme, results) == ["README.md: section 'gains' does not match what it cites; run python -m heli_afsmc.readme_tables --update"]
    assert update(readme, results, [run]) == ["gains"] and "at most 2.0 % of the ticks after 15 s (m+ rotor-)." in sections(readme.read_text())["gains"][1]


def test_a_hand_edited_table_is_stale_and_an_unknown_section_is_named(copy):
    readme, results = copy
    text = readme.read_text()
    body = sections(text)["topics"][1]
    readme.write_text(text.replace(body, body.replace("sim time, published", "sim time, sent")))
    assert stale(readme, results) == ["README.md: section 'topics' does not match what it cites; run python -m heli_afsmc.readme_tables --update"]
    readme.write_text(readme.read_text() + "\n<!-- generated: nope -->\nx\n<!-- end generated: nope -->\n")
    assert any("'nope' is not one of" in p for p in stale(readme, results))


def test_from_directories_are_planned_per_target_and_refused_when_they_hold_none_or_part(copy, tmp_path):
    _readme, results = copy
    paper = demo_run(results, tmp_path / "paper")
    sweep = sweep_report(tmp_path / "sweep")
    assert plan([paper, sweep]) == {"make demo": paper, "make sweep": sweep}
    both = demo_run(results, tmp_path / "both")
    sweep_report(both)
    assert plan([both]) == {"make demo": both, "make sweep": both}  # one directory may hold several targets' files
    partial = tmp_path / "partial"
    partial.mkdir()
    shutil.copyfile(results / "comparison.md", partial / "comparison.md")
    refusals = {"none": (tmp_path / "empty", "holds none of the files the README cites"),
                "part": (partial, "has comparison.md but not actuators.json, robustness.md: run make demo (it writes them into out/paper)"),
                "file": (paper / "comparison.md", "is not a directory")}
    (tmp_path / "empty").mkdir()
    for where, words in refusals.values():
        with pytest.raises(SourceError, match=re.escape(words)):
            plan([where])
    with pytest.raises(SourceError, match="both hold the files of make demo"):
        plan([paper, both])
    with pytest.raises(SourceError) as exc:
        plan([tmp_path / "empty"])
    for target, out in TARGETS.items():  # the refusal says what each target writes, and where
        assert f"{target} writes {', '.join(target_files(target))} into {out}" in str(exc.value)


def test_a_file_that_cannot_be_rendered_is_refused_and_changes_nothing(copy, tmp_path):
    readme, results = copy
    run = tmp_path / "gains"
    run.mkdir()
    (run / "bounds.json").write_text(json.dumps({"smc": {"rho": "no channels"}}))
    text, had = readme.read_text(), (results / "bounds.json").is_file()
    with pytest.raises(SourceError, match="section 'gains' cannot be rendered from .*not the output of heli-afsmc bounds --json"):
        update(readme, results, [run])
    assert readme.read_text() == text and (results / "bounds.json").is_file() == had


def test_the_command_line_checks_and_refuses_a_run_without_the_outputs(tmp_path, capsys):
    assert readme_tables.main(["--check"]) == 0
    text = README.read_text()
    partial = tmp_path / "paper"
    partial.mkdir()
    shutil.copyfile(RESULTS / "actuators.json", partial / "actuators.json")
    for where, words in ((tmp_path, "holds none of the files the README cites"), (partial, "but not comparison.md, robustness.md: run make demo")):
        assert readme_tables.main(["--update", "--from", str(where)]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1 and err.endswith("\n")
    assert README.read_text() == text
    with pytest.raises(SystemExit):
        readme_tables.main(["--check", "--from", str(tmp_path)])
    assert render("speed", tmp_path) == "Not measured yet: run `make bench`, then `make readme`.\n"


def front_md(where, mae: str = "3.65"):
    """make study's front.md in the layout heli_afsmc.front.front_markdown writes (title, what was
    flown, ``## Verdict``, its lines, Fig. 12, the point table), and its figure."""
    where.mkdir(parents=True, exist_ok=True)
    (where / "front.md").write_text("\n".join([
        "# Fronts: tracking against control activity over an ensemble", "", "`heli-afsmc study front`: smc, afsmc over 50 plants.", "",
        "Activity = hf(Tm) / T0 + ...", "", "## Verdict", "", "- At matched activity: AFSMC's MAE is 0.232 x SMC's.", "",
        "![Fig. 12](fig12_front.png)", "", "| controller | law | s | MAE after 15 s (mm) |", "|---|---|---|---|",
        f"| afsmc | sign | 0.25 | {mae} (3.2-4.1) |", ""]))
    (where / "fig12_front.png").write_bytes(b"png")
    return where


def test_the_study_front_section_is_make_studys_front_md_tracked_apart_from_make_demos(copy, tmp_path):
    readme, results = copy
    study = front_md(tmp_path / "out" / "study")
    paper = demo_run(results, tmp_path / "out" / "paper")
    front_md(paper, mae="9.99")  # make demo's small front writes a front.md too: out/paper stays make demo's
    assert plan([paper, study]) == {"make demo": paper, "make study": study}
    shutil.rmtree(results / "study", ignore_errors=True)
    update(readme, results)
    assert sections(readme.read_text())["study-front"][1] == "Not measured yet: run `make study`, then `make readme`.\n"
    assert "study-front" in update(readme, results, [paper, study], commit=COMMIT)
    body = sections(readme.read_text())["study-front"][1]
    assert body.startswith("`heli-afsmc study front`: smc, afsmc over 50 plants.\n\nActivity")
    assert "# Fronts" not in body and "## Verdict" not in body and "| afsmc | sign | 0.25 | 3.65 (3.2-4.1) |" in body
    assert "![Fig. 12](docs/results/study/fig12_front.png)" in body  # tracked beside its front.md, not over make demo's Fig. 12
    assert (results / "study" / "front.md").read_bytes() == (study / "front.md").read_bytes()
    assert (results / "study" / "fig12_front.png").is_file() and "9.99" not in (results / "study" / "front.md").read_text()
    assert note(readme, "study-front") == (" from docs/results/study/front.md, made by "
                                           f"`{SECTIONS['study-front'].command}` at commit {COMMIT}")
    assert stale(readme, results) == []
    (results / "study" / "front.md").write_text((study / "front.md").read_text().replace("3.65", "3.66"))
    assert stale(readme, results) == ["README.md: section 'study-front' does not match what it cites; run python -m heli_afsmc.readme_tables --update"]
    (paper / "front.md").unlink()
    assert plan([paper]) == {"make demo": paper}  # make demo's files alone: no study in it
    other = front_md(tmp_path / "other")
    (other / "front.md").write_text("# Other\n")
    with pytest.raises(SourceError, match="not the front.md of heli-afsmc study front"):
        update(readme, results, [other])


def test_the_floor_row_says_it_was_taken_around_the_flight_when_it_was(copy, tmp_path):
    readme, results = copy
    run = tmp_path / "out" / "bench"
    run.mkdir(parents=True)
    around = dict(BENCH, pattern_events={"us_per_tick": 163.0, "ticks": 120000, "before_us_per_tick": 172.0, "after_us_per_tick": 154.0})
    (run / "bench.json").write_text(json.dumps(around))
    update(readme, results, [run], commit=COMMIT)
    body = sections(readme.read_text())["speed"][1]
    rows = dict(tuple(c.strip() for c in line.strip("|").split(" | ")) for line in body.splitlines()[4:])
    assert rows["its floor: the graph's message pattern with no work in it, per tick"] == (
        "EventsExecutor 163 us (the mean of 172 and 154 us: the flight's ticks right before it and right after it), "
        "SingleThreadedExecutor not measured")


def test_the_paired_rounds_row_shows_both_ratios_or_that_they_were_not_measured(copy, tmp_path):
    readme, results = copy
    run = tmp_path / "out" / "bench"
    run.mkdir(parents=True)
    row = "the graph over its floor, paired rounds (20 s flights, each between two floors of its ticks)"
    for bench, expected in ((BENCH, "not measured"),
                            (dict(BENCH, paired={"quiet_x_floor": 1.7649, "median_x_floor": 1.6412, "rounds": [{}] * 5}),
                             "1.76 on the quiet machine (the quickest tenth of the flights' seconds against that of the floors' stretches), "
                             "1.64 the median of 5 rounds")):
        (run / "bench.json").write_text(json.dumps(bench))
        update(readme, results, [run], commit=COMMIT)
        body = sections(readme.read_text())["speed"][1]
        rows = dict(tuple(c.strip() for c in line.strip("|").split(" | ")) for line in body.splitlines()[4:])
        assert rows[row] == expected
