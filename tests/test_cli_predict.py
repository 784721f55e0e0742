"""`vib2move predict` as a user runs it: JSON, plot, and clean errors."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from vib2move_drake import limit_surface as ls
from vib2move_drake.cli import main
from vib2move_drake.limit_surface import LimitSurfaceParams


def run_cli(*args):
    """Runs the console entry point in a subprocess (as a user would)."""
    return subprocess.run([sys.executable, "-m", "vib2move_drake.cli", *args],
                          capture_output=True, text=True, timeout=120)


def test_json_path_is_the_model_path_in_mm_and_degrees(capsys):
    assert main(["predict", "--finger", "-20,-25,10", "--gripper-angle", "25",
                 "--steps", "12", "--step-mm", "0.5", "--json"]) == 0
    path = np.array(json.loads(capsys.readouterr().out)["path"])
    assert path.shape == (13, 3)
    start = np.array([-0.020, -0.025, math.radians(10)])
    expected = ls.predict_path(start, math.radians(25), LimitSurfaceParams(),
                               0.5e-3, 12)
    np.testing.assert_allclose(path[:, :2], expected[:, :2] * 1e3, atol=1e-9)
    np.testing.assert_allclose(path[:, 2], np.degrees(expected[:, 2]),
                               atol=1e-9)
    np.testing.assert_allclose(path[0], [-20, -25, 10], atol=1e-12)


def test_plain_and_radius_flags_reach_the_model(capsys):
    args = ["predict", "--finger", "-30,0,0", "--gripper-angle", "0",
            "--steps", "1", "--json", "--object", "1"]
    main(args + ["--radius-mm", "10", "--c", "0.5"])
    modified = json.loads(capsys.readouterr().out)["path"][1]
    main(args + ["--radius-mm", "10", "--c", "0.5", "--plain"])
    plain = json.loads(capsys.readouterr().out)["path"][1]
    params = LimitSurfaceParams(pad_radius=0.01, c=0.5, modified=False)
    expected = ls.step([-0.03, 0.0, 0.0], 0.0, params, 1e-3)
    np.testing.assert_allclose(plain[2], math.degrees(expected[2]), atol=1e-9)
    assert abs(plain[2]) > 5 * abs(modified[2])   # k shrinks only modified


def test_pad_leaving_the_plate_stops_the_path(capsys):
    # Finger 54.5 mm above the centre of the 150 mm plate: the pad reaches
    # the edge (75 - 15 = 60 mm) between steps 5 and 6.
    main(["predict", "--finger", "0,54.5,0", "--gripper-angle", "0",
          "--steps", "30", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["pad_left_plate_at_step"] == 6
    assert out["path"][-1] == out["path"][6]


def test_plot_is_written(tmp_path):
    out = tmp_path / "fig5.png"
    result = run_cli("predict", "--finger", "-20,-25,0", "--gripper-angle",
                     "25", "--steps", "40", "--plot", str(out))
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.stat().st_size > 20_000
    assert f"plot written to {out}" in result.stdout


@pytest.mark.parametrize("args, message", [
    (["--finger", "1,2", "--gripper-angle", "0", "--steps", "3"],
     "argument --finger: expected X,Y,DEG (mm, mm, degrees), e.g. 0,40,0; "
     "got '1,2'"),
    (["--finger", "0,40,0", "--gripper-angle", "0", "--steps", "0"],
     "argument --steps: must be >= 1, got 0"),
    (["--finger", "0,40,0", "--gripper-angle", "0", "--steps", "3",
      "--c", "2"], "c = 2 is out of range; accepted range is [0.05, 1]"),
    (["--finger", "0,40,0", "--gripper-angle", "0", "--steps", "3",
      "--step-mm", "-1"], "--step-mm = -1 mm is out of range"),
    (["--finger", "80,0,0", "--gripper-angle", "0", "--steps", "3"],
     "puts the 30 mm pad 50.0 mm over the edge of plate 1 (90 x 150 mm)"),
    (["--finger", "0,40,0", "--gripper-angle", "0", "--steps", "3",
      "--object", "9"], "object 9 is not a known plate; accepted ids are "
                        "[1, 2, 3, 4, 5, 6]"),
    (["--finger", "0,40,nan", "--gripper-angle", "0", "--steps", "3"],
     "pose must be finite"),
])
def test_bad_input_gives_a_clear_error_and_exit_2(args, message):
    result = run_cli("predict", *args)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def _plot(tmp_path, finger, angle_deg, steps, step_mm=1.0):
    from vib2move_drake.plates import get_plate
    from vib2move_drake.plotting import plot_predicted_path
    params = LimitSurfaceParams()
    plate = get_plate(1)

    def off_plate(batch):
        return plate.pad_margin(batch, params.pad_radius) < 0

    path = ls.predict_path(np.array(finger), math.radians(angle_deg), params,
                           step_mm * 1e-3, steps, stop=off_plate)
    return path, plot_predicted_path(path, math.radians(angle_deg), params,
                                     plate, tmp_path / "fig5.png",
                                     step_mm=step_mm)


def test_plot_where_the_pad_leaves_the_plate(tmp_path):
    # The pad leaves the plate at step 6 of 30 (as above): the outlines and
    # labels stop there, none piles up on the resting pose, and the caption
    # says how many steps were made.
    path, drawn = _plot(tmp_path, [0.0, 0.0545, 0.0], 0.0, 30)
    labels = drawn["labels"]
    assert labels[0] == 0 and labels[-1] == 6 and max(labels) == 6
    centres = {i: path[i, :2] * 1e3 for i in labels}
    assert all(np.hypot(*(centres[a] - centres[b])) >= 4.0
               for a in labels for b in labels if a < b)
    assert drawn["caption"] == ("the pad left the plate at step 6 of 30: 6 "
                                "steps of 1 mm made, the path stops there")
    # Straight down under gravity: translation only.
    assert drawn["legend"] == ["pad", "translation"]


def test_plot_legend_lists_only_the_phases_present(tmp_path):
    _, turning = _plot(tmp_path, [-0.02, -0.025, 0.0], 25.0, 40)
    assert turning["legend"] == ["pad", "near rotation"]
    assert turning["caption"] == ("40 steps of 1 mm; the pad stays on the "
                                  "plate")
    assert len(turning["labels"]) == 6          # far enough apart


def test_step_labels_keep_the_ends_and_drop_crowded_ones():
    from vib2move_drake.plotting import step_labels
    points = np.array([[0, 0], [1, 0], [2, 0], [10, 0], [10.5, 0]])
    assert step_labels(points, [0, 3, 6, 9, 12]) == [0, 12]
    assert step_labels(points, [0, 3, 6, 9, 12], gap_mm=0.4) == [0, 3, 6, 9,
                                                                  12]
    assert step_labels(points[:1], [5]) == [5]


def test_predict_text_counts_the_steps_made(capsys):
    main(["predict", "--finger", "0,54.5,0", "--gripper-angle", "0",
          "--steps", "30"])
    out = capsys.readouterr().out
    assert "after 6 steps of 1 mm" in out
    assert "the pad leaves the plate at step 6" in out
