"""Figures in the style of the paper's (matplotlib, written to files)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from vib2move_drake import limit_surface  # noqa: E402

ROTATION_COLOUR = "tab:orange"
TRANSLATION_COLOUR = "tab:blue"


def plate_in_gripper(q_r):
    """X_EO as (p_EO (…, 2) m, angle (…) rad) from q_r (finger in plate)."""
    q_r = np.asarray(q_r, dtype=float)
    c, s = np.cos(q_r[..., 2]), np.sin(q_r[..., 2])
    p = -np.stack([c * q_r[..., 0] + s * q_r[..., 1],
                   -s * q_r[..., 0] + c * q_r[..., 1]], axis=-1)
    return p, -q_r[..., 2]


#: Step labels closer than this to one already drawn are left out, mm.
LABEL_GAP_MM = 4.0


def pad_left_plate_at(path, params, plate):
    """The first step index at which the pad (radius ``params.pad_radius``)
    overhangs ``plate``'s edge along ``path`` ((n, 3) finger-in-plate
    poses), or None when it stays on the plate throughout."""
    off = np.asarray(plate.pad_margin(np.asarray(path, dtype=float),
                                      params.pad_radius)) < 0
    return int(np.argmax(off)) if off.any() else None


def plot_predicted_path(path, theta_e, params, plate, filename, drawn=6,
                        stopped="auto", step_mm=None):
    """The paper's Fig. 5: the plate's path in the gripper frame E.

    ``path`` is (n, 3) finger-in-plate poses (m, rad), entry 0 the start
    (limit_surface.predict_path).  ``stopped``: the step at which the pad
    left the plate (the path stays put from there), None when it did not,
    "auto" to find it from ``plate``.  The plate outline is drawn at
    ``drawn`` steps up to the last one made, each labelled with its step
    (labels closer than LABEL_GAP_MM to a drawn one are left out), the
    centre of mass's path as a line; steps in which the plate pivots
    (instantaneous centre under the pad) in one colour, translating steps
    in another, and the legend names only the phases present.  The caption
    says how many steps were made and whether the pad left the plate.
    ``step_mm``: the step length for the caption.  Axes in mm.  Returns
    {"labels": steps labelled, "caption": text, "legend": entries}.
    """
    path = np.asarray(path, dtype=float)
    if isinstance(stopped, str):
        stopped = pad_left_plate_at(path, params, plate)
    asked = len(path) - 1
    last = asked if stopped is None else int(stopped)
    path = path[:last + 1]             # past the stop the plate stays put
    rotating = np.asarray(limit_surface.is_near_rotation(
        path, np.full(len(path), theta_e), params), dtype=bool).reshape(-1)
    centre, angle = plate_in_gripper(path)
    fig, ax = plt.subplots(figsize=(6, 6.4))
    shown = np.unique(np.linspace(0, last, drawn).round().astype(int))
    for i in shown:
        c, s = np.cos(angle[i]), np.sin(angle[i])
        corners = plate.outline() @ np.array([[c, s], [-s, c]]) + centre[i]
        colour = ROTATION_COLOUR if rotating[i] else TRANSLATION_COLOUR
        ax.add_patch(Polygon(corners * 1e3, closed=True, alpha=0.15,
                             facecolor=colour, edgecolor=colour))
    labels = step_labels(centre[shown] * 1e3, shown)
    for i in labels:
        colour = ROTATION_COLOUR if rotating[i] else TRANSLATION_COLOUR
        ax.annotate(str(i), centre[i] * 1e3, fontsize=7, color=colour)
    for i in range(len(path) - 1):
        colour = ROTATION_COLOUR if rotating[i] else TRANSLATION_COLOUR
        ax.plot(centre[i:i + 2, 0] * 1e3, centre[i:i + 2, 1] * 1e3,
                color=colour, lw=2)
    ax.add_patch(Circle((0, 0), params.pad_radius * 1e3, color="0.3",
                        alpha=0.6, label="pad"))
    gravity = np.array([-np.sin(theta_e), -np.cos(theta_e)]) * 20.0
    ax.annotate("", xy=gravity, xytext=(0, 0),
                arrowprops=dict(arrowstyle="->", color="k"))
    phases = rotating[:-1] if len(path) > 1 else rotating
    if phases.any():
        ax.plot([], [], color=ROTATION_COLOUR, lw=6, alpha=0.5,
                label="near rotation")
    if (~phases).any():
        ax.plot([], [], color=TRANSLATION_COLOUR, lw=6, alpha=0.5,
                label="translation")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x in gripper frame (mm)")
    ax.set_ylabel("y in gripper frame (mm)")
    ax.set_title(f"Predicted sliding, gripper at {np.degrees(theta_e):.0f} deg"
                 f" (arrow: gravity)")
    legend = ax.legend(loc="best", fontsize=8)
    caption = predicted_path_caption(asked, stopped, step_mm)
    fig.text(0.5, 0.01, caption, ha="center", va="bottom", fontsize=9)
    fig.savefig(filename, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return {"labels": labels, "caption": caption,
            "legend": [t.get_text() for t in legend.get_texts()]}


def step_labels(points_mm, steps, gap_mm: float = LABEL_GAP_MM):
    """The steps to label among ``steps`` drawn at ``points_mm`` ((n, 2)):
    the first and the last, then the others in order, each only if it is
    at least ``gap_mm`` from every label kept (no pile of labels where the
    plate hardly moves)."""
    points = np.asarray(points_mm, dtype=float)
    order = [0, len(steps) - 1] + list(range(1, len(steps) - 1))
    kept = []
    for k in dict.fromkeys(order):
        if all(np.hypot(*(points[k] - points[j])) >= gap_mm for j in kept):
            kept.append(k)
    return [int(steps[k]) for k in sorted(kept)]


def predicted_path_caption(asked, stopped, step_mm=None) -> str:
    """The caption of plot_predicted_path: how many of the ``asked`` steps
    were made, and where the pad left the plate (``stopped``, a step, or
    None)."""
    of = f" of {step_mm:g} mm" if step_mm is not None else ""
    if stopped is None:
        return f"{asked} steps{of}; the pad stays on the plate"
    return (f"the pad left the plate at step {stopped} of {asked}: "
            f"{stopped} steps{of} made, the path stops there")


STAGE_COLOURS = {1: "tab:green", 2: "tab:blue", 3: "tab:orange"}
STAGE_LABELS = {1: "stage 1: centre", 2: "stage 2: goal point",
                3: "stage 3: orientation"}


def plot_error_distribution(rows, filename):
    """The paper's Fig. 10: final errors of the bench trials, per plate.

    ``rows`` are bench trial rows (``plate``, ``final_error_mm``,
    ``final_error_deg``, ``success``).  Two panels: position error (mm) and
    orientation error (deg), one box and the points per plate; failed runs
    drawn as crosses.
    """
    plates = sorted({r["plate"] for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, label in ((axes[0], "final_error_mm", "position error (mm)"),
                           (axes[1], "final_error_deg",
                            "orientation error (deg)")):
        data = [[r[key] for r in rows if r["plate"] == p] for p in plates]
        ax.boxplot(data, positions=range(len(plates)), widths=0.5,
                   showfliers=False)
        for i, p in enumerate(plates):
            mine = [r for r in rows if r["plate"] == p]
            jitter = np.linspace(-0.12, 0.12, max(len(mine), 1))
            for j, r in enumerate(mine):
                ax.plot(i + jitter[j], r[key], "x" if not r["success"]
                        else "o", color="tab:red" if not r["success"]
                        else "tab:blue", ms=4, alpha=0.7)
        ax.set_xticks(range(len(plates)))
        ax.set_xticklabels([str(p) for p in plates])
        ax.set_xlabel("plate")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_title("final position error (true pose vs goal)")
    axes[1].set_title("final orientation error (o: success, x: failed)")
    fig.tight_layout()
    fig.savefig(filename, dpi=120)
    plt.close(fig)


def _stage_spans(path):
    """[(stage, first index, last index)] of the consecutive runs of one
    stage in ``path``'s stage column (the last index is the next run's
    first sample, so the runs join up)."""
    stages = np.asarray(path)[:, 4].astype(int)
    spans, begin = [], 0
    for k in range(1, len(stages) + 1):
        if k == len(stages) or stages[k] != stages[begin]:
            spans.append((int(stages[begin]), begin,
                          min(k, len(stages) - 1)))
            begin = k
    return spans


def plot_stage_path(path, plate, goal, filename, title="", command=None):
    """The paper's Fig. 12: the finger's path in the plate frame, the three
    stages shaded, and the relative angle phi (degrees) against time with
    the stages shaded the same way and the goal angle as a line.

    ``path`` is (n, 5) rows (t s, x m, y m, phi rad, stage) of the true q_r;
    ``goal`` the goal q_g (m, m, rad).  Axes in mm; the pad drawn at the
    start and the goal.  ``command`` (the trial's `vib2move sim` command
    line) is written under the panels.
    """
    import textwrap

    path = np.asarray(path, dtype=float)
    fig, (ax, ax_phi) = plt.subplots(
        1, 2, figsize=(11, 7), gridspec_kw={"width_ratios": [1, 1.3]})
    ax.add_patch(Polygon(plate.outline() * 1e3, closed=True, fill=False,
                         edgecolor="k", lw=1.5))
    ax.plot(0, 0, "k+", ms=12, label="centre of mass")
    labelled = set()
    for stage, first, last in _stage_spans(path):
        colour = STAGE_COLOURS.get(stage, "0.5")
        label = None if stage in labelled else STAGE_LABELS.get(
            stage, f"stage {stage}")
        labelled.add(stage)
        xy = path[first:last + 1, 1:3] * 1e3
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=10, alpha=0.25,
                solid_capstyle="round")
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.5, label=label)
        ax_phi.axvspan(path[first, 0], path[last, 0], color=colour,
                       alpha=0.15, lw=0, label=label)
    pad = 15.0
    ax.add_patch(Circle(path[0, 1:3] * 1e3, pad, fill=False, ls="--",
                        color="0.4"))
    ax.add_patch(Circle(np.asarray(goal[:2]) * 1e3, pad, fill=False,
                        color="tab:red"))
    ax.plot(*(path[0, 1:3] * 1e3), "ko", ms=5, label="start")
    ax.plot(*(np.asarray(goal[:2]) * 1e3), "r*", ms=12, label="goal")
    ax.set_aspect("equal")
    ax.set_xlim(-plate.width_mm / 2 - 5, plate.width_mm / 2 + 5)
    ax.set_ylim(-plate.height_mm / 2 - 5, plate.height_mm / 2 + 5)
    ax.set_xlabel("x in plate frame (mm)")
    ax.set_ylabel("y in plate frame (mm)")
    ax.set_title(title or "finger path in the plate frame")
    ax.legend(loc="lower right", fontsize=7)
    ax_phi.plot(path[:, 0], np.degrees(path[:, 3]), "k", lw=1.5,
                label="relative angle")
    ax_phi.axhline(np.degrees(goal[2]), color="tab:red", ls="--",
                   label="goal angle")
    ax_phi.set_xlabel("time (s)")
    ax_phi.set_ylabel("relative angle phi (deg)")
    ax_phi.set_title("relative angle against time")
    ax_phi.grid(alpha=0.3)
    ax_phi.legend(loc="best", fontsize=7)
    bottom = 0.0
    if command:
        lines = textwrap.wrap(command, 150, break_on_hyphens=False)[:8]
        fig.text(0.01, 0.01, "rerun: " + "\n".join(lines), fontsize=7,
                 family="monospace", va="bottom", ha="left")
        bottom = min(0.4, 0.03 + 0.022 * len(lines))
    fig.tight_layout(rect=(0, bottom, 1, 1))
    fig.savefig(filename, dpi=120)
    plt.close(fig)


def plot_model_errors(rows, filename, rmse_position_mm=None,
                      rmse_orientation_deg=None):
    """Table I as a figure: the model's predicted against the observed
    (true plate) displacement (mm) and rotation (deg) of each pulse, two
    scatter panels with the y = x line; the RMSEs (of the model's position
    and angle error) in the titles.

    ``rows`` are the per-pulse rows of :func:`vib2move_drake.bench.
    model_bench` (``predicted_displacement_mm``,
    ``observed_displacement_mm``, ``predicted_rotation_deg``,
    ``observed_rotation_deg``, ``error_mm``, ``error_deg``).
    """
    def column(key):
        return np.array([r[key] for r in rows], dtype=float)

    if rmse_position_mm is None:
        rmse_position_mm = float(np.sqrt(np.mean(column("error_mm") ** 2)))
    if rmse_orientation_deg is None:
        rmse_orientation_deg = float(np.sqrt(np.mean(
            column("error_deg") ** 2)))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.8))
    for ax, kind, unit, value in (
            (axes[0], "displacement", "mm", rmse_position_mm),
            (axes[1], "rotation", "deg", rmse_orientation_deg)):
        observed = column(f"observed_{kind}_{unit}")
        predicted = column(f"predicted_{kind}_{unit}")
        ax.plot(observed, predicted, "o", ms=3, alpha=0.5,
                color=TRANSLATION_COLOUR if kind == "displacement"
                else ROTATION_COLOUR)
        both = np.concatenate([observed, predicted])
        low, high = (float(both.min()), float(both.max())) if both.size \
            else (0.0, 1.0)
        ax.plot([low, high], [low, high], "k--", lw=1, label="y = x")
        ax.set_xlabel(f"observed {kind} per pulse ({unit})")
        ax.set_ylabel(f"predicted {kind} per pulse ({unit})")
        ax.set_title(f"{kind}: RMSE {value:.3f} {unit} "
                     f"({len(observed)} pulses)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    fig.suptitle("Table I: the model's prediction of single pulses")
    fig.tight_layout()
    fig.savefig(filename, dpi=120)
    plt.close(fig)
