"""``python -m ftc_analysis VERB ...``: the analysis tools under one command.

    python -m ftc_analysis paper [--out results/paper] [--modes ...]    # = make report
    python -m ftc_analysis analyze bags/<run> [--compare-headless] [--replay ...]
    python -m ftc_analysis evaluate_observers [--duration 16] [--quick]
    python -m ftc_analysis fit_diagnosis --robot panda [--runs 20] ...

Each verb is the module of its name, given the rest of the command line: ``python -m
ftc_analysis VERB ...`` runs what ``python -m ftc_analysis.VERB ...`` runs, with the same
options (``VERB --help``) and exit codes (:mod:`ftc_common.exit_codes`).  An unknown verb is
refused in one line, exit 2, before any tool is imported.
"""

from __future__ import annotations

import importlib
import sys

from ftc_common.exit_codes import EXIT_OK, EXIT_USAGE

PROG = "python -m ftc_analysis"

#: Verb -> what it does; each is the module ``ftc_analysis.<verb>`` and its ``main(argv)``.
VERBS = {
    "paper": "the paper's scenario headless in each mode: results table, figures, report",
    "analyze": "metrics and figures of a recorded bag, --compare-headless, --replay",
    "evaluate_observers": "the observer targets under noise, quantization and both schemes",
    "fit_diagnosis": "the robust method's NN weights and residual bounds for one arm",
}


def usage() -> str:
    """The command's help: its usage line and the verbs, one line each."""
    width = max(map(len, VERBS))
    verbs = "\n".join(f"  {verb:<{width}}  {what}" for verb, what in VERBS.items())
    return (
        f"usage: {PROG} VERB [ARGS ...]\n\nThe analysis tools of the FTC graph, a verb each.\n\n"
        f"verbs ({PROG} VERB --help for each one's options):\n{verbs}\n"
    )


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in ("-h", "--help"):
        print(usage(), end="")
        return EXIT_OK
    if not argv or argv[0] not in VERBS:
        given = f"unknown verb {argv[0]!r}" if argv else "no verb given"
        print(f"{PROG}: {given}; one of {', '.join(VERBS)} (--help)", file=sys.stderr)
        return EXIT_USAGE
    tool = importlib.import_module(f"ftc_analysis.{argv[0]}")
    return tool.main(argv[1:]) or EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
