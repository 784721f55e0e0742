"""``vib2move predict``: the model's path for a gripper held still while vibrating."""

from __future__ import annotations

import json
import math

import numpy as np

from vib2move_drake.cli.parsing import (finite_float, pose_mm_deg,
                                        positive_int)

HELP = ("Predict the plate's sliding path (limit-surface model) with the "
        "gripper held still while vibrating.")


def add_arguments(parser):
    parser.add_argument("--finger", type=pose_mm_deg, required=True,
                        metavar="X,Y,PHI",
                        help="start pose of the finger in the plate frame "
                             "(mm, mm, degrees)")
    parser.add_argument("--gripper-angle", type=finite_float, required=True,
                        metavar="DEG", help="gripper angle in the plane, "
                                            "degrees (counter-clockwise)")
    parser.add_argument("--steps", type=positive_int, required=True,
                        metavar="N", help="number of vibration steps")
    parser.add_argument("--step-mm", type=finite_float, default=1.0,
                        metavar="D", help="step length, mm (default 1)")
    parser.add_argument("--radius-mm", type=finite_float, default=15.0,
                        metavar="R", help="pad patch radius r, mm "
                                          "(default 15)")
    parser.add_argument("--c", type=finite_float, default=0.6,
                        help="limit-surface torque factor c (default 0.6)")
    parser.add_argument("--plain", action="store_true",
                        help="plain update (k = 1) instead of the paper's "
                             "modified k = 1/(w^T A w)")
    parser.add_argument("--object", type=int, default=1, metavar="N",
                        help="plate id from models/plates.yaml, for the "
                             "outline and the edge stop (default 1)")
    parser.add_argument("--json", action="store_true",
                        help='print {"path": [[x_mm, y_mm, phi_deg], ...]}')
    parser.add_argument("--plot", metavar="OUT.png",
                        help="draw the path in the gripper frame (Fig. 5)")


#: The most steps a prediction makes (100 m of sliding at 1 mm a step).
MAX_STEPS = 100_000


def run(args) -> int:
    from vib2move_drake import limit_surface
    from vib2move_drake.limit_surface import LimitSurfaceParams
    from vib2move_drake.plates import get_plate
    from vib2move_drake.validation import check_range

    from vib2move_drake.cli.running import check_output

    check_range("--steps", args.steps, 1, MAX_STEPS)
    if args.plot:
        check_output("--plot", args.plot, ".png")
    params = LimitSurfaceParams(pad_radius=args.radius_mm / 1000.0, c=args.c,
                                modified=not args.plain).validate()
    delta = check_range("--step-mm", args.step_mm, 1e-3, 50.0, "mm") / 1e3
    theta = math.radians(check_range("--gripper-angle", args.gripper_angle,
                                     -180.0, 180.0, "deg"))
    plate = get_plate(args.object)
    start = np.asarray(args.finger)
    margin = plate.pad_margin(start, params.pad_radius)
    if margin < 0:
        raise ValueError(
            f"--finger {start[0]*1e3:g},{start[1]*1e3:g} mm puts the "
            f"{params.pad_radius*2e3:g} mm pad {-margin*1e3:.1f} mm over the "
            f"edge of plate {plate.id} ({plate.width_mm:g} x "
            f"{plate.height_mm:g} mm)")

    def off_plate(batch):
        return plate.pad_margin(batch, params.pad_radius) < 0

    path = limit_surface.predict_path(start, theta, params, delta, args.steps,
                                      stop=off_plate)
    leaves = off_plate(path)
    stopped = int(np.argmax(leaves)) if leaves.any() else None
    path_out = [[q[0] * 1e3, q[1] * 1e3, math.degrees(q[2])] for q in path]
    if args.plot:
        from vib2move_drake.plotting import plot_predicted_path
        plot_predicted_path(path, theta, params, plate, args.plot,
                            stopped=stopped, step_mm=args.step_mm)
    if args.json:
        print(json.dumps({"path": path_out, "pad_left_plate_at_step": stopped}))
    else:
        x0, y0, p0 = path_out[0]
        x1, y1, p1 = path_out[-1]
        print(f"start  finger in plate: x {x0:8.2f} mm  y {y0:8.2f} mm  "
              f"phi {p0:8.2f} deg")
        made = len(path) - 1 if stopped is None else stopped
        print(f"after {made} steps of {args.step_mm:g} mm: "
              f"x {x1:8.2f} mm  y {y1:8.2f} mm  phi {p1:8.2f} deg")
        if stopped is not None:
            print(f"the pad leaves the plate at step {stopped}; the path "
                  f"stops there")
        if args.plot:
            print(f"plot written to {args.plot}")
    return 0
