"""The README's generated sections match what they cite: the topic registry, the study's output."""

import json
import shutil

import pytest

from heli_afsmc import readme_tables
from heli_afsmc.readme_tables import README, RESULTS, SECTIONS, sections, stale, update


def test_every_generated_section_of_the_readme_matches_what_it_cites():
    found = sections(README.read_text())
    assert {"topics", "actuators", "actuator-findings"} <= set(found)
    assert stale() == []  # refresh: python -m heli_afsmc.readme_tables --update [--from out/paper]


def test_the_topic_table_lists_every_topic_of_the_registry():
    from heli_common.ros import topics

    body = sections(README.read_text())["topics"][1]
    listed = [line.split("|")[1].strip() for line in body.splitlines()[2:]]
    assert listed == list(topics.TYPES | topics.SUITE_TYPES | topics.SCENE_TYPES | topics.OTHER_TYPES)
    for t in (topics.ACTUATORS_APPLIED, topics.PUBLISHER_MATCHES, topics.RECORDER_READY, topics.SETPOINT):
        assert t in listed


def test_a_cited_section_names_its_command_and_commit():
    note = sections(README.read_text())["actuators"][0]
    assert "docs/results/actuators.json" in note and "heli-afsmc study actuators" in note and "at commit " in note


@pytest.fixture
def copy(tmp_path):
    readme = tmp_path / "README.md"
    shutil.copyfile(README, readme)
    results = tmp_path / "docs" / "results"
    shutil.copytree(RESULTS, results)
    return readme, results


def test_a_changed_output_makes_its_section_stale_and_update_from_a_run_refreshes_it(copy, tmp_path):
    readme, results = copy
    run = tmp_path / "out" / "paper"
    run.mkdir(parents=True)
    summary = json.loads((results / "actuators.json").read_text())
    flight = next(f for f in summary["flights"] if not f["diverged"])
    flight["mae_after_15s_m"] *= 2  # a new run with other numbers
    (run / "actuators.json").write_text(json.dumps(summary))
    shutil.copyfile(results / "comparison.md", run / "comparison.md")  # the run's comparison, unchanged
    assert stale(readme, results) == []
    shutil.copyfile(run / "actuators.json", results / "actuators.json")
    problems = stale(readme, results)
    assert len(problems) == 2 and all("does not match" in p for p in problems)  # the table and the findings
    assert sorted(update(readme, results, source=run)) == ["actuator-findings", "actuators"]
    assert stale(readme, results) == []
    assert f"{1000 * flight['mae_after_15s_m']:.1f}" in sections(readme.read_text())["actuators"][1]


def test_a_hand_edited_table_is_stale_and_an_unknown_section_is_named(copy):
    readme, results = copy
    text = readme.read_text()
    body = sections(text)["topics"][1]
    readme.write_text(text.replace(body, body.replace("sim time, published", "sim time, sent")))
    assert stale(readme, results) == ["README.md: section 'topics' does not match what it cites; run python -m heli_afsmc.readme_tables --update"]
    readme.write_text(readme.read_text() + "\n<!-- generated: nope -->\nx\n<!-- end generated: nope -->\n")
    assert any("'nope' is not one of" in p for p in stale(readme, results))


def test_the_command_line_checks_and_refuses_a_run_without_the_outputs(tmp_path, capsys):
    assert readme_tables.main(["--check"]) == 0
    assert readme_tables.main(["--update", "--from", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "has no actuators.json" in err and "\n" == err[-1] and err.count("\n") == 1
    assert set(SECTIONS) >= {"topics", "actuators"}
