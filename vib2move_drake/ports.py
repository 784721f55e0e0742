"""The station contract: port names every station exports, simulated or real.

The controller diagram is connected to a station by these names only
(docs/architecture.md, "The station contract").  Units: m, rad, s; poses are
planar (x, y, theta) in the working plane P.
"""

# Station inputs (the controller's outputs).
GRIPPER_POSE_COMMAND = "gripper_pose_command"    # q_e desired, (3,)
VIBRATION_COMMAND = "vibration_command"          # 1 on / 0 off, (1,)

# Station outputs (the controller's inputs).
GRIPPER_POSE_MEASURED = "gripper_pose_measured"  # q_e, (3,)
OBJECT_POSE_MEASURED = "object_pose_measured"    # q_o from the camera, (3,)
OBJECT_POSE_AGE = "object_pose_age"              # s since that image; inf: none
VIBRATION_STATE = "vibration_state"              # what the pads do, (1,)
# Stations with an arm (the robot sim station, hardware): not read by the
# controller; for the view, the log and replay.
IIWA_POSITION_MEASURED = "iiwa_position_measured"  # iiwa joints, (7,), rad

# Simulated stations only: the truth, for scoring a run (never for control).
OBJECT_POSE_TRUE = "object_pose_true"            # q_o, (3,)
FINGER_IN_OBJECT_TRUE = "finger_in_object_true"  # q_r, (3,)
