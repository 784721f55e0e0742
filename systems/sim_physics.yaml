# The simulated plate is the physics plant (vib2move_drake.physics.
# PhysicsPlate: the plate between compliant hydroelastic pads in a
# MultibodyPlant, vibrated by coin motors) instead of the limit-surface
# slider.  The planner and controller are unchanged and still believe in the
# limit surface of `planner.model` (c = 0.6, the paper's).
#   vib2move sim --scenario sim_physics --goal 10,30,17     (~0.1x real time)
# Every other setting keeps its default; PhysicsPlantParams' fields are
# documented in vib2move_drake/physics/params.py.
# The precise planner, as in the other scenarios. On this plant its
# limit-surface fit mispredicts (docs/model.md, "The precise planner"),
# but it identifies enough to end 3 of the bench's 6 physics trials within
# 3 mm & 1 deg against none for the paper's planner (2.67 mm / 0.40 deg
# against 9.60 mm / 1.13 deg); `{planner: !PlannerParams
# {slide_speed_estimate: 0.0168}}` selects the paper's.
planner:
  # The speed fitted on the physics plant by `vib2move bench --model
  # --plant physics` (40 fit pulses of 0.1 s on the six plates, seed 0).
  slide_speed_estimate: 0.0168
  # Stage 2 aims S for the present angle, not for the one the fit's
  # rollout of its travel predicts: that fit is the limit surface, which
  # mispredicts this plant's turns (on the bench's 6 physics trials 5.88 mm,
  # 3 within 3 mm & 1 deg, with the rollout; 3.05 mm, 4 within, without).
  travel_turn_iterations: 0
  # The fit rolls each pulse out from its measured start: fitting the
  # observations' poses too trusts the limit surface's pulse ends to 0.3 mm,
  # which this plant's are not (the bench's 6 physics trials 10.04 mm, 2
  # within 3 mm & 1 deg, plate 3 41 mm off, with it).
  fit_poses: false
  # Stage 2 hands over to stage 3 once the plate has turned 60 deg: the
  # limit-surface default of 100 deg gave 5.37 mm, 2 of the 6 within, here
  # (the fit does not predict this plant's stage-2 turn).
  guard_turn: 1.0471975511965976
  # Stage 2 follows S's ray with the 10 mm lookahead: the limit-surface
  # default of 3 mm, which sweeps less area onto the ray, gave 3.72 mm,
  # 1 of the 6 within, here (plate 1 1.45 -> 6.00 mm).
  goal_lookahead: 0.01
station:
  plate: !PhysicsPlantParams {}
