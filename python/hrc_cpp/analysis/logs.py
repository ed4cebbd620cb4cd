"""Reading the cell's LCM logs: pandas DataFrames per channel, a terminal summary, CSV /
Parquet export.

Every message in a log is decoded by its 8-byte fingerprint against the ``hrc_cpp.msg``
types, whatever channel it came on (as lcm-spy does). A message whose fingerprint is
unknown, whose payload is shorter or longer than its type says, or whose tail of the file
is cut off is counted as a decode error, never raised.

:func:`frames` gives one DataFrame per channel: ``t`` in seconds from the log's first
message, array fields as named columns (``r_wrist_x``, ``executable_refill_blocks``), enum
fields as pandas Categoricals labelled by the lcmtypes constants, and the unit of each
column in ``df.attrs["units"]``.

>>> from hrc_cpp.analysis import logs
>>> s = logs.summary("tests/data/cell_small.lcmlog")  # doctest: +SKIP
>>> print(logs.format_summary(s))  # doctest: +SKIP
>>> sk = logs.frames("tests/data/cell_small.lcmlog")["HRC_SKELETON"]  # doctest: +SKIP
>>> sk[["t", "r_wrist_x", "r_wrist_y", "r_wrist_z"]].describe()  # doctest: +SKIP
"""

from __future__ import annotations

import io
import json
import logging
import os
import struct
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import cache, partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hrc_cpp import InputError, msg
from hrc_cpp._core import runtime as _runtime
from hrc_cpp._core import sim
from hrc_cpp._repr import short_repr
from hrc_cpp.bundle.model import made_public
from hrc_cpp.recordings import lcmlog

if TYPE_CHECKING:
    import pandas as pd  # Lazy: pandas takes a second to load; `import hrc_cpp` stays fast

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

logger = logging.getLogger(__name__)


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
    t: Any = candidates[0]  # an lcm-gen class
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

    __repr__ = short_repr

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

    def message_utime(self) -> np.ndarray:
        """Message time of each decoded message [us]: its ``utime`` field, or the logger's
        receive time for a message type without one."""
        return np.asarray(
            [getattr(m, "utime", t) for m, t in zip(self.messages, self.log_utime, strict=True)],
            dtype=np.int64,
        )

    def frame(self, t0_utime: int = 0) -> pd.DataFrame:
        """The decoded messages as a DataFrame (see :func:`frames`); ``t`` is counted from
        ``t0_utime`` [us]."""
        import pandas as pd  # Lazy: pandas takes a second to load; `import hrc_cpp` stays fast

        type_name = type(self.messages[0]).__name__ if self.messages else ""
        units = {"t": "s", "log_utime": "us"}
        cols = _columns(self.messages, units) if self.messages else {}
        if cols is None:  # several types, or arrays of varying length: row by row
            df = pd.DataFrame.from_records([_named_fields(m, units) for m in self.messages])
        else:
            df = pd.DataFrame(cols)
        for col, labels in _enum_labels(type_name).items():
            if col in df:
                df[col] = _categorical(df[col], labels)
        t = (self.message_utime() - t0_utime) * 1e-6
        df.insert(0, "t", t)
        df["log_utime"] = np.asarray(self.log_utime, dtype=np.int64)
        df.attrs["units"] = {c: units[c] for c in df.columns if c in units}
        df.attrs["channel"] = self.name
        df.attrs["type"] = type_name
        return df


@dataclass
class Log:
    """A whole log read into memory, one ChannelData per channel in first-seen order."""

    __repr__ = short_repr

    path: Path
    channels: dict[str, ChannelData]
    events: int
    truncated: bool  # the file ended inside an event; the partial event is a decode error
    damage: lcmlog.Damage | None = None  # where and why reading stopped early
    #: Earliest message time of every decoded message, kept or not [us] (None: unknown).
    first_message_utime: int | None = None

    @property
    def decode_errors(self) -> int:
        return sum(c.decode_errors for c in self.channels.values()) + int(self.truncated)

    def messages(self, channel: str) -> list[Any]:
        """Decoded messages on ``channel``; empty if the channel is not in the log."""
        c = self.channels.get(channel)
        return c.messages if c else []

    def time_span(self) -> tuple[int, int]:
        """(first, last) message time over every decoded message of the log [us]; (0, 0)
        if nothing decoded."""
        spans = [(t.min(), t.max()) for c in self.channels.values() if len(t := c.message_utime())]
        if not spans:
            return 0, 0
        return int(min(a for a, _ in spans)), int(max(b for _, b in spans))

    def frames(self) -> dict[str, pd.DataFrame]:
        """One DataFrame per channel with decoded messages, in first-seen order; see
        :func:`frames`."""
        t0 = self.first_message_utime
        if t0 is None:
            t0 = self.time_span()[0]
        return {n: c.frame(t0) for n, c in self.channels.items() if c.messages}


def _events(path: Path) -> Iterator[tuple[int, str, bytes] | lcmlog.Damage]:
    """(timestamp [us], channel, data) per event, then a final lcmlog.Damage if the file
    does not end after a whole event (cut short while written, or corrupt): the headers
    are checked by hrc_cpp.recordings.lcmlog before any length in them is trusted."""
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
    first: int | None = None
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
        mt = getattr(m, "utime", ts)
        first = mt if first is None else min(first, mt)
        if channels is None or name in channels:
            c.messages.append(m)
            c.log_utime.append(ts)
    if n == 0 and damage is not None:
        raise InputError(
            f"{path} is not an LCM log: no whole event in {path.stat().st_size} bytes "
            f"({damage}); give a file written by lcm-logger or hrc run"
        )
    return Log(path, out, n, damage is not None, damage, first)


# -- DataFrames ------------------------------------------------------------------------


def frames(path: str | os.PathLike, channels: set[str] | None = None) -> dict[str, pd.DataFrame]:
    """The messages of an LCM log as one pandas DataFrame per channel.

    Parameters
    ----------
    path : path-like
        An lcm-logger format file.
    channels : set of str, optional
        Only these channels (``t`` still counts from the first message of the log).

    Returns
    -------
    dict of str to DataFrame
        Channel name to its decoded messages in log order (channels with none are left
        out), columns:

        - ``t`` [s]: message time (the ``utime`` field, the cell's clock; the logger's
          receive time for a type without one) from the first message time of the log;
        - every field of the message type; arrays as one column per element, named by
          what the element is: ``r_wrist_x`` (skeleton joints by the C++ skeleton's
          ``hrc_cpp._core.sim.JOINT_NAMES``), ``y_alpha``, ``executable_refill_blocks``,
          ``next_skt_prob_2``;
        - task numbers, the decision mode and the access kind as pandas Categoricals
          labelled by the lcmtypes constants (``refill_blocks``, ``rule_based``,
          ``enter``; a failed task ``-T`` of robot_state_t as ``failed_<task>``);
        - ``log_utime`` [us]: the logger's receive time.

        ``df.attrs`` holds ``units`` (column to unit, as in the lcmtypes comments:
        ``"m"``, ``"s"``, ``"rad"``, ``"N m"``), ``channel`` and ``type``.

    Raises
    ------
    InputError
        The file does not exist or is not an LCM log.
    """
    return read(path, channels).frames()


def _plain(v: Any) -> Any:
    if isinstance(v, (map, tuple, list)):
        return [_plain(x) for x in v]
    return v


XYZ = ("x", "y", "z")
POSE = ("x", "y", "alpha")  # robot_state_t y, y_ref
WRENCH = ("fx", "fy", "nz")


@cache
def joint_names() -> tuple[str, ...]:
    """COCO-18 joint names in skeleton_t order, from the C++ skeleton (cpp/sim/skeleton.h)."""
    return tuple(sim.JOINT_NAMES)


@cache
def constants(type_name: str) -> dict[int, str]:
    """The integer constants of an lcmtypes type, value to lowercase name
    (``robot_cmd_t``: ``{0: "wait", 1: "refill_blocks", ...}``)."""
    t = getattr(msg, type_name)
    return {
        getattr(t, k): k.lower() for k in vars(t) if k.isupper() and isinstance(getattr(t, k), int)
    }


def task_labels() -> dict[int, str]:
    """Task number to name, from the robot_cmd_t constants."""
    return constants("robot_cmd_t")


def _task_element(field: str) -> Callable[[int], str]:
    """Elements of a per-task array (numbered 1..num_tasks) named by their task."""

    def name(i: int) -> str:
        return f"{field}_{task_labels()[i + 1]}"

    return name


# Column names of array elements by (type, field): called with the element's indices.
_ELEMENT_NAMES: dict[tuple[str, str], Callable[..., str]] = {
    ("skeleton_t", "position"): lambda j, a: f"{joint_names()[j]}_{XYZ[a]}",
    ("skeleton_t", "confidence"): lambda j: f"{joint_names()[j]}_confidence",
    ("access_event_t", "position"): lambda a: f"position_{XYZ[a]}",
    ("robot_state_t", "y"): lambda a: f"y_{POSE[a]}",
    ("robot_state_t", "y_ref"): lambda a: f"y_ref_{POSE[a]}",
    ("robot_state_t", "wrench"): lambda a: f"wrench_{WRENCH[a]}",
    ("selection_decision_t", "executable"): _task_element("executable"),
    ("selection_decision_t", "priority"): _task_element("priority"),
}

# Units of the fields, as the lcmtypes comments give them (lcmtypes/hrc/*.lcm); a tuple
# gives one unit per element. tests/python/test_frames.py checks them against the comments.
UNITS: dict[str, dict[str, str | tuple[str, ...]]] = {
    "skeleton_t": {"utime": "us", "position": "m"},
    "access_event_t": {"utime": "us", "duration_s": "s", "position": "m", "mahalanobis": "-"},
    "task_estimate_t": {"utime": "us", "elapsed_s": "s", "expected_work_time_s": "s"},
    "selection_decision_t": {"utime": "us"},
    "robot_cmd_t": {"utime": "us"},
    "robot_state_t": {
        "utime": "us",
        "q": "rad",
        "qd": "rad/s",
        "tau": "N m",
        "y": ("m", "m", "rad"),
        "y_ref": ("m", "m", "rad"),
        "wrench": ("N", "N", "N m"),
        "separation_m": "m",
    },
    "sim_clock_t": {"utime": "us"},
    "feedback_t": {"utime": "us"},
    "cell_state_t": {"utime": "us"},
}

# (type, field) -> name of the lcmtypes type whose constants label the field's values.
_ENUMS = {
    ("access_event_t", "kind"): "access_event_t",
    ("selection_decision_t", "mode"): "selection_decision_t",
    ("selection_decision_t", "task"): "robot_cmd_t",
    ("robot_cmd_t", "task"): "robot_cmd_t",
    ("robot_state_t", "task"): "robot_cmd_t",
    ("feedback_t", "robot_task"): "robot_cmd_t",
    ("feedback_t", "correct_task"): "robot_cmd_t",
}


def _enum_labels(type_name: str) -> dict[str, dict[int, str]]:
    out = {}
    for (t, f), source in _ENUMS.items():
        if t == type_name:
            labels = dict(constants(source))
            if (t, f) == ("robot_state_t", "task"):  # -T once when task T failed
                labels.update({-k: f"failed_{n}" for k, n in constants(source).items() if k})
            out[f] = labels
    return out


def _categorical(values: Any, labels: dict[int, str]) -> Any:
    """Integer codes as a Categorical of their labels, categories in code order; a code
    without a constant keeps its number as its label."""
    import pandas as pd  # Lazy: pandas takes a second to load; `import hrc_cpp` stays fast

    extra = sorted(set(values) - set(labels))
    names = {**labels, **{v: str(v) for v in extra}}
    return pd.Categorical([names[v] for v in values], categories=[names[k] for k in sorted(names)])


def _element_name(type_name: str, field: str, index: tuple[int, ...]) -> str:
    name = _ELEMENT_NAMES.get((type_name, field))
    if name is not None:
        try:
            return name(*index)
        except (IndexError, KeyError):  # more elements than the names: numbered
            pass
    return "_".join([field, *map(str, index)])


def _unit(type_name: str, field: str, index: tuple[int, ...]) -> str:
    u = UNITS.get(type_name, {}).get(field, "")
    if isinstance(u, tuple):
        return u[index[-1]] if index and index[-1] < len(u) else ""
    return u


def _columns(messages: list[Any], units: dict[str, str]) -> dict[str, Any] | None:
    """Messages of one type as columns, an array field's elements named as in frames();
    None if the messages are of several types or an array's length varies."""
    t = type(messages[0])
    if any(type(m) is not t for m in messages):
        return None
    type_name = t.__name__
    cols: dict[str, Any] = {}
    for f in t.__slots__:
        values = [getattr(m, f) for m in messages]
        if not isinstance(values[0], list):
            cols[f] = values
            if u := _unit(type_name, f, ()):
                units[f] = u
            continue
        try:
            a = np.asarray(values)
        except ValueError:  # ragged
            return None
        if a.dtype == object or a.ndim < 2:
            return None
        for index in np.ndindex(a.shape[1:]):
            name = _element_name(type_name, f, index)
            cols[name] = a[(slice(None), *index)]
            if u := _unit(type_name, f, index):
                units[name] = u
    return cols


def _named_fields(m: Any, units: dict[str, str]) -> dict[str, Any]:
    """One message as a flat dict: array elements as named columns (see frames()); the
    unit of each column is added to ``units``."""
    type_name = type(m).__name__
    out: dict[str, Any] = {}

    def put(field: str, index: tuple[int, ...], v: Any) -> None:
        if isinstance(v, list):
            for i, x in enumerate(v):
                put(field, (*index, i), x)
            return
        name = _element_name(type_name, field, index) if index else field
        if name not in units and (u := _unit(type_name, field, index)):
            units[name] = u
        out[name] = v

    for f in type(m).__slots__:
        put(f, (), _plain(getattr(m, f)))
    return out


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


def export(
    path: str | os.PathLike,
    out_dir: str | os.PathLike,
    format: str = "csv",
    *,
    allow_partial: bool = False,
) -> list[Path]:
    """Write the :func:`frames` of a log, one file per channel.

    Parameters
    ----------
    path : path-like
        The LCM log.
    out_dir : path-like
        Created if missing; files are ``<CHANNEL>.csv`` or ``<CHANNEL>.parquet``.
    format : {"csv", "parquet"}
        Parquet (needs pyarrow, ``pip install hrc[parquet]``) keeps the dtypes, the
        categories and ``df.attrs`` (units, channel, type): ``pandas.read_parquet`` gives
        the frame back equal; each field's unit is also in its pyarrow field metadata
        (``unit``). CSV holds the category labels as text and its units go to
        ``units.json`` beside the tables (channel to column to unit).
    allow_partial : bool
        A damaged log (one that stops being a log before its end, :attr:`Log.damage`)
        is refused unless this is set; then the events before the damage are exported
        and a warning names the byte offset and the reason.

    Returns
    -------
    list of Path
        The files written: the tables sorted by channel, then ``units.json`` for CSV.
        Channels with no decodable message get no file.

    Raises
    ------
    InputError
        The log is damaged and ``allow_partial`` is not set (nothing is written), the
        file is not an LCM log, or the format is unknown or needs a missing package.
    """
    if format not in EXPORT_FORMATS:
        raise InputError(
            f"unknown export format {format!r}: use one of {', '.join(EXPORT_FORMATS)}"
        )
    if format == "parquet":
        try:
            import pyarrow  # noqa: F401  (Lazy: pyarrow is the optional parquet extra)
        except ImportError as e:
            raise InputError(
                "parquet export needs pyarrow: pip install pyarrow, or use --format csv"
            ) from e
    log = read(path)
    if log.damage is not None:
        # Tables cut at the damage look like a whole log once written: say so, loudly.
        whole = f"the {log.events} whole event(s) before byte {log.damage.offset}"
        if not allow_partial:
            raise InputError(
                f"{log.path}: {log.damage}; nothing exported: pass --allow-partial to export "
                f"{whole}, or export an undamaged copy of the log"
            )
        logger.warning(
            "%s: %s; exported %s only, the rest of the file is not in the tables",
            log.path, log.damage, whole,
        )  # fmt: skip
    tables = log.frames()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name in sorted(tables):
        df = tables[name]
        if format == "csv":
            written.append(_write_atomic(out_dir / f"{name}.csv", partial(_csv, df)))
        else:
            written.append(_write_atomic(out_dir / f"{name}.parquet", partial(_parquet, df)))
    if format == "csv":
        units = {name: tables[name].attrs["units"] for name in sorted(tables)}
        text = json.dumps(units, indent=1) + "\n"
        written.append(_write_atomic(out_dir / "units.json", lambda fh: fh.write(text.encode())))
    return written


def _csv(df: pd.DataFrame, fh: Any) -> None:
    text = io.TextIOWrapper(fh, encoding="utf-8", newline="")
    df.to_csv(text, index=False, lineterminator="\n", na_rep="NaN")
    text.detach()  # flushed; ``fh`` stays open for the fsync


def _parquet(df: pd.DataFrame, fh: Any) -> None:
    import pyarrow as pa  # Lazy: pyarrow is the optional parquet extra

    schema = pa.Schema.from_pandas(df, preserve_index=False)
    units = df.attrs.get("units", {})
    schema = pa.schema(
        [f.with_metadata({"unit": units[f.name]}) if f.name in units else f for f in schema],
        metadata=schema.metadata,
    )
    df.to_parquet(fh, schema=schema, index=False)


def _write_atomic(f: Path, write: Callable[[Any], Any]) -> Path:
    """``write(binary file)`` into a file beside ``f``, renamed to ``f`` when whole."""
    fd, tmp = tempfile.mkstemp(prefix=f".{f.name}.tmp-", dir=f.parent)
    made_public(tmp)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, f)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return f
