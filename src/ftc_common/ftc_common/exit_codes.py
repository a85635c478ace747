"""Exit codes: one meaning per code, for every command-line tool of the workspace.

The scenario runner, the analysis, the bag tools, the recorder and its writer process, the
player, the campaign, the fault injector's client and the graph container all exit with
these, so a script (or a CI job) reads a status the same way whichever tool it ran.  Each
tool uses the codes that can happen to it; none gives a code another meaning.

====  ================  ==================================================================
code  name              meaning
====  ================  ==================================================================
0     EXIT_OK           done: the run completed, the check passed, the file was written
1     EXIT_FAILED       the work was done and failed: a node exited, the graph did not
                        connect, the recorder missed messages, a check or target failed
2     EXIT_USAGE        refused before anything was done: a bad option, input file,
                        scenario or ``--set`` override, a bag the tool cannot read, no
                        node to talk to (argparse's own code for a bad command line)
3     EXIT_STALLED      the graph stopped making progress (``run_scenario
                        --stall-timeout``)
4     EXIT_REFUSED      a node refused input, or a publisher the graph contract does not
                        name was on an input
5     EXIT_DISK         a bag or a result could not be written (read-only, no space left)
6     EXIT_TIMER_GAP    real time: the plant's timer had a gap longer than its limit
130   EXIT_INTERRUPTED  interrupted by Ctrl-C (SIGINT) or SIGTERM (128 + SIGINT, as a
                        shell reports it)
====  ================  ==================================================================

ROS-free, no imports: ``arm_model``, which this package depends on, cannot import it and
uses the same numbers (0, 2) written out.
"""

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_STALLED = 3
EXIT_REFUSED = 4
EXIT_DISK = 5
EXIT_TIMER_GAP = 6
EXIT_INTERRUPTED = 130

#: Name -> code, in the order of the table.
CODES = {
    name: value
    for name, value in dict(globals()).items()
    if name.startswith("EXIT_") and isinstance(value, int)
}
