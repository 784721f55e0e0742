"""The device programs import without Drake and without their optional
packages (the relay runs on a Raspberry Pi that has neither)."""

import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import vib2move_drake.devices

REPO = Path(__file__).resolve().parent.parent
DRAKE = ("pydrake", "drake")
# Imported on use inside the devices modules, never when they are imported.
OPTIONAL = ("lcm", "gpiozero", "cv2", "pupil_apriltags", "pyrealsense2",
            "yaml", "PIL")
DEVICES = sorted(f"vib2move_drake.devices.{m.name}" for m in
                 pkgutil.iter_modules(vib2move_drake.devices.__path__))
# The command lines of the device programs.
COMMANDS = ["vib2move_drake.cli.relay", "vib2move_drake.cli.tracker",
            "vib2move_drake.cli.calibrate"]


def _import_with_blocked(module, blocked):
    """Imports ``module`` in a fresh interpreter in which importing any of
    ``blocked`` raises ImportError (``sys.modules[name] = None``)."""
    code = (f"import sys\n"
            f"for name in {tuple(blocked)!r}:\n"
            f"    sys.modules[name] = None\n"
            f"import {module}\n")
    return subprocess.run([sys.executable, "-c", code], cwd=REPO,
                          capture_output=True, text=True, timeout=120)


def test_every_device_program_is_checked():
    assert set(DEVICES) >= {
        f"vib2move_drake.devices.{name}" for name in (
            "benchmark", "calibration", "camera", "config", "messages",
            "relay", "synthetic", "tags", "tracker")}


@pytest.mark.parametrize("module", DEVICES + COMMANDS)
def test_imports_without_drake_or_optional_packages(module):
    result = _import_with_blocked(module, DRAKE + OPTIONAL)
    assert result.returncode == 0, result.stderr


def test_the_block_does_stop_a_drake_import():
    result = _import_with_blocked("vib2move_drake.hardware.lcm_systems",
                                  DRAKE)
    assert result.returncode != 0
    assert "pydrake" in result.stderr or "drake" in result.stderr
