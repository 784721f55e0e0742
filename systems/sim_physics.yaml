# The simulated plate is the physics plant (vib2move_drake.physics.
# PhysicsPlate: the plate between compliant hydroelastic pads in a
# MultibodyPlant, vibrated by coin motors) instead of the limit-surface
# slider.  The planner and controller are unchanged and still believe in the
# limit surface of `planner.model` (c = 0.6, the paper's).
#   vib2move sim --scenario sim_physics --goal 10,30,17     (~0.1x real time)
# Every other setting keeps its default; PhysicsPlantParams' fields are
# documented in vib2move_drake/physics/params.py.
# The paper's planner, not the default precise one: the precise planner's
# limit-surface fit does not represent this plant (docs/model.md, "The
# precise planner"). On the same 6 trials it ends nearer the goal point
# (7.34 mm against 9.60 mm) but not the angle (1.68 deg against 1.13 deg),
# in twice the time; `{planner: !PrecisePlannerParams {slide_speed_estimate:
# 0.0168}}` selects it.
planner: !PlannerParams
  # The speed fitted on the physics plant by `vib2move bench --model
  # --plant physics` (40 fit pulses of 0.1 s on the six plates, seed 0).
  slide_speed_estimate: 0.0168
station:
  plate: !PhysicsPlantParams {}
