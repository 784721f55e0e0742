"""The robot scene in Drake's Meshcat, with the Vib2Move overlay, and HTML export.

Drawn under ``/vib2move`` (MeshcatVisualizer draws the plant under /drake):

* ``goal``: the goal as a ghost plate's green outline, where the plate
  would be with the finger at the goal q_g (a relative pose) and the
  gripper where it is.  Four bars round the plate's edge, standing out of
  both faces, so that no face lies in the plate's own (no z-fighting);
* ``gripper/pressure_centre``: the pressure centre C, a red pin through the
  plate at E + R(theta_e) (cx, cy);
* ``gripper/vibration``: yellow halos round both pads, shown while vibrating;
* ``plate/trail/<i>``: the finger's trail on the plate, dots in the plate
  frame every ``trail_spacing`` (m), the last ``trail_length`` kept;
* ``stage/<k>``: a lamp beside the plate in the colour of stage k
  (STAGE_COLOURS, named by STAGE_NAMES; the stage input is the stage
  index, a vector of size 1);
* ``legend``: a panel beside the plate that says what the lamp's colours,
  the trail, the outline, the pin and the halos mean (a textured quad, so
  it is in the live view and in the HTML alike).

The default camera (:func:`set_camera`) frames the work: it looks at the
working area along the plane's normal from the side away from the arm, so
that the plate and the pads fill a good part of the window and the arm
stands behind them.

Every change is sent with ``time_in_recording`` = the context time, so a
Meshcat recording (StartRecording ... export_html) plays it back.  Only
transforms and "visible" change over time, both of which recordings hold.
The overlay also draws on a forced publish, so that the last state of a
run (drawn by ``ForcedPublish`` when it ends: "done", "failed") is the
last frame of its recording.
"""

import math
import tempfile
import weakref
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box, Cylinder, Mesh, Meshcat, MeshcatVisualizer, MeshcatVisualizerParams,
    Role, Sphere)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from vib2move_drake import limit_surface
from vib2move_drake.robot.kinematics import planar_to_spatial
from vib2move_drake.robot.models import rgba
from vib2move_drake.robot.scene import RobotScene, plate_pose
from vib2move_drake.slider import VIBRATION_ON_THRESHOLD

#: Overlay input port names.
OBJECT_POSE = "object_pose"        # q_o, (3,)
GRIPPER_POSE = "gripper_pose"      # q_e, (3,)
VIBRATION = "vibration"            # (1,), on above 0.5
STAGE = "stage"                    # (1,), the stage index (rounded)
GOAL = "goal"                      # q_g, (3,), finger in plate; optional

#: Stage lamp colours by stage index (RGBA; the planner's Stage values);
#: other indices are dark grey.  None of them is a plate's colour.
STAGE_COLOURS = (
    (0.6, 0.6, 0.6, 1.0),    # 0: idle / not started
    (0.95, 0.45, 0.75, 1.0),  # 1: centre the plate on the finger
    (0.1, 0.8, 0.8, 1.0),    # 2: move the finger to the goal point
    (0.55, 0.3, 0.95, 1.0),  # 3: adjust the relative angle
    (0.2, 0.8, 0.25, 1.0),   # 4: done
    (0.9, 0.1, 0.1, 1.0),    # 5: failed
)
#: What each lamp colour means (the legend's words), by stage index.
STAGE_NAMES = ("not started", "1 centre", "2 goal point", "3 goal angle",
               "done", "failed")
_UNKNOWN_STAGE_COLOUR = (0.3, 0.3, 0.3, 1.0)
#: Colours of the other overlay marks (RGBA).
GOAL_COLOUR = (0.1, 0.75, 0.2, 1.0)
PIN_COLOUR = (0.9, 0.05, 0.05, 1.0)
HALO_COLOUR = (1.0, 0.9, 0.1, 0.6)
TRAIL_COLOUR = (0.05, 0.05, 0.05, 1.0)
#: Width of the goal outline's bars, m.
GOAL_BAR = 0.0025
#: How far the pressure centre's pin stands out of each face of the plate, m.
PIN_PROUD = 0.024

#: The default view (set_camera): the point looked at, in P (m), the
#: camera's distance from it (m), its elevation above the plane's normal
#: (rad; 0: straight along it, the plate seen square and the legend flat)
#: and its vertical field of view (degrees; Meshcat's own is 75).
#: The window's height then spans 2 d tan(fov / 2) = 0.32 m of the plane:
#: a 0.15 m plate fills about half of it, and the narrow field keeps the
#: near gripper from looming over the plate.
VIEW_TARGET = (0.0, -0.005)
VIEW_DISTANCE = 0.44
VIEW_ELEVATION = 0.0
VIEW_FIELD = 40.0
#: Where the legend panel stands in P (m; its centre, on the screen's left:
#: P_x points left when the plane is seen from the side away from the arm),
#: how far behind the plane (m, along P_z: the plate hides it rather than
#: cross it), its size (m) and the stage lamp's place, above it.
LEGEND_CENTRE = (0.165, -0.03)
LEGEND_DEPTH = 0.03
LEGEND_SIZE = (0.085, 0.19)
LAMP_POSITION = (0.165, 0.095)
LAMP_RADIUS = 0.01
ROOT = "/vib2move"

class Vib2MoveOverlay(LeafSystem):
    """Draws the goal, pressure centre, finger trail, stage and vibration.

    Input ports: object_pose q_o (3), gripper_pose q_e (3), vibration (1),
    stage (1, the stage index), goal q_g (3, optional: unconnected means no
    ghost, or the constructor's fixed ``goal``).  All poses planar, in P.

    State (abstract): the trail, ``(count, points)`` with points an
    (trail_length, 2) array of finger positions in the plate frame (m),
    updated every ``publish_period`` (s) by an unrestricted update; the
    publish event that follows draws from it.  A forced publish draws too.

    ``stage_lamp_position`` and ``legend_centre`` (m, in P) place the lamp
    and the legend panel; ``legend`` False leaves the panel out.
    """

    def __init__(self, meshcat: Meshcat, scene: RobotScene, *,
                 publish_period: float = 1.0 / 32.0,
                 pressure_centre=(0.0, 0.0), goal=None,
                 trail_spacing: float = 0.002, trail_length: int = 200,
                 stage_lamp_position=LAMP_POSITION,
                 legend_centre=LEGEND_CENTRE, legend: bool = True):
        super().__init__()
        self._meshcat = meshcat
        self._X_WP = scene.X_WP
        self._plate = scene.plate
        self._thickness = scene.thickness
        self._pressure_centre = np.asarray(pressure_centre, dtype=float)
        self._fixed_goal = None if goal is None else np.asarray(
            goal, dtype=float)
        self._spacing = float(trail_spacing)
        self._length = int(trail_length)
        self._lamp = np.asarray(stage_lamp_position, dtype=float)
        self._legend_centre = np.asarray(legend_centre, dtype=float)
        self._legend = bool(legend)
        self._q_o = self.DeclareVectorInputPort(OBJECT_POSE, 3)
        self._q_e = self.DeclareVectorInputPort(GRIPPER_POSE, 3)
        self._vibration = self.DeclareVectorInputPort(VIBRATION, 1)
        self._stage = self.DeclareVectorInputPort(STAGE, 1)
        self._goal = self.DeclareVectorInputPort(GOAL, 3)
        self._trail = self.DeclareAbstractState(AbstractValue.Make(
            (0, np.full((self._length, 2), np.nan))))
        self.DeclareInitializationPublishEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            publish_period, 0.0, self._update_trail)
        self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._draw)
        # The run's and the replay's last drawing (ForcedPublish at the
        # end) shows the final stage.
        self.DeclareForcedPublishEvent(self._draw)

    # Pure helpers ---------------------------------------------------------
    def finger_point(self, q_e, q_o):
        """The finger's (x, y) in the plate frame, m."""
        return np.asarray(limit_surface.finger_in_object(q_e, q_o))[:2]

    def next_trail(self, trail, point):
        """The trail after the finger reached ``point`` (plate frame, m):
        a new dot when it is ``trail_spacing`` from the last one."""
        count, points = trail
        if count:
            last = points[(count - 1) % self._length]
            if np.hypot(*(point - last)) < self._spacing:
                return trail
        points = points.copy()
        points[count % self._length] = point
        return count + 1, points

    @staticmethod
    def lamp_index(stage) -> int:
        """The lamp shown for a stage input value: its index in
        STAGE_COLOURS, or len(STAGE_COLOURS) (the unknown lamp)."""
        current = int(round(stage)) if math.isfinite(stage) else -1
        if not 0 <= current < len(STAGE_COLOURS):
            current = len(STAGE_COLOURS)
        return current

    # Events ---------------------------------------------------------------
    def _initialize(self, context):
        mc, t = self._meshcat, context.get_time()
        mc.Delete(ROOT)
        spec, th = self._plate, self._thickness
        self._add_goal_outline(spec.width, spec.height, th)
        mc.SetProperty(f"{ROOT}/goal", "visible", False, t)
        # Long enough to stand out of the WSG's fingers (20 mm behind each
        # pad face), which would hide a pin as short as the plate.
        pin = Cylinder(0.003, th + 2 * PIN_PROUD)
        mc.SetObject(f"{ROOT}/gripper/pressure_centre", pin,
                     rgba(PIN_COLOUR))
        for side, z in (("left", 1.0), ("right", -1.0)):
            path = f"{ROOT}/gripper/vibration/{side}"
            mc.SetObject(path, Cylinder(0.019, 0.0015), rgba(HALO_COLOUR))
            mc.SetTransform(path, RigidTransform(
                [0.0, 0.0, z * (th / 2 + 0.003)]))
        mc.SetProperty(f"{ROOT}/gripper/vibration", "visible", False, t)
        dot = Cylinder(0.0015, th + 0.002)
        colour = rgba(TRAIL_COLOUR)
        for i in range(self._length):
            path = f"{ROOT}/plate/trail/{i}"
            mc.SetObject(path, dot, colour)
            mc.SetProperty(path, "visible", False, t)
        lamp = planar_to_spatial([*self._lamp, 0.0], self._X_WP)
        for k, c in enumerate(STAGE_COLOURS + (_UNKNOWN_STAGE_COLOUR,)):
            path = f"{ROOT}/stage/{k}"
            mc.SetObject(path, Sphere(LAMP_RADIUS), rgba(c))
            mc.SetTransform(path, lamp)
            mc.SetProperty(path, "visible", False, t)
        if self._legend:
            add_legend(mc, f"{ROOT}/legend", self._X_WP,
                       self._legend_centre)

    def _add_goal_outline(self, width, height, thickness):
        """The goal's outline (goal_outline_bars) under ROOT/goal."""
        colour = rgba(GOAL_COLOUR)
        for name, size, centre in goal_outline_bars(width, height,
                                                    thickness):
            path = f"{ROOT}/goal/{name}"
            self._meshcat.SetObject(path, Box(*size), colour)
            self._meshcat.SetTransform(path, RigidTransform(centre))

    def _update_trail(self, context, state):
        q_e, q_o = self._q_e.Eval(context), self._q_o.Eval(context)
        trail = context.get_abstract_state(self._trail).get_value()
        new = self.next_trail(trail, self.finger_point(q_e, q_o))
        if new is not trail:
            state.get_mutable_abstract_state(self._trail).set_value(new)

    def _draw(self, context):
        mc, t = self._meshcat, context.get_time()
        q_e, q_o = self._q_e.Eval(context), self._q_o.Eval(context)
        mc.SetTransform(f"{ROOT}/gripper",
                        planar_to_spatial(q_e, self._X_WP), t)
        cx, cy = self._pressure_centre
        mc.SetTransform(f"{ROOT}/gripper/pressure_centre", RigidTransform(
            RotationMatrix(), [cx, cy, 0.0]), t)
        vibrating = self._vibration.Eval(context)[0] > VIBRATION_ON_THRESHOLD
        mc.SetProperty(f"{ROOT}/gripper/vibration", "visible",
                       bool(vibrating), t)
        mc.SetTransform(f"{ROOT}/plate", plate_pose(q_o, self._X_WP), t)
        count, points = context.get_abstract_state(self._trail).get_value()
        if count:
            i = (count - 1) % self._length
            path = f"{ROOT}/plate/trail/{i}"
            mc.SetTransform(path, RigidTransform([*points[i], 0.0]), t)
            mc.SetProperty(path, "visible", True, t)
        goal = self._goal_value(context)
        mc.SetProperty(f"{ROOT}/goal", "visible", goal is not None, t)
        if goal is not None:
            q_goal = limit_surface.object_pose(q_e, goal)
            mc.SetTransform(f"{ROOT}/goal", plate_pose(q_goal, self._X_WP),
                            t)
        current = self.lamp_index(self._stage.Eval(context)[0])
        for k in range(len(STAGE_COLOURS) + 1):
            mc.SetProperty(f"{ROOT}/stage/{k}", "visible", k == current, t)

    def _goal_value(self, context):
        if self._goal.HasValue(context):
            return np.asarray(self._goal.Eval(context))
        return self._fixed_goal


def goal_outline_bars(width, height, thickness, bar: float = GOAL_BAR):
    """The goal outline's four bars for a ``width`` x ``height`` x
    ``thickness`` plate (m), in the plate frame: [(name, box size (3,),
    centre (3,))].  Each bar is ``bar`` wide, half inside and half outside
    the plate's edge, and 1 mm proud of both faces, so that none of its
    faces lies in one of the plate's (no z-fighting when the plate reaches
    its goal)."""
    depth = thickness + 0.002
    hx, hy = width / 2.0, height / 2.0
    return [("bottom", (width + bar, bar, depth), (0.0, -hy, 0.0)),
            ("top", (width + bar, bar, depth), (0.0, hy, 0.0)),
            ("left", (bar, height - bar, depth), (-hx, 0.0, 0.0)),
            ("right", (bar, height - bar, depth), (hx, 0.0, 0.0))]


# The legend ------------------------------------------------------------------

def legend_entries():
    """The legend's rows: (kind, RGBA or None, text); kind "title",
    "lamp", "dot", "bar", "pin" or "ring"."""
    rows = [("title", None, "stage lamp")]
    rows += [("lamp", c, name) for c, name in zip(STAGE_COLOURS,
                                                  STAGE_NAMES)]
    rows += [("title", None, "marks"),
             ("dot", TRAIL_COLOUR, "finger's trail"),
             ("bar", GOAL_COLOUR, "goal pose"),
             ("pin", PIN_COLOUR, "pressure centre"),
             ("ring", HALO_COLOUR, "vibrating")]
    return rows


def legend_image(path, size=LEGEND_SIZE, pixels_per_m=4000.0):
    """Draws the legend (legend_entries) as a PNG of ``size`` (m) at
    ``pixels_per_m``; returns the path.  Matplotlib's Agg canvas, no
    pyplot."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dpi = 100.0
    width, height = (v * pixels_per_m / dpi for v in size)
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(0, 1)
    rows = legend_entries()
    ax.set_ylim(len(rows) - 0.4, -0.7)
    ax.axis("off")
    font = 0.52 * height * 72.0 / (len(rows) + 0.3)   # points per row
    marker = 0.8 * font
    for i, (kind, colour, text) in enumerate(rows):
        if kind == "title":
            ax.text(0.05, i, text, fontsize=font, weight="bold",
                    va="center")
            continue
        style = {"lamp": dict(marker="o", ms=marker),
                 "dot": dict(marker="o", ms=0.4 * marker),
                 "pin": dict(marker="o", ms=0.6 * marker),
                 "bar": dict(marker="s", ms=marker, mfc="none", mew=4),
                 "ring": dict(marker="o", ms=marker, mfc="none",
                              mew=5)}[kind]
        style.setdefault("mfc", colour[:3])
        ax.plot([0.14], [i], ls="none", mec=colour[:3], **style)
        ax.text(0.3, i, text, fontsize=0.9 * font, va="center")
    fig.savefig(path, dpi=dpi, facecolor=(0.97, 0.97, 0.97))
    return path


_QUAD_OBJ = """mtllib legend.mtl
v -0.5 -0.5 0
v 0.5 -0.5 0
v 0.5 0.5 0
v -0.5 0.5 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
usemtl legend
f 1/1/1 2/2/1 3/3/1
f 1/1/1 3/3/1 4/4/1
"""


def add_legend(meshcat: Meshcat, path: str, X_WP: RigidTransform,
               centre=LEGEND_CENTRE, size=LEGEND_SIZE,
               depth: float = LEGEND_DEPTH):
    """Adds the legend panel (legend_image) at ``centre`` (m, in P),
    ``depth`` (m) behind the plane (along P_z), ``size`` (m) wide and tall,
    upright (W_z) and facing the default camera (the plane's side away
    from the arm, see set_camera)."""
    with tempfile.TemporaryDirectory(prefix="vib2move_legend_") as folder:
        folder = Path(folder)
        legend_image(folder / "legend.png", size)
        (folder / "legend.mtl").write_text(
            "newmtl legend\nKa 1 1 1\nKd 1 1 1\nmap_Kd legend.png\n")
        (folder / "legend.obj").write_text(_QUAD_OBJ)
        # Meshcat reads the files (and the texture) here.
        meshcat.SetObject(path, Mesh(str(folder / "legend.obj"),
                                     [size[0], size[1], 1.0]))
    normal = -X_WP.rotation().col(2)          # towards the camera
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(up, normal)
    R_WL = RotationMatrix(np.column_stack([right, up, normal]))
    p_WL = X_WP @ np.array([centre[0], centre[1], depth])
    meshcat.SetTransform(path, RigidTransform(R_WL, p_WL))


# The view and the HTML export ------------------------------------------------

def add_meshcat_view(builder: DiagramBuilder, meshcat: Meshcat,
                     scene: RobotScene, *, publish_period: float = 1 / 32,
                     **overlay_options):
    """Adds MeshcatVisualizer (the scene's illustration geometry) and the
    Vib2MoveOverlay; returns (visualizer, overlay).  Connect the overlay's
    inputs (object_pose, gripper_pose, vibration, stage, optional goal).
    Points the camera at the work (set_camera)."""
    params = MeshcatVisualizerParams()
    params.role = Role.kIllustration
    params.publish_period = publish_period
    params.prefix = "drake"
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, scene.scene_graph, meshcat, params)
    overlay = builder.AddSystem(Vib2MoveOverlay(
        meshcat, scene, publish_period=publish_period, **overlay_options))
    overlay.set_name("vib2move_overlay")
    set_camera(meshcat, scene.X_WP)
    return visualizer, overlay


#: The camera target of each Meshcat set_camera pointed, in three.js's
#: y-up world (StaticHtml does not keep it; export_html puts it back).
_CAMERA_TARGETS = weakref.WeakKeyDictionary()


def camera_pose(X_WP: RigidTransform, target=VIEW_TARGET,
                distance: float = VIEW_DISTANCE,
                elevation: float = VIEW_ELEVATION):
    """(camera, target) in W, m: the camera ``distance`` from the point
    ``target`` (m, in P), on the plane's side away from the arm (-P_z;
    the arm reaches the plane from +P_z), raised ``elevation`` (rad)
    above the plane's normal."""
    p_target = X_WP @ np.array([target[0], target[1], 0.0])
    away = -X_WP.rotation().col(2)      # -P_z: the side without the arm
    up = np.array([0.0, 0.0, 1.0])
    away = away - up * (away @ up)
    away /= np.linalg.norm(away)
    direction = math.cos(elevation) * away + math.sin(elevation) * up
    return p_target + distance * direction, p_target


def set_camera(meshcat: Meshcat, X_WP: RigidTransform, *,
               target=VIEW_TARGET, distance: float = VIEW_DISTANCE,
               elevation: float = VIEW_ELEVATION,
               field_of_view: float = VIEW_FIELD):
    """Frames the work: looks at ``target`` (m, in P) along the plane's
    normal from the side away from the arm, from ``distance`` (m), raised
    by ``elevation`` (rad; see camera_pose), with a vertical
    ``field_of_view`` (degrees).  The plate and the pads then fill a good
    part of the window, with the wrist and the arm behind them.  Kept by
    the HTML export (export_html)."""
    camera, p_target = camera_pose(X_WP, target, distance, elevation)
    meshcat.SetCameraPose(camera, p_target)
    meshcat.SetProperty("/Cameras/default/rotated/<object>", "fov",
                        float(field_of_view))
    x, y, z = (float(v) for v in p_target)
    _CAMERA_TARGETS[meshcat] = (x, z, -y)    # Drake z-up -> three.js y-up


def start_recording(meshcat: Meshcat, frames_per_second: float = 32.0):
    """Starts a Meshcat recording (call before simulating)."""
    meshcat.StartRecording(frames_per_second=frames_per_second,
                           set_visualizations_while_recording=True)


#: The line of Meshcat's static HTML after which the camera target goes.
_VIEWER_LINE = ('var viewer = new MeshCat.Viewer(document.getElementById('
                '"meshcat-pane"));')


def static_html(meshcat: Meshcat) -> str:
    """``meshcat.StaticHtml()`` with the camera's target (set_camera) put
    back: Meshcat keeps the camera's position in the file but not what it
    looks at, so the file would look at the world's origin (the arm's
    base)."""
    html = meshcat.StaticHtml()
    target = _CAMERA_TARGETS.get(meshcat)
    if target is not None and _VIEWER_LINE in html:
        html = html.replace(_VIEWER_LINE, _VIEWER_LINE + (
            "\n    viewer.set_camera_target([%.6f, %.6f, %.6f]);" % target),
            1)
    return html


def export_html(meshcat: Meshcat, path) -> int:
    """Stops the recording, publishes it, and writes a standalone HTML file
    that plays it back offline, with the camera of set_camera.  Returns
    the file's size in bytes."""
    meshcat.StopRecording()
    meshcat.PublishRecording()
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True)
    path.write_text(static_html(meshcat), encoding="utf-8")
    return path.stat().st_size
