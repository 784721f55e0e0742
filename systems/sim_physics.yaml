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
# precise planner"). On the same 6 trials it ends 4 within 3 mm & 1 deg
# against none, but one turn stopped with the plate held 39 mm off (8.75 mm
# / 8.63 deg against 9.60 mm / 1.13 deg); `{planner: !PrecisePlannerParams
# {slide_speed_estimate: 0.0168}}` selects it.
planner: !PlannerParams
  # The speed fitted on the physics plant by `vib2move bench --model
  # --plant physics` (40 fit pulses of 0.1 s on the six plates, seed 0).
  slide_speed_estimate: 0.0168
station:
  plate: !PhysicsPlantParams {}
