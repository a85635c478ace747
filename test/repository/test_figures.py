"""Every measured figure that the docs show comes from a stored result file.

Timings and rates live in ``bench/results/*.json`` (rendered into ``BENCHMARKS.md`` by
``python bench/benchmarks_md.py``) and the diagnosis results in ``docs/results/data/*.json``
(rendered into ``docs/results/*.md`` by ``python docs/results/render.py``).  The design
docs and the package READMEs point there instead of copying a figure, which would drift.
This test scans them for a number followed by a timing or rate unit (µs, "us per", ms,
ticks/s, runs/min, "% late", per hour, /h) and fails with file:line for each one that is
not a parameter or limit of ``ALLOWED``.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: The docs that must not hold hand-written measured figures (the rendered results,
#: BENCHMARKS.md and the generated docs/parameters.md are not among them).
DOCS = [
    "docs/decisions.md",
    "docs/observers.md",
    "docs/plants.md",
    "docs/campaigns.md",
    "docs/runner.md",
    "docs/trajectories.md",
    "docs/graph_contract.md",
    "docs/bag_analysis.md",
    "docs/playback.md",
]

_NUMBER = r"(?<![\w.])\d+(?:[.,]\d+)*(?:\s*[–-]\s*\d+(?:[.,]\d+)*)?"
_UNIT = (
    r"(?:µs\b|us per\b|ms\b|ticks/s\b|ticks per (?:wall )?second\b|runs/min\b|% late\b"
    r"|(?:(?:false )?alarms? )?per hour\b|/h\b)"
)
#: A number followed by a timing or rate unit.
FIGURE = re.compile(_NUMBER + r"\s*" + _UNIT)

#: The graph's tick and the plant's RK4 substep: the definitions every timing is stated in.
DEFINITIONS = re.compile(r"(?<![\w.])(?:1|0\.1) ms\b")

#: A parameter's value: "`name` (10 ms)", "(default 10 ms)", "default 10 ms".
PARAMETER = re.compile(
    r"(?:`[\w.]+`\s*\(|\bdefaults?:?\s*(?:\w+;\s*)?(?:\d+ and )?)" + _NUMBER + r"\s*" + _UNIT
)

#: Text fragments whose figures are parameters or limits, each with its reason.  A figure
#: is allowed only inside one of them, not anywhere on its line.
ALLOWED = [
    # the CPU wake-up latency request the runner holds in real time (`--cpu-latency`)
    "latency request of 0 µs",
    # the recorder's hand-over period to its writer process
    "every 20 ms",
    # the `sys.setswitchinterval` values tried on the writer-thread variant (parameters)
    "(0.1 / 0.5 ms)",
    # the hand-over periods tried on the writer-thread variant (parameters)
    "(2 / 5 ms)",
    # the state publisher's drawing rule: 50 Hz of simulation time
    "at least 20 ms of",
    # the paper's filter constant a of eq. 21
    "a = 2 ms",
    # `stale_ticks` (default 5) expressed in time at 1 kHz
    "5 ms at 1 kHz",
    # the bound a test asserts on the flag delay (test_diagnosis_robust.py)
    "flagged within 50 ms",
]


def scanned_files(root: Path = ROOT) -> list[Path]:
    """The design docs above and every package README."""
    return [root / d for d in DOCS] + sorted(root.glob("src/*/README.md"))


def _spans(line: str, pattern: re.Pattern[str]) -> list[tuple[int, int]]:
    return [m.span() for m in pattern.finditer(line)]


def figures_in(text: str, allowed: list[str] = ALLOWED) -> list[tuple[int, str]]:
    """(line number, figure) of every measured-looking figure outside the allowed text."""
    found = []
    for number, line in enumerate(text.splitlines(), 1):
        ok = _spans(line, DEFINITIONS) + _spans(line, PARAMETER)
        for fragment in allowed:
            start = line.find(fragment)
            while start >= 0:
                ok.append((start, start + len(fragment)))
                start = line.find(fragment, start + 1)
        for m in FIGURE.finditer(line):
            if not any(a <= m.start() and m.end() <= b for a, b in ok):
                found.append((number, m.group(0)))
    return found


def test_the_docs_hold_no_hand_written_measured_figure():
    problems = []
    for path in scanned_files():
        rel = path.relative_to(ROOT)
        for number, figure in figures_in(path.read_text(encoding="utf-8")):
            problems.append(f"{rel}:{number}: {figure!r}")
    assert not problems, (
        "measured figures written by hand (point to BENCHMARKS.md or docs/results/, "
        "or allow a parameter in test_figures.ALLOWED):\n" + "\n".join(problems)
    )


def test_a_reintroduced_timing_is_found():
    text = (
        "The plant's step is compiled.\n"
        "The whole loop took 123 µs per tick on this machine.\n"
        "Lockstep ran at 1,866 ticks/s, and 2.9 % late ticks became 0.5 % late.\n"
        "The campaign ran 263 runs/min with 1.2 false alarms per hour (0.6 /h).\n"
        "The recorder's publish costs 15 us per message; a stall of 33–38 ms.\n"
    )
    found = figures_in(text)
    assert (2, "123 µs") in found
    assert [n for n, _ in found] == [2, 3, 3, 3, 4, 4, 4, 5, 5]
    assert (4, "1.2 false alarms per hour") in found


def test_parameters_and_definitions_pass():
    text = (
        "ten RK4 steps of 0.1 ms per 1 ms tick\n"
        "longer than `timer_gap_limit` (10 ms); beyond it (default 10 ms) it is a gap\n"
        "hold a CPU wake-up latency request of 0 µs in real time\n"
    )
    assert figures_in(text) == []
    # an allowed fragment covers its own figure only, not others on the same line
    assert figures_in("every 20 ms, and it took 40 ms") == [(1, "40 ms")]
