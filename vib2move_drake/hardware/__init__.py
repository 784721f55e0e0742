"""The hardware station's Drake side, behind the station's port names.

- ``config``       HardwareConfig: LCM URL, channel names, timeouts, grasp
                   force, and the relay and camera settings (plain
                   dataclasses).
- ``lcm_systems``  Drake systems for the hardware station (iiwa, WSG, relay,
                   plate pose, status watchdog) and ``add_hardware_interfaces``.
- ``station``      the hardware station (``build_hardware_station``), the
                   station choice (``build_station``) and ``run_scenario``.
- ``loopback``     simulated drivers behind Drake's iiwa / WSG LCM driver
                   components, for ``systems/loopback.yaml``.
- ``log``          records and reads ``.lcmlog`` files: time series, and a
                   replayable Recording (``recording_from_lcmlog``).

The programs that run on the devices without Drake (the relay on the
Raspberry Pi, the plate tracker and the calibration on the lab PC), and the
wire format of our own channels, are in ``vib2move_drake.devices``.
"""
