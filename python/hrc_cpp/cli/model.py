"""Subcommands of ``hrc`` (registered by hrc_cpp.cli.main): ``fit``, ``show``, ``worklog``."""

from __future__ import annotations

import argparse
import csv
import io as _io
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from hrc_cpp import InputError
from hrc_cpp.bundle.model import CellModel, add_file, check_replaceable, made_public, output_lock
from hrc_cpp.cli.progress import progress_bar
from hrc_cpp.recordings.io import Trajectory, read_any
from hrc_cpp.recordings.register import MAX_RESIDUAL_M, register_trajectory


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
    _add_fitter_options(p)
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
    p.add_argument(
        "--register",
        action="store_true",
        help="the camera may have moved since the model's demonstrations: find the "
        "recording's work areas, fit the rigid transform (rotation + translation) onto the "
        "model's SKT means over every correspondence, report its RMS residual and apply it",
    )
    p.add_argument(
        "--max-residual",
        type=float,
        default=None,
        metavar="M",
        help="largest RMS residual of an accepted --register transform [m] (default "
        "0.03); above it the work log is refused: the work areas are laid out differently",
    )
    p.set_defaults(func=cmd_worklog)


#: The fitter settings ``hrc fit`` exposes: name -> (estimator, option type, help).
FITTER_OPTIONS: dict[str, tuple[str, Any, str]] = {
    "work_speed_quantile": (
        "SktFitter",
        float,
        "frames at or below this speed quantile are work points",
    ),
    "smooth_s": ("SktFitter", float, "moving-average window of the wrist speed [s]"),
    "bandwidth_m": (
        "SktFitter",
        "length",
        "mean-shift bandwidth [m], or auto: a multiple of the noise sd",
    ),
    "min_dwell_fraction": ("SktFitter", float, "least share of the work time of a kept work area"),
    "min_visits": ("SktFitter", int, "fewest separate stays of a kept work area"),
    "visit_gap_s": ("SktFitter", float, "stays further apart are separate visits [s]"),
    "min_std_m": (
        "SktFitter",
        "length",
        "floor of every SKT axis' sd [m], or auto: a multiple of the noise sd",
    ),
    "access_probability": ("SktFitter", float, "Gaussian mass inside an SKT's access radius"),
    "exit_speed_quantile": (
        "SktFitter",
        float,
        "past the paper: no access while the wrist is faster than this speed quantile",
    ),
    "num_classes": ("WorkTimeFitter", int, "work-time classes per SKT"),
    "error_fraction": (
        "WorkTimeFitter",
        float,
        "human-error threshold as a share of an SKT's median work time",
    ),
    "n_states": ("WorkTimeFitter", int, "hidden states of each SKT's work-time HMM"),
    "min_accesses": ("WorkTimeFitter", int, "fewest accesses of an SKT to fit its HMM"),
}


class _FitterDefault:
    """A fitter setting's default, looked up only when shown: hrc_cpp.fitting.fit imports
    scikit-learn, which would slow every ``hrc`` command down by seconds."""

    def __init__(self, estimator: str, name: str) -> None:
        self.estimator, self.name = estimator, name

    def __str__(self) -> str:
        # Lazy: hrc_cpp.fitting.fit imports scikit-learn (seconds); `hrc` imports this module
        # for every command.
        from hrc_cpp.fitting import fit

        value = getattr(fit, self.estimator)().get_params()[self.name]
        if self.name in ("bandwidth_m", "min_std_m") and value == "auto":
            factor = fit.BANDWIDTH_PER_NOISE if self.name == "bandwidth_m" else fit.FLOOR_PER_NOISE
            return f"auto = {factor:g} x noise sd"
        return str(value)


def _add_fitter_options(p: argparse.ArgumentParser) -> None:
    """One option per SktFitter / WorkTimeFitter setting, its default shown."""
    g = p.add_argument_group("fitter settings (hrc_cpp.fitting.fit.SktFitter / WorkTimeFitter)")
    for name, (estimator, kind, text) in FITTER_OPTIONS.items():
        g.add_argument(
            "--" + name.replace("_", "-"),
            dest=name,
            type=_auto_or_float if kind == "length" else kind,
            metavar="M" if kind == "length" else None,  # metres, or "auto"
            default=_FitterDefault(estimator, name),
            help=text,
        )


def _fitter_settings(args: argparse.Namespace, estimator) -> dict:
    """The settings of ``estimator`` given on the command line."""
    return {
        k: getattr(args, k)
        for k in estimator.get_params()
        if k in FITTER_OPTIONS and not isinstance(getattr(args, k), _FitterDefault)
    }


def _auto_or_float(text: str) -> float | str:
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a length in m or 'auto', got {text!r}"
        ) from None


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

    # Lazy: scikit-learn and matplotlib take seconds to load; `hrc` imports this module for
    # every command.
    from hrc_cpp.analysis.plots import trajectory_png
    from hrc_cpp.fitting.fit import SktFitter, WorkTimeFitter, fit_cell_model

    # The lock and --out are checked first: a second fit to the same --out, or an --out
    # that is not a bundle, fails now, not after the fit.
    with output_lock(args.out):
        check_replaceable(args.out)
        trajs = [read_any(p, fps=args.fps, units=args.units) for p in args.inputs]
        sf = SktFitter(**_fitter_settings(args, SktFitter()), random_state=args.seed)
        wf = WorkTimeFitter(**_fitter_settings(args, WorkTimeFitter()), random_state=args.seed)
        with progress_bar(args.quiet, total=4, unit="stage", desc="hrc fit"):
            model = fit_cell_model(
                trajs, skt_fitter=sf, work_time_fitter=wf, fps=args.fps, progress=not args.quiet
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
    print(
        f"noise sd {sf.noise_std_m_ * 1e3:.1f} mm: bandwidth {sf.bandwidth_m_ * 1e3:.1f} mm, "
        f"floor {sf.min_std_m_ * 1e3:.1f} mm per axis"
    )
    if math.isfinite(sf.exit_speed_mps_):
        print(
            f"exit speed {sf.exit_speed_mps_:.3f} m/s (quantile {sf.exit_speed_quantile:g} of "
            f"the wrist's speed over {sf.smooth_s:g} s): no access while it is faster"
        )
    for w in fit_warnings(sf, model):
        print(f"hrc fit: warning: {w}", file=sys.stderr)
    return 0


def fit_warnings(sf, model) -> list[str]:
    """What makes a fit degenerate: every SKT at the covariance floor, no HMM fitted."""
    out = []
    if sf.at_floor_.all():
        out.append(
            f"every SKT is at the {sf.min_std_m_ * 1e3:.1f} mm covariance floor: the floor, "
            "not the data, sets their size (lower --min-std-m, or record more visits)"
        )
    if all(h is None for h in model.work_time_hmm):
        out.append(
            "no work-time HMM fitted: every SKT has fewer accesses than --min-accesses "
            "(record more demonstrations)"
        )
    return out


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
    # Lazy: scikit-learn and matplotlib take seconds to load; `hrc` imports this module for
    # every command.
    from hrc_cpp.analysis.plots import png_bytes, worklog_figure
    from hrc_cpp.fitting.fit import track_trajectory

    model = CellModel.load(args.model)
    traj = read_any(args.input, fps=args.fps, units=args.units)
    if args.max_residual is not None and not args.register:
        raise InputError("--max-residual applies to --register only")
    if args.register:
        limit = MAX_RESIDUAL_M if args.max_residual is None else args.max_residual
        reg = register_trajectory(traj, model, max_residual_m=limit)
        tx, ty, tz = reg.translation
        print(
            f"registered {len(reg.pairs)} work areas onto SKTs {[k for _, k in reg.pairs]}: "
            f"rotation {reg.angle_deg:.1f} deg, translation ({tx:+.3f}, {ty:+.3f}, {tz:+.3f}) "
            f"m, RMS residual {reg.residual_m * 1e3:.1f} mm (limit {limit * 1e3:.1f} mm; "
            "the SKTs widened by it)"
        )
        traj = reg.apply_trajectory(traj)
    skts = reg.skt_set(model) if args.register else model.skt_set()
    log = track_trajectory(skts, model.tracker_params(), traj)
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
