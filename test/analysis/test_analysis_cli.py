"""``python -m ftc_analysis VERB``: every verb reaches its tool (its ``--help`` exits 0 and
is the tool's own), and an unknown verb is refused with the usage exit code in one line."""

import subprocess
import sys

import pytest

from ftc_analysis import __main__ as analysis
from ftc_common.exit_codes import EXIT_OK, EXIT_USAGE

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("verb", sorted(analysis.VERBS))
def test_each_verb_s_help_is_its_tool_s_and_exits_0(verb, capsys):
    with pytest.raises(SystemExit) as done:
        analysis.main([verb, "--help"])
    assert done.value.code == EXIT_OK
    out = capsys.readouterr().out
    assert out.startswith("usage: ") and "-h, --help" in out, out
    assert not out.startswith(f"usage: {analysis.PROG}"), out  # the tool's, not the dispatcher's


def test_help_lists_every_verb(capsys):
    assert analysis.main(["--help"]) == EXIT_OK
    out = capsys.readouterr().out
    for verb in analysis.VERBS:
        assert f"\n  {verb} " in out, out


@pytest.mark.parametrize("argv", [["nosuch"], []])
def test_unknown_or_missing_verb_exits_with_the_usage_code_in_one_line(argv, capsys):
    assert analysis.main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("python -m ftc_analysis: ") and "paper" in err


def test_python_dash_m_ftc_analysis_exits_with_the_usage_code():
    r = subprocess.run(
        [sys.executable, "-m", "ftc_analysis", "nosuch"], capture_output=True, text=True
    )
    assert r.returncode == EXIT_USAGE, r.stderr
    assert r.stderr.splitlines() == [
        "python -m ftc_analysis: unknown verb 'nosuch'; one of "
        + ", ".join(analysis.VERBS)
        + " (--help)"
    ]
