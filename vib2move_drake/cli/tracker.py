"""``vib2move tracker``: the plate's planar pose from AprilTags, on LCM."""

from __future__ import annotations

import math
from pathlib import Path

from vib2move_drake.cli.parsing import finite_float, positive_int
from vib2move_drake.devices import messages
from vib2move_drake.devices.calibration import load_calibration
from vib2move_drake.devices.camera import open_source
from vib2move_drake.devices.config import CameraConfig
from vib2move_drake.devices.synthetic import tag_image
from vib2move_drake.devices.tags import load_tag_layouts, plate_layout
from vib2move_drake.devices.tracker import PlateTracker, run_tracker
from vib2move_drake.validation import check_range

HELP = ("Track the plate's AprilTags in camera frames and publish its pose "
        "(lcmt_planar_manipuland_status) on LCM.")


def add_arguments(parser):
    parser.add_argument("--source", default=CameraConfig().source,
                        help="realsense, opencv:N (device N), a folder of "
                             "images or a video file (default %(default)s)")
    parser.add_argument("--calibration", metavar="FILE",
                        help="camera-to-plane calibration from `vib2move "
                             "calibrate` (holds the intrinsics too)")
    parser.add_argument("--object", type=int, metavar="N",
                        help="plate id (its tag layout in models/tags.yaml)")
    parser.add_argument("--lcm-url", metavar="URL",
                        help="LCM bus to publish on, e.g. "
                             "udpm://239.255.76.67:7667?ttl=1")
    parser.add_argument("--channel",
                        default=messages.PLATE_POSE_CHANNEL,
                        help="default %(default)s")
    parser.add_argument("--fps", type=finite_float, metavar="HZ",
                        help="pace a folder of images at this rate "
                             "(default: as fast as they are processed)")
    parser.add_argument("--max-frames", type=positive_int, metavar="N",
                        help="stop after N frames")
    parser.add_argument("--max-residual-mm", type=finite_float,
                        default=CameraConfig().max_residual * 1e3,
                        metavar="MM", help="tag fits worse than this are "
                                           "stale (default %(default)s mm)")
    parser.add_argument("--save-frames", metavar="DIR",
                        help="also save every frame as a PNG; without "
                             "--calibration only save (to collect the "
                             "calibration views)")
    parser.add_argument("--quiet", action="store_true",
                        help="no line per frame")
    parser.add_argument("--write-tags", metavar="DIR",
                        help="instead of tracking: write printable PNGs of "
                             "the plate's tags (--object) and the gripper "
                             "tag, at --dpi")
    parser.add_argument("--dpi", type=positive_int, default=600,
                        help="print resolution for --write-tags "
                             "(default %(default)s)")


def _write_tags(args) -> int:
    # Pillow is not a declared dependency (matplotlib brings it): on use.
    from PIL import Image

    layouts = load_tag_layouts()
    keys = ["gripper"] + ([args.object] if args.object is not None
                          else sorted(k for k in layouts if k != "gripper"))
    out = Path(args.write_tags)
    out.mkdir(parents=True, exist_ok=True)
    for key in keys:
        if key not in layouts:
            raise ValueError(f"--object {key}: no tag layout in tags.yaml")
        for tag in layouts[key].tags:
            bit_px = max(1, round(tag.size * 1e3 / 8 / 25.4 * args.dpi))
            printed_mm = bit_px * 8 / args.dpi * 25.4
            path = out / f"tag36h11_{tag.id:03d}_{tag.size * 1e3:g}mm.png"
            Image.fromarray(tag_image(tag.id, bit_px)).save(
                path, dpi=(args.dpi, args.dpi))
            print(f"{path}: {layouts[key].name}, black square "
                  f"{printed_mm:.2f} mm at {args.dpi} dpi (layout "
                  f"{tag.size * 1e3:g} mm; print at 100 % scale)")
    return 0


def _capture(args) -> int:
    """--save-frames without --calibration: only save frames (e.g. the
    calibration views, before there is a calibration)."""
    import cv2  # optional (hardware extra): imported on use

    out = Path(args.save_frames)
    out.mkdir(parents=True, exist_ok=True)
    source = open_source(args.source, fps=args.fps)
    count = 0
    try:
        for frame in source:
            path = out / f"frame_{count:06d}.png"
            cv2.imwrite(str(path), frame.image)
            print(f"saved {path}", flush=True)
            count += 1
            if args.max_frames and count >= args.max_frames:
                break
    except KeyboardInterrupt:
        pass
    finally:
        source.close()
    return 0


def run(args) -> int:
    if args.write_tags:
        return _write_tags(args)
    if args.save_frames and args.calibration is None:
        return _capture(args)
    missing = [flag for flag, value in (("--calibration", args.calibration),
                                        ("--object", args.object),
                                        ("--lcm-url", args.lcm_url))
               if value is None]
    if missing:
        raise ValueError(f"tracking needs {', '.join(missing)}")
    import lcm  # optional (hardware extra): imported on use

    residual = check_range("--max-residual-mm", args.max_residual_mm, 0.01,
                           50.0, "mm") / 1e3
    calibration = load_calibration(args.calibration)
    tracker = PlateTracker(calibration, plate_layout(args.object),
                           max_residual=residual)
    source = open_source(args.source, calibration.camera.width,
                         calibration.camera.height, args.fps)
    bus = lcm.LCM(args.lcm_url)
    save = Path(args.save_frames) if args.save_frames else None
    if save:
        save.mkdir(parents=True, exist_ok=True)

    saved = [0]

    def echo(frame, estimate):
        if save:
            import cv2  # optional (hardware extra): imported on use
            cv2.imwrite(str(save / f"frame_{saved[0]:06d}.png"), frame.image)
            saved[0] += 1
        if args.quiet:
            return
        if estimate.stale:
            print(f"{frame.name}: STALE ({estimate.reason})", flush=True)
        else:
            x, y, theta = estimate.pose
            print(f"{frame.name}: x {x * 1e3:8.2f} mm  y {y * 1e3:8.2f} mm  "
                  f"theta {math.degrees(theta):7.2f} deg  tags "
                  f"{','.join(map(str, estimate.tag_ids))}  residual "
                  f"{estimate.residual * 1e3:.2f} mm", flush=True)

    try:
        count = run_tracker(source, tracker, bus, args.channel,
                            args.max_frames, echo)
    except KeyboardInterrupt:
        count = None
    finally:
        source.close()
    if count is not None and not args.quiet:
        print(f"{count} frames published on {args.channel}")
    return 0
