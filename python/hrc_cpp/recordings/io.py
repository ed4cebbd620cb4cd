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

Text recordings are parsed in blocks and cleaned in place, so memory follows the wrist
(32 bytes a frame), not the file; binary data and endless lines are errors; positions
are metres unless ``units="mm"``, and millimetre-sized values without it are an error
(docs/files.md).
"""

from __future__ import annotations

import csv
import io as _io
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hrc_cpp import InputError
from hrc_cpp._core import runtime as _runtime
from hrc_cpp._core import sim
from hrc_cpp._repr import short_repr

__all__ = [
    "RIGHT_WRIST",
    "ReadReport",
    "Trajectory",
    "clean_wrist",
    "read_any",
    "read_csv",
    "read_human_assembly",
    "read_lcm_log",
    "to_metres",
]

#: Index of the right wrist among skeleton_t's joints (``sim.JOINT_NAMES``, COCO-18 order,
#: paper 000 §III.A).
RIGHT_WRIST: int = sim.RIGHT_WRIST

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
    damage: str = ""  #: where an LCM log stopped being readable ("" if it did not)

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
            + (f"; read stopped at the {self.damage}" if self.damage else "")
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

    __repr__ = short_repr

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
                "clean it with hrc_cpp.recordings.io.clean_wrist first"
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
    overwrite_input: bool = False,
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
    overwrite_input : bool
        Clean in the memory of ``t`` and ``wrist`` (float64 arrays the caller gives up):
        the readers do, so a long recording is held once, not twice.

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

    # In blocks, into one output buffer: memory is the input plus the output, whatever
    # the length of the recording (10^7 frames are 320 MB each).
    n = wrist.shape[0]
    # Rows are written at or before the block being read, after it is copied: in place
    # is safe.
    if overwrite_input and t.flags.writeable and wrist.flags.c_contiguous and wrist.flags.writeable:
        out_t, out_w = t, wrist
    else:
        out_t, out_w = np.empty(n), np.empty((n, 3))
    m = 0
    prev = None  # the last seen frame of the previous block
    for a in range(0, n, _CLEAN_BLOCK):
        w, tt = wrist[a : a + _CLEAN_BLOCK], t[a : a + _CLEAN_BLOCK]
        seen = np.all(np.isfinite(w), axis=1)
        report.nan_rows += int(np.count_nonzero(~seen))
        w, tt = w[seen], tt[seen]
        if not w.shape[0]:
            continue
        fresh = np.ones(w.shape[0], dtype=bool)
        fresh[1:] = np.any(w[1:] != w[:-1], axis=1)
        if prev is not None:
            fresh[0] = bool(np.any(w[0] != prev))
        prev = w[-1].copy()
        report.repeated += int(np.count_nonzero(~fresh))
        k = int(np.count_nonzero(fresh))
        out_w[m : m + k], out_t[m : m + k] = w[fresh], tt[fresh]
        m += k

    if m >= 5:
        ok = _near_running_median(out_w[:m], spike_m)
        report.dropouts += int(np.count_nonzero(~ok))
        j = 0
        for a in range(0, m, _CLEAN_BLOCK):  # compact in place: j <= a, blocks copied first
            b = min(a + _CLEAN_BLOCK, m)
            sel = ok[a:b]
            k = int(np.count_nonzero(sel))
            out_w[j : j + k], out_t[j : j + k] = out_w[a:b][sel], out_t[a:b][sel]
            j += k
        m = j
    t, wrist = _shrunk(out_t, (m,)), _shrunk(out_w, (m, 3))

    if wrist.shape[0] == 0:
        raise InputError(
            f"{name}: no usable wrist frames ({report.summary()}); check the file and the "
            "column / channel it is read from"
        )
    return Trajectory(t=t, wrist=wrist, source=source, report=report)


_CLEAN_BLOCK = 1 << 16  # frames per block of clean_wrist (the median's copy is 8 MB)


def _shrunk(a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """The first rows of ``a`` as an array of ``shape``: resized in place when ``a`` owns
    its memory (no copy, the rest is freed), else copied."""
    if a.shape == shape:
        return a
    try:
        a.resize(shape, refcheck=False)  # callers hold no view of a's tail
        return a
    except ValueError:
        return a[: shape[0]].copy()


def _near_running_median(wrist: np.ndarray, spike_m: float) -> np.ndarray:
    """Per frame: is it within ``spike_m`` of the per-axis median of itself and its two
    neighbours on each side (edges repeated)? Computed in blocks, so memory stays a few
    times one block whatever the length of the recording."""
    n = wrist.shape[0]
    ok = np.empty(n, dtype=bool)
    for a in range(0, n, _CLEAN_BLOCK):
        b = min(a + _CLEAN_BLOCK, n)
        lo, hi = max(a - 2, 0), min(b + 2, n)
        seg = np.pad(wrist[lo:hi], ((2 - (a - lo), 2 - (hi - b)), (0, 0)), mode="edge")
        windows = np.lib.stride_tricks.sliding_window_view(seg, 5, axis=0)  # (b - a, 3, 5)
        median = np.median(windows, axis=2)
        ok[a:b] = np.linalg.norm(wrist[a:b] - median, axis=1) <= spike_m
    return ok


#: Units a recording's positions may be in, and the factor to metres.
UNITS = {"m": 1.0, "mm": 1e-3}
#: A wrist further than this from the camera / cell origin is not in metres [m].
MAX_PLAUSIBLE_M = 10.0
#: Longest line a text recording may have [bytes] (a human-assembly row is ~200).
MAX_LINE_BYTES = 1 << 16
_BLOCK_BYTES = 1 << 22


def to_metres(wrist: np.ndarray, units: str | None, source: str) -> np.ndarray:
    """Scale positions to metres.

    Parameters
    ----------
    wrist : ndarray (N, 3)
        Positions in ``units``; NaN where not seen.
    units : {"m", "mm"} or None
        None: metres, unless the values look like millimetres (the median distance from
        the origin above :data:`MAX_PLAUSIBLE_M`), which is an error asking for the unit.

    Raises
    ------
    hrc_cpp.InputError
        Unknown unit, or millimetre-sized values without ``units``.
    """
    if units is not None and units not in UNITS:
        raise InputError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    if units is None:
        sample = wrist[:: max(1, wrist.shape[0] // 100_000)]  # the median of ~1e5 frames
        norms = np.linalg.norm(sample, axis=1)
        norms = norms[np.isfinite(norms)]
        if norms.size and float(np.median(norms)) > MAX_PLAUSIBLE_M:
            raise InputError(
                f"{source}: the wrist is a median {float(np.median(norms)):.4g} from the "
                f"origin, which looks like millimetres: pass --units mm (or units='mm'); "
                "--units m if it really is metres"
            )
        return wrist
    return wrist * UNITS[units] if units != "m" else wrist


def _line_blocks(path: Path, skip: int = 0) -> Iterator[tuple[int, bytes]]:
    """Whole lines of a text file in blocks of about 4 MB: (line number of the block's
    first line, bytes). Refuses binary data and lines longer than MAX_LINE_BYTES, so a
    device or a file without newlines (/dev/zero) is an error, not an unbounded read."""
    lineno = 1
    carry = b""
    with path.open("rb") as f:
        if skip:
            f.seek(skip)
            lineno = 2
        while True:
            block = f.read(_BLOCK_BYTES)
            if not block:
                break
            if b"\0" in block:
                raise InputError(
                    f"{path}: binary data (a NUL byte) after line {lineno}; a recording is "
                    "a text file (.txt rows of 18 numbers, .csv t,x,y,z) or an .lcmlog"
                )
            buf = carry + block
            cut = buf.rfind(b"\n") + 1
            if len(buf) - cut > MAX_LINE_BYTES:
                at = lineno + buf.count(b"\n", 0, cut)
                raise InputError(
                    f"{path}:{at}: a line longer than "
                    f"{MAX_LINE_BYTES} bytes; this is not a text recording"
                )
            carry = buf[cut:]
            if cut:
                yield lineno, buf[:cut]
                lineno += buf.count(b"\n", 0, cut)
    if carry:
        yield lineno, carry


def _check_fps(fps: float) -> float:
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive frame rate in Hz, got {fps!r}")
    return fps


def _rows_slow(path: Path, lineno: int, block: bytes, ncols: int) -> np.ndarray:
    """Parse whitespace-separated rows one by one, raising the exact error of a bad row."""
    rows = []
    for i, line in enumerate(block.decode("utf-8", errors="replace").split("\n")):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != ncols:
            raise InputError(
                f"{path}:{lineno + i}: expected {ncols} numbers per row (6 joints x xyz), got "
                f"{len(parts)}; is this a human-assembly trial file?"
            )
        try:
            rows.append([float(p) for p in parts])
        except ValueError as e:
            raise InputError(f"{path}:{lineno + i}: not a number: {e}") from None
    return np.asarray(rows, dtype=np.float64).reshape(-1, ncols)


def _whitespace_rows(path: Path, lineno: int, block: bytes, ncols: int) -> np.ndarray:
    if not block.strip():
        return np.zeros((0, ncols))
    try:
        rows = np.loadtxt(_io.BytesIO(block), dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        rows = None
    if rows is None or rows.shape[1] != ncols:
        rows = _rows_slow(path, lineno, block, ncols)  # says which line is wrong
    return rows


def read_human_assembly(
    path: str | Path, fps: float = 30.0, *, units: str | None = None, **clean_kw
) -> Trajectory:
    """Read one trial of the Human_Motion_Data_Assembly_Tasks data set.

    Each row is one camera frame of 18 numbers: left wrist, right wrist, left elbow, right
    elbow, left shoulder, right shoulder (x, y, z each) [m], camera frame (z is depth).
    The right wrist is columns 4-6 (1-based). The source does not state a frame rate.
    The file is parsed in blocks, so memory is the wrist columns, not the rows.

    Parameters
    ----------
    path : str or Path
        A ``trialN.txt`` file.
    fps : float
        Frame rate [Hz]; frame i is at ``i / fps`` seconds.
    units : {"m", "mm"}, optional
        Unit of the positions; see :func:`to_metres`.
    **clean_kw
        Passed to :func:`clean_wrist` (``spike_m``).

    Returns
    -------
    Trajectory
    """
    fps = _check_fps(fps)
    path = Path(path)
    # Copies of the wrist columns, not views that would keep every 18-column block alive.
    parts = [_whitespace_rows(path, n, block, 18)[:, 3:6].copy() for n, block in _line_blocks(path)]
    wrist = np.concatenate(parts) if parts else np.zeros((0, 3))
    del parts
    if not wrist.shape[0]:
        raise InputError(f"{path}: the file has no rows; nothing to read")
    report = ReadReport(frames_read=wrist.shape[0])
    wrist = to_metres(wrist, units, str(path))
    t = np.arange(wrist.shape[0], dtype=np.float64) / fps
    return clean_wrist(t, wrist, report, source=str(path), overwrite_input=True, **clean_kw)


def _csv_rows_slow(path: Path, lineno: int, block: bytes, ncols: int) -> np.ndarray:
    """Parse CSV rows one by one (blank rows skipped, empty cells NaN), raising the exact
    error of a bad row."""
    rows = []
    text = block.decode("utf-8", errors="replace")
    for i, row in enumerate(csv.reader(text.split("\n"))):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != ncols:
            raise InputError(f"{path}:{lineno + i}: {len(row)} columns, the header has {ncols}")
        vals = []
        for cell in row:
            cell = cell.strip()
            try:
                vals.append(float(cell) if cell else math.nan)
            except ValueError:
                raise InputError(f"{path}:{lineno + i}: not a number: {cell!r}") from None
        rows.append(vals)
    return np.asarray(rows, dtype=np.float64).reshape(-1, ncols)


def _csv_rows(path: Path, lineno: int, block: bytes, ncols: int) -> np.ndarray:
    import pandas as pd  # Lazy: pandas takes a second to load; `import hrc_cpp` stays fast

    try:
        rows = pd.read_csv(
            _io.BytesIO(block),
            header=None,
            names=list(range(ncols)),
            dtype=np.float64,
            engine="c",
            skip_blank_lines=True,
        ).to_numpy()
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError):
        rows = None
    # pandas fills short rows with NaN and keeps rows of empty cells: check the commas
    # and fall back to the row-by-row parser, which says exactly what is wrong.
    if (
        rows is None
        or block.count(b",") != (ncols - 1) * rows.shape[0]
        or np.any(np.all(np.isnan(rows), axis=1))
    ):
        rows = _csv_rows_slow(path, lineno, block, ncols)
    return rows


def read_csv(
    path: str | Path, fps: float = 30.0, *, units: str | None = None, **clean_kw
) -> Trajectory:
    """Read a wrist trajectory from a CSV file with a header.

    The header names the columns ``t,x,y,z`` (time [s], position [m]) or ``x,y,z`` (frames
    at ``fps``). Other columns are ignored; empty cells and ``nan`` are NaN. The file is
    parsed in blocks (pandas' C parser), so memory is the four columns, not the rows.

    Parameters
    ----------
    path : str or Path
    fps : float
        Frame rate [Hz] when there is no ``t`` column.
    units : {"m", "mm"}, optional
        Unit of the positions; see :func:`to_metres`.
    **clean_kw
        Passed to :func:`clean_wrist`.

    Returns
    -------
    Trajectory
    """
    fps = _check_fps(fps)
    path = Path(path)
    with path.open("rb") as f:
        first = f.readline(MAX_LINE_BYTES + 1)
    if not first.strip():
        raise InputError(f"{path}: the file is empty; expected a header t,x,y,z or x,y,z")
    if len(first) > MAX_LINE_BYTES or b"\0" in first:
        raise InputError(f"{path}: the first line is not a CSV header t,x,y,z or x,y,z")
    header = next(csv.reader([first.decode("utf-8", errors="replace").strip("\r\n")]))
    names = [h.strip().lower() for h in header]
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise InputError(
            f"{path}: header {header} lacks column(s) {missing}; expected t,x,y,z or x,y,z"
        )
    cols = [names.index(c) for c in ("x", "y", "z")]
    tcol = names.index("t") if "t" in names else None
    wrist_parts, t_parts = [], []
    for lineno, block in _line_blocks(path, skip=len(first)):
        rows = _csv_rows(path, lineno, block, len(names))
        wrist_parts.append(np.ascontiguousarray(rows[:, cols]))  # pandas' blocks are F-order
        if tcol is not None:
            t_parts.append(rows[:, tcol].copy())  # not a view that keeps the block alive
        del rows
    wrist = np.concatenate(wrist_parts) if wrist_parts else np.zeros((0, 3))
    del wrist_parts
    if not wrist.shape[0]:
        raise InputError(f"{path}: no data rows after the header; nothing to read")
    report = ReadReport(frames_read=wrist.shape[0])
    if tcol is None:
        t = np.arange(wrist.shape[0], dtype=np.float64) / fps
    else:
        t = np.concatenate(t_parts)
        del t_parts
    if not np.all(np.isfinite(t)):
        raise InputError(f"{path}: column t has empty or non-finite times")
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise InputError(
            f"{path}: times must strictly increase, data row {i + 2} has t={t[i + 1]!r} after "
            f"{t[i]!r}; sort the rows"
        )
    wrist = to_metres(wrist, units, str(path))
    return clean_wrist(t, wrist, report, source=str(path), overwrite_input=True, **clean_kw)


def read_lcm_log(
    path: str | Path,
    channel: str = _runtime.CHANNEL_SKELETON,
    *,
    person_id: int = 0,
    min_confidence: float = 0.3,
    units: str | None = None,
    **clean_kw,
) -> Trajectory:
    """Read the right wrist from ``skeleton_t`` messages in an LCM log file.

    The log is read by :mod:`hrc_cpp.recordings.lcmlog`, which checks every event header: at a
    corrupt or cut-off event reading stops, the frames before it are used, and the
    report says where (``report.damage``, one more decode error).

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
    units : {"m", "mm"}, optional
        Unit of the positions (skeleton_t says metres); see :func:`to_metres`.
    **clean_kw
        Passed to :func:`clean_wrist`.

    Returns
    -------
    Trajectory
        Times are the messages' ``utime`` in seconds.
    """
    # Lazy: the log reader and its lcm types would add ~25 ms to every `import hrc_cpp`.
    from hrc_cpp.recordings import lcmlog

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such LCM log file")
    report = ReadReport()
    with lcmlog.EventReader(path) as events:
        payloads = [e.data for e in events if e.channel == channel]
        if events.damage is not None:
            report.damage = str(events.damage)
    report.frames_read = len(payloads)
    if report.frames_read == 0:
        why = f" before the {report.damage}" if report.damage else ""
        raise InputError(f"{path}: no messages on channel {channel!r}{why}; nothing to read")
    frames = _skeleton_fields(payloads, channel)
    report.decode_errors = int(np.count_nonzero(~frames["ok"]))
    mine = frames["ok"] & (frames["person_id"] == person_id)
    report.frames_read -= int(np.count_nonzero(frames["ok"] & ~mine))
    with_wrist = mine & (frames["num_joints"] > RIGHT_WRIST)
    report.nan_rows += int(np.count_nonzero(mine & ~with_wrist))
    utime = frames["utime"][with_wrist]
    back = np.flatnonzero(np.diff(utime) <= 0)
    if back.size:
        i = int(back[0])
        raise InputError(
            f"{path}: utime {utime[i + 1]} us on {channel} is not after the previous "
            f"frame's {utime[i]} us; the log is out of order"
        )
    if not utime.size:
        raise InputError(f"{path}: no usable wrist frames ({report.summary()})")
    xyz = frames["wrist"][with_wrist]
    xyz[frames["confidence"][with_wrist] < min_confidence] = math.nan
    t = utime * 1e-6
    wrist = to_metres(xyz, units, str(path))
    return clean_wrist(t, wrist, report, source=str(path), **clean_kw)


def _skeleton_fields(payloads: list[bytes], channel: str) -> dict[str, np.ndarray]:
    """Per payload: whether it is a whole skeleton_t (``ok``), and its utime, person_id,
    num_joints and right wrist (position, confidence). Payloads of lcm-gen's exact
    encoding (fingerprint, then the fields big-endian: 32 bytes of head, 24 per joint
    position, 4 per confidence) are read as one numpy array per size; anything else goes
    through the strict per-message decoder, which names it a decode error or not."""
    n = len(payloads)
    out = {
        "ok": np.zeros(n, dtype=bool),
        "utime": np.zeros(n, dtype=np.int64),
        "person_id": np.zeros(n, dtype=np.int64),
        "num_joints": np.zeros(n, dtype=np.int64),
        "wrist": np.full((n, 3), math.nan),
        "confidence": np.zeros(n),
    }
    # Lazy: the lcm types and the log decoder would add ~25 ms to every `import hrc_cpp`.
    from hrc_cpp.analysis import logs
    from hrc_cpp.msg import skeleton_t

    fingerprint = skeleton_t._get_packed_fingerprint()
    sizes = np.fromiter(map(len, payloads), dtype=np.int64, count=n)
    slow = np.ones(n, dtype=bool)
    for size in np.unique(sizes):
        joints = (int(size) - 32) // 28
        if joints < 0 or 32 + 28 * joints != size:
            continue
        rows = np.flatnonzero(sizes == size)
        dtype = np.dtype(
            [
                ("fingerprint", "V8"),
                ("utime", ">i8"),
                ("frame", ">i8"),
                ("person_id", ">i4"),
                ("num_joints", ">i4"),
                ("position", ">f8", (joints, 3)),
                ("confidence", ">f4", (joints,)),
            ]
        )
        rec = np.frombuffer(b"".join(payloads[i] for i in rows), dtype=dtype)
        whole = (rec["fingerprint"] == np.void(fingerprint)) & (rec["num_joints"] == joints)
        rows, rec = rows[whole], rec[whole]
        slow[rows] = False
        out["ok"][rows] = True
        out["utime"][rows] = rec["utime"]
        out["person_id"][rows] = rec["person_id"]
        out["num_joints"][rows] = joints
        if joints > RIGHT_WRIST:
            out["wrist"][rows] = rec["position"][:, RIGHT_WRIST]
            out["confidence"][rows] = rec["confidence"][:, RIGHT_WRIST]
    types = logs.message_types()
    for i in np.flatnonzero(slow):
        try:
            msg = logs.decode(payloads[i], channel, types)
        except InputError:
            continue
        if type(msg).__name__ != "skeleton_t":
            continue
        out["ok"][i] = True
        out["utime"][i] = msg.utime
        out["person_id"][i] = msg.person_id
        out["num_joints"][i] = msg.num_joints
        if msg.num_joints > RIGHT_WRIST:
            out["wrist"][i] = msg.position[RIGHT_WRIST]
            out["confidence"][i] = msg.confidence[RIGHT_WRIST]
    return out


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
