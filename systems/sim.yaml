# The simulated station and the closed loop of `vib2move sim` / `bench`:
# every setting at its default (vib2move_drake.scenario.Scenario), so this
# file sets nothing.  See every field with
#   vib2move run --scenario sim --object 1 --goal 0,0,0 --dump-scenario
# and change one on the command line with --scenario-text, e.g.
#   vib2move sim --goal 10,30,17 --scenario-text '{planner: {r_error: 0.004}}'
# A bundled scenario repeats no default (tests/test_scenarios.py).
{}
