"""The plate tracker (``vib2move tracker``): camera frames -> the plate's
planar pose -> ``lcmt_planar_manipuland_status`` on LCM.

Each frame: detect the plate's tags (tags.TagDetector), back-project their
corners onto the tag plane with the camera-to-plane calibration, fit the
plate pose to the layout (least squares over all corners).  A frame with
no tag of the plate, or a fit worse than ``max_residual``, is published
with a NaN pose: stale, so the planner holds still.  Units SI.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vib2move_drake.devices import messages
from vib2move_drake.devices.calibration import Calibration
from vib2move_drake.devices.tags import (TagDetector, TagLayout,
                                         fit_planar_pose, pixels_to_plane)


@dataclasses.dataclass(frozen=True)
class PlateEstimate:
    """The plate pose (x, y, theta) in P, or None if the frame is stale."""
    pose: tuple | None
    tag_ids: tuple = ()
    residual: float = math.nan    # m, RMS over the corners
    reason: str = ""

    @property
    def stale(self) -> bool:
        return self.pose is None


class PlateTracker:
    """Plate pose from one grayscale image."""

    def __init__(self, calibration: Calibration, layout: TagLayout,
                 max_residual: float = 0.002,
                 min_decision_margin: float = 20.0):
        self.calibration = calibration
        self.layout = layout
        self.max_residual = max_residual
        self._known = layout.by_id()
        self._detector = TagDetector(min_decision_margin)

    def estimate(self, gray) -> PlateEstimate:
        detections = [d for d in self._detector.detect(gray)
                      if d.id in self._known]
        if not detections:
            return PlateEstimate(None, reason=f"no tag of {self.layout.name}")
        c = self.calibration
        ids = tuple(d.id for d in detections)
        pixels = np.concatenate([d.corners for d in detections])
        try:
            measured = pixels_to_plane(c.camera, c.R_CP, c.p_CP, pixels,
                                       self.layout.face_z)
        except ValueError as error:
            return PlateEstimate(None, ids, reason=str(error))
        pose, residual = fit_planar_pose(self.layout.corners_in_body(ids),
                                         measured)
        if residual > self.max_residual:
            return PlateEstimate(None, ids, residual,
                                 f"tag fit residual {residual * 1e3:.2f} mm "
                                 f"> {self.max_residual * 1e3:.2f} mm")
        return PlateEstimate(pose, ids, residual)


def pose_message(estimate: PlateEstimate, utime: int) -> bytes:
    """The plate-pose message for a frame (NaN pose when stale)."""
    x, y, theta = estimate.pose if estimate.pose else (math.nan,) * 3
    return messages.encode_plate_pose(utime, x, y, theta)


def run_tracker(source, tracker: PlateTracker, lcm, channel: str,
                max_frames: int | None = None, echo=None) -> int:
    """Publishes one message per frame of ``source`` (utime: the frame's
    capture time) on ``lcm`` (anything with ``publish(channel, bytes)``,
    e.g. ``lcm.LCM``).  Returns the number of frames."""
    count = 0
    for frame in source:
        estimate = tracker.estimate(frame.image)
        lcm.publish(channel, pose_message(estimate,
                                          int(round(frame.time * 1e6))))
        if echo:
            echo(frame, estimate)
        count += 1
        if max_frames is not None and count >= max_frames:
            break
    return count
