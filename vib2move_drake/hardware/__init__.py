"""The hardware station's Drake side, behind the station's port names.

- ``config``       HardwareConfig: LCM URL, channel names, timeouts, grasp
                   force, and the relay and camera settings (plain
                   dataclasses).
- ``lcm_systems``  Drake systems for the hardware station: a checked
                   receiver per status channel (iiwa, WSG, relay, plate
                   pose; counts what it rejects, stops on silence), the
                   command senders, and ``add_hardware_interfaces``.
- ``station``      the hardware station (``build_hardware_station``), its
                   start (``prepare_hardware_station``) and every stop
                   (``stop_hardware_station``: vibration off, relay off
                   awaited).
- ``loopback``     simulated drivers behind Drake's iiwa / WSG LCM driver
                   components, for ``systems/loopback.yaml``.
- ``faults``       fault injection on what the simulated drivers publish
                   (``LoopbackStation.faults``).
- ``log``          records and reads ``.lcmlog`` files: time series, and a
                   replayable Recording (``recording_from_lcmlog``).

The programs that run on the devices without Drake (the relay on the
Raspberry Pi, the plate tracker and the calibration on the lab PC), and the
wire format of our own channels, are in ``vib2move_drake.devices``.
"""
