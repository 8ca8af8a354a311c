"""README sections generated from the code and from the outputs they cite.

A generated section of README.md sits between two markers::

    <!-- generated: NAME ... -->
    ...
    <!-- end generated: NAME -->

and is exactly what :data:`SECTIONS` renders for NAME. A section drawn from a run's output (the
actuator study's ``actuators.json``) renders from a tracked copy under ``docs/results/``, whose
marker names the command that made it and the commit it was made at; ``tests/test_readme_tables.py``
fails when a section no longer matches what it cites. To refresh after ``make demo``::

    python -m heli_afsmc.readme_tables --update --from out/paper   # copy the outputs, rewrite the sections
    python -m heli_afsmc.readme_tables --check                     # exit 1 naming each stale section

Without ``--from`` the update re-renders from the tracked copies (a code change to a table's
format, or to the topic registry).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
RESULTS = ROOT / "docs" / "results"
MARKER = re.compile(r"<!-- generated: (?P<name>[\w-]+)(?P<note>[^\n]*?) -->\n(?P<body>.*?)<!-- end generated: (?P=name) -->", re.S)


def topic_table() -> str:
    """The README's topic table: every topic of :mod:`heli_common.ros.topics` with its type and content."""
    from heli_common.ros import topics

    types = topics.TYPES | topics.SUITE_TYPES | topics.SCENE_TYPES | topics.OTHER_TYPES
    missing = sorted(set(types) - set(topics.CONTENT))
    if missing:
        raise ValueError(f"topics.CONTENT has no description of {', '.join(missing)}")
    lines = ["| topic | type | content |", "|---|---|---|"]
    lines += [f"| {t} | {types[t]} | {topics.CONTENT[t]} |" for t in types]
    return "\n".join(lines) + "\n"


def actuator_table(results: Path) -> str:
    from heli_afsmc.study import actuator_table as table

    return "\n".join(table(json.loads((results / "actuators.json").read_text()))) + "\n"


def actuator_findings(results: Path) -> str:
    from heli_afsmc.study import findings

    return "".join(f"- {line}\n" for line in findings(json.loads((results / "actuators.json").read_text())))


def comparison_part(heading: str) -> Callable[[Path], str]:
    """The part of ``comparison.md`` under its ``## HEADING...`` line, up to the next ``## ``
    heading; its figure links point into ``docs/`` (where ``--update --from`` copies the figures)."""

    def render(results: Path) -> str:
        lines = (results / "comparison.md").read_text().splitlines()
        start = next((i for i, line in enumerate(lines) if line.startswith("## " + heading)), None)
        if start is None:
            raise ValueError(f"{results / 'comparison.md'} has no section '## {heading}'")
        end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
        body = "\n".join(lines[start + 1:end]).strip("\n").replace("](fig", "](docs/fig")
        return body + "\n"

    return render


DEMO = "make demo (out/paper/comparison.md)"
DEMO_FIGURES = ("fig8_error.png", "fig9_control.png", "fig12_front.png")
"""Figures of ``make demo`` the README shows, copied into docs/ by ``--update --from``."""


@dataclass(frozen=True)
class Section:
    """``render(results_dir)`` -> the section's text; ``outputs``: the files it cites, copied by ``--update --from``;
    ``command``: what makes them."""

    render: Callable[[Path], str]
    outputs: tuple[str, ...] = ()
    command: str | None = None


SECTIONS: dict[str, Section] = {
    "topics": Section(lambda _results: topic_table()),
    "actuators": Section(actuator_table, ("actuators.json",), "heli-afsmc study actuators --out out/paper (make demo)"),
    "actuator-findings": Section(actuator_findings, ("actuators.json",), "heli-afsmc study actuators --out out/paper (make demo)"),
    "verdict": Section(comparison_part("Verdict"), ("comparison.md",), DEMO),
    "table3": Section(comparison_part("Table 3"), ("comparison.md",), DEMO),
    "after-transient": Section(comparison_part("After the transient"), ("comparison.md",), DEMO),
    "reproduced": Section(comparison_part("What is reproduced"), ("comparison.md",), DEMO),
}


def sections(text: str) -> dict[str, tuple[str, str]]:
    """``{name: (note, body)}`` of the generated sections in a README's ``text``."""
    return {m["name"]: (m["note"], m["body"]) for m in MARKER.finditer(text)}


def stale(readme: Path = README, results: Path = RESULTS) -> list[str]:
    """One line per generated section of ``readme`` that does not match what it renders (or is unknown)."""
    out = []
    for name, (_note, body) in sections(readme.read_text()).items():
        if name not in SECTIONS:
            out.append(f"{readme.name}: section {name!r} is not one of {', '.join(SECTIONS)}")
        elif body != SECTIONS[name].render(results):
            out.append(f"{readme.name}: section {name!r} does not match what it cites; run python -m heli_afsmc.readme_tables --update")
    return out


def _commit() -> str:
    try:
        sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return sha + ("+changes" if dirty else "")


def update(readme: Path = README, results: Path = RESULTS, source: Path | None = None) -> list[str]:
    """Rewrite every generated section of ``readme``; with ``source`` (a run's output directory)
    first copy the outputs each section cites into ``results``. Returns the names rewritten."""
    text = readme.read_text()
    commit = _commit()
    changed = []

    def one(m: re.Match) -> str:
        name, note = m["name"], m["note"]
        sec = SECTIONS.get(name)
        if sec is None:
            return m.group(0)
        if source is not None and sec.outputs:
            results.mkdir(parents=True, exist_ok=True)
            for f in sec.outputs:
                shutil.copyfile(source / f, results / f)
            cited = ", ".join(str((results / f).relative_to(readme.parent)) if results.is_relative_to(readme.parent) else str(results / f)
                              for f in sec.outputs)
            note = f" from {cited}, made by `{sec.command}` at commit {commit}"
        body = sec.render(results)
        if body != m["body"]:
            changed.append(name)
        return f"<!-- generated: {name}{note} -->\n{body}<!-- end generated: {name} -->"

    readme.write_text(MARKER.sub(one, text))
    return changed


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m heli_afsmc.readme_tables", description=__doc__.split("\n")[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--check", action="store_true", help="exit 1 naming each README section that no longer matches what it cites")
    g.add_argument("--update", action="store_true", help="rewrite the README's generated sections")
    p.add_argument("--from", dest="source", type=Path, help="with --update: copy the cited outputs from this run directory first (out/paper)")
    args = p.parse_args(argv)
    if args.check:
        problems = stale()
        for line in problems:
            print(line, file=sys.stderr)
        return 1 if problems else 0
    if args.source is not None:
        missing = [f for s in SECTIONS.values() for f in s.outputs if not (args.source / f).is_file()]
        if missing:
            print(f"readme_tables: {args.source} has no {', '.join(missing)}; run make demo first", file=sys.stderr)
            return 2
    changed = update(source=args.source)
    if args.source is not None:
        for f in DEMO_FIGURES:
            if (args.source / f).is_file():
                shutil.copyfile(args.source / f, ROOT / "docs" / f)
    print(f"README.md: rewrote {', '.join(changed) if changed else 'nothing (every section matched)'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
