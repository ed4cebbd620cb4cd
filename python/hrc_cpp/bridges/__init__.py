"""Bridges from sensors to the cell's LCM channels, and ``hrc bridge``.

``openpose``: OpenPose's per-frame JSON keypoints to HRC_SKELETON.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import lcm

from hrc_cpp import InputError
from hrc_cpp.bridges.openpose import Calibration, OpenPoseBridge


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bridge",
        help="sensor input onto the bus: openpose",
        description="Publish a sensor's output on the cell's LCM bus. Sources: openpose "
        "(OpenPose JSON keypoints as HRC_SKELETON). hrc bridge SOURCE -h for each.",
    )
    bsub = p.add_subparsers(dest="bridge", required=True, metavar="SOURCE")
    q = bsub.add_parser(
        "openpose",
        help="OpenPose JSON keypoints (COCO-18 or BODY_25) to HRC_SKELETON",
        description="Publishes each frame of an OpenPose --write_json folder as skeleton_t in "
        "wall-clock time: replayed at --fps, or followed while written (--live).",
    )
    q.add_argument("directory", type=Path, help="folder of OpenPose *_keypoints.json files")
    q.add_argument("--lcm-url", required=True, help="e.g. tcpq://127.0.0.1:7700")
    q.add_argument("--fps", type=float, default=30.0, help="frame rate [Hz]")
    q.add_argument(
        "--calibration",
        type=Path,
        metavar="FILE",
        help="camera-to-cell TOML/JSON (default: identity, m)",
    )
    q.add_argument("--live", action="store_true", help="follow the folder as OpenPose writes it")
    q.add_argument("--idle-timeout", type=float, default=None, metavar="S",
                   help="--live: stop after S seconds without a new file")  # fmt: skip
    q.add_argument("--min-confidence", type=float, default=0.1,
                   help="keypoints below it are not seen: NaN, confidence 0")  # fmt: skip
    q.set_defaults(func=cmd_openpose)


def cmd_openpose(args: argparse.Namespace) -> int:
    cal = Calibration.load(args.calibration) if args.calibration else Calibration.identity()
    try:
        lc = lcm.LCM(args.lcm_url)
    except Exception as e:  # lcm raises a bare RuntimeError for a bad URL
        raise InputError(f"cannot open LCM URL {args.lcm_url!r}: {e}") from e
    bridge = OpenPoseBridge(args.directory, cal, lc, args.fps, args.live, args.min_confidence)
    try:
        s = bridge.run(args.idle_timeout)
    except KeyboardInterrupt:
        s = bridge.stats
    layouts = ", ".join(f"{n} {k}" for k, n in sorted(s.layouts.items())) or "none"
    print(
        f"hrc bridge openpose: {s.files} files, {s.published} skeletons published "
        f"({layouts}), {s.empty} without a person",
        file=sys.stderr,
    )
    return 0
