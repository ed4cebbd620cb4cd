"""Fit quality of the SKTs on recorded wrist data (paper 000 §III.B).

A frame is *dwell* when its wrist speed (central differences, no smoothing) is at or below
that trial's 30th percentile and *transit* when at or above its 70th. Camera jitter
dominates the unsmoothed speed of a still wrist, so the table also gives the shares with
the speed smoothed over 0.2 s (as the fitter sees it); the targets apply to the raw speed.
A good set of SKTs puts the dwell frames inside access intervals of the work log and
leaves the transit frames out. Targets, averaged over trials fitted and evaluated on themselves:
dwell ≥ 80 %, transit ≤ 40 %. The same is reported for a model fitted on one trial of a
person and applied to that person's other trials (no target: the camera may have moved).

Run ``python -m hrc_cpp.fitting.evaluate data/human_assembly`` for the markdown table.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hrc_cpp.bundle.model import CellModel
from hrc_cpp.fitting.fit import fit_cell_model, log_seconds, track_trajectory, wrist_speed
from hrc_cpp.recordings.io import Trajectory, read_any

__all__ = [
    "DWELL_QUANTILE",
    "TRANSIT_QUANTILE",
    "DWELL_TARGET",
    "TRANSIT_TARGET",
    "FitQualityRow",
    "access_mask",
    "coverage",
    "dwell_transit_shares",
    "fit_quality",
    "to_markdown",
]

DWELL_QUANTILE = 0.3  #: speed quantile at or below which a frame is dwell
TRANSIT_QUANTILE = 0.7  #: speed quantile at or above which a frame is transit
DWELL_TARGET = 0.8  #: least mean share of dwell frames in access intervals
TRANSIT_TARGET = 0.4  #: largest mean share of transit frames in access intervals


@dataclass
class FitQualityRow:
    """One (fitted on, applied to) pair."""

    person: str
    fitted_on: str
    applied_to: str
    num_skts: int
    dwell_in: float  #: share of dwell frames inside access intervals [0, 1]
    transit_in: float  #: share of transit frames inside access intervals [0, 1]
    accesses: int  #: access intervals in the work log
    dwell_in_smoothed: float = float("nan")  #: as dwell_in, speed smoothed over 0.2 s
    transit_in_smoothed: float = float("nan")  #: as transit_in, speed smoothed over 0.2 s

    @property
    def self_fit(self) -> bool:
        """Fitted and evaluated on the same trial."""
        return self.fitted_on == self.applied_to


def access_mask(t: np.ndarray, log: list[tuple[int, float, float]]) -> np.ndarray:
    """Boolean (N,): frame time t[i] [s] lies in some access interval [start, end)."""
    inside = np.zeros(t.shape[0], dtype=bool)
    for _, start, end in log:
        inside |= (t >= start) & (t < end)
    return inside


def dwell_transit_shares(
    traj: Trajectory, log: list[tuple[int, float, float]], smooth_s: float = 0.0
) -> tuple[float, float]:
    """(dwell share, transit share) of ``traj``'s frames inside the access intervals of
    ``log``. The speed is by central differences on the frame times; ``smooth_s`` > 0
    averages it over a centred window of that length [s] first (as the fitter does)."""
    speed = wrist_speed(traj, smooth_s)
    lo, hi = np.quantile(speed, [DWELL_QUANTILE, TRANSIT_QUANTILE])
    inside = access_mask(log_seconds(traj), log)
    return float(inside[speed <= lo].mean()), float(inside[speed >= hi].mean())


def coverage(
    model: CellModel, traj: Trajectory, smooth_s: float = 0.0, skts=None
) -> tuple[float, float, int]:
    """(dwell share, transit share, accesses) of ``traj`` under ``model``'s SKTs, or
    ``skts`` (e.g. a registration's widened ones) with the model's tracker
    (:func:`dwell_transit_shares` of the work log)."""
    skts = model.skt_set() if skts is None else skts
    log = track_trajectory(skts, model.tracker_params(), traj)
    return (*dwell_transit_shares(traj, log, smooth_s), len(log))


def _trials(data_dir: Path) -> dict[str, list[Path]]:
    people: dict[str, list[Path]] = {}
    for f in sorted(data_dir.rglob("*.txt")):
        if f.name.lower().startswith(("readme", "license")):
            continue
        people.setdefault(str(f.parent.relative_to(data_dir)), []).append(f)
    if not people:
        raise FileNotFoundError(f"{data_dir}: no trial files (*.txt) found")
    return people


def fit_quality(data_dir: str | Path, fps: float = 30.0, **fit_kw) -> list[FitQualityRow]:
    """Fit each trial, apply it to itself and to the person's other trials.

    Parameters
    ----------
    data_dir : str or Path
        A directory of ``<person>/trialN.txt`` files (the human-assembly layout).
    fps : float
        Frame rate of the recordings [Hz].
    **fit_kw
        Passed to :func:`hrc_cpp.fitting.fit.fit_cell_model`.

    Returns
    -------
    list of FitQualityRow
    """
    data_dir = Path(data_dir)
    rows = []
    for person, files in _trials(data_dir).items():
        trajs = {f.name: read_any(f, fps=fps) for f in files}
        for name, traj in trajs.items():
            model = fit_cell_model([traj], fps=fps, progress=False, **fit_kw)
            for other, otraj in trajs.items():
                dwell, transit, n = coverage(model, otraj)
                dwell_s, transit_s, _ = coverage(model, otraj, smooth_s=0.2)
                rows.append(
                    FitQualityRow(
                        person, name, other, model.num_skts, dwell, transit, n, dwell_s, transit_s
                    )
                )
    return rows


def summary(rows: list[FitQualityRow]) -> dict[str, float]:
    """Means over the self-fit and the cross-trial rows."""
    own = [r for r in rows if r.self_fit]
    cross = [r for r in rows if not r.self_fit]
    out = {
        "self_dwell_in": float(np.mean([r.dwell_in for r in own])),
        "self_transit_in": float(np.mean([r.transit_in for r in own])),
        "self_dwell_in_smoothed": float(np.mean([r.dwell_in_smoothed for r in own])),
        "self_transit_in_smoothed": float(np.mean([r.transit_in_smoothed for r in own])),
    }
    if cross:
        out["cross_dwell_in"] = float(np.mean([r.dwell_in for r in cross]))
        out["cross_transit_in"] = float(np.mean([r.transit_in for r in cross]))
    return out


def to_markdown(rows: list[FitQualityRow]) -> str:
    """The rows and their means as a markdown table."""
    lines = [
        "| person | fitted on | applied to | SKTs | accesses "
        "| dwell in access | transit in access | dwell (smoothed) | transit (smoothed) |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r.person} | {r.fitted_on} | {r.applied_to} | {r.num_skts} | {r.accesses} "
            f"| {100 * r.dwell_in:.1f} % | {100 * r.transit_in:.1f} % "
            f"| {100 * r.dwell_in_smoothed:.1f} % | {100 * r.transit_in_smoothed:.1f} % |"
        )
    s = summary(rows)
    ok_d = s["self_dwell_in"] >= DWELL_TARGET
    ok_t = s["self_transit_in"] <= TRANSIT_TARGET
    lines.append(
        f"| **mean, self** | | | | | **{100 * s['self_dwell_in']:.1f} %** "
        f"(target ≥ {100 * DWELL_TARGET:.0f} %: {'met' if ok_d else 'MISSED'}) "
        f"| **{100 * s['self_transit_in']:.1f} %** "
        f"(target ≤ {100 * TRANSIT_TARGET:.0f} %: {'met' if ok_t else 'MISSED'}) "
        f"| {100 * s['self_dwell_in_smoothed']:.1f} % "
        f"| {100 * s['self_transit_in_smoothed']:.1f} % |"
    )
    if "cross_dwell_in" in s:
        lines.append(
            f"| **mean, other trial** | | | | | {100 * s['cross_dwell_in']:.1f} % "
            f"| {100 * s['cross_transit_in']:.1f} % | | |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m hrc_cpp.fitting.evaluate DATA_DIR [--fps 30]``: print the table."""
    p = argparse.ArgumentParser(
        prog="python -m hrc_cpp.fitting.evaluate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("data_dir", type=Path, help="directory of <person>/trialN.txt files")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate [Hz] (default 30)")
    args = p.parse_args(argv)
    rows = fit_quality(args.data_dir, fps=args.fps)
    print(to_markdown(rows))
    s = summary(rows)
    return 0 if s["self_dwell_in"] >= DWELL_TARGET and s["self_transit_in"] <= TRANSIT_TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
