"""The robot in the loop: iiwa 14 + WSG-50 models, planar-pose kinematics,
the robot scene and its Meshcat view."""
