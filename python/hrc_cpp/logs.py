"""Reading the cell's LCM logs: per-channel tables, a terminal summary, CSV / Parquet export.

Every message in a log is decoded by its 8-byte fingerprint against the ``hrc_cpp.msg``
types, whatever channel it came on (as lcm-spy does). A message whose fingerprint is
unknown, whose payload is shorter or longer than its type says, or whose tail of the file
is cut off is counted as a decode error, never raised.

>>> from hrc_cpp import logs
>>> s = logs.summary("tests/data/cell_small.lcmlog")  # doctest: +SKIP
>>> print(logs.format_summary(s))  # doctest: +SKIP
"""

from __future__ import annotations

import csv
import io
import math
import os
import struct
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cpp import InputError, lcmlog
from hrc_cpp._core import runtime as _runtime

# Channel names the runtime publishes on (DESIGN.md, data flow), as cpp/bus/bus.h names them.
SKELETON = _runtime.CHANNEL_SKELETON
ACCESS = _runtime.CHANNEL_ACCESS
TASK_ESTIMATE = _runtime.CHANNEL_TASK_ESTIMATE
DECISION = _runtime.CHANNEL_DECISION
ROBOT_CMD = _runtime.CHANNEL_ROBOT_CMD
ROBOT_STATE = _runtime.CHANNEL_ROBOT_STATE
FEEDBACK = _runtime.CHANNEL_FEEDBACK
CELL = _runtime.CHANNEL_CELL
SIM_CLOCK = _runtime.CHANNEL_SIM_CLOCK

EXPORT_FORMATS = ("csv", "parquet")


# The type each channel carries. LCM hashes field names and types, not the type name, so
# two types with the same fields would share a fingerprint; the channel then decides.
CHANNEL_TYPES = {
    SKELETON: "skeleton_t",
    ACCESS: "access_event_t",
    TASK_ESTIMATE: "task_estimate_t",
    DECISION: "selection_decision_t",
    ROBOT_CMD: "robot_cmd_t",
    ROBOT_STATE: "robot_state_t",
    FEEDBACK: "feedback_t",
    CELL: "cell_state_t",
    SIM_CLOCK: "sim_clock_t",
}


def message_types() -> dict[bytes, list[type]]:
    """Every ``hrc_cpp.msg`` type by its packed 8-byte fingerprint (several may share one)."""
    from hrc_cpp import msg

    types: dict[bytes, list[type]] = {}
    for name in sorted(dir(msg)):
        t = getattr(msg, name)
        if isinstance(t, type) and hasattr(t, "_get_packed_fingerprint"):
            types.setdefault(t._get_packed_fingerprint(), []).append(t)
    return types


def decode(data: bytes, channel: str = "", types: dict[bytes, list[type]] | None = None) -> Any:
    """Decode one LCM payload by its fingerprint, strictly.

    Parameters
    ----------
    data : bytes
        The payload as published (fingerprint first).
    channel : str
        Picks the type when several share the fingerprint (see CHANNEL_TYPES).

    Raises
    ------
    InputError
        Unknown fingerprint, truncated payload, or bytes left over after the message.
    """
    types = message_types() if types is None else types
    candidates = types.get(bytes(data[:8]))
    if not candidates:
        raise InputError(
            f"unknown message fingerprint {bytes(data[:8]).hex()}: not an hrc_cpp.msg type; "
            "decode it with its own lcm-gen type"
        )
    t = candidates[0]
    want = CHANNEL_TYPES.get(channel)
    for c in candidates:
        if c.__name__ == want:
            t = c
    buf = io.BytesIO(data)
    try:
        m = t.decode(buf)
    except (struct.error, ValueError, UnicodeDecodeError, MemoryError) as e:
        raise InputError(f"malformed {t.__name__} payload of {len(data)} bytes: {e}") from e
    if buf.read(1):
        raise InputError(
            f"malformed {t.__name__} payload: {len(data) - buf.tell() + 1} bytes left over "
            "after the message; the writer used another version of the type"
        )
    for name in t.__slots__:  # arrays as lists (lcm-gen gives tuples and one-shot maps)
        v = getattr(m, name)
        if isinstance(v, (map, tuple, list)):
            setattr(m, name, _plain(v))
    return m


@dataclass
class ChannelData:
    """The decoded messages of one channel.

    Attributes
    ----------
    name : str
        Channel name.
    type_name : str
        LCM type of the decoded messages ("" if none decoded); a channel carrying
        several types reports the first.
    log_utime : list[int]
        Logger receive time of each decoded message [us].
    messages : list
        The decoded message objects, in log order.
    count : int
        Events on the channel, decoded or not.
    first_utime, last_utime : int
        Logger time of the first and last event on the channel [us].
    decode_errors : int
        Events that did not decode (unknown fingerprint or malformed payload).
    """

    name: str
    type_name: str = ""
    log_utime: list[int] = field(default_factory=list)
    messages: list[Any] = field(default_factory=list)
    count: int = 0
    first_utime: int = 0
    last_utime: int = 0
    decode_errors: int = 0

    @property
    def rate_hz(self) -> float:
        """Mean event rate [Hz]: (count - 1) / (last - first); 0 with fewer than 2 events."""
        span = (self.last_utime - self.first_utime) * 1e-6
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0

    def columns(self) -> dict[str, np.ndarray]:
        """The decoded messages as flat columns, plus ``log_utime`` [us]; see flatten()."""
        rows = [flatten(m) for m in self.messages]
        names: dict[str, None] = {"log_utime": None}
        for r in rows:
            names.update(dict.fromkeys(r))
        cols: dict[str, np.ndarray] = {"log_utime": np.asarray(self.log_utime, dtype=np.int64)}
        for n in list(names)[1:]:
            vals = [r.get(n) for r in rows]
            cols[n] = _column_array(vals)
        return cols


@dataclass
class Log:
    """A whole log read into memory, one ChannelData per channel in first-seen order."""

    path: Path
    channels: dict[str, ChannelData]
    events: int
    truncated: bool  # the file ended inside an event; the partial event is a decode error
    damage: lcmlog.Damage | None = None  # where and why reading stopped early

    @property
    def decode_errors(self) -> int:
        return sum(c.decode_errors for c in self.channels.values()) + int(self.truncated)

    def messages(self, channel: str) -> list[Any]:
        """Decoded messages on ``channel``; empty if the channel is not in the log."""
        c = self.channels.get(channel)
        return c.messages if c else []


def _events(path: Path) -> Iterator[tuple[int, str, bytes] | lcmlog.Damage]:
    """(timestamp [us], channel, data) per event, then a final lcmlog.Damage if the file
    does not end after a whole event (cut short while written, or corrupt): the headers
    are checked by hrc_cpp.lcmlog before any length in them is trusted."""
    for ev in lcmlog.events(path):
        if isinstance(ev, lcmlog.Damage):
            yield ev
            return
        yield ev.timestamp, ev.channel, ev.data


def read(path: str | os.PathLike, channels: set[str] | None = None) -> Log:
    """Read an LCM log, decoding every event by fingerprint.

    Parameters
    ----------
    path : path-like
        An lcm-logger format file.
    channels : set of str, optional
        Keep messages of these channels only (counts are still taken for all).

    Raises
    ------
    InputError
        The file does not exist or is not an LCM log.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no LCM log at {path}: give the path of a .lcmlog file")
    types = message_types()
    out: dict[str, ChannelData] = {}
    n = 0
    damage = None
    for ev in _events(path):
        if isinstance(ev, lcmlog.Damage):
            damage = ev
            break
        ts, name, data = ev
        n += 1
        c = out.get(name)
        if c is None:
            c = out[name] = ChannelData(name, first_utime=ts)
        c.count += 1
        c.last_utime = ts
        try:
            m = decode(data, name, types)
        except InputError:
            c.decode_errors += 1
            continue
        if not c.type_name:
            c.type_name = type(m).__name__
        if channels is None or name in channels:
            c.messages.append(m)
            c.log_utime.append(ts)
    if n == 0 and damage is not None:
        raise InputError(
            f"{path} is not an LCM log: no whole event in {path.stat().st_size} bytes "
            f"({damage}); give a file written by lcm-logger or hrc run"
        )
    return Log(path, out, n, damage is not None, damage)


# -- flattening ------------------------------------------------------------------------


def _plain(v: Any) -> Any:
    if isinstance(v, (map, tuple, list)):
        return [_plain(x) for x in v]
    return v


def flatten(m: Any) -> dict[str, Any]:
    """One message as a flat dict: arrays become ``name_i`` (and ``name_i_j``) fields.

    >>> from hrc_cpp.msg import access_event_t
    >>> e = access_event_t(); e.position = (1.0, 2.0, 3.0)
    >>> sorted(flatten(e))[:4]
    ['duration_s', 'kind', 'mahalanobis', 'position_0']
    """
    out: dict[str, Any] = {}

    def put(prefix: str, v: Any) -> None:
        if isinstance(v, list):
            for i, x in enumerate(v):
                put(f"{prefix}_{i}", x)
        else:
            out[prefix] = v

    for name in type(m).__slots__:
        put(name, _plain(getattr(m, name)))
    return out


def _column_array(vals: list[Any]) -> np.ndarray:
    present = [v for v in vals if v is not None]
    if present and all(isinstance(v, bool) for v in present) and len(present) == len(vals):
        return np.asarray(vals, dtype=bool)
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        if len(present) == len(vals):
            return np.asarray(vals, dtype=np.int64)
        return np.asarray([math.nan if v is None else v for v in vals], dtype=float)
    if present and all(isinstance(v, (int, float)) for v in present):
        return np.asarray([math.nan if v is None else v for v in vals], dtype=float)
    return np.asarray(["" if v is None else str(v) for v in vals], dtype=object)


# -- summary ---------------------------------------------------------------------------


@dataclass
class ChannelSummary:
    """One row of the lcm-spy view, on both clocks: the logger's receive time and the
    messages' own ``utime`` (the cell's clock; sim time in a simulated run)."""

    channel: str
    type_name: str
    count: int
    rate_hz: float  # events per second of receive time
    first_utime: int  # logger time of the first event [us]
    last_utime: int  # logger time of the last event [us]
    decode_errors: int
    timed: int = 0  # decoded messages with a utime field
    first_msg_utime: int = 0  # message time of the first of them [us]
    last_msg_utime: int = 0  # message time of the last of them [us]

    @property
    def msg_rate_hz(self) -> float:
        """Messages per second of message time; 0 with fewer than 2 timed messages."""
        span = (self.last_msg_utime - self.first_msg_utime) * 1e-6
        return (self.timed - 1) / span if self.timed > 1 and span > 0 else 0.0


@dataclass
class LogSummary:
    """What is in a log: channels sorted by name, totals, and decode errors."""

    path: Path
    channels: list[ChannelSummary]
    events: int
    decode_errors: int
    truncated: bool

    @property
    def duration_s(self) -> float:
        """From the first to the last event of the log, receive time [s]."""
        if not self.channels:
            return 0.0
        first = min(c.first_utime for c in self.channels)
        last = max(c.last_utime for c in self.channels)
        return (last - first) * 1e-6

    @property
    def msg_duration_s(self) -> float:
        """From the first to the last message time of the log [s]; 0 if nothing is timed."""
        timed = [c for c in self.channels if c.timed]
        if not timed:
            return 0.0
        first = min(c.first_msg_utime for c in timed)
        last = max(c.last_msg_utime for c in timed)
        return (last - first) * 1e-6


def summary(path: str | os.PathLike) -> LogSummary:
    """Channels, counts, rates [Hz], first / last time and decode errors of a log, by
    receive time and by message time."""
    log = read(path)
    rows = []
    for c in sorted(log.channels.values(), key=lambda c: c.name):
        msg_t = [m.utime for m in c.messages if isinstance(getattr(m, "utime", None), int)]
        rows.append(
            ChannelSummary(
                c.name,
                c.type_name or "?",
                c.count,
                c.rate_hz,
                c.first_utime,
                c.last_utime,
                c.decode_errors,
                len(msg_t),
                min(msg_t, default=0),
                max(msg_t, default=0),
            )
        )
    return LogSummary(log.path, rows, log.events, log.decode_errors, log.truncated)


def format_summary(s: LogSummary) -> str:
    """The summary as a fixed-width table for a terminal: receive time from the log's first
    event, message time from its first message ("-" for a channel without timed messages)."""
    t0 = min((c.first_utime for c in s.channels), default=0)
    m0 = min((c.first_msg_utime for c in s.channels if c.timed), default=0)
    head = (
        f"{'channel':<20} {'type':<22} {'count':>7} {'rate[Hz]':>9} "
        f"{'first[s]':>9} {'last[s]':>9} {'errors':>6} "
        f"{'msg_rate[Hz]':>12} {'msg_first[s]':>12} {'msg_last[s]':>12}"
    )
    lines = [
        f"{s.path}: {s.events} events, {s.duration_s:.3f} s received, "
        f"{s.msg_duration_s:.3f} s of message time, "
        f"{s.decode_errors} decode errors" + (" (file cut short)" if s.truncated else ""),
        head,
        "-" * len(head),
    ]
    for c in s.channels:
        if c.timed:
            msg = (
                f"{c.msg_rate_hz:>12.2f} {(c.first_msg_utime - m0) * 1e-6:>12.3f} "
                f"{(c.last_msg_utime - m0) * 1e-6:>12.3f}"
            )
        else:
            msg = f"{'-':>12} {'-':>12} {'-':>12}"
        lines.append(
            f"{c.channel:<20} {c.type_name:<22} {c.count:>7} {c.rate_hz:>9.2f} "
            f"{(c.first_utime - t0) * 1e-6:>9.3f} {(c.last_utime - t0) * 1e-6:>9.3f} "
            f"{c.decode_errors:>6} {msg}"
        )
    return "\n".join(lines)


# -- export ----------------------------------------------------------------------------


def export(path: str | os.PathLike, out_dir: str | os.PathLike, format: str = "csv") -> list[Path]:
    """Write one table per decoded channel, flattened fields as columns.

    Parameters
    ----------
    path : path-like
        The LCM log.
    out_dir : path-like
        Created if missing; files are ``<CHANNEL>.csv`` or ``<CHANNEL>.parquet``.
    format : {"csv", "parquet"}
        Parquet needs pyarrow (``pip install hrc[parquet]``).

    Returns
    -------
    list of Path
        The files written, sorted by channel. Channels with no decodable message get
        no file.
    """
    if format not in EXPORT_FORMATS:
        raise InputError(
            f"unknown export format {format!r}: use one of {', '.join(EXPORT_FORMATS)}"
        )
    if format == "parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError as e:
            raise InputError(
                "parquet export needs pyarrow: pip install pyarrow, or use --format csv"
            ) from e
    from hrc_cpp.model import made_public

    log = read(path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for c in sorted(log.channels.values(), key=lambda c: c.name):
        if not c.messages:
            continue
        cols = c.columns()
        f = out_dir / f"{c.name}.{format}"
        # Each table is written beside its final name and renamed into place when whole.
        fd, tmp = tempfile.mkstemp(prefix=f".{f.name}.tmp-", dir=out_dir)
        made_public(tmp)
        try:
            text = {"mode": "w", "newline": ""} if format == "csv" else {"mode": "wb"}
            with os.fdopen(fd, **text) as fh:
                if format == "csv":
                    w = csv.writer(fh)
                    w.writerow(cols)
                    w.writerows(zip(*(cols[k].tolist() for k in cols), strict=False))
                else:
                    table = pa.table(
                        {k: (v.tolist() if v.dtype == object else v) for k, v in cols.items()}
                    )
                    pq.write_table(table, fh)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, f)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        written.append(f)
    return written
