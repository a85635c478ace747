"""BENCHMARKS.md is what bench/benchmarks_md.py writes from bench/results/*.json."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "benchmarks_md.py"


def run(*args):
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=60
    )


def test_benchmarks_md_is_up_to_date():
    r = run("--check")
    assert r.returncode == 0, r.stderr + r.stdout


def test_check_fails_on_a_stale_file(tmp_path):
    out = tmp_path / "BENCHMARKS.md"
    assert run("--output", str(out)).returncode == 0
    written = out.read_text()
    assert run("--check", "--output", str(out)).returncode == 0
    out.write_text(written.replace("ticks/s", "ticks/min", 1))
    r = run("--check", "--output", str(out))
    assert r.returncode == 1 and "stale" in r.stderr


def test_every_result_file_is_in_benchmarks_md():
    """A result file the generator ignores would be a figure without its document."""
    text = (ROOT / "BENCHMARKS.md").read_text()
    for path in sorted((ROOT / "bench" / "results").glob("*.json")):
        stem = path.stem
        named = f"bench/results/{stem}.json" in text or f"`python bench/{stem}.py" in text
        assert named, f"{path.name} is not in BENCHMARKS.md"


def test_no_result_file_names_a_directory_of_this_machine():
    """Results are read on other machines: a path inside them is repository-relative."""
    root = str(ROOT)
    for path in sorted((ROOT / "bench" / "results").glob("*.json")) + sorted(
        (ROOT / "docs" / "results" / "data").glob("*.json")
    ):
        assert root not in path.read_text(), f"{path.name} names {root}"
