"""``bimanual bench``: the per-step cost of the analytic controller against QP whole-body control.

Answers, on this machine and in one run, how much a control step of [Shahbazi]'s analytic
controller costs next to the same problem solved as a QP (what TSID, OpenSoT or mc_rtc would
solve), for the paper's planar system, Baxter's two arms and TALOS's torso and arms (issue 5),
and of the whole-body step on a floating base (TALOS and CENTAURO standing with a box).

The package, from the bottom up:

    workloads    the robots, the constraint-consistent states, the files the C++ binary reads
    whole_body   the floating-base workloads (WholeBodyController) and their methods
    rows         the table's rows: built from each measurement, compared with our step
    methods      the methods timed from Python: bimanual's Python call, Pinocchio's Python terms,
                 the Python QP (ProxSuite, qpsolvers) and TSID (in its own interpreter)
    tsid_worker  the TSID timing loop, a plain script run inside TSID's virtual environment
    runner       the C++ benchmark binary shipped with the package, and run_benchmark
    output       the table, the README section, the scaling plot and the JSON

The command line (``bimanual bench``, or ``python -m bimanual.bench``) is parsed in
:mod:`bimanual.cli` and runs :func:`bimanual.bench.runner.main`.
"""
