"""Wrist trajectories from recorded data: text matrices, CSV files and LCM logs.

Paper 000 §III.A: only the worker's right wrist is used. A camera gives gaps and glitches,
so every reader cleans its input the same way (:func:`clean_wrist`) and says in
:class:`ReadReport` how many frames it dropped and why:

- *NaN rows*: the joint was not seen (any non-finite coordinate, or low confidence);
- *repeated frames*: the wrist is bit-for-bit where it was in the previous frame, i.e. the
  tracker re-sent an old estimate instead of measuring;
- *dropouts*: a single-frame jump away from the neighbouring frames (the skeleton fit
  grabbed another body part or the background), detected against a running median.

An input with nothing usable left raises :class:`hrc_cpp.InputError` (a ``ValueError``).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hrc_cpp import InputError

__all__ = [
    "COCO18_JOINTS",
    "RIGHT_WRIST",
    "ReadReport",
    "Trajectory",
    "clean_wrist",
    "read_any",
    "read_csv",
    "read_human_assembly",
    "read_lcm_log",
]

#: Joint names in COCO-18 order, as the RealSense skeleton SDK reports them (paper 000 §III.A).
COCO18_JOINTS: list[str] = [
    "nose",
    "neck",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "right_hip",
    "right_knee",
    "right_ankle",
    "left_hip",
    "left_knee",
    "left_ankle",
    "right_eye",
    "left_eye",
    "right_ear",
    "left_ear",
]
#: Index of the right wrist in :data:`COCO18_JOINTS`.
RIGHT_WRIST: int = COCO18_JOINTS.index("right_wrist")

#: Default largest deviation from the 5-frame running median before a frame is a dropout [m].
DEFAULT_SPIKE_M = 0.06


@dataclass
class ReadReport:
    """What a reader did with its input frames (counts of frames)."""

    frames_read: int = 0  #: frames (rows, messages on the channel) found in the input
    nan_rows: int = 0  #: skipped: wrist not seen (non-finite or below the confidence floor)
    repeated: int = 0  #: skipped: exact repeat of the previous frame's wrist
    dropouts: int = 0  #: skipped: single-frame jumps away from the running median
    decode_errors: int = 0  #: skipped: messages on the channel that are not skeleton_t

    @property
    def frames_skipped(self) -> int:
        """All frames skipped for any reason."""
        return self.nan_rows + self.repeated + self.dropouts + self.decode_errors

    @property
    def frames_used(self) -> int:
        """Frames that made it into the trajectory."""
        return self.frames_read - self.frames_skipped

    def to_dict(self) -> dict[str, int]:
        """The counts as a plain dict (for JSON and printing)."""
        return {
            "frames_read": self.frames_read,
            "frames_used": self.frames_used,
            "frames_skipped": self.frames_skipped,
            "nan_rows": self.nan_rows,
            "repeated": self.repeated,
            "dropouts": self.dropouts,
            "decode_errors": self.decode_errors,
        }

    def summary(self) -> str:
        """One line: used / read and the reasons for skipping."""
        return (
            f"{self.frames_used}/{self.frames_read} frames used "
            f"(skipped {self.nan_rows} NaN, {self.repeated} repeated, "
            f"{self.dropouts} dropouts, {self.decode_errors} undecodable)"
        )


@dataclass
class Trajectory:
    """A cleaned right-wrist trajectory.

    Attributes
    ----------
    t : ndarray of shape (N,)
        Frame times [s], strictly increasing (gaps where frames were skipped).
    wrist : ndarray of shape (N, 3)
        Right wrist positions [m], in the frame of the input (camera or cell frame).
    source : str
        Where it came from (a path).
    report : ReadReport
        Counts of the frames read and skipped.
    """

    t: np.ndarray
    wrist: np.ndarray
    source: str = ""
    report: ReadReport = field(default_factory=ReadReport)

    def __post_init__(self) -> None:
        self.t = np.ascontiguousarray(self.t, dtype=np.float64)
        self.wrist = np.ascontiguousarray(self.wrist, dtype=np.float64)
        if self.t.ndim != 1:
            raise InputError(f"Trajectory.t must be 1-D (N,), got shape {self.t.shape}")
        if self.wrist.shape != (self.t.shape[0], 3):
            raise InputError(
                f"Trajectory.wrist must have shape ({self.t.shape[0]}, 3) to match t, "
                f"got {self.wrist.shape}"
            )
        if not (np.all(np.isfinite(self.t)) and np.all(np.isfinite(self.wrist))):
            raise InputError(
                f"Trajectory from {self.source or 'input'} has NaN/inf values: "
                "clean it with hrc_cpp.io.clean_wrist first"
            )
        if self.t.shape[0] > 1 and np.any(np.diff(self.t) <= 0):
            i = int(np.argmax(np.diff(self.t) <= 0))
            raise InputError(
                f"Trajectory times must strictly increase: t[{i + 1}]={self.t[i + 1]!r} s "
                f"after t[{i}]={self.t[i]!r} s in {self.source or 'input'}; sort the frames "
                "or drop the duplicates"
            )

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def utime(self) -> np.ndarray:
        """Frame times as LCM utime [us] (int64)."""
        return np.round(self.t * 1e6).astype(np.int64)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last frame [s]."""
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0


def clean_wrist(
    t: np.ndarray,
    wrist: np.ndarray,
    report: ReadReport,
    *,
    source: str = "",
    spike_m: float = DEFAULT_SPIKE_M,
) -> Trajectory:
    """Drop NaN rows, exact repeats and single-frame dropouts; count each in ``report``.

    Parameters
    ----------
    t : array_like of shape (N,)
        Frame times [s], strictly increasing.
    wrist : array_like of shape (N, 3)
        Raw wrist positions [m]; NaN where the wrist was not seen.
    report : ReadReport
        Updated in place (``nan_rows``, ``repeated``, ``dropouts``).
    source : str
        Name of the input, for messages.
    spike_m : float
        A frame further than this from the per-axis median of itself and its two
        neighbours on each side is a dropout [m].

    Returns
    -------
    Trajectory

    Raises
    ------
    hrc_cpp.InputError
        If no frame is left, or the times are not increasing.
    """
    t = np.asarray(t, dtype=np.float64)
    wrist = np.asarray(wrist, dtype=np.float64)
    name = source or "input"
    if wrist.ndim != 2 or wrist.shape[1] != 3 or t.shape != (wrist.shape[0],):
        raise InputError(
            f"{name}: need times (N,) and wrist (N, 3), got {t.shape} and {wrist.shape}"
        )
    if not (math.isfinite(spike_m) and spike_m > 0):
        raise InputError(f"spike_m must be a positive distance in metres, got {spike_m!r}")
    if t.size and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0)):
        raise InputError(f"{name}: frame times must be finite and strictly increasing")

    seen = np.all(np.isfinite(wrist), axis=1)
    report.nan_rows += int(np.count_nonzero(~seen))
    t, wrist = t[seen], wrist[seen]

    if wrist.shape[0] > 1:
        fresh = np.ones(wrist.shape[0], dtype=bool)
        fresh[1:] = np.any(wrist[1:] != wrist[:-1], axis=1)
        report.repeated += int(np.count_nonzero(~fresh))
        t, wrist = t[fresh], wrist[fresh]

    if wrist.shape[0] >= 5:
        padded = np.pad(wrist, ((2, 2), (0, 0)), mode="edge")
        windows = np.lib.stride_tricks.sliding_window_view(padded, 5, axis=0)  # (N, 3, 5)
        median = np.median(windows, axis=2)
        ok = np.linalg.norm(wrist - median, axis=1) <= spike_m
        report.dropouts += int(np.count_nonzero(~ok))
        t, wrist = t[ok], wrist[ok]

    if wrist.shape[0] == 0:
        raise InputError(
            f"{name}: no usable wrist frames ({report.summary()}); check the file and the "
            "column / channel it is read from"
        )
    return Trajectory(t=t, wrist=wrist, source=source, report=report)


def _check_fps(fps: float) -> float:
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive frame rate in Hz, got {fps!r}")
    return fps


def read_human_assembly(path: str | Path, fps: float = 30.0, **clean_kw) -> Trajectory:
    """Read one trial of the Human_Motion_Data_Assembly_Tasks data set.

    Each row is one camera frame of 18 numbers: left wrist, right wrist, left elbow, right
    elbow, left shoulder, right shoulder (x, y, z each) [m], camera frame (z is depth).
    The right wrist is columns 4-6 (1-based). The source does not state a frame rate.

    Parameters
    ----------
    path : str or Path
        A ``trialN.txt`` file.
    fps : float
        Frame rate [Hz]; frame i is at ``i / fps`` seconds.
    **clean_kw
        Passed to :func:`clean_wrist` (``spike_m``).

    Returns
    -------
    Trajectory
    """
    fps = _check_fps(fps)
    path = Path(path)
    rows: list[list[float]] = []
    with path.open("r", encoding="utf-8") as f:
        for lineno, line in enumerate(f, start=1):
            parts = line.split()
            if not parts:
                continue
            if len(parts) != 18:
                raise InputError(
                    f"{path}:{lineno}: expected 18 numbers per row (6 joints x xyz), got "
                    f"{len(parts)}; is this a human-assembly trial file?"
                )
            try:
                rows.append([float(p) for p in parts])
            except ValueError as e:
                raise InputError(f"{path}:{lineno}: not a number: {e}") from None
    report = ReadReport(frames_read=len(rows))
    if not rows:
        raise InputError(f"{path}: the file has no rows; nothing to read")
    data = np.asarray(rows)
    t = np.arange(data.shape[0], dtype=np.float64) / fps
    return clean_wrist(t, data[:, 3:6], report, source=str(path), **clean_kw)


def read_csv(path: str | Path, fps: float = 30.0, **clean_kw) -> Trajectory:
    """Read a wrist trajectory from a CSV file with a header.

    The header names the columns ``t,x,y,z`` (time [s], position [m]) or ``x,y,z`` (frames
    at ``fps``). Other columns are ignored; empty cells and ``nan`` are NaN.

    Parameters
    ----------
    path : str or Path
    fps : float
        Frame rate [Hz] when there is no ``t`` column.
    **clean_kw
        Passed to :func:`clean_wrist`.

    Returns
    -------
    Trajectory
    """
    fps = _check_fps(fps)
    path = Path(path)
    with path.open("r", encoding="utf-8", newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            raise InputError(f"{path}: the file is empty; expected a header t,x,y,z or x,y,z")
        names = [h.strip().lower() for h in header]
        missing = [c for c in ("x", "y", "z") if c not in names]
        if missing:
            raise InputError(
                f"{path}: header {header} lacks column(s) {missing}; expected t,x,y,z or x,y,z"
            )
        cols = [names.index(c) for c in ("x", "y", "z")]
        tcol = names.index("t") if "t" in names else None
        ts: list[float] = []
        xyz: list[list[float]] = []
        for lineno, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != len(names):
                raise InputError(
                    f"{path}:{lineno}: {len(row)} columns, the header has {len(names)}"
                )

            def num(cell: str, lineno: int = lineno) -> float:
                cell = cell.strip()
                if not cell:
                    return math.nan
                try:
                    return float(cell)
                except ValueError:
                    raise InputError(f"{path}:{lineno}: not a number: {cell!r}") from None

            xyz.append([num(row[c]) for c in cols])
            ts.append(num(row[tcol]) if tcol is not None else (len(ts)) / fps)
    report = ReadReport(frames_read=len(xyz))
    if not xyz:
        raise InputError(f"{path}: no data rows after the header; nothing to read")
    t = np.asarray(ts)
    if not np.all(np.isfinite(t)):
        raise InputError(f"{path}: column t has empty or non-finite times")
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise InputError(
            f"{path}: times must strictly increase, row {i + 3} has t={t[i + 1]!r} after "
            f"{t[i]!r}; sort the rows"
        )
    return clean_wrist(t, np.asarray(xyz), report, source=str(path), **clean_kw)


def read_lcm_log(
    path: str | Path,
    channel: str = "HRC_SKELETON",
    *,
    person_id: int = 0,
    min_confidence: float = 0.3,
    **clean_kw,
) -> Trajectory:
    """Read the right wrist from ``skeleton_t`` messages in an LCM log file.

    Parameters
    ----------
    path : str or Path
        An lcm-logger file.
    channel : str
        The skeleton channel.
    person_id : int
        Only this tracked person is read (0 = the worker); others are ignored.
    min_confidence : float
        A wrist below this confidence counts as not seen.
    **clean_kw
        Passed to :func:`clean_wrist`.

    Returns
    -------
    Trajectory
        Times are the messages' ``utime`` in seconds.
    """
    import lcm

    from hrc_cpp.msg import skeleton_t

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such LCM log file")
    report = ReadReport()
    ts: list[float] = []
    xyz: list[list[float]] = []
    log = lcm.EventLog(str(path), "r")
    try:
        for event in log:
            if event.channel != channel:
                continue
            report.frames_read += 1
            try:
                msg = skeleton_t.decode(event.data)
            except ValueError:
                report.decode_errors += 1
                continue
            if msg.person_id != person_id:
                report.frames_read -= 1
                continue
            if msg.num_joints <= RIGHT_WRIST:
                report.nan_rows += 1
                continue
            t = msg.utime * 1e-6
            if ts and t <= ts[-1]:
                raise InputError(
                    f"{path}: utime {msg.utime} us on {channel} is not after the previous "
                    f"frame's {round(ts[-1] * 1e6)} us; the log is out of order"
                )
            p = list(msg.position[RIGHT_WRIST])
            if msg.confidence[RIGHT_WRIST] < min_confidence:
                p = [math.nan] * 3
            ts.append(t)
            xyz.append(p)
    finally:
        log.close()
    if report.frames_read == 0:
        raise InputError(f"{path}: no messages on channel {channel!r}; nothing to read")
    if not xyz:
        raise InputError(f"{path}: no usable wrist frames ({report.summary()})")
    return clean_wrist(np.asarray(ts), np.asarray(xyz), report, source=str(path), **clean_kw)


def read_any(path: str | Path, fps: float = 30.0, **kw) -> Trajectory:
    """Read a trajectory, choosing the reader by the file name.

    ``.csv`` → :func:`read_csv`; ``.lcmlog`` / ``.lcm`` / ``lcmlog-*`` → :func:`read_lcm_log`;
    ``.txt`` / ``.dat`` → :func:`read_human_assembly`.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return read_csv(path, fps=fps, **kw)
    if suffix in (".lcmlog", ".lcm", ".log") or path.name.startswith("lcmlog"):
        return read_lcm_log(path, **kw)
    if suffix in (".txt", ".dat", ""):
        return read_human_assembly(path, fps=fps, **kw)
    raise InputError(
        f"{path}: unknown input type {suffix!r}; use .csv (t,x,y,z), .txt (human-assembly "
        "rows of 18) or .lcmlog (skeleton_t)"
    )
