# The hardware station: the same controller on the real KUKA iiwa 14,
# WSG-50, vibration relay (Raspberry Pi) and AprilTag tracker, over LCM.
# Every other setting keeps its default (vib2move_drake.hardware.config.
# HardwareConfig: channel names, timeouts, grasp force, relay, camera);
# see them all with `vib2move run --scenario hardware --object 1 --goal 0,0,0 --dump-scenario`.
#   vib2move run --scenario hardware --object N --goal X,Y,DEG
# Bring-up order and safety: docs/hardware.md.  The relay program on the Pi
# reads this file too (`vib2move relay`, default --scenario hardware): put
# the relay's settings here, under station.interface.relay, not on its
# command line, and the station and the relay cannot disagree.

# The cell's geometry, in the iiwa's base frame W (iiwa_link_0, z up).
# MEASURE YOURS before the first run: `vib2move calibrate --cell` prints
# both fields from where the arm stands (docs/hardware.md, "Cell
# geometry").  The values below are our lab cell's (plane 0.60 m in front
# of the base, 0.25 m above it), not the simulated cell's defaults.
robot:
  # p_WP: the working plane P's origin, m.  P is vertical, parallel to W_x,
  # its normal towards the arm; the pads' contact centre E sits at this
  # point, the gripper pointing straight down, at rest.
  plane_position: [0.0, 0.60, 0.25]
  # The rest posture, rad (iiwa_joint_1..7): E at P's origin, theta_e = 0.
  # The IK starts from it and keeps its elbow, so it must be the arm's
  # posture at plane_position (both come from the same `--cell` reading).
  home: [1.5708, 0.5854, 0.0, -1.3886, 0.0, 1.1676, 1.5708]

station: !HardwareStation
  interface:
    # The lab network's LCM bus: UDP multicast with ttl=1 (stays on the
    # lab's LAN, reaches the Raspberry Pi).  The PC, the Pi,
    # drake-iiwa-driver and drake-schunk-driver must all use this URL.  For
    # a real lab only: tests and CI never use it (memq:// or file://).
    lcm_url: "udpm://239.255.76.67:7667?ttl=1"
    status_wait_on_start: 5.0   # s of wall clock to wait for the drivers
