"""The device programs and the code they need, without Drake.

These run on the Raspberry Pi (the relay) or the lab PC (the tracker, the
calibration) next to the station, and never import Drake
(tests/test_devices_without_drake.py checks that each module imports with
``pydrake`` and ``drake`` blocked).  Optional packages (lcm, gpiozero, cv2,
pupil_apriltags, pyrealsense2, yaml) are imported inside the functions that
use them, so each module imports with numpy alone.

- ``messages``     the wire format of our own LCM channels (vibration command
                   and status, plate pose) and their default names; the
                   station (``vib2move_drake.hardware``) uses it too.
- ``config``       RelayConfig and CameraConfig (plain dataclasses; the
                   station's HardwareConfig holds them), and
                   ``load_relay_settings``: the relay's settings read from
                   the station's own scenario file with PyYAML.
- ``console``      timestamped, levelled log lines (Python ``logging``) for
                   the programs that run unattended (relay, runner).
- ``relay``        the vibration relay program (``vib2move relay``) and its
                   logic ``relay_step``.
- ``tags``         AprilTag layouts (models/tags.yaml), the camera model, the
                   plane geometry and the tag detector.
- ``camera``       frame sources: RealSense, OpenCV device, images, video.
- ``tracker``      the plate tracker (``vib2move tracker``).
- ``calibration``  the camera-to-plane calibration (``vib2move calibrate``)
                   and the capture of its views (``capture_views``).
- ``synthetic``    synthetic tag images, for tests and trying the tracker.
- ``benchmark``    tracker, calibration and relay figures:
                   ``python -m vib2move_drake.devices.benchmark``.
"""
