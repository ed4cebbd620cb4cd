"""Fits that transfer: fit a cell model on one trial of a person, register and apply it to
that person's other trial (paper 000 §III.B, §VI.C failure cause 1).

For every person of ``<data>/<person>/trialN.txt`` and both directions, print the share of
the other trial's dwell and transit frames (hrc_cpp.fitting.evaluate's speed quantiles) inside
access intervals of the model's work log, without and with registration, and the mean.
Goal: mean dwell >= 70 %, transit <= 40 %, registration included.

    PYTHONPATH=build/dev/stage .venv/bin/python scripts/transfer.py data/human_assembly
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DWELL_GOAL, TRANSIT_GOAL = 0.70, 0.40
#: The exit gate at the 80th percentile of the demonstration's wrist speed (past the paper).
EXIT_SPEED_QUANTILE = 0.8


@dataclass
class TransferRow:
    person: str
    fitted_on: str
    applied_to: str
    num_skts: int
    residual_mm: float  #: registration RMS residual, NaN when refused
    angle_deg: float
    dwell_raw: float  #: no registration
    transit_raw: float
    dwell_in: float  #: registered (the raw frame when registration was refused)
    transit_in: float


def transfer_rows(data_dir: str | Path, fps: float = 30.0, **fitter_kw) -> list[TransferRow]:
    """Both directions for every person with two or more trials."""
    from hrc_cpp import ModelError
    from hrc_cpp.fitting.evaluate import _trials, coverage
    from hrc_cpp.fitting.fit import SktFitter, fit_cell_model
    from hrc_cpp.recordings.io import read_any
    from hrc_cpp.recordings.register import register_trajectory

    rows = []
    for person, files in _trials(Path(data_dir)).items():
        trajs = {f.stem: read_any(f, fps=fps) for f in files}
        for a, ta in trajs.items():
            model = fit_cell_model([ta], skt_fitter=SktFitter(**fitter_kw), progress=False)
            for b, tb in trajs.items():
                if a == b:
                    continue
                dr, tr, _ = coverage(model, tb)
                try:
                    reg = register_trajectory(tb, model, SktFitter(**fitter_kw))
                    d, t, _ = coverage(model, reg.apply_trajectory(tb), skts=reg.skt_set(model))
                    res, ang = reg.residual_m * 1e3, reg.angle_deg
                except ModelError:
                    d, t, res, ang = dr, tr, float("nan"), float("nan")
                rows.append(TransferRow(person, a, b, model.num_skts, res, ang, dr, tr, d, t))
    return rows


def to_markdown(rows: list[TransferRow]) -> str:
    out = [
        "| person | fitted on | applied to | SKTs | residual [mm] | rotation [deg] "
        "| dwell in (raw) | transit in (raw) | dwell in | transit in |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        out.append(
            f"| {r.person} | {r.fitted_on} | {r.applied_to} | {r.num_skts} | "
            f"{r.residual_mm:.1f} | {r.angle_deg:.1f} | {r.dwell_raw:.1%} | "
            f"{r.transit_raw:.1%} | {r.dwell_in:.1%} | {r.transit_in:.1%} |"
        )
    m = lambda f: float(np.mean([f(r) for r in rows]))  # noqa: E731
    out.append(
        f"| **mean** | | | | | | {m(lambda r: r.dwell_raw):.1%} | "
        f"{m(lambda r: r.transit_raw):.1%} | **{m(lambda r: r.dwell_in):.1%}** (≥ 70) | "
        f"**{m(lambda r: r.transit_in):.1%}** (≤ 40) |"
    )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("data", type=Path, help="directory of <person>/trialN.txt")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate [Hz] (default 30)")
    p.add_argument(
        "--access-probability",
        type=float,
        default=None,
        help="SktFitter.access_probability (default: the fitter's)",
    )
    p.add_argument(
        "--exit-speed-quantile",
        type=lambda v: None if v.lower() == "none" else float(v),
        default=EXIT_SPEED_QUANTILE,
        help="SktFitter.exit_speed_quantile, past the paper; 'none' for the paper's access "
        f"by region alone (default {EXIT_SPEED_QUANTILE})",
    )
    args = p.parse_args(argv)
    kw = {} if args.access_probability is None else {"access_probability": args.access_probability}
    kw["exit_speed_quantile"] = args.exit_speed_quantile
    rows = transfer_rows(args.data, fps=args.fps, **kw)
    print(to_markdown(rows))
    d = np.mean([r.dwell_in for r in rows])
    t = np.mean([r.transit_in for r in rows])
    ok = d >= DWELL_GOAL and t <= TRANSIT_GOAL
    print(f"\nmean dwell in {d:.1%}, transit in {t:.1%}: goal {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
