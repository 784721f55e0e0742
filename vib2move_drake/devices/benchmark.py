"""Measured figures of the device programs, printed (not a test).

    python -m vib2move_drake.devices.benchmark [--poses N]

- tracker: plate pose error on synthetic 1280x720 images (tag36h11 drawn by
  OpenCV, Gaussian pixel noise sigma 2 grey levels), camera 0.38 m from the
  plane, 12 deg off its normal, random plate poses;
- calibration: X_CP error from 6 synthetic gripper-tag views, and the plate
  error when tracking with that estimate;
- relay: real-time delay from the last heartbeat to the pin going off, and
  the on-time limit, on memq:// with mock pins.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from vib2move_drake.devices import messages as msg
from vib2move_drake.devices.calibration import (Calibration,
                                                estimate_camera_to_plane,
                                                rotation_angle_between)
from vib2move_drake.devices.config import RelayConfig
from vib2move_drake.devices.relay import Relay
from vib2move_drake.devices.synthetic import (look_at, render_tags,
                                              tag_placements)
from vib2move_drake.devices.tags import (CameraModel, TagDetector,
                                         load_tag_layouts, plate_layout)
from vib2move_drake.devices.tracker import PlateTracker


def _tracker(n_poses: int, rng):
    camera = CameraModel(920.0, 920.0, 639.5, 359.5, 1280, 720)
    R, p = look_at([0.06, 0.05, 0.38], [0.0, 0.0, 0.0])
    for plate_id, only in ((1, None), (6, None), (1, "one tag")):
        layout = plate_layout(plate_id)
        tracker = PlateTracker(Calibration(camera, R, p), layout)
        errors, stale = [], 0
        for k in range(n_poses):
            pose = (rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03),
                    rng.uniform(-math.pi / 4, math.pi / 4))
            placements = tag_placements(layout, pose)
            if only:
                placements = placements[k % len(placements):][:1]
            image = render_tags(camera, R, p, placements, noise_sigma=2.0,
                                seed=k)
            estimate = tracker.estimate(image)
            if estimate.stale:
                stale += 1
                continue
            errors.append((math.hypot(estimate.pose[0] - pose[0],
                                      estimate.pose[1] - pose[1]),
                           abs(math.remainder(estimate.pose[2] - pose[2],
                                              2 * math.pi))))
        e = np.array(errors)
        label = f"plate {plate_id}" + (f" ({only})" if only else "")
        print(f"tracker {label:18s}: {len(e)} poses, position error mean "
              f"{e[:, 0].mean() * 1e3:.3f} mm max {e[:, 0].max() * 1e3:.3f} "
              f"mm; angle error mean {math.degrees(e[:, 1].mean()):.3f} deg "
              f"max {math.degrees(e[:, 1].max()):.3f} deg; stale {stale}")


def _calibration():
    camera = CameraModel(920.0, 920.0, 639.5, 359.5, 1280, 720)
    R, p = look_at([0.11, 0.04, 0.37], [0.0, 0.01, 0.0])
    gripper = load_tag_layouts()["gripper"]
    poses = [(-0.06, -0.07, 0.0), (0.06, -0.07, math.radians(20)),
             (0.06, 0.0, math.radians(-25)), (-0.06, 0.0, math.radians(10)),
             (0.0, -0.04, math.radians(35)), (0.0, -0.10, math.radians(-10))]
    detector = TagDetector()
    views = [(q, detector.detect(render_tags(
        camera, R, p, tag_placements(gripper, q), noise_sigma=2.0, seed=k)))
        for k, q in enumerate(poses)]
    result = estimate_camera_to_plane(camera, gripper, views)
    angle = math.degrees(rotation_angle_between(result.R_CP, R))
    eye = np.linalg.norm(result.R_CP.T @ result.p_CP - R.T @ p)
    print(f"calibration: {result.num_views} views, rotation error "
          f"{angle:.4f} deg, camera centre error {eye * 1e3:.3f} mm, "
          f"reprojection RMS {result.rms_px:.3f} px")
    layout = plate_layout(1)
    tracker = PlateTracker(result, layout)
    worst = [0.0, 0.0]
    rng = np.random.default_rng(5)
    for k in range(10):
        pose = (rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03),
                rng.uniform(-0.7, 0.7))
        estimate = tracker.estimate(render_tags(
            camera, R, p, tag_placements(layout, pose), noise_sigma=2.0,
            seed=100 + k))
        worst[0] = max(worst[0], math.hypot(estimate.pose[0] - pose[0],
                                            estimate.pose[1] - pose[1]))
        worst[1] = max(worst[1], abs(estimate.pose[2] - pose[2]))
    print(f"tracking with the estimated calibration: max position error "
          f"{worst[0] * 1e3:.3f} mm, max angle error "
          f"{math.degrees(worst[1]):.3f} deg (10 poses)")


def _relay(trials: int = 5):
    # gpiozero is optional (the hardware extra): imported on use.
    from gpiozero.pins.mock import MockFactory

    config = RelayConfig(heartbeat_timeout=0.25, max_on_time=1.0)
    delays, limits = [], []
    for _ in range(trials):
        factory = MockFactory()
        relay = Relay(config, "memq://", "C", "S", pin_factory=factory)
        seq, start = 0, time.monotonic()
        while time.monotonic() - start < 0.5:
            relay.lcm.publish("C", msg.VibrationCommand(True, seq).encode())
            seq += 1
            last = time.monotonic()
            relay.poll(20)
        while relay.pin_on:
            relay.poll(10)
        delays.append(time.monotonic() - last)
        relay.lcm.publish("C", msg.VibrationCommand(False, seq).encode())
        relay.poll(0)
        start = time.monotonic()
        while relay.pin_on or seq < 3 or time.monotonic() - start < 0.01:
            seq += 1
            relay.lcm.publish("C", msg.VibrationCommand(True, seq).encode())
            relay.poll(20)
            if not relay.pin_on and relay.state.reason == \
                    msg.REASON_ON_TIME_LIMIT:
                break
        limits.append(time.monotonic() - start)
        relay.shutdown()
        factory.close()
    print(f"relay: last heartbeat -> pin off {min(delays) * 1e3:.0f}.."
          f"{max(delays) * 1e3:.0f} ms (timeout 250 ms, poll 10 ms, "
          f"{trials} trials); on-time limit 1 s tripped after "
          f"{min(limits):.3f}..{max(limits):.3f} s")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=20)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    _tracker(args.poses, rng)
    _calibration()
    _relay()


if __name__ == "__main__":
    main()
