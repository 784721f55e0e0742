"""vib2move_drake: in-hand reconfiguration of flat objects by fingertip
micro-vibration (after Vib2Move, Yi & Fazeli), as Drake systems.

The API a user starts from, importable from here::

    from vib2move_drake import (load_scenario, make_station,
                                build_controller, connect_by_port_name,
                                run_reconfiguration, get_plate)

These names are loaded on first use (PEP 562): the package's device
programs (vib2move_drake.devices, the relay on a Raspberry Pi) import this
package without Drake.
"""

import importlib
import importlib.metadata

#: The installed distribution's version (pyproject.toml is its one home).
__version__ = importlib.metadata.version("vib2move-drake")

#: Public name -> module that defines it.
_API = {
    "load_scenario": "vib2move_drake.scenario",
    "Scenario": "vib2move_drake.scenario",
    "make_station": "vib2move_drake.station",
    "Station": "vib2move_drake.station",
    "connect_by_port_name": "vib2move_drake.station",
    "build_controller": "vib2move_drake.controller",
    "run_reconfiguration": "vib2move_drake.run",
    "build_run_diagram": "vib2move_drake.run",
    "RunResult": "vib2move_drake.run",
    "get_plate": "vib2move_drake.plates",
    "load_plates": "vib2move_drake.plates",
}

__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'vib2move_drake' has no attribute {name!r}")
