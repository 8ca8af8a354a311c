"""README sections generated from the code and from the outputs they cite.

A generated section of README.md sits between two markers::

    <!-- generated: NAME ... -->
    ...
    <!-- end generated: NAME -->

and is exactly what :data:`SECTIONS` renders for NAME. A section drawn from a run's output renders
from a tracked copy under ``docs/results/``, whose marker names the file, the command that made
it and the commit it was made at; ``tests/test_readme_tables.py`` fails when a section no longer
matches what it cites. Each section's files come from one make target (:data:`TARGETS`: ``make
demo`` writes out/paper, ``make sweep`` out/sweep, ``make bench`` out/bench, ``make gains``
out/gains, ``make study`` out/study: its copies go into ``docs/results/study/``, since make demo's
small front writes a front.md too). To refresh after any of them (``make readme`` passes every one of those directories
that exists)::

    python -m heli_afsmc.readme_tables --update --from out/paper --from out/sweep   # copy the outputs, rewrite the sections
    python -m heli_afsmc.readme_tables --check                                      # exit 1 naming each stale section

A ``--from`` directory must hold every file of each target it holds files of; one that holds
none of them, or only part of one target's, is refused (one line, exit 2). A section whose
cited files are the same bytes as its tracked copies keeps the commit its marker names (a
``make readme`` after ``make sweep`` does not re-date ``make demo``'s sections); a changed one
takes ``--commit`` or, by default, this checkout's HEAD. A section whose files were never
copied renders one line saying which target makes them. Without ``--from`` the update
re-renders from the tracked copies (a code change to a table's format, or to the topic
registry).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
RESULTS = ROOT / "docs" / "results"
MARKER = re.compile(r"<!-- generated: (?P<name>[\w-]+)(?P<note>[^\n]*?) -->\n(?P<body>.*?)<!-- end generated: (?P=name) -->", re.S)
NOTE_COMMIT = re.compile(r" at commit (?P<commit>\S+)$")
NOT_MEASURED = "not measured"
RENDER_ERRORS = (OSError, ValueError, KeyError, TypeError, AttributeError, IndexError)
"""What a cited file that is not what its section reads raises while rendering."""

TARGETS: dict[str, str] = {"make demo": "out/paper", "make sweep": "out/sweep", "make bench": "out/bench", "make gains": "out/gains",
                           "make study": "out/study"}
"""Each make target whose outputs the README cites, and the directory it writes them into."""

TRACKED_UNDER: dict[str, str] = {"make study": "study"}
"""Targets whose tracked copies live in a subdirectory of ``docs/results`` (their file names are
another target's too: make study's front.md is also in make demo's out/paper)."""

WRITTEN_BY_TOO: dict[str, str] = {"make study": "make demo"}
"""Targets whose files another target writes too (make demo flies a small front, front.md): a
directory holding the whole of that other target's files is that target's, not this one's."""


class SourceError(ValueError):
    """A ``--from`` directory that cannot refresh the README: one line for the user."""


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


def markdown_part(path: Path, heading: str, level: int = 2) -> list[str]:
    """The lines of markdown file ``path`` under its first heading of ``level`` that starts with
    ``heading``, up to the next heading of that level or above, blank lines at both ends cut."""
    lines = path.read_text().splitlines()
    mark = "#" * level + " "
    start = next((i for i, line in enumerate(lines) if line.startswith(mark + heading)), None)
    if start is None:
        raise ValueError(f"{path} has no section '{mark}{heading}'")
    end = next((i for i in range(start + 1, len(lines)) if re.match(f"#{{1,{level}}} ", lines[i])), len(lines))
    part = lines[start + 1:end]
    while part and not part[0].strip():
        part.pop(0)
    while part and not part[-1].strip():
        part.pop()
    return part


def file_part(name: str, heading: str, level: int = 2) -> Callable[[Path], str]:
    """The part of output ``name`` under its ``HEADING...`` line of ``level`` (:func:`markdown_part`);
    figure links point into ``docs/`` (where ``--update --from`` copies the figures)."""

    def render(results: Path) -> str:
        return "\n".join(markdown_part(results / name, heading, level)).replace("](fig", "](docs/fig") + "\n"

    return render


def comparison_part(heading: str, level: int = 2) -> Callable[[Path], str]:
    """The part of ``comparison.md`` under its ``## HEADING...`` line (or ``### `` at ``level`` 3)."""
    return file_part("comparison.md", heading, level)


SWEEP_PARTS = ("Success and tracking error after 15 s", "Chattering (", "Paired:")
"""The parts of sweep.md the README shows (:func:`heli_afsmc.sweep_report.sweep_markdown`'s ``## `` headings)."""


def sweep_summary(results: Path) -> str:
    """sweep.md's opening (what was flown, its package and commit; not the run's timing line) and
    its :data:`SWEEP_PARTS`, their headings one level down (``### ``); a part sweep.md has not
    (no chattering columns, a single controller: no pairs) is left out."""
    path = results / "sweep.md"
    lines = path.read_text().splitlines()
    first = next((i for i, line in enumerate(lines) if line.startswith("## ")), len(lines))
    blocks = [line for line in lines[1:first] if line.strip() and not line.startswith("Run: ")]
    for heading in SWEEP_PARTS:
        title = next((line for line in lines if line.startswith("## " + heading)), None)
        if title is None:
            if heading == SWEEP_PARTS[0]:
                raise ValueError(f"{path} has no section '## {heading}': not a sweep's report")
            continue
        blocks += ["#" + title, "\n".join(markdown_part(path, heading))]
    return "\n\n".join(blocks) + "\n"


def _value(fmt: str, *values) -> str:
    """``fmt`` with ``values``, or :data:`NOT_MEASURED` when any is missing."""
    return NOT_MEASURED if any(v is None for v in values) else fmt.format(*values)


def _at(r: dict, *keys):
    for k in keys:
        if not isinstance(r, dict) or r.get(k) is None:
            return None
        r = r[k]
    return r


REALTIME_ROWS = (("realtime_processes_500", "processes engine, pace 1.0, 500 Hz"),
                 ("realtime_processes_500_default_scheduler", "processes engine, pace 1.0, 500 Hz, default scheduler (`--fifo-priority 0`)"),
                 ("realtime_in_process_500", "in-process graph, pace 1.0, 500 Hz"),
                 ("realtime_processes_250", "processes engine, pace 1.0, 250 Hz"),
                 ("realtime_processes_100", "processes engine, pace 1.0, 100 Hz"))
"""benchmarks/bench.py's real-time flights (AFSMC, the paper's 120 s), by their key in bench.json."""


def _realtime(x: dict | None) -> str:
    rt = _at(x, "realtime")
    if not rt:
        return NOT_MEASURED
    ticks, commanded = rt.get("ticks"), rt.get("ticks_commanded")
    pct = 100.0 * commanded / ticks if ticks and commanded is not None else None
    out = _value("real-time factor {:.3f}, latency p99 {:.2f} ms, {:.2f} % of ticks commanded, failsafe hold / trim events {} / {}",
                 rt.get("realtime_factor"), rt.get("latency_p99_ms"), pct, rt.get("failsafe_hold_events"), rt.get("failsafe_trim_events"))
    mae, lockstep = x.get("mae_after_15s_m"), x.get("lockstep_mae_after_15s_m")
    if out != NOT_MEASURED and mae is not None and lockstep is not None:
        out += f"; MAE after 15 s {1e3 * mae:.1f} mm (lockstep {1e3 * lockstep:.1f} mm)"
    return out


def speed_table(results: Path) -> str:
    """The speed figures of ``bench.json`` (benchmarks/bench.py, ``make bench``) in one table; a
    figure the file has not is "not measured"."""
    r = json.loads((results / "bench.json").read_text())
    m = r.get("machine") or {}
    load = [_at(r, k) for k in ("load_before", "load_after")]
    head = (f"`make bench` on {m.get('date', '?')}, commit {m.get('commit', '?')}: {m.get('cpu', '?')}, {m.get('cores', '?')} cores"
            + (f"; load average (1 min) before / after the run {load[0][0]:.1f} / {load[1][0]:.1f}" if all(load) else "")
            + (f"; the run took {m['bench_wall_min']} min" if m.get("bench_wall_min") is not None else "")
            + ". These figures move with the machine's load.")
    rows: list[tuple[str, str]] = []
    offline = [k for k in r if k.startswith("offline_")]
    for k in offline or ["offline_"]:
        rows.append((f"offline engine, {k[len('offline_'):].upper() or 'every law'}, 120 s",
                     _value("{:.2f} s wall, {:.0f} sim s per wall s", _at(r, k, "wall_s"), _at(r, k, "rtf"))))
    for k, label in (("graph_afsmc", "in-process graph, EventsExecutor (the default), AFSMC, 120 s"),
                     ("graph_single_afsmc", "in-process graph, SingleThreadedExecutor, AFSMC, 120 s")):
        rows.append((label, _value("{:.0f} us per tick (sim seconds 1 to the end), {:.2f} sim s per wall s (set-up included)",
                                   _at(r, k, "us_per_tick"), _at(r, k, "rtf"))))
    around = _at(r, "pattern_events", "before_us_per_tick"), _at(r, "pattern_events", "after_us_per_tick")
    rows.append(("its floor: the graph's message pattern with no work in it, per tick",
                 "EventsExecutor " + _value("{:.0f} us", _at(r, "pattern_events", "us_per_tick"))
                 + (f" (the mean of {around[0]:.0f} and {around[1]:.0f} us: the flight's ticks right before it and right after it)"
                    if None not in around else "")
                 + ", SingleThreadedExecutor " + _value("{:.0f} us", _at(r, "pattern_single", "us_per_tick"))))
    paired = r.get("paired")
    rows.append(("the graph over its floor, paired rounds (20 s flights, each between two floors of its ticks)",
                 _value("{:.2f} on the quiet machine (the quickest tenth of the flights' seconds against that of the floors' stretches), "
                        "{:.2f} the median of {} rounds",
                        _at(paired, "quiet_x_floor"), _at(paired, "median_x_floor"), len(_at(paired, "rounds") or []) or None)))
    rows.append(("a bare publish -> callback round trip, EventsExecutor, median",
                 "CDR bytes (what the graph sends) " + _value("{:.1f} us", _at(r, "floor_events_raw", "median_us"))
                 + ", rclpy message objects " + _value("{:.1f} us", _at(r, "floor_events_msg", "median_us"))))
    p = r.get("processes_lockstep")
    rows.append(("processes engine, lockstep, AFSMC, 20 s",
                 _value("{:.1f} s wall (start-up included), {:.2f} sim s per wall s", _at(p, "wall_s"), _at(p, "rtf"))
                 + "; state -> actuator latency " + _value("{:.2f} ms median, {:.2f} ms p99", _at(p, "latency_median_ms"), _at(p, "latency_p99_ms"))))
    steps = [k for k in r if k.startswith("steps_")]
    rows.append(("controller step, median (one call of the control loop)",
                 ", ".join(f"{k[len('steps_'):].upper()} " + _value("{:.1f} us", _at(r, k, "median_us")) for k in steps) or NOT_MEASURED))
    rows += [(label, _realtime(r.get(k))) for k, label in REALTIME_ROWS]
    for k, hz in (("floor_processes_500", 500), ("floor_processes_250", 250)):
        x = r.get(k)
        rows.append((f"its floor: the empty pattern as five processes, pace 1.0, {hz} Hz",
                     _value("real-time factor {:.3f}, latency p99 {:.2f} ms, {:.2f} % of ticks commanded",
                            _at(x, "rtf"), _at(x, "latency_p99_ms"), _at(x, "commanded_pct"))))
    for k, label in (("live_off", "no live view"), ("live_server", "`--live`, no client"),
                     ("live_client", "`--live`, a client subscribed to every channel")):
        rows.append((f"live view, in-process lockstep AFSMC 10 s: {label}",
                     _value("{:.0f} us per tick wall, {:.0f} us CPU", _at(r, k, "wall_us_per_tick"), _at(r, k, "cpu_us_per_tick"))))
    return "\n".join([head, "", "| what | measured |", "|---|---|"] + [f"| {a} | {b} |" for a, b in rows]) + "\n"


def _n(v, fmt: str = "{:.2f}") -> str:
    return "n/a" if v is None else fmt.format(v)


def gains_table(results: Path) -> str:
    """The switching-gain table of ``bounds.json`` (``heli-afsmc bounds --design --json``, ``make
    gains``): per law and channel the bound, D, eta, margin, the bound with the clip, the plain
    max |LP r| and the plant that sets the bound; per law its rounds, the channels that fail and
    the tilt-limited fraction. ``n/a``: a flight of the class did not complete."""
    from heli_afsmc.analysis.bounds import CHANNELS, TILT_LIMITED_WARN
    from heli_controller_node import law_names

    data = json.loads((results / "bounds.json").read_text())
    known = [k for k, v in data.items() if isinstance(v, dict) and isinstance(v.get("channels"), dict)]
    if not known:
        raise ValueError(f"{results / 'bounds.json'} has no law's channels: not the output of heli-afsmc bounds --json")
    laws = [n for n in law_names() if n in known] + sorted(set(known) - set(law_names()))
    lines = ["| controller | channel | bound | D | eta | margin (of bound + D) | bound with clip | plain max abs(LP r) | set by |",
             "|---|---|---|---|---|---|---|---|---|"]
    notes = []
    for law in laws:
        d = data[law]
        for ch in CHANNELS:
            c = d["channels"][ch]
            rel = "" if c.get("margin_rel") is None else f" ({100 * c['margin_rel']:.1f} %)"
            lines.append(f"| {law.upper()} | {ch} | {_n(c['bound'])} | {_n(c['D'], '{:g}')} | {_n(c['eta'], '{:.1f}')} | "
                         f"{_n(c['margin'], '{:+.2f}')}{rel} | {_n(c['bound_with_clip'])} | {_n(c['plain_lp_r'])} | {c['set_by']} |")
        fail = [ch for ch in CHANNELS if not d["channels"][ch]["pass"]]
        fail_clip = [ch for ch in CHANNELS if not d["channels"][ch]["pass_with_clip"]]
        rounds = d.get("design_rounds")
        tilt = d.get("tilt_limited_fraction")
        notes.append(f"- {law.upper()}: " + (f"{len(rounds)} design round{'s' if len(rounds) != 1 else ''}; " if rounds else "the configured gains; ")
                     + ("eta >= bound + D on every channel" if not fail else f"eta < bound + D on {', '.join(fail)}")
                     + ("; with the clip, on every channel too" if not fail_clip else f"; with the clip it fails on {', '.join(fail_clip)}")
                     + ("" if tilt is None else f"; desired force on the tilt limit on at most {100 * tilt:.1f} % of the ticks after 15 s "
                        f"({d.get('tilt_limited_set_by')})" + (f", above the {100 * TILT_LIMITED_WARN:g} % at which bounds warns"
                                                               if d.get("on_tilt_limit") else "")) + ".")
    margin = data.get("design_margin")
    head = [] if margin is None else [f"The rule's margin: {100 * margin:g} % of bound + D; the margin column is eta - (bound + D).", ""]
    return "\n".join(head + lines + [""] + notes) + "\n"


def study_front(results: Path) -> str:
    """make study's front.md under its title: what was flown, the verdict (its heading left out:
    the README's section heads it), Fig. 12 (tracked beside it) and the table of every point."""
    lines = (results / "front.md").read_text().splitlines()
    if not lines or not lines[0].startswith("# Fronts"):
        raise ValueError(f"{results / 'front.md'} is not the front.md of heli-afsmc study front")
    body = [line for line in lines[1:] if line != "## Verdict"]
    text = "\n".join(body).strip("\n").replace("](fig", f"]({STUDY_DOCS}/fig")
    return re.sub(r"\n{3,}", "\n\n", text) + "\n"


STUDY_DOCS = str((RESULTS / TRACKED_UNDER["make study"]).relative_to(ROOT))
"""Where make study's tracked copies (front.md and its figure) live, as the README links them."""

TRACKED_FIGURES: dict[str, tuple[str, ...]] = {"make study": ("fig12_front.png",)}
"""Figures tracked beside a target's files (make demo's go into docs/: :data:`DEMO_FIGURES`)."""

DEMO = "make demo (out/paper/comparison.md)"
DEMO_FIGURES = ("fig8_error.png", "fig9_control.png", "fig10_actuator_lag.png", "fig11_control_servo.png", "fig12_front.png")
"""Figures of ``make demo`` the README shows, copied into docs/ by ``--update --from``."""


@dataclass(frozen=True)
class Section:
    """``render(results_dir)`` -> the section's text; ``outputs``: the files it cites, copied by
    ``--update --from`` from the directory of ``target`` (a key of :data:`TARGETS`); ``command``:
    what makes them."""

    render: Callable[[Path], str]
    outputs: tuple[str, ...] = ()
    command: str | None = None
    target: str | None = None


ACTUATORS = "heli-afsmc study actuators --out out/paper (make demo)"
SECTIONS: dict[str, Section] = {
    "topics": Section(lambda _results: topic_table()),
    "actuators": Section(actuator_table, ("actuators.json",), ACTUATORS, "make demo"),
    "actuator-findings": Section(actuator_findings, ("actuators.json",), ACTUATORS, "make demo"),
    "verdict": Section(comparison_part("Verdict"), ("comparison.md",), DEMO, "make demo"),
    "table3": Section(comparison_part("Table 3"), ("comparison.md",), DEMO, "make demo"),
    "after-transient": Section(comparison_part("After the transient"), ("comparison.md",), DEMO, "make demo"),
    "reproduced": Section(comparison_part("What is reproduced"), ("comparison.md",), DEMO, "make demo"),
    "saturation": Section(comparison_part("Saturation", 3), ("comparison.md",), DEMO, "make demo"),
    "robustness": Section(file_part("robustness.md", "The paper's flight"), ("robustness.md",),
                          "heli-afsmc study robustness --out out/paper (make demo)", "make demo"),
    "suites": Section(file_part("robustness.md", "Sensor suites"), ("robustness.md",),
                      "heli-afsmc study robustness --out out/paper (make demo)", "make demo"),
    "sweep": Section(sweep_summary, ("sweep.md",), "heli-afsmc sweep config/sweeps/robustness.yaml --out out/sweep (make sweep)", "make sweep"),
    "speed": Section(speed_table, ("bench.json",), "python -m benchmarks.bench (make bench)", "make bench"),
    "study-front": Section(study_front, ("front.md",), "heli-afsmc study front --out out/study (make study)", "make study"),
    "gains": Section(gains_table, ("bounds.json",), "heli-afsmc bounds --design --json out/gains/bounds.json (make gains)", "make gains"),
}


def target_files(target: str) -> tuple[str, ...]:
    """Every file of ``target`` that a section cites, in the order the sections name them."""
    return tuple(dict.fromkeys(f for s in SECTIONS.values() if s.target == target for f in s.outputs))


def tracked(results: Path, target: str | None) -> Path:
    """Where the tracked copies of ``target``'s files live under ``results``."""
    return results / TRACKED_UNDER[target] if target in TRACKED_UNDER else results


def render(name: str, results: Path = RESULTS, source: Path | None = None) -> str:
    """Section ``name`` from the tracked copies under ``results`` (or from the run directory
    ``source``); one line naming the target that makes them when they were never copied."""
    sec = SECTIONS[name]
    results = source if source is not None else tracked(results, sec.target)
    if any(not (results / f).is_file() for f in sec.outputs):
        return f"Not measured yet: run `{sec.target}`, then `make readme`.\n"
    return sec.render(results)


def sections(text: str) -> dict[str, tuple[str, str]]:
    """``{name: (note, body)}`` of the generated sections in a README's ``text``."""
    return {m["name"]: (m["note"], m["body"]) for m in MARKER.finditer(text)}


def stale(readme: Path = README, results: Path = RESULTS) -> list[str]:
    """One line per generated section of ``readme`` that does not match what it renders (or is unknown)."""
    out = []
    for name, (_note, body) in sections(readme.read_text()).items():
        if name not in SECTIONS:
            out.append(f"{readme.name}: section {name!r} is not one of {', '.join(SECTIONS)}")
            continue
        try:
            want = render(name, results)
        except RENDER_ERRORS as exc:
            out.append(f"{readme.name}: section {name!r} cannot be rendered from {results}: {type(exc).__name__}: {exc}")
            continue
        if body != want:
            out.append(f"{readme.name}: section {name!r} does not match what it cites; run python -m heli_afsmc.readme_tables --update")
    return out


def plan(dirs: Sequence[Path]) -> dict[str, Path]:
    """``{make target: the directory its files are copied from}`` for the ``--from`` directories.

    Raises :class:`SourceError` for a directory that is not one, holds none of any target's
    files, or only part of one target's, and for two directories holding the same target's files."""
    out: dict[str, Path] = {}
    for d in dirs:
        if not d.is_dir():
            raise SourceError(f"{d} is not a directory")
        held = False
        for target in TARGETS:
            files = target_files(target)
            have = [f for f in files if (d / f).is_file()]
            other = WRITTEN_BY_TOO.get(target)
            if not have or (other is not None and all((d / f).is_file() for f in target_files(other))):
                continue
            missing = [f for f in files if f not in have]
            if missing:
                raise SourceError(f"{d} has {', '.join(have)} but not {', '.join(missing)}: run {target} (it writes them into {TARGETS[target]})")
            if target in out:
                raise SourceError(f"{out[target]} and {d} both hold the files of {target}; give one of them")
            out[target] = d
            held = True
        if not held:
            raise SourceError(f"{d} holds none of the files the README cites ("
                              + "; ".join(f"{t} writes {', '.join(target_files(t))} into {o}" for t, o in TARGETS.items()) + ")")
    return out


def _commit() -> str:
    try:
        sha = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return sha + ("+changes" if dirty else "")


def _cited(readme: Path, results: Path, sec: Section) -> str:
    results = tracked(results, sec.target)
    return ", ".join(str((results / f).relative_to(readme.parent)) if results.is_relative_to(readme.parent) else str(results / f)
                     for f in sec.outputs)


def update(readme: Path = README, results: Path = RESULTS, sources: Sequence[Path] = (), commit: str | None = None) -> list[str]:
    """Rewrite every generated section of ``readme``; with ``sources`` (run output directories,
    :func:`plan`) the sections of their targets render from them and the files they cite are
    copied into ``results``. A section whose files are the same bytes as their tracked copies
    keeps its marker's commit; a changed one takes ``commit`` (default: HEAD). Every section is
    rendered before anything is copied or written: a file that cannot be rendered raises
    :class:`SourceError` and changes nothing. Returns the names whose body changed."""
    where = plan(sources)
    changed_files = {(t, f) for t, d in where.items() for f in target_files(t)
                     if not (tracked(results, t) / f).is_file() or (tracked(results, t) / f).read_bytes() != (d / f).read_bytes()}
    changed = []

    def one(m: re.Match) -> str:
        name, note = m["name"], m["note"]
        sec = SECTIONS.get(name)
        if sec is None:
            return m.group(0)
        src = where.get(sec.target, tracked(results, sec.target))
        if sec.outputs:
            cited = _cited(readme, results, sec)
            old = NOTE_COMMIT.search(note)
            if not all((src / f).is_file() for f in sec.outputs):
                note = f" from {cited}, made by `{sec.command}` (not made yet)"
            elif sec.target in where or old is None:
                keep = old is not None and not changed_files & {(sec.target, f) for f in sec.outputs}
                note = f" from {cited}, made by `{sec.command}` at commit {old['commit'] if keep else commit or _commit()}"
        try:
            body = render(name, source=src)
        except RENDER_ERRORS as exc:
            raise SourceError(f"section {name!r} cannot be rendered from {src}: {type(exc).__name__}: {exc}") from exc
        if body != m["body"]:
            changed.append(name)
        return f"<!-- generated: {name}{note} -->\n{body}<!-- end generated: {name} -->"

    text = MARKER.sub(one, readme.read_text())
    for target, d in where.items():
        into = tracked(results, target)
        into.mkdir(parents=True, exist_ok=True)
        for f in target_files(target) + TRACKED_FIGURES.get(target, ()):
            if (d / f).is_file():
                shutil.copyfile(d / f, into / f)
    readme.write_text(text)
    return changed


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m heli_afsmc.readme_tables", description=__doc__.split("\n")[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--check", action="store_true", help="exit 1 naming each README section that no longer matches what it cites")
    g.add_argument("--update", action="store_true", help="rewrite the README's generated sections")
    p.add_argument("--from", dest="sources", type=Path, action="append", default=[], metavar="DIR",
                   help="with --update: copy the cited outputs from this run directory first "
                   "(repeatable: out/paper, out/sweep, out/bench, out/gains, out/study)")
    p.add_argument("--commit", default=None, help="with --from: the commit the changed outputs were made at (default: this checkout's HEAD)")
    args = p.parse_args(argv)
    if args.check and (args.sources or args.commit):
        p.error("--from and --commit apply to --update")
    if args.check:
        problems = stale()
        for line in problems:
            print(line, file=sys.stderr)
        return 1 if problems else 0
    try:
        changed = update(sources=args.sources, commit=args.commit)
    except SourceError as exc:
        print(f"readme_tables: {exc}", file=sys.stderr)
        return 2
    demo = plan(args.sources).get("make demo")
    for f in DEMO_FIGURES if demo is not None else ():
        if (demo / f).is_file():
            shutil.copyfile(demo / f, ROOT / "docs" / f)
    print(f"README.md: rewrote {', '.join(changed) if changed else 'nothing (every section matched)'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
