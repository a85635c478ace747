"""One meaning per exit code (ftc_common.exit_codes): declared once, documented in one
table (docs/exit_codes.md), and the runner's --help naming the same codes."""

import re
from pathlib import Path

import pytest

from ftc_bringup.run_scenario import EXIT_CODES_HELP
from ftc_common import exit_codes

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "exit_codes.md"
ROW = re.compile(r"^\| (\d+) \| `(EXIT_\w+)` \|", re.M)
#: A row of an exit code table: the interrupted code first in its row.
TABLE_ROW = re.compile(r"^\| 130 \|", re.M)


def test_the_doc_s_table_is_the_module_s():
    assert dict((name, int(code)) for code, name in ROW.findall(DOC.read_text())) == (
        exit_codes.CODES
    )
    assert len(set(exit_codes.CODES.values())) == len(exit_codes.CODES)  # one name per code


def test_no_other_doc_repeats_the_table():
    for md in ROOT.rglob("*.md"):
        rel = md.relative_to(ROOT)
        if rel.parts[0] in {"build", "install", "log", "results", ".venv"} or md == DOC:
            continue
        assert not TABLE_ROW.search(md.read_text()), f"{rel}: link docs/exit_codes.md instead"


def test_exit_codes_are_declared_in_ftc_common_alone():
    declared = re.compile(r"^\s*(?:EXIT_\w+|[A-Z_]+_EXIT)\s*=\s*\d+\s*(?:#.*)?$", re.M)
    for path in sorted((ROOT / "src").rglob("*.py")) + sorted((ROOT / "scripts").glob("*.py")):
        if path.name == "exit_codes.py":
            continue
        assert not declared.findall(path.read_text()), f"{path.relative_to(ROOT)}"


def test_the_runner_s_help_names_the_workspace_s_codes():
    shown = {int(c) for c in re.findall(r"^  (\d+) ", EXIT_CODES_HELP, re.M)}
    runner = {"OK", "FAILED", "USAGE", "STALLED", "REFUSED", "DISK", "TIMER_GAP", "INTERRUPTED"}
    assert shown == {exit_codes.CODES[f"EXIT_{name}"] for name in runner}
