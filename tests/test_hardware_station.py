"""The hardware station: the station contract over LCM, the scenario files
that select it, and how a run stops when the drivers are silent.  Only
memq:// and file:// LCM URLs."""

import dataclasses
import json
import math

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from vib2move_drake import ports
from vib2move_drake.cli import main
from vib2move_drake.hardware import log as runlog
from vib2move_drake.hardware.config import HardwareConfig
from vib2move_drake.hardware.lcm_systems import StatusTimeoutError
from vib2move_drake.hardware.log import read_lcm_log
from vib2move_drake.devices.messages import (VibrationCommand,
                                              decode_drake_signal)
from vib2move_drake.hardware.station import (EDGE_SEQ_BASE,
                                             build_hardware_station,
                                             seed_hardware_station)
from vib2move_drake.resources import systems_dir
from vib2move_drake.run import run_reconfiguration
from vib2move_drake.scenario import STATION_KINDS, Scenario, load_scenario
from vib2move_drake.station import make_station

CONTRACT_IN = {ports.GRIPPER_POSE_COMMAND, ports.VIBRATION_COMMAND}
CONTRACT_OUT = {ports.GRIPPER_POSE_MEASURED, ports.OBJECT_POSE_MEASURED,
                ports.OBJECT_POSE_AGE, ports.VIBRATION_STATE}
LONG = 50.0   # s: a status timeout that never trips here


def _names(system, kind):
    count = getattr(system, f"num_{kind}_ports")()
    get = getattr(system, f"get_{kind}_port")
    return {get(i).get_name() for i in range(count)}


def _memq_hardware(**hardware):
    """systems/hardware.yaml on the in-process bus instead of the lab's."""
    scenario = load_scenario(systems_dir() / "hardware.yaml")
    scenario.hardware.lcm_url = "memq://"
    for name, value in hardware.items():
        setattr(scenario.hardware, name, value)
    return scenario


def test_hardware_and_loopback_files_load_and_keep_the_other_defaults():
    defaults = Scenario()
    hardware = load_scenario(systems_dir() / "hardware.yaml")
    loopback = load_scenario(systems_dir() / "loopback.yaml")
    assert (hardware.station_kind, loopback.station_kind) == (
        "hardware", "loopback")
    assert set(STATION_KINDS.values()) == {"sim", "hardware", "loopback"}
    # The lab's multicast bus, one hop; the loopback stays in process.
    assert hardware.hardware.lcm_url.startswith("udpm://239.")
    assert "ttl=1" in hardware.hardware.lcm_url
    assert loopback.hardware.lcm_url == "memq://"
    assert 1.0 <= hardware.hardware.status_wait_on_start <= 30.0
    assert loopback.hardware.status_wait_on_start == 0.0
    for scenario in (hardware, loopback):
        scenario.hardware.validate()
        for field in dataclasses.fields(Scenario):
            # The station, and on hardware the cell's measured geometry.
            if field.name == "station" or (
                    field.name == "robot" and scenario is hardware):
                continue
            # (repr: Drake's SimulatorConfig has no __eq__)
            assert repr(getattr(scenario, field.name)) == repr(getattr(
                defaults, field.name)), field.name
    # Settings the file does not name keep HardwareConfig's defaults.
    assert hardware.hardware.plate_pose_poll_period == \
        HardwareConfig().plate_pose_poll_period
    assert hardware.hardware.camera == HardwareConfig().camera


def test_station_selector_refuses_bad_names_before_opening_a_bus():
    with pytest.raises(ValueError, match=r"'Real' did not match any of the "
                       r"allowed type options for 'station'"):
        load_scenario("loopback", text="{station: !Real {}}")
    scenario = load_scenario(systems_dir() / "hardware.yaml")
    # The loopback with the lab's udpm:// URL.
    scenario.station = type(load_scenario("loopback").station)(
        interface=scenario.station.interface)
    with pytest.raises(ValueError, match="loopback runs on memq:// only"):
        make_station(scenario)


def test_hardware_station_exports_the_station_contract():
    scenario = _memq_hardware()
    station = build_hardware_station(scenario, DrakeLcm("memq://"))
    assert _names(station, "input") == CONTRACT_IN
    assert CONTRACT_OUT <= _names(station, "output")
    sim = make_station(load_scenario())
    assert _names(sim, "input") == CONTRACT_IN
    assert CONTRACT_OUT <= _names(sim, "output")


def test_seeded_station_reports_where_the_arm_is_before_any_status():
    # At initialisation the planner holds the gripper where the station
    # says it is: before the first status that is the seed's FK, not the
    # FK of zeros.
    scenario = _memq_hardware()
    station = build_hardware_station(scenario, DrakeLcm("memq://"))
    context = station.CreateDefaultContext()
    ik = station.GetSubsystemByName("iiwa_ik")
    q_e = [0.03, -0.02, 0.5]
    q = ik.kinematics.inverse(q_e)
    assert np.allclose(seed_hardware_station(station, context, q), q_e,
                       atol=1e-4)
    np.testing.assert_allclose(
        station.GetOutputPort(ports.GRIPPER_POSE_MEASURED).Eval(context),
        q_e, atol=1e-4)
    np.testing.assert_allclose(
        station.GetOutputPort(ports.IIWA_POSITION_MEASURED).Eval(context), q)


def test_no_drivers_raises_the_timeout_naming_the_channel_vibration_off(
        tmp_path):
    scenario = _memq_hardware(status_wait_on_start=0.2)
    scenario.task.goal = [0.005, 0.02, 0.2]
    path = tmp_path / "none.lcmlog"
    with pytest.raises(StatusTimeoutError) as error:
        run_reconfiguration(scenario, log_path=path)
    assert error.value.channel == "IIWA_STATUS"
    assert "'IIWA_STATUS'" in str(error.value)
    assert "none has ever arrived" in str(error.value)
    assert "drake-iiwa-driver" in str(error.value)
    assert error.value.silent_for >= 0.2
    events = list(read_lcm_log(path))
    channels = [c for _, c, _ in events]
    # Nothing was sent to the arm or the gripper; the relay got an off.
    assert "IIWA_COMMAND" not in channels
    assert "SCHUNK_WSG_COMMAND" not in channels
    vibration = [VibrationCommand.decode(d) for _, c, d in events
                 if c == scenario.hardware.vibration_command_channel]
    assert vibration and not vibration[-1].on
    end = [decode_drake_signal(d) for _, c, d in events
           if c == runlog.RUN_END_CHANNEL]
    assert end[-1][0] == (0.0,) and "IIWA_STATUS" in end[-1][1][0]


def test_a_pulse_shorter_than_the_heartbeat_reaches_the_bus(tmp_path):
    # A 20 ms pulse between two 50 ms heartbeats: the edges go out at once.
    scenario = _memq_hardware(
        iiwa_status_timeout=LONG, wsg_status_timeout=LONG,
        vibration_status_timeout=LONG, plate_pose_timeout=LONG,
        status_wait_on_start=0.0)
    lcm = DrakeLcm("memq://")
    station = build_hardware_station(scenario, lcm)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    station.GetInputPort(ports.GRIPPER_POSE_COMMAND).FixValue(
        context, scenario.task.gripper_start)
    command = station.GetInputPort(ports.VIBRATION_COMMAND)
    sent = []
    lcm.Subscribe(scenario.hardware.vibration_command_channel,
                  lambda data: sent.append((context.get_time(),
                                            VibrationCommand.decode(data))))
    for until, on in ((0.06, 0.0), (0.08, 1.0), (0.2, 0.0)):
        command.FixValue(context, [on])
        simulator.AdvanceTo(until)
    lcm.HandleSubscriptions(0)
    beats = [(t, m.on) for t, m in sent if m.seq < EDGE_SEQ_BASE]
    edges = [(t, m.on) for t, m in sent if m.seq >= EDGE_SEQ_BASE]
    assert [on for _, on in beats] == [False] * len(beats)
    assert [on for _, on in edges] == [True, False]
    assert edges[1][0] - edges[0][0] == pytest.approx(0.02, abs=1e-9)
    assert 0.06 <= edges[0][0] <= 0.06 + 0.0051
    assert len({m.seq for _, m in sent}) == len(sent)   # each one fresh


def test_cli_run_without_drivers_stops_and_says_which_channel(tmp_path,
                                                              capsys):
    path = tmp_path / "memq_hardware.yaml"
    path.write_text("station: !HardwareStation\n  interface:\n    lcm_url: "
                    "\"memq://\"\n    status_wait_on_start: 0.2\n")
    log = tmp_path / "run.lcmlog"
    code = main(["run", "--scenario", str(path), "--object", "1", "--goal",
                 "5,20,11", "--start", "0,-20,0", "--log", str(log)])
    err = capsys.readouterr().err
    assert code == 3
    assert "STOPPED" in err and "'IIWA_STATUS'" in err
    assert "vibration off sent" in err and str(log) in err
    assert any(c == runlog.RUN_INFO_CHANNEL for _, c, _ in read_lcm_log(log))


def test_cli_run_on_the_sim_station(capsys):
    code = main(["run", "--scenario", str(systems_dir() / "sim.yaml"),
                 "--object", "1", "--goal", "5,20,11.5", "--start", "0,-20,0",
                 "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["station"] == "sim" and out["scored_on"] == "true pose"
    assert code == (0 if out["success"] else 1)
    assert out["success"], out["reason"]
    assert out["final_error_mm"] < 10.0
    assert out["final_error_deg"] < math.degrees(0.035) + 1.5
    with pytest.raises(SystemExit) as exit_:
        main(["run", "--scenario", str(systems_dir() / "sim.yaml"),
              "--object", "1", "--goal", "5,20,11", "--log", "x.lcmlog"])
    assert exit_.value.code == 2
    assert "the sim station has none" in capsys.readouterr().err
