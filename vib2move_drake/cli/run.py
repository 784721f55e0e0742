"""``vib2move run``: one reconfiguration on the station a scenario names.

The same controller and run path on ``sim`` (simulation), ``loopback`` (the
hardware station against simulated drivers on memq://) or ``hardware`` (the
real iiwa, WSG-50, relay and tracker, in real time); hardware and loopback
runs are recorded as an LCM log.  Exit status: 0 goal reached, 1 the
planner failed, 2 bad input (nothing moved), 3 the run was stopped (a
silent status channel, a refused command, another error), 130 Ctrl-C /
SIGTERM.
"""

from __future__ import annotations

from vib2move_drake.cli.running import add_run_arguments, run_command

HELP = ("Run one reconfiguration on the station a scenario names (sim, "
        "loopback or hardware) with the same controller; hardware and "
        "loopback runs are recorded as an LCM log.")


def add_arguments(parser):
    add_run_arguments(parser, default_scenario=None)


def run(args) -> int:
    return run_command(args)
