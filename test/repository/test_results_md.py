"""docs/results/*.md and README.md's results table are what docs/results/render.py writes
from docs/results/data/*.json."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "docs" / "results" / "render.py"
DATA = ROOT / "docs" / "results" / "data"


def run(*args):
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=60
    )


def test_rendered_files_are_up_to_date():
    r = run("--check")
    assert r.returncode == 0, r.stderr + r.stdout


def test_check_fails_on_a_stale_file(tmp_path):
    readme = tmp_path / "README.md"
    shutil.copy(ROOT / "README.md", readme)
    args = ("--out-dir", str(tmp_path), "--readme", str(readme))
    assert run(*args).returncode == 0
    assert run("--check", *args).returncode == 0
    paper = tmp_path / "paper.md"
    paper.write_text(paper.read_text().replace("0.002", "0.001", 1))
    r = run("--check", *args)
    assert r.returncode == 1 and "stale" in r.stderr and "paper.md" in r.stderr


def test_every_result_file_is_rendered():
    """A stored result no rendered file names would be a figure without its document."""
    text = "".join(p.read_text() for p in (ROOT / "docs" / "results").glob("*.md"))
    for path in sorted(DATA.glob("*.json")):
        stem = path.stem
        named = f"docs/results/data/{stem}.json" in text or (
            stem.startswith("paper_") and "docs/results/data/paper_<robot>_<method>.json" in text
        )
        assert named, f"{path.name} is in no file of docs/results"
        assert "command" in json.loads(path.read_text()), f"{path.name} names no command"


def test_readme_table_is_rendered():
    text = (ROOT / "README.md").read_text()
    assert "<!-- results/render.py: begin" in text and "<!-- results/render.py: end -->" in text
