# The hardware station: the same controller on the real KUKA iiwa 14,
# WSG-50, vibration relay (Raspberry Pi) and AprilTag tracker, over LCM.
# Every other setting keeps its default (vib2move_drake.hardware.config.
# HardwareConfig: channel names, timeouts, grasp force, relay, camera);
# see them all with `vib2move run --scenario hardware --dump-scenario`.
#   vib2move run --scenario hardware --object N --goal X,Y,DEG
# Bring-up order and safety: docs/hardware.md.
station: !HardwareStation
  interface:
    # The lab network's LCM bus: UDP multicast with ttl=1 (stays on the
    # lab's LAN, reaches the Raspberry Pi).  The PC, the Pi,
    # drake-iiwa-driver and drake-schunk-driver must all use this URL.  For
    # a real lab only: tests and CI never use it (memq:// or file://).
    lcm_url: "udpm://239.255.76.67:7667?ttl=1"
    status_wait_on_start: 5.0   # s of wall clock to wait for the drivers
