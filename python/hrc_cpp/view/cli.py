"""``hrc view``: the cell in 3D in a web browser, live from the bus or replayed from a log."""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from hrc_cpp import InputError
from hrc_cpp.analysis import logs
from hrc_cpp.bundle.model import CellModel


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="the cell in 3D in a web browser (meshcat): live from LCM or replayed from a log",
        description="Serves a three.js page on 127.0.0.1 only (port 7000, or the next free "
        "one). Replay: the log becomes an animation with a time slider (Open Controls > "
        "Animations). Live: draws the bus. Ctrl-C or SIGTERM stops it.",
    )
    p.add_argument("log", nargs="?", type=Path, help="an LCM log to replay (omit for --lcm-url)")
    p.add_argument("--model", type=Path, help="cell model bundle: its SKTs are drawn")
    p.add_argument(
        "--lcm-url",
        help="view live from this LCM URL, e.g. tcpq://127.0.0.1:7700 or "
        "udpm://239.255.76.67:7667?ttl=0",
    )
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
    from hrc_cpp.runs.config import check_lcm_url
    from hrc_cpp.view import CellScene, Viewer, replay, screenshot
    from hrc_cpp.view.live import LiveView
    from hrc_cpp.view.server import DEFAULT_PORT

    if (args.log is None) == (args.lcm_url is None):
        raise InputError("give either a LOG to replay or --lcm-url to view live, not both")
    if args.lcm_url is not None:
        check_lcm_url(args.lcm_url, "", "--lcm-url")
    size = _size(args.size)
    model = CellModel.load(args.model) if args.model else None
    with _sigterm_as_ctrl_c(), Viewer() as v:
        scene = CellScene(model)
        # Said, so that a view left running elsewhere is not taken for this one.
        taken = f" (port {DEFAULT_PORT} is in use)" if v.port != DEFAULT_PORT else ""
        print(f"hrc view: open {v.url}{taken}", file=sys.stderr, flush=True)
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


@contextlib.contextmanager
def _sigterm_as_ctrl_c() -> Iterator[None]:
    """SIGTERM ends the view as Ctrl-C does: as KeyboardInterrupt in the main thread, so the
    Viewer is closed and its server's ports are free once ``hrc view`` has exited.

    Python's default for SIGTERM ends the process without unwinding; the server outlived
    the view then (it now ends when its stdin pipe closes, but only after the view is gone).
    """
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be set from the main thread
        return

    def on_sigterm(signum: int, frame: object) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _serve(duration_s: float | None) -> None:
    try:
        if duration_s is None:
            while True:
                time.sleep(3600)
        time.sleep(duration_s)
    except KeyboardInterrupt:
        pass
