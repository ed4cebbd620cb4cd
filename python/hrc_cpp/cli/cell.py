"""Subcommands of ``hrc`` that run the cell and read its logs (registered by hrc_cpp.cli.main).

- ``hrc demo --out DIR``: the study in small (hrc_cpp.runs.study.demo);
- ``hrc run --config FILE --out DIR``: what a run configuration says (hrc_cpp.runs.config);
- ``hrc log summary FILE`` / ``hrc log export FILE --out DIR --format csv|parquet``;
- ``hrc spy --lcm-url URL``: the real lcm-spy, decoding hrc's channels.
"""

from __future__ import annotations

import argparse
import logging
import os
import shlex
import shutil
import signal
import subprocess
from pathlib import Path

import hrc_cpp
from hrc_cpp import HrcError, InputError
from hrc_cpp.analysis import logs
from hrc_cpp.cli.progress import progress_bar
from hrc_cpp.runs import config, study
from hrc_cpp.runs.config import check_lcm_url

logger = logging.getLogger(__name__)

JAVA_DIRS = (Path("/usr/share/java"), Path("/usr/local/share/java"))


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's subcommands to the ``hrc`` parser."""
    p = sub.add_parser(
        "demo",
        help="simulated demonstration, fit, before-learning tasks",
        description="Run the study in small: simulated demonstration, fitted "
        "cell model, then tasks before learning, with logs and timeline "
        "pictures in --out.",
    )
    p.add_argument(
        "--out", type=Path, default=Path("out/demo"), metavar="DIR", help="output directory"
    )
    p.add_argument(
        "--seed", type=int, default=1, metavar="N", help="base seed of every random draw"
    )
    p.add_argument(
        "--tasks",
        type=int,
        default=None,
        metavar="N",
        help="tasks per profile and phase (default: the demo's own)",
    )
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "run",
        help="run the cell as a TOML configuration says",
        description="Run the demonstration and evaluation phases a run configuration "
        "describes (see hrc_cpp.runs.config), with a progress bar on a terminal. The run is "
        "written beside --out and moved into place when every task is done; Ctrl-C (or "
        "SIGTERM) stops it after the task that is running and leaves the finished tasks "
        "in OUT.partial, marked PARTIAL.",
    )
    p.add_argument(
        "--config", type=Path, required=True, metavar="FILE", help="TOML run configuration"
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output directory (default: the configuration's out_dir)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace a non-empty output directory (only once the new run is complete)",
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "log",
        help="read LCM logs: summary, export, timeline",
        description="Read the cell's LCM logs. Actions: summary (channels, counts, rates, "
        "times, decode errors), export (one CSV or Parquet table per channel, from "
        "hrc_cpp.analysis.logs.frames), timeline (a PNG of the task). hrc log ACTION -h for each.",
    )
    lsub = p.add_subparsers(dest="log_command", required=True, metavar="ACTION")
    q = lsub.add_parser(
        "summary",
        help="channels, counts, rates, times, decode errors",
        description="Print the lcm-spy view of a log: per channel its type, count, rate, "
        "first and last time (receive time and message time) and decode errors.",
    )
    q.add_argument("file", type=Path, metavar="LOG", help="an .lcmlog file")
    q.set_defaults(func=cmd_log_summary)
    q = lsub.add_parser(
        "export",
        help="one CSV or Parquet table per channel",
        description="Write one table per channel: t [s] from the log's first message, "
        "named columns (r_wrist_x, y_alpha, executable_refill_blocks), task numbers and "
        "modes as their names. Parquet keeps dtypes, categories and units; CSV writes the "
        "units to units.json. A damaged log (cut short, or a corrupt event) is refused "
        "with the byte offset and the reason, and nothing is written, unless "
        "--allow-partial.",
    )
    q.add_argument("file", type=Path, metavar="LOG", help="an .lcmlog file")
    q.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    q.add_argument("--format", choices=("csv", "parquet"), default="csv", help="table format")
    q.add_argument(
        "--allow-partial",
        action="store_true",
        help="of a damaged log, export the events before the damage (with a warning)",
    )
    q.set_defaults(func=cmd_log_export)
    q = lsub.add_parser(
        "timeline",
        help="a PNG timeline of the task in a log",
        description="Draw the worker's SKT accesses, the robot's tasks and the cell's "
        "inventory over the task's time, with the robot's decisions (paper 000 §VI).",
    )
    q.add_argument("file", type=Path, metavar="LOG", help="an .lcmlog file")
    q.add_argument("--out", type=Path, required=True, metavar="FILE.png", help="output picture")
    q.add_argument("--profile", default="", metavar="NAME", help="worker profile, for the title")
    q.add_argument("--task", default="", metavar="TASK", help="task name or number, for the title")
    q.set_defaults(func=cmd_log_timeline)

    p = sub.add_parser(
        "spy",
        help="lcm-spy with hrc's message types",
        description="Start the real lcm-spy (Java) with hrc_types.jar on its "
        "class path so it decodes hrc's channels.",
    )
    p.add_argument(
        "--lcm-url",
        default=os.environ.get("LCM_DEFAULT_URL", ""),
        metavar="URL",
        help="LCM URL to listen on (tcpq://HOST:PORT or udpm://...); "
        "default $LCM_DEFAULT_URL or LCM's own default",
    )
    p.add_argument("--print-command", action="store_true", help="print the command and exit")
    p.add_argument(
        "--duration",
        type=float,
        default=0.0,
        metavar="S",
        help="stop lcm-spy after this many seconds [s]; 0 runs until it is closed",
    )
    p.set_defaults(func=cmd_spy)


# -- log -------------------------------------------------------------------------------


def cmd_log_summary(args: argparse.Namespace) -> int:
    print(logs.format_summary(logs.summary(args.file)))
    return 0


def cmd_log_export(args: argparse.Namespace) -> int:
    files = logs.export(args.file, args.out, args.format, allow_partial=args.allow_partial)
    for f in files:
        print(f)
    logger.info("hrc log export: %d files in %s", len(files), args.out)
    return 0


def cmd_log_timeline(args: argparse.Namespace) -> int:
    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    from hrc_cpp.analysis import timeline

    fig = timeline.task_figure(args.file, profile=args.profile, task=args.task)
    print(timeline.save(fig, args.out))
    return 0


# -- spy -------------------------------------------------------------------------------


def _find_jar(name: str) -> Path | None:
    for d in JAVA_DIRS:
        if (d / name).is_file():
            return d / name
    return None


def spy_classpath() -> list[Path]:
    """lcm.jar, hrc_types.jar (installed with hrc_cpp) and jchart2d.jar, checked to exist.

    Raises
    ------
    HrcError
        A jar is missing; the message says which package provides it.
    """
    ours = Path(hrc_cpp.__file__).resolve().parent / "java" / "hrc_types.jar"
    lcm_jar, chart = _find_jar("lcm.jar"), _find_jar("jchart2d.jar")
    missing = []
    if lcm_jar is None:
        missing.append("lcm.jar (Debian package liblcm-java)")
    if not ours.is_file():
        missing.append(
            f"{ours} (built with hrc where a JDK is installed: apt-get install "
            "default-jdk-headless liblcm-java, then bash scripts/setup.sh --tests)"
        )
    if chart is None:
        missing.append("jchart2d.jar (Debian package libjchart2d-java)")
    if missing:
        raise HrcError("lcm-spy class path incomplete, missing: " + "; ".join(missing))
    assert lcm_jar is not None and chart is not None
    return [lcm_jar, ours, chart]


def spy_command(lcm_url: str = "") -> list[str]:
    """The java command line that starts lcm-spy decoding hrc's types.

    Debian's ``lcm-spy`` wrapper script fails on Java 17, so hrc starts the class directly.
    """
    if lcm_url.startswith("memq://"):
        raise InputError(
            "memq:// lives inside one process, lcm-spy cannot see it: run the "
            "cell on tcpq://127.0.0.1:PORT (with lcm.lcm.TCPService) or udpm://"
        )
    java = shutil.which("java")
    if java is None:
        raise HrcError("no java on PATH: install default-jre (or default-jdk-headless)")
    cp = ":".join(str(p) for p in spy_classpath())
    cmd = [java, "-cp", cp, "lcm.spy.Spy"]
    if lcm_url:
        check_lcm_url(lcm_url, "hrc spy", "--lcm-url")
        cmd += ["--lcm-url", lcm_url]
    return cmd


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def cmd_spy(args: argparse.Namespace) -> int:
    cmd = spy_command(args.lcm_url)
    if args.print_command:
        print(shlex.join(cmd))
        return 0
    if not has_display():
        xvfb = shutil.which("xvfb-run")
        if xvfb is None:
            raise HrcError(
                "no DISPLAY: lcm-spy is a window and needs a graphical display; "
                "run it on a desktop, over ssh -X, or install xvfb to run it "
                "headless (hrc spy --print-command shows the command)"
            )
        logger.info("hrc spy: no DISPLAY, running lcm-spy under xvfb-run")
        cmd = [xvfb, "-a", *cmd]
    proc = subprocess.Popen(cmd, start_new_session=True)
    try:
        rc = proc.wait(timeout=args.duration if args.duration > 0 else None)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)  # the group this call started: xvfb-run, java
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        return 0
    except KeyboardInterrupt:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait()
        return 0
    if rc != 0:
        raise HrcError(f"lcm-spy exited with status {rc}")
    return 0


# -- demo / run ------------------------------------------------------------------------


def cmd_demo(args: argparse.Namespace) -> int:
    study.demo(args.out, seed=args.seed, tasks=args.tasks)
    return 0


def cmd_run(args: argparse.Namespace) -> int:

    cfg = config.load(args.config)
    with progress_bar(args.quiet, total=study.task_count(cfg), unit="task", desc="hrc run") as bar:
        results = study.run(
            cfg, out_dir=args.out, force=args.force, on_task=lambda t: bar.update(1)
        )
    print(study.format_results(results, args.out if args.out is not None else cfg.out_dir))
    return 0
