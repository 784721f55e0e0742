"""``vib2move replay``: show a recorded run in Meshcat, or write it as HTML,
without simulating again."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

from vib2move_drake.cli.parsing import finite_float

HELP = ("Replay a recorded run (vib2move sim --log RUN.npz, or a hardware "
        ".lcmlog) in Meshcat or as a standalone HTML file.")

#: Suffixes replay reads.
SUFFIXES = (".npz", ".lcmlog")


def add_arguments(parser):
    parser.add_argument("file", metavar="FILE",
                        help="the recording: RUN.npz (vib2move sim --log) "
                             "or RUN.lcmlog (hardware/loopback LCM log)")
    parser.add_argument("--html", metavar="OUT.html", default=None,
                        help="write the replay as a standalone HTML file "
                             "that plays offline")
    parser.add_argument("--meshcat", action="store_true",
                        help="show it live in Drake's Meshcat (localhost; "
                             "the URL is printed); the default without "
                             "--html")
    parser.add_argument("--realtime-rate", type=finite_float, default=None,
                        metavar="R",
                        help="replayed seconds per wall second (default 1 "
                             "live, as fast as possible for --html alone)")


def load_recording(path):
    """The Recording in ``path``, by its suffix: .npz (Recording.load) or
    .lcmlog (vib2move_drake.hardware.log.recording_from_lcmlog).
    ValueError for a missing file, another suffix or an unreadable file."""
    from vib2move_drake.recording import Recording

    path = Path(path)
    if path.suffix not in SUFFIXES:
        kind = path.suffix or "a name without a suffix"
        raise ValueError(f"{str(path)!r}: replay reads "
                         f"{' or '.join(SUFFIXES)} files, not {kind}")
    if not path.is_file():
        raise ValueError(f"recording {str(path)!r} does not exist")
    if path.suffix == ".npz":
        return Recording.load(path)
    try:
        log = importlib.import_module("vib2move_drake.hardware.log")
        reader = log.recording_from_lcmlog
    except (ImportError, AttributeError) as error:
        raise ValueError(
            f"cannot replay {str(path)!r}: reading .lcmlog files needs "
            "vib2move_drake.hardware.log.recording_from_lcmlog, which this "
            f"installation lacks ({error})") from None
    return reader(str(path))


def run(args) -> int:
    from vib2move_drake.recording import replay

    if args.html is not None and Path(args.html).suffix != ".html":
        raise ValueError(f"--html {args.html!r} must end in .html")
    if args.realtime_rate is not None and args.realtime_rate < 0:
        raise ValueError(f"--realtime-rate = {args.realtime_rate:g}; "
                         "accepted range is [0, inf)")
    recording = load_recording(args.file)
    meshcat = None
    if args.meshcat or args.html is None:
        from pydrake.geometry import Meshcat
        meshcat = Meshcat()
        print(f"Meshcat: {meshcat.web_url()}  (open it in a browser)",
              flush=True)
    print(f"replaying {args.file}: {recording.duration:.2f} s, "
          f"{len(recording)} samples, plate {recording.object_id}, "
          f"source {recording.source}"
          + (f", ended: {recording.reason}" if recording.reason else ""),
          flush=True)
    try:
        size = replay(recording, meshcat=meshcat, html=args.html,
                      realtime_rate=args.realtime_rate)
    except KeyboardInterrupt:
        print("interrupted (Ctrl-C)", file=sys.stderr)
        return 130
    if size is not None:
        print(f"HTML replay: {args.html} ({size / 1e6:.2f} MB), open it in "
              "a browser (works offline)")
    if meshcat is not None:
        from vib2move_drake.cli.running import keep_meshcat_open
        keep_meshcat_open()
    return 0
