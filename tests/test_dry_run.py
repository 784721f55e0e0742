"""``--dry-run``: the arm goes through the plan's first poses with the
vibration disabled at the source; ``--out-dir``: where the run's log goes."""

import json
from pathlib import Path

import numpy as np
import pytest

from vib2move_drake.cli import main
from vib2move_drake.devices.messages import (VibrationCommand,
                                              decode_drake_signal)
from vib2move_drake.hardware.log import read_lcm_log
from vib2move_drake.run import run_reconfiguration
from vib2move_drake.scenario import load_scenario

TASK = ["--object", "1", "--goal", "5,20,11", "--start", "0,-20,0"]
LOOP = ["run", "--scenario", "loopback", *TASK]


def _bus(path, config):
    """(vibration commands' on, relay status on, IIWA_COMMAND positions)."""
    from drake import lcmt_iiwa_command
    commands, relay, arm = [], [], []
    for _, channel, data in read_lcm_log(path):
        if channel == config.vibration_command_channel:
            commands.append(VibrationCommand.decode(data).on)
        elif channel == config.vibration_status_channel:
            relay.append(decode_drake_signal(data)[0][0] > 0.5)
        elif channel == config.iiwa_command_channel:
            arm.append(lcmt_iiwa_command.decode(data).joint_position)
    return commands, relay, np.array(arm)


def test_a_loopback_dry_run_moves_the_arm_and_never_vibrates(
        tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main([*LOOP, "--dry-run", "--json", "--log", "dry.lcmlog"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["dry_run"] == {"poses": 5, "requested": 5,
                                  "complete": True}
    assert summary["reason"] == "dry run: 5 poses reached, vibration never on"
    assert summary["success"] is False and summary["relay_off"] is True
    path = tmp_path / "out" / "dry.lcmlog"          # a bare name: --out-dir
    assert Path(summary["log"]) == Path("out") / "dry.lcmlog"
    commands, relay, arm = _bus(path, load_scenario("loopback").hardware)
    assert commands and not any(commands)        # heartbeats and edges: OFF
    assert relay and not any(relay)
    assert len(arm) > 10
    assert np.ptp(arm, axis=0).max() > 1e-3      # the arm moved


def test_a_loopback_run_with_vibration_switches_the_relay_on(tmp_path):
    # (the check above can fail: without --dry-run the same log has ons)
    scenario = load_scenario("loopback")
    scenario.task.start, scenario.task.goal = [0, -0.02, 0], [0.005, 0.02,
                                                              0.19]
    scenario.planner.time_budget = 3.0
    path = tmp_path / "wet.lcmlog"
    run_reconfiguration(scenario, log_path=path)
    commands, relay, _ = _bus(path, scenario.hardware)
    assert any(commands) and any(relay)


def test_a_sim_dry_run_is_bounded_and_the_pads_stay_off(capsys):
    assert main(["sim", "--goal", "5,20,11", "--start", "0,-20,0",
                 "--dry-run", "3"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("dry run: 3 poses reached, vibration never on")
    scenario = load_scenario("sim")
    scenario.task.start, scenario.task.goal = [0, -0.02, 0], [0.005, 0.02,
                                                              0.19]
    result = run_reconfiguration(scenario, record=True, dry_run=2)
    assert result.dry_run["complete"] and result.pulses == 2
    assert not result.recording.vibration.any()
    # the plate did not slide: the finger is where it started
    np.testing.assert_allclose(result.recording.finger_in_object[-1][:2],
                               [0, -0.02], atol=2e-3)


@pytest.mark.parametrize("argv", [["--dry-run", "0"], ["--dry-run", "x"]])
def test_a_dry_run_needs_a_positive_count(argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*LOOP, *argv])
    assert exit_.value.code == 2
    assert "--dry-run" in capsys.readouterr().err


def test_run_logs_into_out_dir_never_the_current_directory(
        tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([*LOOP, "--dry-run", "1"]) == 0      # default: out/
    logs = list((tmp_path / "out").glob("vib2move-run-*.lcmlog"))
    assert len(logs) == 1 and not list(tmp_path.glob("*.lcmlog"))
    assert main([*LOOP, "--dry-run", "1", "--out-dir", "a/b",
                 "--log", "x.lcmlog"]) == 0          # made, nested
    assert (tmp_path / "a" / "b" / "x.lcmlog").is_file()
    (tmp_path / "c").mkdir()
    assert main([*LOOP, "--dry-run", "1", "--out-dir", "a/b",
                 "--log", "c/y.lcmlog"]) == 0        # a folder: as given
    assert (tmp_path / "c" / "y.lcmlog").is_file()
    assert main(["run", "--scenario", "sim", *TASK, "--dry-run", "1",
                 "--log", "s.npz"]) == 0             # run on sim too
    assert (tmp_path / "out" / "s.npz").is_file()


def test_sim_keeps_a_bare_log_name_in_the_current_directory_by_default(
        tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    goal = ["--goal", "5,20,11", "--start", "0,-20,0", "--dry-run", "1"]
    assert main(["sim", *goal, "--log", "s.npz"]) == 0
    assert (tmp_path / "s.npz").is_file() and not (tmp_path / "out").exists()
    assert main(["sim", *goal, "--log", "t.npz", "--out-dir", "o"]) == 0
    assert (tmp_path / "o" / "t.npz").is_file()


def test_the_cli_default_pose_count_is_the_run_default():
    from vib2move_drake import run
    from vib2move_drake.cli import running
    assert running.DRY_RUN_POSES == run.DRY_RUN_POSES
