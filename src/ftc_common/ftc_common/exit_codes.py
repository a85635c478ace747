"""Exit codes: one meaning per code, for every command-line tool of the workspace.

The scenario runner, the analysis, the bag tools, the recorder and its writer process, the
player, the campaign, the fault injector's and the controller's clients and the node
processes all exit with these, so that a script (or a CI job) reads a status the same way
whichever tool it ran.  Each tool uses the codes that can happen to it; none gives a code
another meaning.  The table for the user is docs/exit_codes.md.

====  ================  ==================================================================
code  name              meaning
====  ================  ==================================================================
0     EXIT_OK           done: the run completed, the request took effect, the check passed
1     EXIT_FAILED       the work was done and failed: a node exited, the graph did not
                        connect, the recorder missed messages, a check or target failed
2     EXIT_USAGE        refused before anything was done: a bad option, input file,
                        scenario or ``--set`` override, a bag the tool cannot read
                        (argparse's own code for a bad command line)
3     EXIT_STALLED      the graph stopped making progress: simulated time did not advance
                        (``run_scenario --stall-timeout``), the node under test did not
                        answer a tick (``play --lockstep``)
4     EXIT_REFUSED      a node refused input: messages on its topics (or a publisher the
                        graph contract does not name on one), a fault or a trajectory
                        requested of it (the reason is printed)
5     EXIT_DISK         a bag or a result could not be written (read-only, no space left)
6     EXIT_TIMER_GAP    real time: the plant's timer had a gap longer than its limit
7     EXIT_UNREACHABLE  the node a tool talks to is not there: it did not come within the
                        tool's timeout, or went away before the request was done
8     EXIT_REPLACED     the request was replaced by another before it was done (a
                        trajectory by a newer one)
9     EXIT_TIMEOUT      the request was taken but not done within the tool's wait limit
130   EXIT_INTERRUPTED  interrupted by Ctrl-C (SIGINT) or SIGTERM (128 + SIGINT, as a
                        shell reports it)
====  ================  ==================================================================

ROS-free and without imports: ``arm_model``, which this package depends on, cannot import
it and writes out the two codes its tools use (0 and 2).
"""

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_STALLED = 3
EXIT_REFUSED = 4
EXIT_DISK = 5
EXIT_TIMER_GAP = 6
EXIT_UNREACHABLE = 7
EXIT_REPLACED = 8
EXIT_TIMEOUT = 9
EXIT_INTERRUPTED = 130

#: Name -> code, in the order of the table.
CODES = {
    name: value
    for name, value in dict(globals()).items()
    if name.startswith("EXIT_") and isinstance(value, int)
}
