"""Which model class fits the physics plant's single pulses: the paper's
limit surface, or its load-proportional limit.

The load-proportional limit is the same limit-surface code with the plain
update (``modified: false``) and the torque row left out of the step's
normalisation (``norm_length`` 1e-6 m): each step translates the finger by
the step length along A f whatever the torque, and turns the plate by the
torque over (r c)^2 times it.  The limit surface instead trades
translation against rotation.

The same single pulses as ``vib2move bench --identify N`` (N random held
poses per plate, seed 0, 0.1 s of vibration each:
``physics.identify_model``) are fitted for each class and each c: the
slide speed per plate, then the RMSE of the predicted pulse ends
(position mm, orientation deg) over all pulses.  Prints a row per class
and c, and the no-motion baseline.

    .venv/bin/python examples/physics_model_class.py [--pulses 8]

About 120 CPU s at 8 pulses per plate (the pulses run once per class).
"""

import argparse
import math

from vib2move_drake.limit_surface import LimitSurfaceParams
from vib2move_drake.physics.experiments import identify_model

#: The model classes compared: name -> the planner's LimitSurfaceParams.
CLASSES = {
    "limit surface": LimitSurfaceParams(),
    "load-proportional": LimitSurfaceParams(modified=False,
                                            norm_length=1e-6),
}
#: The torque factors c tried for each class.
C_VALUES = (0.6, 0.7, 0.8, 0.9, 1.0)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--pulses", type=int, default=8,
                        help="single pulses per plate (default 8)")
    args = parser.parse_args()
    print(f"{'class':>18} {'c':>4} {'RMSE mm':>8} {'RMSE deg':>8} "
          f"{'speed per plate, mm/s'}")
    baseline = None
    for name, model in CLASSES.items():
        result = identify_model(model, pulses_per_plate=args.pulses,
                                progress=False, c_values=C_VALUES)
        for row in result["rows"]:
            fits = _speeds(result, row["c"])
            print(f"{name:>18} {row['c']:4.1f} "
                  f"{row['rmse_position'] * 1e3:8.3f} "
                  f"{math.degrees(row['rmse_orientation']):8.2f} {fits}")
        baseline = result["baseline"]
    print(f"{'no motion':>18} {'':>4} {baseline[0] * 1e3:8.3f} "
          f"{math.degrees(baseline[1]):8.2f}")


def _speeds(result, c):
    """The fitted slide speeds (mm/s) per plate at c, if c was the best."""
    if c != result["c"]:
        return ""
    return ", ".join(f"{p}: {v['slide_speed'] * 1e3:.1f}"
                     for p, v in sorted(result["plates"].items()))


if __name__ == "__main__":
    main()
