"""``hrc view``: the cell in 3D in a web browser, live from the bus or replayed from a log."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from hrc_cpp import InputError
from hrc_cpp.analysis import logs
from hrc_cpp.bundle.model import CellModel


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="the cell in 3D in a web browser (meshcat): live from LCM or replayed from a log",
        description="Serves a three.js page on 127.0.0.1 only. Replay: the log becomes an "
        "animation with a time slider (Open Controls > Animations). Live: draws the bus.",
    )
    p.add_argument("log", nargs="?", type=Path, help="an LCM log to replay (omit for --lcm-url)")
    p.add_argument("--model", type=Path, help="cell model bundle: its SKTs are drawn")
    p.add_argument("--lcm-url", help="view live from this LCM URL, e.g. tcpq://127.0.0.1:7700")
    p.add_argument("--fps", type=float, default=10.0, help="replay frames per second")
    p.add_argument("--at", type=float, default=None, metavar="S", help="replay: state shown [s]")
    p.add_argument(
        "--screenshot", type=Path, metavar="PNG", help="write a PNG by headless Chromium"
    )
    p.add_argument(
        "--size", default="1280x800", metavar="SIZE", help="screenshot WIDTHxHEIGHT [px]"
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="live: stop after S seconds; replay: serve S seconds (default: until Ctrl-C)",
    )
    p.set_defaults(func=cmd_view)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size {text!r}: give WIDTHxHEIGHT in pixels, e.g. 1280x800") from None
    return w, h


def cmd_view(args: argparse.Namespace) -> int:
    # Lazy: meshcat and matplotlib take a second to load; `hrc` imports this module for every
    # command.
    from hrc_cpp.view import CellScene, Viewer, replay, screenshot
    from hrc_cpp.view.live import LiveView

    if (args.log is None) == (args.lcm_url is None):
        raise InputError("give either a LOG to replay or --lcm-url to view live, not both")
    size = _size(args.size)
    model = CellModel.load(args.model) if args.model else None
    with Viewer() as v:
        scene = CellScene(model)
        print(f"hrc view: open {v.url}", file=sys.stderr, flush=True)
        if args.log is not None:
            log = logs.read(args.log)
            if args.screenshot:  # of the state at --at, before the animation is sent
                replay(v.vis, scene, log, fps=args.fps, at_s=args.at, animate=False)
                print(screenshot(v.url, args.screenshot, size))
                if args.duration is None:
                    return 0
            r = replay(v.vis, scene, log, fps=args.fps, at_s=args.at)
            print(
                f"{args.log}: {r.duration_s:.1f} s in {r.frames} frames at {r.fps:g} fps "
                f"(Open Controls > Animations: play, time slider)",
                file=sys.stderr,
            )
            _serve(args.duration)
        else:
            live = LiveView(v.vis, scene, args.lcm_url)
            try:
                live.run(args.duration)
            except KeyboardInterrupt:
                pass
            if args.screenshot:
                print(screenshot(v.url, args.screenshot, size))
            print(f"hrc view: received {live.received}", file=sys.stderr)
    return 0


def _serve(duration_s: float | None) -> None:
    try:
        if duration_s is None:
            while True:
                time.sleep(3600)
        time.sleep(duration_s)
    except KeyboardInterrupt:
        pass
