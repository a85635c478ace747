"""The repository's Markdown files point only at what exists and speak of the project alone.

Every relative link ``[text](target)`` must resolve from the file that holds it; every path
that starts with ``src/``, ``docs/``, ``bench/``, ``scripts/`` or ``test/`` (backticked or
not) must exist relative to the repository root, unless it is a pattern (``<run>``, ``*``,
``{a,b}``, ``$VAR``).  No Markdown file may speak of how the work went (``FORBIDDEN``), an
issue number ("issue 7", "#13"), a temporary or outside path (``/work/``, ``../shared``) or a
design file that is not in the repository (DESIGN.md).  The words of the first and the
temporary path are assembled from parts, so that this file does not contain them either.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: Directories that hold build output, environments, recorded data or run results.
SKIP_DIRS = {".git", ".venv", "build", "install", "log", "node_modules", "__pycache__"}

#: Top-level directories of run output (``docs/results/`` is documentation and is checked).
SKIP_TOP = {"results", "bags"}

#: Prefixes of repository paths that the docs name, checked from the repository root.
PATH_PREFIXES = ("src/", "docs/", "bench/", "scripts/", "test/")

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
PATH = re.compile(
    r"(?<![\w./-])((?:%s)[\w./<>*{}$,+-]*)" % "|".join(map(re.escape, PATH_PREFIXES))
)
PATTERN_CHARS = set("<>*{}$")

_WORK = "ses" + "sion"  # a period of work: history, which is git log's
_TMP = "/" + "tmp/"
WORK_LABEL = "a work " + _WORK
FORBIDDEN = [
    (re.compile(r"\b%ss?\b" % _WORK, re.IGNORECASE), WORK_LABEL),
    (re.compile(r"\bissues?\s*#?\d+", re.IGNORECASE), "an issue number"),
    (re.compile(r"(?<![\w&])#\d+\b"), "an issue number"),
    (re.compile(re.escape(_TMP)), "a temporary path"),
    (re.compile(r"/work/"), "a path outside the repository"),
    (re.compile(r"\.\./shared"), "a path outside the repository"),
    (re.compile(r"DESIGN\.md"), "a design file not in the repository"),
]


def markdown_files(root: Path = ROOT) -> list[Path]:
    """Every ``*.md`` of the repository, outside build output, environments and results."""
    found = []
    for path in sorted(root.rglob("*.md")):
        rel = path.relative_to(root)
        if any(part in SKIP_DIRS for part in rel.parts[:-1]) or rel.parts[0] in SKIP_TOP:
            continue
        found.append(path)
    return found


def link_problems(md: Path, root: Path = ROOT) -> list[str]:
    """Relative links and repository paths in ``md`` that do not exist."""
    problems = []
    for lineno, line in enumerate(md.read_text(encoding="utf-8").splitlines(), 1):
        for target in LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue  # URL, mailto:, or an anchor of this page
            path = target.split("#", 1)[0]
            if path and not (md.parent / path).exists():
                problems.append(f"{md.relative_to(root)}:{lineno}: link to missing {target}")
        for token in PATH.findall(LINK.sub(" ", line)):
            token = token.rstrip(".,;:")
            if PATTERN_CHARS & set(token):
                continue
            if not (root / token).exists():
                problems.append(f"{md.relative_to(root)}:{lineno}: missing path {token}")
    return problems


def wording_problems(md: Path, root: Path = ROOT) -> list[str]:
    """Lines of ``md`` that speak of the work's history, issues, temporary or outside paths."""
    problems = []
    for lineno, line in enumerate(md.read_text(encoding="utf-8").splitlines(), 1):
        for pattern, what in FORBIDDEN:
            m = pattern.search(line)
            if m:
                problems.append(f"{md.relative_to(root)}:{lineno}: {what}: {m.group(0)!r}")
    return problems


def test_markdown_files_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in markdown_files()}
    assert {
        "README.md",
        "BENCHMARKS.md",
        "docs/graph_contract.md",
        "docs/results/paper.md",
    } <= names


@pytest.mark.parametrize("md", markdown_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_links_and_paths_exist(md):
    assert link_problems(md) == []


@pytest.mark.parametrize("md", markdown_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_history_or_outside_paths(md):
    assert wording_problems(md) == []


def test_the_checks_catch_what_they_are_for(tmp_path):
    """The checks fail on each kind of problem (so that a pass means something)."""
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "there.md").write_text("x\n")
    md = tmp_path / "README.md"
    md.write_text(
        "[ok](docs/there.md) [ok](docs/there.md#part) [web](https://example.org) [a](#top)\n"
        "[bad](docs/missing.md)\n"
        "see `docs/there.md`, `bench/results/<script>.json` and `src/gone.py`\n"
        "run `python scripts/absent.py --flag`\n"
        f"In {_WORK} 5 we fixed issue 7 (#13), see {_TMP}x, ../shared/y and DESIGN.md.\n"
    )
    links = link_problems(md, tmp_path)
    assert links == [
        "README.md:2: link to missing docs/missing.md",
        "README.md:3: missing path src/gone.py",
        "README.md:4: missing path scripts/absent.py",
    ]
    words = wording_problems(md, tmp_path)
    assert [w.split(": ")[1] for w in words] == [
        WORK_LABEL,
        "an issue number",
        "an issue number",
        "a temporary path",
        "a path outside the repository",
        "a design file not in the repository",
    ]
