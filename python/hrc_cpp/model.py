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
from hrc_cpp._core import skt as _skt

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

#: Version of cell_model.json this code writes and the newest it reads.
SCHEMA_VERSION = 1
#: Access-tracker defaults (hrc::skt::TrackerParams).
DEFAULT_TRACKER: dict[str, float] = {"hysteresis": 0.15, "min_dwell_s": 0.2, "max_gap_s": 0.5}
JSON_NAME = "cell_model.json"
ARRAYS_NAME = "arrays.npz"
#: Largest cell_model.json read [bytes] (a 20-SKT bundle is ~1 MB).
MAX_JSON_BYTES = 64 << 20

# Plausibility bounds of a cell in a room: a bundle outside them is damaged or not in
# metres and seconds, whatever its types say.
#: Range of an SKT covariance's eigenvalues [m^2]: sd 0.1 mm to 1 m.
COV_EIGENVALUES_M2 = (1e-8, 1.0)
#: Largest distance of an SKT centre from the origin [m].
MAX_POSITION_M = 100.0
#: Largest access radius (a Mahalanobis distance; 99.99 % of a 3D Gaussian is 4.4) [-].
MAX_ACCESS_RADIUS = 10.0
#: Largest tracker hysteresis (outer radius = radius * (1 + hysteresis)) [-].
MAX_HYSTERESIS = 1.0
#: Largest tracker min_dwell_s and max_gap_s [s].
MAX_TRACKER_S = 60.0
#: Largest work-time class edge [s] (a day).
MAX_WORK_TIME_S = 86400.0
STATIONS = ("WS1", "WS2", "WS3", "WS4", "Storage")


@dataclass
class SktParams:
    """One Spatial-Knowledge-Tag as stored in the bundle (paper 000 §III.B)."""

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
        Access tracker parameters ``hysteresis`` [-], ``min_dwell_s`` [s], ``max_gap_s`` [s].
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

    def skt_set(self) -> _skt.SktSet:
        """The SKTs as a C++ ``hrc_cpp._core.skt.SktSet``."""
        return _skt.SktSet(
            [
                _skt.Skt(
                    np.asarray(s.mean, dtype=np.float64),
                    np.asarray(s.covariance, dtype=np.float64),
                    float(s.access_radius),
                )
                for s in self.skts
            ]
        )

    def tracker_params(self) -> _skt.TrackerParams:
        """The tracker parameters as a C++ ``hrc_cpp._core.skt.TrackerParams``."""
        return _skt.TrackerParams(
            hysteresis=float(self.tracker["hysteresis"]),
            min_dwell_s=float(self.tracker["min_dwell_s"]),
            max_gap_s=float(self.tracker["max_gap_s"]),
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
        self.validate()
        return {
            "schema_version": SCHEMA_VERSION,
            "hrc_version": self.hrc_version,
            "source": dict(self.source),
            "skts": [
                {
                    "mean": [float(v) for v in s.mean],
                    "covariance": [[float(v) for v in row] for row in np.asarray(s.covariance)],
                    "access_radius": float(s.access_radius),
                    "station": s.station,
                    "weight": float(s.weight),
                }
                for s in self.skts
            ],
            "tracker": {k: float(self.tracker[k]) for k in DEFAULT_TRACKER},
            "work_time": {
                "edges": [[float(v) for v in e] for e in self.work_time_edges],
                "hmm": [_hmm_to_json(h) for h in self.work_time_hmm],
            },
            "markov": {
                "num_classes": self.num_classes,
                "smoothing": float(self.markov_smoothing),
                "counts": np.asarray(self.markov_counts, dtype=np.float64).tolist(),
            },
        }

    @classmethod
    def from_json(cls, doc: Any, points: np.ndarray | None = None) -> CellModel:
        """Build and validate a model from a ``cell_model.json`` document.

        Raises
        ------
        hrc_cpp.ModelError
            Naming the field that is missing, of the wrong type or shape, or out of range,
            or when ``schema_version`` is newer than :data:`SCHEMA_VERSION`.
        """
        doc = _obj(doc, "cell_model.json")
        version = _get(doc, "schema_version", "")
        if not isinstance(version, int) or isinstance(version, bool) or version < 1:
            raise ModelError(f"schema_version must be a positive integer, got {version!r}")
        if version > SCHEMA_VERSION:
            raise ModelError(
                f"schema_version {version} is newer than this hrc reads ({SCHEMA_VERSION}); "
                "upgrade hrc to load this bundle"
            )
        hrc_version = _get(doc, "hrc_version", "")
        if not isinstance(hrc_version, str):
            raise ModelError(f"hrc_version must be a string, got {hrc_version!r}")
        source = _obj(_get(doc, "source", ""), "source")
        skts_doc = _get(doc, "skts", "")
        if not isinstance(skts_doc, list) or not skts_doc:
            raise ModelError("skts must be a non-empty list of SKTs")
        skts = []
        for k, s in enumerate(skts_doc):
            where = f"skts[{k}]"
            s = _obj(s, where)
            station = _get(s, "station", where)
            if station is not None and station not in STATIONS:
                raise ModelError(
                    f"{where}.station must be one of {STATIONS} or null, got {station!r}"
                )
            skts.append(
                SktParams(
                    mean=_array(_get(s, "mean", where), (3,), f"{where}.mean"),
                    covariance=_array(_get(s, "covariance", where), (3, 3), f"{where}.covariance"),
                    access_radius=_number(
                        _get(s, "access_radius", where), f"{where}.access_radius"
                    ),
                    station=station,
                    weight=_number(_get(s, "weight", where), f"{where}.weight"),
                )
            )
        tracker_doc = _obj(_get(doc, "tracker", ""), "tracker")
        tracker = {
            k: _number(_get(tracker_doc, k, "tracker"), f"tracker.{k}") for k in DEFAULT_TRACKER
        }
        wt = _obj(_get(doc, "work_time", ""), "work_time")
        edges_doc = _get(wt, "edges", "work_time")
        if not isinstance(edges_doc, list):
            raise ModelError("work_time.edges must be a list (one list of edges per SKT)")
        edges = []
        for k, e in enumerate(edges_doc):
            if not isinstance(e, list):
                raise ModelError(f"work_time.edges[{k}] must be a list of numbers")
            edges.append([_number(v, f"work_time.edges[{k}][{j}]") for j, v in enumerate(e)])
        hmm_doc = _get(wt, "hmm", "work_time")
        if not isinstance(hmm_doc, list):
            raise ModelError("work_time.hmm must be a list (one HMM or null per SKT)")
        hmms = [_hmm_from_json(h, f"work_time.hmm[{k}]") for k, h in enumerate(hmm_doc)]
        mk = _obj(_get(doc, "markov", ""), "markov")
        num_classes = _get(mk, "num_classes", "markov")
        if not isinstance(num_classes, int) or isinstance(num_classes, bool):
            raise ModelError(f"markov.num_classes must be an integer, got {num_classes!r}")
        counts = _array(_get(mk, "counts", "markov"), None, "markov.counts")
        model = cls(
            skts=skts,
            tracker=tracker,
            work_time_edges=edges,
            work_time_hmm=hmms,
            markov_counts=counts,
            markov_smoothing=_number(_get(mk, "smoothing", "markov"), "markov.smoothing"),
            source=source,
            points=np.zeros((0, 3)) if points is None else points,
            hrc_version=hrc_version,
        )
        if num_classes != model.num_classes:
            raise ModelError(
                f"markov.num_classes is {num_classes} but work_time.edges give "
                f"{model.num_classes} classes (edges per SKT + 1)"
            )
        model.validate()
        return model

    def validate(self) -> None:
        """Check shapes and ranges; raise :class:`hrc_cpp.ModelError` naming the field."""
        k = len(self.skts)
        if k == 0:
            raise ModelError("skts must hold at least one SKT")
        if not isinstance(self.hrc_version, str) or not self.hrc_version:
            raise ModelError(f"hrc_version must be a non-empty string, got {self.hrc_version!r}")
        lo, hi = COV_EIGENVALUES_M2
        for i, s in enumerate(self.skts):
            mean = np.asarray(s.mean, dtype=float)
            cov = np.asarray(s.covariance, dtype=float)
            if mean.shape != (3,) or not np.all(np.isfinite(mean)):
                raise ModelError(f"skts[{i}].mean must be 3 finite numbers [m], got {s.mean!r}")
            if np.linalg.norm(mean) > MAX_POSITION_M:
                raise ModelError(
                    f"skts[{i}].mean is {np.linalg.norm(mean):.4g} m from the origin, more than "
                    f"{MAX_POSITION_M:g} m: the bundle is not in metres; refit it with hrc fit"
                )
            if cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
                raise ModelError(f"skts[{i}].covariance must be a finite 3x3 matrix [m^2]")
            if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-15):
                raise ModelError(f"skts[{i}].covariance must be symmetric")
            eig = np.linalg.eigvalsh(cov)
            if eig.min() <= 0:
                raise ModelError(f"skts[{i}].covariance must be positive definite")
            if not (lo <= eig.min() and eig.max() <= hi):
                raise ModelError(
                    f"skts[{i}].covariance has eigenvalues {eig.min():.3g}..{eig.max():.3g} m^2, "
                    f"outside [{lo:g}, {hi:g}] m^2 (an SKT's sd from 0.1 mm to 1 m); refit "
                    "it with hrc fit (recordings in millimetres need --units mm)"
                )
            if not (math.isfinite(s.access_radius) and 0 < s.access_radius <= MAX_ACCESS_RADIUS):
                raise ModelError(
                    f"skts[{i}].access_radius must be in (0, {MAX_ACCESS_RADIUS:g}], "
                    f"got {s.access_radius!r}"
                )
            if not (math.isfinite(s.weight) and 0 <= s.weight <= 1):
                raise ModelError(f"skts[{i}].weight must be in [0, 1], got {s.weight!r}")
        for name in DEFAULT_TRACKER:
            if name not in self.tracker:
                raise ModelError(f"tracker.{name} is missing")
        t = self.tracker
        for name, low, high, closed in (
            ("hysteresis", 0.0, MAX_HYSTERESIS, True),
            ("min_dwell_s", 0.0, MAX_TRACKER_S, True),
            ("max_gap_s", 0.0, MAX_TRACKER_S, False),
        ):
            v = t[name]
            ok = isinstance(v, (int, float)) and math.isfinite(v) and v <= high
            ok = ok and (v >= low if closed else v > low)
            if not ok:
                rng = f"[{low:g}, {high:g}]" if closed else f"({low:g}, {high:g}]"
                raise ModelError(f"tracker.{name} must be in {rng}, got {v!r}")
        if len(self.work_time_edges) != k:
            raise ModelError(
                f"work_time.edges has {len(self.work_time_edges)} entries, one per SKT ({k}) needed"
            )
        n_edges = len(self.work_time_edges[0])
        for i, e in enumerate(self.work_time_edges):
            if len(e) != n_edges or n_edges < 1:
                raise ModelError(
                    f"work_time.edges[{i}] has {len(e)} edges; every SKT needs the same "
                    f"number (>= 1, here {n_edges})"
                )
            if not all(math.isfinite(v) and 0 < v <= MAX_WORK_TIME_S for v in e):
                raise ModelError(
                    f"work_time.edges[{i}] must be seconds in (0, {MAX_WORK_TIME_S:g}], got {e!r}"
                )
            if any(b <= a for a, b in zip(e, e[1:], strict=False)):
                raise ModelError(f"work_time.edges[{i}] must be strictly ascending, got {e!r}")
        if len(self.work_time_hmm) != k:
            raise ModelError(
                f"work_time.hmm has {len(self.work_time_hmm)} entries, one per SKT ({k}) needed"
            )
        for i, h in enumerate(self.work_time_hmm):
            if h is not None:
                _check_hmm(h, f"work_time.hmm[{i}]")
        c = n_edges + 1
        counts = np.asarray(self.markov_counts)
        if counts.shape != (k + 1, k, c, k):
            raise ModelError(
                f"markov.counts must have shape (K+1, K, C, K) = {(k + 1, k, c, k)}, "
                f"got {counts.shape}"
            )
        if not np.all(np.isfinite(counts)) or np.any(counts < 0):
            raise ModelError("markov.counts must be finite and non-negative")
        for j in range(k):
            if np.any(counts[:, j, :, j] != 0):
                raise ModelError(
                    f"markov.counts[:, {j}, :, {j}] must be 0: the model has no "
                    "self-transitions (an SKT's next SKT is another one)"
                )
        if not (math.isfinite(self.markov_smoothing) and self.markov_smoothing >= 0):
            raise ModelError(f"markov.smoothing must be >= 0, got {self.markov_smoothing!r}")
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
            doc = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise ModelError(f"{path}: corrupt JSON ({e}); re-run hrc fit") from None
        except RecursionError:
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
        try:
            return cls.from_json(doc, points=points)
        except ModelError as e:
            fix = "" if "hrc fit" in str(e) else "; re-run hrc fit"
            raise ModelError(f"{path}: {e}{fix}") from None
        except RecursionError:
            raise ModelError(f"{path}: a field is nested too deeply; re-run hrc fit") from None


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


def _reject_constant(name: str) -> float:
    raise ModelError(f"{name} is not allowed in a cell model (numbers must be finite)")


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


def _obj(v: Any, where: str) -> dict:
    if not isinstance(v, dict):
        raise ModelError(f"{where} must be a JSON object, got {type(v).__name__}")
    return v


def _get(d: dict, key: str, where: str) -> Any:
    if key not in d:
        name = f"{where}.{key}" if where else key
        raise ModelError(f"{name} is missing")
    return d[key]


def _number(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ModelError(f"{where} must be a finite number, got {v!r}")
    return float(v)


def _array(v: Any, shape: tuple[int, ...] | None, where: str) -> np.ndarray:
    try:
        a = np.array(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise ModelError(f"{where} must be a (nested) list of numbers") from None
    if a.dtype == object or (shape is not None and a.shape != shape):
        raise ModelError(f"{where} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{where} must be finite")
    return a


def _hmm_to_json(h: dict[str, Any] | None) -> dict[str, Any] | None:
    if h is None:
        return None
    return {
        "startprob": [float(v) for v in h["startprob"]],
        "transmat": [[float(v) for v in row] for row in h["transmat"]],
        "means": [float(v) for v in h["means"]],
        "vars": [float(v) for v in h["vars"]],
    }


def _hmm_from_json(h: Any, where: str) -> dict[str, Any] | None:
    if h is None:
        return None
    h = _obj(h, where)
    out: dict[str, Any] = {}
    for key in ("startprob", "means", "vars"):
        a = _array(_get(h, key, where), None, f"{where}.{key}")
        if a.ndim != 1:
            raise ModelError(f"{where}.{key} must be a list of numbers")
        out[key] = [float(v) for v in a]
    t = _array(_get(h, "transmat", where), None, f"{where}.transmat")
    out["transmat"] = [[float(v) for v in row] for row in np.atleast_2d(t)]
    _check_hmm(out, where)
    return out


def _check_hmm(h: dict[str, Any], where: str) -> None:
    for key in ("startprob", "transmat", "means", "vars"):
        if key not in h:
            raise ModelError(f"{where}.{key} is missing")
    s = np.asarray(h["startprob"], dtype=float)
    n = s.size
    if n < 1 or s.ndim != 1:
        raise ModelError(f"{where}.startprob must be a non-empty list")
    t = np.asarray(h["transmat"], dtype=float)
    if t.shape != (n, n):
        raise ModelError(f"{where}.transmat must be {n}x{n}, got shape {t.shape}")
    for key in ("means", "vars"):
        if np.asarray(h[key], dtype=float).shape != (n,):
            raise ModelError(f"{where}.{key} must have {n} entries")
    if np.any(s < 0) or abs(s.sum() - 1) > 1e-6:
        raise ModelError(f"{where}.startprob must be probabilities summing to 1")
    if np.any(t < 0) or np.any(np.abs(t.sum(axis=1) - 1) > 1e-6):
        raise ModelError(f"{where}.transmat rows must be probabilities summing to 1")
    if not np.all(np.isfinite(h["means"])):
        raise ModelError(f"{where}.means must be finite")
    v = np.asarray(h["vars"], dtype=float)
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ModelError(f"{where}.vars must be positive")
