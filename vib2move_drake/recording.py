"""The record of one run -- simulated or real -- and its replay in Meshcat.

A :class:`Recording` holds every signal a replay needs, sampled at times
``t``; ``save``/``load`` keep it in a NumPy ``.npz`` file (plain arrays, no
pickles: readable from any language with an npz reader).  :func:`replay`
draws it in Drake's Meshcat -- the robot scene (add_robot_scene) and the
Vib2Move overlay fed from the arrays -- without simulating the plate again.

Units: SI (m, rad, s); planar poses (x, y, theta) in the working plane P.
"""

from __future__ import annotations

import dataclasses
import logging
import zipfile
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from vib2move_drake.robot.kinematics import ArmKinematics
from vib2move_drake.robot.scene import add_robot_scene
from vib2move_drake.robot.systems import (IIWA_POSITION_COMMAND,
                                          PlanarPoseToJoints)
from vib2move_drake.robot.visualizer import (add_meshcat_view, export_html,
                                             start_recording)
from vib2move_drake.robot.config import RobotConfig
from vib2move_drake.scenario import Scenario, load_scenario, validate

#: Warnings of the replay (a recording's scenario of another version).
_LOG = logging.getLogger("vib2move.replay")

#: Version of the .npz layout written by Recording.save.
FORMAT_VERSION = 1

#: The per-sample arrays and their widths (None: a vector of length n).
SIGNALS = {"gripper_pose": 3, "object_pose": 3, "finger_in_object": 3,
           "object_pose_measured": 3, "vibration": None, "stage": None,
           "iiwa_position": 7}


@dataclasses.dataclass
class Recording:
    """The signals of one run, sampled at times ``t`` (n,), s.

    Attributes:
        t: sample times, s, non-decreasing.
        gripper_pose: q_e, (n, 3), the gripper pose measured (what the
            station reports; with the robot, FK of the iiwa joints).
        object_pose: q_o, (n, 3), the plate's true pose (in simulation; on
            hardware the best pose known, e.g. the camera's).
        finger_in_object: q_r, (n, 3), the finger in the plate frame.
        object_pose_measured: (n, 3), the camera's q_o (zeros before the
            first image).
        vibration: (n,), the pads' state, on above 0.5.
        stage: (n,), the planner's stage (vib2move_drake.planner.Stage
            values; 0 before it starts).
        iiwa_position: (n, 7) joint positions, rad, or None without an arm
            (replay then solves the IK of gripper_pose for the picture).
        goal: q_g, (3,), the goal relative pose.
        object_id: the plate id (models/plates.yaml).
        scenario_yaml: the scenario as YAML text (yaml_dump_typed of a
            vib2move_drake.scenario.Scenario); "" when there is none.
        seed: the scenario's seed.
        source: where it comes from, e.g. "sim" or "lcmlog".
        pressure_centre: the pads' pressure centre drawn, m in E (2,).
        reason: how the run ended ("" when unknown).
    """
    t: np.ndarray
    gripper_pose: np.ndarray
    object_pose: np.ndarray
    finger_in_object: np.ndarray
    object_pose_measured: np.ndarray
    vibration: np.ndarray
    stage: np.ndarray
    iiwa_position: np.ndarray | None
    goal: np.ndarray
    object_id: int
    scenario_yaml: str = ""
    seed: int = 0
    source: str = "sim"
    pressure_centre: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros(2))
    reason: str = ""

    def __post_init__(self):
        self.validate()

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, s (0 when empty)."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def validate(self) -> "Recording":
        """Converts the arrays to float and checks their shapes; ValueError
        naming the field and the shape expected."""
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        n = len(self.t)
        if n and not np.all(np.diff(self.t) >= 0.0):
            raise ValueError("recording field t must be non-decreasing (s)")
        for name, width in SIGNALS.items():
            value = getattr(self, name)
            if value is None and name == "iiwa_position":
                continue
            array = np.asarray(value, dtype=float)
            shape = (n,) if width is None else (n, width)
            if width is not None and array.size == 0 and n == 0:
                array = array.reshape(shape)
            if array.shape != shape:
                raise ValueError(
                    f"recording field {name} has shape {array.shape}; "
                    f"expected {shape} for {n} samples")
            setattr(self, name, array)
        self.goal = _vector("goal", self.goal, 3)
        self.pressure_centre = _vector("pressure_centre",
                                       self.pressure_centre, 2)
        self.object_id = int(self.object_id)
        self.seed = int(self.seed)
        self.scenario_yaml = str(self.scenario_yaml)
        self.source = str(self.source)
        self.reason = str(self.reason)
        return self

    def save(self, path) -> int:
        """Writes the recording to ``path`` (.npz, compressed; the suffix is
        added when missing, as numpy does).  Returns the file's size,
        bytes."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        if not path.parent.exists():
            path.parent.mkdir(parents=True)
        arrays = {name: getattr(self, name) for name in SIGNALS
                  if getattr(self, name) is not None}
        np.savez_compressed(
            path, format_version=np.int64(FORMAT_VERSION), t=self.t,
            goal=self.goal, pressure_centre=self.pressure_centre,
            object_id=np.int64(self.object_id), seed=np.int64(self.seed),
            scenario_yaml=np.str_(self.scenario_yaml),
            source=np.str_(self.source), reason=np.str_(self.reason),
            **arrays)
        return path.stat().st_size

    @classmethod
    def load(cls, path) -> "Recording":
        """Reads a file written by :meth:`save`.  ValueError naming the file
        when it is missing, not an npz file, lacks a field or has a field
        of the wrong shape."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"recording {str(path)!r} does not exist")
        if not zipfile.is_zipfile(path):
            raise ValueError(f"recording {str(path)!r} is not a .npz file "
                             "(not a zip archive)")
        try:
            data = np.load(path, allow_pickle=False)
        except Exception as error:   # numpy raises several kinds
            raise ValueError(
                f"recording {str(path)!r} is not a .npz file written by "
                f"vib2move ({type(error).__name__}: {error})") from None
        with data:
            names = set(data.files)
            required = {"t", "goal", "object_id"} | (set(SIGNALS)
                                                     - {"iiwa_position"})
            missing = sorted(required - names)
            if missing:
                raise ValueError(
                    f"recording {str(path)!r} lacks the field(s) "
                    f"{', '.join(missing)}; not a vib2move recording")
            version = int(data["format_version"]) if (
                "format_version" in names) else FORMAT_VERSION
            if version > FORMAT_VERSION:
                raise ValueError(
                    f"recording {str(path)!r} has format version {version}; "
                    f"this vib2move reads up to {FORMAT_VERSION}")

            def text(name):
                return str(data[name][()]) if name in names else ""

            try:
                return cls._from_npz(data, names, text)
            except ValueError as error:
                raise ValueError(f"recording {str(path)!r}: {error}") \
                    from None

    @classmethod
    def _from_npz(cls, data, names, text):
        """The Recording of an open npz file's arrays (see load)."""
        return cls(
            t=data["t"],
            **{name: data[name] for name in SIGNALS
               if name != "iiwa_position"},
            iiwa_position=(data["iiwa_position"] if "iiwa_position" in names
                           else None),
            goal=data["goal"], object_id=int(data["object_id"]),
            scenario_yaml=text("scenario_yaml"),
            seed=int(data["seed"]) if "seed" in names else 0,
            source=text("source") or "sim",
            pressure_centre=(data["pressure_centre"]
                             if "pressure_centre" in names else np.zeros(2)),
            reason=text("reason"))


def _vector(name, value, size):
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ValueError(f"recording field {name} must be {size} finite "
                         f"numbers, got {value!r}")
    return array


# The view: the robot scene and the overlay ---------------------------------

def add_view(builder, meshcat, robot_config, plate, *, gripper_pose,
             object_pose, vibration, stage, iiwa_position=None, goal=None,
             pressure_centre=(0.0, 0.0), initial_pose=(0.0, 0.0, 0.0)):
    """Adds the drawn robot scene, fed by output ports, to ``builder``.

    ``gripper_pose`` (q_e), ``object_pose`` (q_o), ``vibration`` (1),
    ``stage`` (1, Stage values) and ``iiwa_position`` (7, rad) are output
    ports already in ``builder``.  Without ``iiwa_position`` the scene's arm
    follows the IK of ``gripper_pose`` (PlanarPoseToJoints, starting at the
    IK of ``initial_pose``).  ``meshcat`` None builds the scene (SceneGraph)
    without drawing it.  ``goal`` (q_g) is drawn as the ghost plate,
    ``pressure_centre`` (m, in E) as the red pin.  Returns (scene, overlay;
    overlay None without meshcat).
    """
    if iiwa_position is None:
        ik = builder.AddNamedSystem("view_ik", PlanarPoseToJoints(
            robot_config, initial_pose=initial_pose))
        builder.Connect(gripper_pose, ik.get_input_port())
        iiwa_position = ik.GetOutputPort(IIWA_POSITION_COMMAND)
    scene = add_robot_scene(builder, robot_config, plate=plate)
    builder.Connect(iiwa_position, scene.iiwa_position_input())
    builder.Connect(object_pose, scene.object_pose_input())
    overlay = None
    if meshcat is not None:
        _, overlay = add_meshcat_view(
            builder, meshcat, scene, goal=goal,
            pressure_centre=tuple(float(v) for v in pressure_centre))
        for name, port in (("object_pose", object_pose),
                           ("gripper_pose", gripper_pose),
                           ("vibration", vibration), ("stage", stage)):
            builder.Connect(port, overlay.GetInputPort(name))
    return scene, overlay


def plate_pose_in_scene(scene, context):
    """X_WO of the plate body in the scene's SceneGraph (the pose it draws)
    for the root ``context`` of the diagram holding ``scene``."""
    scene_graph, plant = scene.scene_graph, scene.plant
    query = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(context))
    body = plant.GetBodyByName("plate")
    # A copy: the query's pose is a view of a cache entry.
    return RigidTransform(query.GetPoseInWorld(
        plant.GetBodyFrameIdOrThrow(body.index())))


# Replay --------------------------------------------------------------------

#: How long a replay holds the recording's last sample, s: the final state
#: (the "done" or "failed" lamp, the plate where it ended) stays on screen,
#: and is the last stretch of an HTML replay.
FINAL_HOLD = 1.0


@dataclasses.dataclass
class ReplayDiagram:
    """What build_replay_diagram made: the Diagram, its scene, the overlay
    (None without Meshcat), the replay's end time (s: the recording's
    duration and the final hold) and the recording's own duration, s."""
    diagram: object
    scene: object
    overlay: object
    end_time: float
    recording_end: float = 0.0


def _distinct_times(recording):
    """Indices of the samples to replay: of samples at the same time
    (within 1 us) the last one."""
    t = recording.t
    keep = np.ones(len(t), dtype=bool)
    keep[:-1] = np.diff(t) > 1e-6
    return np.flatnonzero(keep)


def joints_for(recording, robot_config):
    """The recording's iiwa joints (n, 7), rad, or, when it has none, the
    IK of its gripper poses (each seeded from the last, from home)."""
    if recording.iiwa_position is not None:
        return recording.iiwa_position
    kinematics = ArmKinematics(robot_config)
    joints, q = np.empty((len(recording), 7)), None
    for i, q_e in enumerate(recording.gripper_pose):
        found = None if q is None else kinematics.solve_newton(q_e, q)
        q = found.q if found is not None else kinematics.inverse(
            q_e, q_seed=q)
        joints[i] = q
    return joints


def scenario_of(recording):
    """The Scenario in ``recording.scenario_yaml`` (defaults when empty).

    A recording outlives the schema it was written with: when its scenario
    no longer loads (a field renamed or removed since), the fields this
    version knows are read and the rest ignored -- the whole scenario if it
    can be, else its ``robot`` section alone (all a replay needs: the
    plane and the arm) -- with a warning on the ``vib2move.replay``
    logger."""
    text = recording.scenario_yaml
    if not text.strip():
        return Scenario()
    try:
        return load_scenario(data=text)
    except ValueError as error:
        problem = error
    try:
        scenario = validate(yaml_load_typed(
            schema=Scenario, data=text, defaults=Scenario(),
            allow_yaml_with_no_schema=True))
        kept = "the fields this version knows"
    except Exception:   # RuntimeError, ValueError, TypeError from the loader
        scenario = Scenario()
        try:
            scenario.robot = yaml_load_typed(
                schema=RobotConfig, data=text, child_name="robot",
                defaults=RobotConfig(),
                allow_yaml_with_no_schema=True).validate()
            kept = "its robot section"
        except Exception:
            kept = "nothing of it (the default cell)"
    _LOG.warning("the recording's scenario does not load with this version "
                 "(%s); replaying with %s", problem, kept)
    return scenario


def build_replay_diagram(recording: Recording, meshcat=None, *,
                         final_hold: float = FINAL_HOLD) -> ReplayDiagram:
    """A Diagram that plays ``recording`` into the robot scene (and, with
    ``meshcat``, draws it): trajectory sources -- first-order hold for the
    poses and joints, zero-order hold for vibration and stage -- feed
    add_view, with the time shifted so that the first sample is at 0 s.  No
    plate model, planner or IK runs (IK only for a recording without
    joints).  The last sample is held for ``final_hold`` s past the
    recording's end (its zero-order holds show the last sample's stage
    from the recording's end on, not the one before).  ValueError for a
    recording with fewer than 2 samples.
    """
    index = _distinct_times(recording)
    if len(index) < 2:
        raise ValueError(
            f"recording has {len(index)} distinct sample time(s); a replay "
            "needs at least 2")
    if not final_hold > 0.0:
        raise ValueError(f"final_hold = {final_hold!r} s must be > 0")
    scenario = scenario_of(recording)
    robot = scenario.robot.validate()
    t = recording.t[index] - recording.t[index[0]]   # replay from 0 s
    end = float(t[-1])
    t = np.append(t, end + final_hold)
    index = np.append(index, index[-1])              # the last sample, held
    joints = joints_for(recording, robot)[index]
    builder = DiagramBuilder()

    def source(name, values, hold):
        values = np.asarray(values, dtype=float).reshape(len(t), -1).T
        trajectory = (PiecewisePolynomial.FirstOrderHold(t, values)
                      if hold == 1 else
                      PiecewisePolynomial.ZeroOrderHold(t, values))
        system = builder.AddNamedSystem(name, TrajectorySource(trajectory))
        return system.get_output_port()

    ports = {
        "gripper_pose": source("gripper_pose", recording.gripper_pose[index],
                               1),
        "object_pose": source("object_pose", recording.object_pose[index], 1),
        "iiwa_position": source("iiwa_position", joints, 1),
        "vibration": source("vibration", recording.vibration[index], 0),
        "stage": source("stage", recording.stage[index], 0)}
    scene, overlay = add_view(
        builder, meshcat, robot, recording.object_id, goal=recording.goal,
        pressure_centre=recording.pressure_centre, **ports)
    diagram = builder.Build()
    diagram.set_name("replay")
    return ReplayDiagram(diagram, scene, overlay, float(t[-1]), end)


def replay(recording: Recording, meshcat=None, html=None,
           realtime_rate: float | None = None) -> int | None:
    """Shows ``recording`` in Meshcat without simulating the plate, in the
    default view (robot.visualizer.set_camera), ending on its last sample
    (the final stage's lamp) held for FINAL_HOLD s.

    ``meshcat``: a pydrake.geometry.Meshcat to draw in live (at
    ``realtime_rate``, default 1 with a Meshcat, as fast as possible when
    only writing HTML).  ``html``: a path; the replay is recorded and
    written there as a standalone HTML file (a Meshcat is made when none is
    given).  Returns the HTML file's size, bytes, or None.
    """
    live = meshcat is not None
    if meshcat is None:
        if html is None:
            raise ValueError("replay needs a meshcat to draw in or an html "
                             "path to write")
        meshcat = Meshcat()
    built = build_replay_diagram(recording, meshcat)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    if realtime_rate is None:
        realtime_rate = 1.0 if live else 0.0
    simulator.set_target_realtime_rate(realtime_rate)
    if html is not None:
        start_recording(meshcat)
    simulator.Initialize()
    simulator.AdvanceTo(built.end_time)
    built.diagram.ForcedPublish(context)
    if html is not None:
        return export_html(meshcat, html)
    return None
