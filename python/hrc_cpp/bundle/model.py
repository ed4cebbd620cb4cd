"""The cell-model bundle: SKTs, tracker parameters, work-time classes and HMMs, conditional
Markov counts (docs/cell_model.md). Written atomically, validated on load, read by the C++
runtime too.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cpp import HrcError, ModelError, __version__
from hrc_cpp._core import estimation as _est
from hrc_cpp._core import model as _model
from hrc_cpp._core import robot as _robot
from hrc_cpp._core import skt as _skt
from hrc_cpp._repr import short_repr

__all__ = [
    "DEFAULT_TRACKER",
    "SCHEMA_VERSION",
    "CellModel",
    "SktParams",
    "add_file",
    "check_replaceable",
    "lock_path",
    "made_public",
    "move_into_place",
    "output_lock",
]

#: Version of cell_model.json this code writes and the newest it reads (the C++ reader's).
SCHEMA_VERSION: int = _model.SCHEMA_VERSION
#: Access-tracker defaults, as hrc::skt::TrackerParams sets them.
DEFAULT_TRACKER: dict[str, float] = {
    k: getattr(_skt.TrackerParams(), k)
    for k in ("hysteresis", "min_dwell_s", "max_gap_s", "exit_speed_mps", "speed_window_s")
}
#: Tracker fields a bundle may leave out (the paper's tracker has no exit gate).
OPTIONAL_TRACKER = ("exit_speed_mps", "speed_window_s")
JSON_NAME = "cell_model.json"
ARRAYS_NAME = "arrays.npz"
#: Largest cell_model.json read [bytes] (a 20-SKT bundle is ~1 MB).
MAX_JSON_BYTES = 64 << 20

STATIONS: tuple[str, ...] = _robot.cell_layout()["names"]  # cpp/common/cell.h


@dataclass
class SktParams:
    """One Spatial-Knowledge-Tag as stored in the bundle (paper 000 §III.B)."""

    __repr__ = short_repr

    mean: np.ndarray  #: centre (3,) [m]
    covariance: np.ndarray  #: (3, 3) symmetric positive definite [m²]
    access_radius: float  #: Mahalanobis distance [-]
    station: str | None = None  #: cell station it sits at, or None (no layout)
    weight: float = 0.0  #: mixture weight [-]

    def axes_m(self) -> np.ndarray:
        """Semi-axis lengths of the access ellipsoid, largest first [m]."""
        w = np.linalg.eigvalsh(self.covariance)
        return np.sort(self.access_radius * np.sqrt(np.maximum(w, 0.0)))[::-1]


@dataclass
class CellModel:
    """A fitted cell model (the bundle of docs/cell_model.md).

    Attributes
    ----------
    skts : list of SktParams
        K SKTs.
    tracker : dict
        Access tracker parameters ``hysteresis`` [-], ``min_dwell_s`` [s], ``max_gap_s`` [s],
        and optionally the exit gate's ``exit_speed_mps`` [m/s] and ``speed_window_s`` [s].
    work_time_edges : list of list of float
        Per SKT, ascending class boundaries [s]; the first is the human-error threshold.
    work_time_hmm : list of dict or None
        Per SKT, Gaussian HMM of log work time (``startprob``, ``transmat``, ``means``,
        ``vars``) or None.
    markov_counts : ndarray (K + 1, K, C, K)
        Conditional Markov transition counts [previous, current, class, next].
    markov_smoothing : float
        Additive smoothing of the counts.
    source : dict
        ``inputs``, ``fps``, ``frames_used``, ``frames_skipped``.
    points : ndarray (M, 3)
        Demonstration points the SKTs were fitted from [m] (plots only).
    hrc_version : str
        Version of hrc that wrote it.
    """

    __repr__ = short_repr

    skts: list[SktParams]
    tracker: dict[str, float]
    work_time_edges: list[list[float]]
    work_time_hmm: list[dict[str, Any] | None]
    markov_counts: np.ndarray
    markov_smoothing: float = 1.0
    source: dict[str, Any] = field(default_factory=dict)
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    hrc_version: str = __version__

    @property
    def num_skts(self) -> int:
        """K."""
        return len(self.skts)

    @property
    def num_classes(self) -> int:
        """C, the number of work-time classes."""
        return len(self.work_time_edges[0]) + 1 if self.work_time_edges else 0

    # ---- C++ objects ---------------------------------------------------------------

    def skt_set(self, widen_m: float = 0.0) -> _skt.SktSet:
        """The SKTs as a C++ ``hrc_cpp._core.skt.SktSet``, each covariance widened by
        ``widen_m``² I [m²] (a registration's residual: ``Registration.skt_set``)."""
        widen = widen_m**2 * np.eye(3)
        return _skt.SktSet(
            [
                _skt.Skt(
                    np.asarray(s.mean, dtype=np.float64),
                    np.asarray(s.covariance, dtype=np.float64) + widen,
                    float(s.access_radius),
                )
                for s in self.skts
            ]
        )

    def tracker_params(self) -> _skt.TrackerParams:
        """The tracker parameters as a C++ ``hrc_cpp._core.skt.TrackerParams``."""
        return _skt.TrackerParams(
            **{k: float(self.tracker.get(k, v)) for k, v in DEFAULT_TRACKER.items()}
        )

    def work_time_classes(self) -> _est.WorkTimeClasses:
        """The class edges as a C++ ``hrc_cpp._core.estimation.WorkTimeClasses``."""
        return _est.WorkTimeClasses([list(map(float, e)) for e in self.work_time_edges])

    def markov(self) -> _est.ConditionalMarkov:
        """The conditional Markov model as a C++ ``ConditionalMarkov`` built from the counts."""
        return _est.ConditionalMarkov(
            np.ascontiguousarray(self.markov_counts, dtype=np.float64),
            float(self.markov_smoothing),
        )

    # ---- JSON ----------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """The ``cell_model.json`` document (validated first)."""
        doc = self._doc()
        self._validate(doc)
        return doc

    def _doc(self) -> dict[str, Any]:
        # Unchecked: the C++ validator judges it (a value that is not a finite number is
        # written as its repr, which the validator names).
        try:
            return {
                "schema_version": SCHEMA_VERSION,
                "hrc_version": self.hrc_version,
                "source": dict(self.source),
                "skts": [
                    {
                        "mean": _num(s.mean),
                        "covariance": _num(s.covariance),
                        "access_radius": _num(s.access_radius),
                        "station": s.station,
                        "weight": _num(s.weight),
                    }
                    for s in self.skts
                ],
                "tracker": {
                    k: _num(self.tracker[k])
                    for k in DEFAULT_TRACKER
                    if k in self.tracker
                    and not (k in OPTIONAL_TRACKER and self.tracker[k] == math.inf)  # no gate
                },
                "work_time": {
                    "edges": _num(self.work_time_edges),
                    "hmm": [_hmm_doc(h) for h in self.work_time_hmm],
                },
                "markov": {
                    "num_classes": self.num_classes,
                    "smoothing": _num(self.markov_smoothing),
                    "counts": _num(self.markov_counts),
                },
            }
        except (TypeError, ValueError, AttributeError) as e:
            raise ModelError(f"the cell model holds a value that is not numbers ({e})") from None

    @classmethod
    def from_json(cls, doc: Any, points: np.ndarray | None = None) -> CellModel:
        """Build a model from a ``cell_model.json`` document, validated by the C++ reader.

        Raises
        ------
        hrc_cpp.ModelError
            Naming the field that is missing, of the wrong type or shape, or out of range,
            or when ``schema_version`` is newer than :data:`SCHEMA_VERSION`.
        """
        _validate(doc)
        return cls._from_valid(doc, points)

    @classmethod
    def _from_valid(cls, doc: dict[str, Any], points: np.ndarray | None) -> CellModel:
        wt, mk = doc["work_time"], doc["markov"]
        return cls(
            skts=[
                SktParams(
                    mean=np.array(s["mean"], dtype=np.float64),
                    covariance=np.array(s["covariance"], dtype=np.float64),
                    access_radius=float(s["access_radius"]),
                    station=s.get("station"),
                    weight=float(s.get("weight", 0.0)),
                )
                for s in doc["skts"]
            ],
            tracker={
                k: float(doc["tracker"][k])
                for k in DEFAULT_TRACKER
                if k not in OPTIONAL_TRACKER or doc["tracker"].get(k) is not None
            },
            work_time_edges=[[float(v) for v in e] for e in wt["edges"]],
            work_time_hmm=[
                None if h is None else {k: h[k] for k in ("startprob", "transmat", "means", "vars")}
                for h in wt["hmm"]
            ],
            markov_counts=np.array(mk["counts"], dtype=np.float64),
            markov_smoothing=float(mk["smoothing"]),
            source=dict(doc.get("source", {})),
            points=np.zeros((0, 3)) if points is None else points,
            hrc_version=doc["hrc_version"],
        )

    def validate(self) -> None:
        """Check shapes and plausibility bounds with the C++ validator; raise
        :class:`hrc_cpp.ModelError` naming the field."""
        self._validate(self._doc())

    def _validate(self, doc: dict[str, Any]) -> None:
        _validate(doc)
        pts = np.asarray(self.points)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ModelError(f"points must have shape (M, 3), got {pts.shape}")

    # ---- files ---------------------------------------------------------------------

    def save(self, directory: str | Path, *, extra_files: dict[str, bytes] | None = None) -> Path:
        """Write the bundle atomically.

        The files go to a temporary sibling directory, are fsynced, and the directory is
        renamed into place (an existing bundle is replaced whole): a crash leaves either
        the old bundle or the new one, never a mix.

        Parameters
        ----------
        directory : str or Path
            Bundle directory to create or replace.
        extra_files : dict of name to bytes, optional
            More files for the bundle (e.g. ``trajectory.png``).

        Returns
        -------
        Path
        """
        directory = Path(directory)
        doc = self.to_json()
        with output_lock(directory):
            return self._save_locked(directory, doc, extra_files or {})

    def _save_locked(self, directory: Path, doc: dict, extra_files: dict[str, bytes]) -> Path:
        parent, name = directory.resolve().parent, directory.resolve().name
        tmp = made_public(tempfile.mkdtemp(prefix=f".{name}.tmp-", dir=parent))
        try:
            text = json.dumps(doc, indent=1, allow_nan=False) + "\n"
            _write_synced(tmp / JSON_NAME, text.encode("utf-8"))
            with open(tmp / ARRAYS_NAME, "wb") as f:
                np.savez(f, points=np.asarray(self.points, dtype=np.float64))
                f.flush()
                os.fsync(f.fileno())
            for file, data in extra_files.items():
                _check_file_name(file)
                _write_synced(tmp / file, data)
            _fsync_dir(tmp)
            check_replaceable(directory)
            move_into_place(tmp, directory)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> CellModel:
        """Read and validate a bundle.

        Raises
        ------
        FileNotFoundError
            If there is no ``cell_model.json``.
        hrc_cpp.ModelError
            On corrupt JSON, a newer schema_version, or any invalid field (named).
        """
        directory = Path(directory)
        path = directory / JSON_NAME
        if not path.is_file():
            raise FileNotFoundError(f"{directory}: no {JSON_NAME}; is this a cell-model bundle?")
        with open(path, "rb") as f:
            raw = f.read(MAX_JSON_BYTES + 1)
        if len(raw) > MAX_JSON_BYTES:
            raise ModelError(
                f"{path}: larger than {MAX_JSON_BYTES >> 20} MB, not a cell model; re-run hrc fit"
            )
        try:
            text = raw.decode("utf-8")
            _model.validate_cell_model(text)
            doc = json.loads(text)
        except UnicodeDecodeError as e:
            raise ModelError(f"{path}: not UTF-8 text ({e}); re-run hrc fit") from None
        except ModelError as e:
            raise ModelError(f"{path}: {_unprefixed(e)}") from None
        except RecursionError:  # an extra field nested deeper than Python parses
            raise ModelError(
                f"{path}: JSON nested too deeply to be a cell model; re-run hrc fit"
            ) from None
        points = None
        arrays = directory / ARRAYS_NAME
        if arrays.is_file():
            try:
                with np.load(arrays, allow_pickle=False) as z:
                    points = np.array(z["points"], dtype=np.float64)
            except Exception as e:  # noqa: BLE001 - any damage to the archive
                raise ModelError(f"{arrays}: unreadable ({e}); re-run hrc fit") from None
        return cls._from_valid(doc, points)


# ---- output folders ----------------------------------------------------------------

_held: dict[Path, int] = {}  # lock files this process holds, and how often (re-entrant)


def lock_path(directory: str | Path) -> Path:
    """The lock file of an output folder: ``.NAME.lock`` beside it (the folder itself is
    replaced whole, so its lock cannot live inside it)."""
    d = Path(directory).resolve()
    return d.parent / f".{d.name}.lock"


@contextlib.contextmanager
def output_lock(directory: str | Path) -> Iterator[Path]:
    """Hold the lock of an output folder while writing it (``fcntl.flock``).

    On taking the lock, the temporaries an earlier, killed writer left beside the folder
    (``.NAME.tmp-*``, ``.NAME.old-*``, older than this lock) are removed: no other
    writer can own them while the lock is free. Re-entrant within one process.

    Raises
    ------
    hrc_cpp.HrcError
        Another process holds the lock; the message names its pid.
    """
    directory = Path(directory)
    lock = lock_path(directory)
    if lock in _held:
        _held[lock] += 1
        try:
            yield lock
        finally:
            _held[lock] -= 1
        return
    lock.parent.mkdir(parents=True, exist_ok=True)
    fd = _take_lock(lock, directory)
    try:
        since = time.time()
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        name = directory.resolve().name
        for stale in (*lock.parent.glob(f".{name}.tmp-*"), *lock.parent.glob(f".{name}.old-*")):
            if stale.lstat().st_mtime < since:
                if stale.is_dir() and not stale.is_symlink():
                    shutil.rmtree(stale, ignore_errors=True)
                else:
                    stale.unlink(missing_ok=True)
        _held[lock] = 1
        try:
            yield lock
        finally:
            del _held[lock]
            lock.unlink(missing_ok=True)  # while still locked: see _take_lock
    finally:
        os.close(fd)  # releases the flock


def _take_lock(lock: Path, directory: Path) -> int:
    """An fd of ``lock`` holding its exclusive flock. A holder deletes the file before it
    lets go, so a lock taken on a file no longer at ``lock`` is stale: try again."""
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise HrcError(
                f"{directory} is being written by another hrc process (pid {holder}, lock "
                f"{lock}); wait for it to finish or write to another --out"
            ) from None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)


def check_output_dir(final: Path, force: bool, marker: str, what: str) -> None:
    """Raise HrcError unless a ``what`` ("run", "study") may write the folder ``final``:
    missing or empty, or (with ``force``) an earlier one's output, known by its ``marker``
    file (results.csv, tasks.csv)."""
    if final.exists() and not final.is_dir():
        raise HrcError(f"--out {final} is a file; give a folder for the {what}'s output")
    if final.is_dir() and any(final.iterdir()):
        if not force:
            raise HrcError(
                f"--out {final} is not empty (an earlier {what}?); pass --force to replace "
                f"it once this {what} is complete, or choose another --out"
            )
        if not (final / marker).is_file():
            raise HrcError(
                f"--out {final} holds files but no {marker}: it is not an earlier {what}'s "
                "output, so not even --force replaces it; choose another --out"
            )


def made_public(path: str | Path) -> Path:
    """Give a file or folder from ``tempfile`` (created 0600 / 0700) the mode an ordinary
    ``open`` or ``mkdir`` would have (0666 / 0777 less the umask)."""
    path = Path(path)
    mask = os.umask(0o022)
    os.umask(mask)
    os.chmod(path, (0o777 if path.is_dir() else 0o666) & ~mask)
    return path


def check_replaceable(directory: str | Path) -> None:
    """Raise OSError unless ``directory`` is missing, empty, or a cell-model bundle: a
    bundle replaces only a bundle, never a folder of other files."""
    directory = Path(directory)
    if not directory.exists() or (directory / JSON_NAME).is_file():
        return
    if directory.is_dir() and not any(directory.iterdir()):
        return
    raise OSError(
        f"{directory} exists and is not a cell-model bundle; refusing to replace it: "
        "remove it or write the bundle to another --out"
    )


def move_into_place(tmp: str | Path, directory: str | Path) -> Path:
    """Rename the finished folder ``tmp`` to ``directory``, replacing an existing one whole.

    ``tmp`` must be a sibling of ``directory`` (same file system). With renameat2 the swap
    is one atomic step; without it the old folder is moved aside first and put back if the
    rename fails. Either way a crash leaves the old folder or the new one, never a mix.
    """
    tmp, directory = Path(tmp), Path(directory)
    parent, name = directory.resolve().parent, directory.resolve().name
    old = None
    if directory.exists():
        if _exchange(tmp, directory):
            _fsync_dir(parent)  # the new folder is in place, the old one is at tmp
            shutil.rmtree(tmp, ignore_errors=True)
            return directory
        old = Path(tempfile.mkdtemp(prefix=f".{name}.old-", dir=parent))
        os.replace(directory, old / "previous")
    try:
        os.replace(tmp, directory)
    except BaseException:
        if old is not None:
            os.replace(old / "previous", directory)
            shutil.rmtree(old, ignore_errors=True)
        raise
    _fsync_dir(parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return directory


def add_file(directory: str | Path, name: str, data: bytes) -> Path:
    """Add (or replace) one extra file of a saved bundle, atomically (e.g. a picture
    drawn after the bundle was saved)."""
    directory = Path(directory)
    _check_file_name(name)
    with output_lock(directory):
        if not (directory / JSON_NAME).is_file():
            raise FileNotFoundError(f"{directory}: no {JSON_NAME}; save the bundle first")
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.tmp-", dir=directory)
        os.close(fd)
        made_public(tmp)
        try:
            _write_synced(Path(tmp), data)
            os.replace(tmp, directory / name)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _fsync_dir(directory)
    return directory / name


def _check_file_name(name: str) -> None:
    if "/" in name or "\0" in name or name in (JSON_NAME, ARRAYS_NAME, "", ".", ".."):
        raise ValueError(f"bad bundle file name {name!r}: a plain file name is needed")


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two directories (Linux renameat2 RENAME_EXCHANGE).

    Returns False when the system cannot (not Linux, old libc or kernel, or a file system
    without support); raises OSError on any other failure.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_uint,
    ]
    renameat2.restype = ctypes.c_int
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _write_synced(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _num(v: Any) -> Any:
    """Numbers (nested lists or arrays of them) as JSON values; anything else, or a number
    that is not finite, as itself or its repr, for the validator to name."""
    if isinstance(v, (np.ndarray, list, tuple)):
        return [_num(x) for x in v]
    if v is None or isinstance(v, (bool, str)):
        return v
    try:
        f = float(v)
    except (TypeError, ValueError):
        return repr(v)
    return f if math.isfinite(f) else repr(f)


def _hmm_doc(h: dict[str, Any] | None) -> dict[str, Any] | None:
    if h is None:
        return None
    return {k: _num(h[k]) for k in ("startprob", "transmat", "means", "vars") if k in h}


def _validate(doc: Any) -> None:
    """The C++ validator (hrc::model::parse_cell_model) on a document."""
    try:
        text = json.dumps(doc)
    except (TypeError, ValueError) as e:
        raise ModelError(f"cell_model.json: not a JSON document ({e})") from None
    _model.validate_cell_model(text)


def _unprefixed(e: ModelError) -> str:
    return str(e).removeprefix(f"{JSON_NAME}: ")
