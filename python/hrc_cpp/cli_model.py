"""Subcommands of ``hrc`` (registered by hrc_cpp.cli): ``fit``, ``show``, ``worklog``."""

from __future__ import annotations

import argparse
import csv
import io as _io
import os
import tempfile
from pathlib import Path

from hrc_cpp.fit import SktFitter, WorkTimeFitter, fit_cell_model, track_trajectory
from hrc_cpp.io import Trajectory, read_any
from hrc_cpp.model import CellModel, add_file, check_replaceable, made_public, output_lock


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's subcommands to the ``hrc`` parser."""
    p = sub.add_parser(
        "fit",
        help="fit a cell model (SKTs, work times, task process) from wrist recordings",
        description="Fit SKTs, work-time classes and HMMs, and the conditional Markov model "
        "(paper 000 §III) from demonstrations; write the bundle and trajectory.png.",
    )
    p.add_argument(
        "inputs",
        nargs="+",
        type=Path,
        metavar="INPUT",
        help="recordings: .txt (human-assembly rows), .csv (t,x,y,z), .lcmlog",
    )
    p.add_argument("--out", required=True, type=Path, help="bundle directory to write")
    p.add_argument(
        "--fps",
        type=float,
        default=30.0,
        help="frame rate of .txt / .csv inputs without times [Hz] (default 30)",
    )
    _add_units(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the mixture and HMM fits")
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser(
        "show",
        help="print the SKTs of a cell-model bundle",
        description="Print a table of the SKTs of a cell-model bundle.",
    )
    p.add_argument("bundle", type=Path, metavar="DIR")
    p.set_defaults(func=cmd_show)

    p = sub.add_parser(
        "worklog",
        help="run the access tracker over a recording and write its work log",
        description="Write the work log (one row per access interval: skt,start_s,end_s,"
        "duration_s) and a timeline PNG beside it.",
    )
    p.add_argument("input", type=Path, metavar="INPUT")
    p.add_argument("--model", required=True, type=Path, metavar="DIR", help="bundle")
    p.add_argument("--out", required=True, type=Path, metavar="FILE.csv")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate [Hz] (default 30)")
    _add_units(p)
    p.set_defaults(func=cmd_worklog)


def _add_units(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--units",
        choices=("m", "mm"),
        default=None,
        help="unit of the recorded positions (default: metres; values that look like "
        "millimetres are an error asking for --units mm)",
    )


#: Most points of one trajectory drawn in trajectory.png (a line of more is not visible).
MAX_DRAWN_POINTS = 20_000


def _thinned(tr):
    step = -(-len(tr) // MAX_DRAWN_POINTS)
    if step <= 1:
        return tr
    return Trajectory(t=tr.t[::step], wrist=tr.wrist[::step], source=tr.source)


def cmd_fit(args: argparse.Namespace) -> int:
    from hrc_cpp.cli import progress_bar  # Lazy: hrc_cpp.cli imports this module.

    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    from hrc_cpp.plots import trajectory_png

    # The lock and --out are checked first: a second fit to the same --out, or an --out
    # that is not a bundle, fails now, not after the fit.
    with output_lock(args.out):
        check_replaceable(args.out)
        trajs = [read_any(p, fps=args.fps, units=args.units) for p in args.inputs]
        with progress_bar(args.quiet, total=4, unit="stage", desc="hrc fit"):
            model = fit_cell_model(
                trajs,
                skt_fitter=SktFitter(random_state=args.seed),
                work_time_fitter=WorkTimeFitter(random_state=args.seed),
                fps=args.fps,
                progress=not args.quiet,
            )
        model.save(args.out)  # the bundle first: a picture that fails loses no fit
        add_file(args.out, "trajectory.png", trajectory_png(model, [_thinned(t) for t in trajs]))
    for tr in trajs:
        print(f"{tr.source}: {tr.report.summary()}")
    used = sum(tr.report.frames_used for tr in trajs)
    skipped = sum(tr.report.frames_skipped for tr in trajs)
    print(
        f"frames used {used}, skipped {skipped}; {model.num_skts} SKTs, "
        f"{model.num_classes} work-time classes -> {args.out}"
    )
    print(_skt_table(model))
    return 0


def _skt_table(model, accesses: list[int] | None = None) -> str:
    header = (
        f"{'SKT':>3} {'station':>7} {'mean x,y,z [m]':>24} {'axes [m]':>20} "
        f"{'radius':>6} {'thresh [s]':>10} {'accesses':>8}"
    )
    lines = [header]
    if accesses is None:
        accesses = model.source.get("accesses")
    for k, s in enumerate(model.skts):
        n = accesses[k] if accesses is not None and k < len(accesses) else "-"
        mean = ",".join(f"{v:+.3f}" for v in s.mean)
        axes = ",".join(f"{v:.3f}" for v in s.axes_m())
        lines.append(
            f"{k:>3} {s.station or '-':>7} {mean:>24} {axes:>20} {s.access_radius:>6.2f} "
            f"{model.work_time_edges[k][0]:>10.2f} {n:>8}"
        )
    return "\n".join(lines)


def cmd_show(args: argparse.Namespace) -> int:
    model = CellModel.load(args.bundle)
    src = model.source
    print(
        f"{args.bundle}: {model.num_skts} SKTs, {model.num_classes} work-time classes, "
        f"hrc {model.hrc_version}; fitted from {len(src.get('inputs', []))} input(s), "
        f"{src.get('frames_used', '?')} frames used, {src.get('frames_skipped', '?')} skipped"
    )
    t = model.tracker
    print(
        f"tracker: hysteresis {t['hysteresis']}, min dwell {t['min_dwell_s']} s, "
        f"max gap {t['max_gap_s']} s"
    )
    print(_skt_table(model))
    return 0


def cmd_worklog(args: argparse.Namespace) -> int:
    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    from hrc_cpp.plots import png_bytes, worklog_figure

    model = CellModel.load(args.model)
    traj = read_any(args.input, fps=args.fps, units=args.units)
    log = track_trajectory(model.skt_set(), model.tracker_params(), traj)
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["skt", "start_s", "end_s", "duration_s"])
    for k, s, e in log:
        w.writerow([k, f"{s:.6f}", f"{e:.6f}", f"{e - s:.6f}"])  # utime resolution: 1 us
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    _atomic_write(out, buf.getvalue().encode("utf-8"))
    png = out.with_suffix(".png")
    fig = worklog_figure(log, model.num_skts, t_range=(traj.t[0], traj.t[-1]))
    _atomic_write(png, png_bytes(fig))
    print(f"{traj.source}: {traj.report.summary()}")
    print(f"{len(log)} accesses of {model.num_skts} SKTs -> {out} and {png}")
    return 0


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    made_public(tmp)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
