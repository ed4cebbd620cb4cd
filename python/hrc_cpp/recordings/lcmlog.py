"""Reading lcm-logger files without trusting their headers.

An lcm-logger file is a sequence of events, each a big-endian header and two byte strings
(lcm ``eventlog.c``)::

    uint32 sync word 0xEDA1DA01
    int64  event number
    int64  timestamp [us]
    int32  channel length
    int32  data length
    channel bytes, data bytes

liblcm's reader allocates whatever a header claims, so one corrupt or crafted header (a
data length of 2 GB in a 1 kB file) crashes the process. This reader checks every length
against what is left of the file before reading, and at the first event that is not whole
or not sane it stops and says where (:attr:`EventReader.damage`): the events before it are
all delivered, nothing after it is guessed at.

>>> from hrc_cpp.recordings import lcmlog
>>> with lcmlog.EventReader("tests/data/cell_small.lcmlog") as r:  # doctest: +SKIP
...     n = sum(1 for _ in r)
"""

from __future__ import annotations

import os
import stat
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from hrc_cpp import InputError

__all__ = ["SYNC_WORD", "Damage", "Event", "EventReader", "events"]

SYNC_WORD = 0xEDA1DA01
_HEADER = struct.Struct(">Iqqii")  # sync, event number, timestamp, channel len, data len
#: Longest channel name LCM publishes (LCM_MAX_CHANNEL_NAME_LENGTH in lcm.h) [bytes].
MAX_CHANNEL_BYTES = 63


@dataclass(frozen=True)
class Event:
    """One event of a log."""

    number: int  #: event number the logger wrote
    timestamp: int  #: logger receive time [us]
    channel: str
    data: bytes
    offset: int  #: byte offset of the event's header in the file


@dataclass(frozen=True)
class Damage:
    """Where and why reading stopped before the end of the file."""

    offset: int  #: byte offset of the first event that is not whole or not sane
    reason: str

    def __str__(self) -> str:
        return f"corrupt event at byte {self.offset}: {self.reason}"


class EventReader:
    """Iterate the events of an lcm-logger file; afterwards :attr:`damage` says whether
    (and where) the file stopped being a log.

    Parameters
    ----------
    path : path-like
        The log file. It must be a regular file (its size bounds every length).

    Raises
    ------
    InputError
        The file does not exist, is not a regular file, or cannot be opened.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.damage: Damage | None = None
        self.events_read = 0
        try:
            self._f: BinaryIO = open(self.path, "rb")  # noqa: SIM115 - closed by close()
        except OSError as e:
            raise InputError(f"{self.path}: cannot open the LCM log: {e.strerror}") from None
        st = os.fstat(self._f.fileno())
        if not stat.S_ISREG(st.st_mode):
            self._f.close()
            raise InputError(f"{self.path}: not a regular file; give an .lcmlog file")
        self._size = st.st_size

    def __enter__(self) -> EventReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._f.close()

    def _left(self, pos: int) -> int:
        """Bytes of the file after ``pos`` (the size is re-read for a log still growing)."""
        if pos > self._size:
            self._size = os.fstat(self._f.fileno()).st_size
        return self._size - pos

    def _stop(self, offset: int, reason: str) -> None:
        self.damage = Damage(offset, reason)

    def __iter__(self) -> Iterator[Event]:
        try:
            yield from self._read()
        finally:
            self.close()  # one pass: the file is closed when the loop ends

    def _read(self) -> Iterator[Event]:
        f = self._f
        while True:
            offset = f.tell()
            head = f.read(_HEADER.size)
            if not head:
                return
            sync = int.from_bytes(head[:4], "big")
            if len(head) >= 4 and sync != SYNC_WORD:
                self._stop(offset, f"no sync word 0x{SYNC_WORD:08X} (found 0x{sync:08X})")
                return
            if len(head) < _HEADER.size:
                self._stop(offset, f"the file ends inside an event header ({len(head)} of 28 B)")
                return
            _, number, timestamp, chan_len, data_len = _HEADER.unpack(head)
            if not 0 < chan_len <= MAX_CHANNEL_BYTES:
                self._stop(
                    offset,
                    f"channel length {chan_len} is outside 1..{MAX_CHANNEL_BYTES} bytes",
                )
                return
            left = self._left(offset + _HEADER.size)
            if data_len < 0 or chan_len + data_len > left:
                self._stop(
                    offset,
                    f"header claims {chan_len} + {data_len} bytes of channel and data but "
                    f"only {max(left, 0)} bytes are left in the file",
                )
                return
            chan = f.read(chan_len)
            data = f.read(data_len)
            if len(chan) + len(data) < chan_len + data_len:  # the file shrank under us
                self._stop(offset, "the file ends inside the event")
                return
            try:
                channel = chan.decode("utf-8")
            except UnicodeDecodeError:
                self._stop(offset, f"channel name {chan!r} is not UTF-8")
                return
            self.events_read += 1
            yield Event(number, timestamp, channel, data, offset)


def events(path: str | os.PathLike) -> Iterator[Event | Damage]:
    """Every whole event of ``path``, then a :class:`Damage` if the file does not end
    cleanly after the last one."""
    with EventReader(path) as r:
        yield from r
        if r.damage is not None:
            yield r.damage
