"""Fitting a cell model from demonstrations (paper 000 §III.B-C).

Three estimators in scikit-learn style (``__init__`` stores its arguments, ``fit`` returns
``self``, fitted attributes end in ``_``):

- :class:`SktFitter` — wrist trajectories → work points → potential work areas →
  important work areas → a 3D Gaussian mixture whose components are the SKTs;
- :class:`WorkTimeFitter` — work logs → per-SKT work-time class edges (the first edge is
  the human-error threshold) and a Gaussian HMM of log work time per SKT (hmmlearn);

and :func:`fit_cell_model`, which runs both, the C++ access tracker in between, and the
conditional Markov model over the resulting (SKT, work-time class) sequences.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted, validate_data

from hrc_cpp import InputError, ModelError
from hrc_cpp._core import estimation as _est
from hrc_cpp._core import model as _model
from hrc_cpp._core import skt as _skt
from hrc_cpp.bundle.model import DEFAULT_TRACKER, OPTIONAL_TRACKER, CellModel, SktParams
from hrc_cpp.recordings.io import Trajectory

__all__ = [
    "SktFitter",
    "WorkTimeFitter",
    "fit_cell_model",
    "log_seconds",
    "track_trajectory",
    "wrist_speed",
    "Progress",
    "noise_std",
    "as_trajectories",
    "access_score",
    "DEFAULT_FPS",
]

DEFAULT_FPS = 30.0  #: frame rate assumed for an array of positions without times [Hz]
#: "auto" mean-shift bandwidth in noise sds: a work place is resolved when it is this many
#: noise sds from the next (paper 000 §III.B clusters the work points).
BANDWIDTH_PER_NOISE = 10.0
#: "auto" floor of an SKT's sd in noise sds: no SKT thinner than twice the jitter of a
#: still wrist (one sd leaves a later visit's stay half outside: the visits scatter too).
FLOOR_PER_NOISE = 2.0
#: work points within this many bandwidths of a kept area's centre feed its mixture component
AREA_REACH = 2.0
#: smallest noise sd used for the "auto" lengths [m] (noise-free synthetic input).
MIN_NOISE_M = 0.0005


logger = logging.getLogger(__name__)


class Progress:
    """A one-line progress report per stage, logged at INFO (``hrc fit: [2/4] SKTs ...``)."""

    def __init__(self, total: int, enabled: bool = True, prefix: str = "hrc fit") -> None:
        self.total = total
        self.enabled = enabled
        self.prefix = prefix
        self._n = 0
        self._t0 = time.perf_counter()

    def stage(self, what: str) -> None:
        """Report that the next stage starts."""
        self._n += 1
        if self.enabled:
            dt = time.perf_counter() - self._t0
            logger.info(
                "%s: [%d/%d] %s (%.1f s)", self.prefix, self._n, self.total, what, dt,
                extra={"progress": (self._n - 1, self.total)},  # stages done: hrc's bar
            )  # fmt: skip


def wrist_speed(traj: Trajectory, smooth_s: float = 0.2) -> np.ndarray:
    """Wrist speed [m/s] per frame by central differences, smoothed by a moving average.

    Parameters
    ----------
    traj : Trajectory
        At least 2 frames.
    smooth_s : float
        Length of the centred moving-average window [s] (0 = no smoothing).

    Returns
    -------
    ndarray of shape (N,)
    """
    if len(traj) < 2:
        raise InputError(f"{traj.source or 'trajectory'}: need at least 2 frames for a speed")
    if not (math.isfinite(smooth_s) and smooth_s >= 0):
        raise InputError(f"smooth_s must be a non-negative time in s, got {smooth_s!r}")
    # np.gradient: second-order central differences on the (possibly uneven) frame times.
    vel = np.gradient(traj.wrist, traj.t, axis=0)
    speed = np.linalg.norm(vel, axis=1)
    dt = float(np.median(np.diff(traj.t)))
    half = int(round(0.5 * smooth_s / dt))
    if half > 0 and speed.size > 2 * half:
        kernel = np.ones(2 * half + 1) / (2 * half + 1)
        padded = np.pad(speed, half, mode="edge")
        speed = np.convolve(padded, kernel, mode="valid")
    return speed


def _frame_dt(traj: Trajectory) -> np.ndarray:
    """Time each frame stands for [s]: half the gap to each neighbour, gaps capped."""
    d = np.diff(traj.t)
    if d.size == 0:
        return np.zeros(1)
    cap = 3.0 * float(np.median(d))
    d = np.minimum(d, cap)
    w = np.zeros(len(traj))
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    w[0] += 0.5 * d[0]
    w[-1] += 0.5 * d[-1]
    return w


def noise_std(
    trajectories: Sequence[Trajectory], masks: Sequence[np.ndarray] | None = None
) -> float:
    """Robust sd of the position noise of a wrist, per axis, RMS over axes [m].

    The residual of each frame from the line through its two neighbours,
    ``r = x_i - (b x_{i-1} + a x_{i+1})`` with ``a + b = 1`` set by the frame times, removes
    the motion up to constant velocity; for white noise of sd σ it has variance
    ``σ² (1 + a² + b²)`` (1.5 σ² at an even frame rate). σ per axis is the MAD of the
    scaled residuals × 1.4826, so reaches and turns (the outliers) do not inflate it.

    Parameters
    ----------
    trajectories : sequence of Trajectory
        At least 3 frames in all.
    masks : sequence of boolean ndarray, optional
        Per trajectory, the frames to use as the middle frame (e.g. the work points);
        all frames otherwise.

    Returns
    -------
    float
    """
    res = []
    for i, traj in enumerate(trajectories):
        if len(traj) < 3:
            continue
        t, x = traj.t, traj.wrist
        a = (t[1:-1] - t[:-2]) / (t[2:] - t[:-2])  # weight of the next frame
        b = 1.0 - a
        r = x[1:-1] - (b[:, None] * x[:-2] + a[:, None] * x[2:])
        r /= np.sqrt(1.0 + a**2 + b**2)[:, None]
        if masks is not None:
            r = r[np.asarray(masks[i], dtype=bool)[1:-1]]
        res.append(r)
    r = np.concatenate(res) if res else np.zeros((0, 3))
    if r.shape[0] < 3:
        raise InputError("need at least 3 frames to estimate the wrist's noise")
    mad = np.median(np.abs(r - np.median(r, axis=0)), axis=0)
    return float(np.sqrt(np.mean((1.4826 * mad) ** 2)))


class SktFitter(BaseEstimator):
    """Fit Spatial-Knowledge-Tags to wrist trajectories (paper 000 §III.B).

    A scikit-learn estimator: the settings below are stored unchanged by ``__init__``
    (``get_params`` / ``set_params`` / ``sklearn.base.clone`` work), ``fit`` sets the
    attributes ending in ``_``, and :meth:`score` (the work-log score of
    :func:`access_score`) lets ``GridSearchCV`` choose settings on held-out demonstrations.

    0. *Noise*: the wrist's position noise σ while working (:func:`noise_std` over the work
       points). ``"auto"`` lengths are multiples of it, so one set of defaults serves a
       camera with 1.5 mm jitter and a simulated one with 8 mm.
    1. *Work points*: frames whose smoothed wrist speed is at or below the
       ``work_speed_quantile`` of that trajectory's speeds. A quantile rather than a speed in
       m/s because the frame rate and scale of a camera recording are often unknown; it
       adapts to each worker's pace.
    2. *Potential work areas*: mean-shift clustering of the work points
       (``sklearn.cluster.MeanShift``). The wrist's work points pile up around the places
       it works at; mean shift finds those density modes without being told how many there
       are, and its one parameter, the bandwidth, is a physical length (how far apart two
       work places must be to be told apart). DBSCAN would chain neighbouring places into
       one area along the slow approach paths; k-means needs the number of areas.
    3. *Importance*: an area is kept when its total dwell time is at least
       ``min_dwell_fraction`` of all work time and it was visited at least ``min_visits``
       times (separate stays, split by ``visit_gap_s``).
    4. *SKTs*: a 3D Gaussian mixture (``sklearn.mixture.GaussianMixture``, full
       covariances) initialised at the kept areas' centres is fitted to the work points
       within ``AREA_REACH`` bandwidths of a kept centre (not only the bandwidth ball, so
       the area's spread, not the bandwidth, sets the SKT's size). Each component is one
       SKT; its covariance's eigenvalues are floored at ``min_std_m``² so no SKT is thinner
       than the noise (paper 000 §VI.C, failure cause 1), and its access radius is the
       Mahalanobis distance enclosing ``access_probability`` of a 3D Gaussian:
       ``sqrt(chi2.ppf(access_probability, 3))``. Two components whose centres lie inside
       each other's access region would be falsely accessed for one another (paper 000
       §VI.C): they are merged and the mixture refitted.

    Parameters
    ----------
    work_speed_quantile : float, default 0.5
        Frames at or below this quantile of a trajectory's smoothed speed are work points.
    smooth_s : float, default 0.2
        Moving-average window of the speed [s].
    bandwidth_m : float or "auto", default "auto"
        Mean-shift kernel bandwidth [m]; ``"auto"``: ``BANDWIDTH_PER_NOISE`` σ.
    min_dwell_fraction : float, default 0.01
        Smallest share of the total work time an area must have.
    min_visits : int, default 1
        Fewest separate stays an area must have.
    visit_gap_s : float, default 0.5
        Stays in one area separated by more than this are separate visits [s].
    min_std_m : float or "auto", default "auto"
        Floor of each SKT's standard deviation along every axis of its ellipsoid [m];
        ``"auto"``: ``FLOOR_PER_NOISE`` σ.
    access_probability : float, default 0.85
        Probability mass of the SKT's Gaussian inside its access radius.
    exit_speed_quantile : float or None, default None
        Past the paper, whose access is by region alone: when set, the work log's tracker
        ends an access while the wrist's speed (``smooth_s`` trailing window, the C++
        tracker's ``wrist_speeds``) exceeds this quantile of the demonstrations' speeds,
        and starts none then: a wrist that fast is passing through a work area.
    random_state : int, default 0
        Seed of the mixture fit.

    Attributes
    ----------
    exit_speed_mps_ : float
        The tracker's exit speed from ``exit_speed_quantile`` [m/s] (inf: no gate).
    means_ : ndarray (K, 3)
        SKT centres [m].
    covariances_ : ndarray (K, 3, 3)
        SKT covariances [m²], floored.
    weights_ : ndarray (K,)
        Mixture weights.
    access_radius_ : float
        Access radius of every SKT, a Mahalanobis distance [-].
    noise_std_m_ : float
        The estimated noise σ of the work points [m].
    bandwidth_m_, min_std_m_ : float
        The bandwidth and floor used [m] (``"auto"`` resolved).
    at_floor_ : ndarray (K,) of bool
        SKTs whose fitted covariance was below the floor on every axis (the floor, not the
        data, set their size).
    area_centers_ : ndarray (A, 3)
        Centres of all potential work areas found by mean shift [m].
    area_dwell_s_ : ndarray (A,)
        Total dwell time per potential area [s].
    area_visits_ : ndarray (A,)
        Number of visits per potential area.
    kept_areas_ : ndarray (K,)
        Indices of the potential areas kept as SKTs.
    points_ : ndarray (M, 3)
        The work points the mixture was fitted to [m].
    n_work_points_ : int
        Work points before the importance filter.
    n_merged_ : int
        Pairs of mixture components merged because each centre lay inside the other's
        access region.

    Notes
    -----
    *Frame times.* The fit works in seconds (speed smoothing, visit gaps, dwell times), so
    it needs each frame's time. A :class:`~hrc_cpp.recordings.io.Trajectory` carries its
    own, with the gaps where its reader dropped frames (``report``: repeats, dropouts). An
    (N, 3) array has none: pass them as ``t`` (``fit(traj.wrist, t=traj.t)`` is
    ``fit(traj)``), or pass ``fps`` for frames evenly spaced at a known rate. Without either,
    the array is taken as evenly spaced at ``DEFAULT_FPS`` and a warning is logged (logger
    ``hrc_cpp.fitting.fit``): scikit-learn's contract, and its estimator checks, want
    ``fit(X)`` to take a plain array, so it is not refused, but the guess is not silent. No
    frame rate makes the array of a cleaned recording fit as the recording does, because
    a rate cannot say where frames were dropped; only ``t`` can. ``t`` and ``fps`` are for
    an array only: with a Trajectory they are an error, not ignored.

    Examples
    --------
    >>> import numpy as np
    >>> from hrc_cpp.recordings.io import Trajectory
    >>> rng = np.random.default_rng(0)
    >>> centres = np.array([[0.0, 0.0, 0.7], [0.2, 0.0, 0.7]])
    >>> stays = [c + 0.005 * rng.standard_normal((60, 3)) for c in centres for _ in range(3)]
    >>> moves = [np.linspace(centres[0], centres[1], 10)] * 6
    >>> xyz = np.concatenate([p for pair in zip(stays, moves) for p in pair])
    >>> SktFitter().fit(xyz, t=np.arange(len(xyz)) / 30.0).means_.shape
    (2, 3)
    """

    def __init__(
        self,
        work_speed_quantile: float = 0.5,
        smooth_s: float = 0.2,
        bandwidth_m: float | str = "auto",
        min_dwell_fraction: float = 0.01,
        min_visits: int = 1,
        visit_gap_s: float = 0.5,
        min_std_m: float | str = "auto",
        access_probability: float = 0.85,
        exit_speed_quantile: float | None = None,
        random_state: int = 0,
    ) -> None:
        self.work_speed_quantile = work_speed_quantile
        self.smooth_s = smooth_s
        self.bandwidth_m = bandwidth_m
        self.min_dwell_fraction = min_dwell_fraction
        self.min_visits = min_visits
        self.visit_gap_s = visit_gap_s
        self.min_std_m = min_std_m
        self.access_probability = access_probability
        self.exit_speed_quantile = exit_speed_quantile
        self.random_state = random_state

    def _validate(self) -> None:
        def positive(
            name: str, lo: float = 0.0, hi: float = math.inf, closed: bool = False
        ) -> None:
            v = getattr(self, name)
            ok = (
                isinstance(v, (int, float, np.integer, np.floating))
                and not isinstance(v, bool)
                and math.isfinite(v)
                and (lo <= v <= hi if closed else lo < v < hi)
            )
            if not ok:
                rng = f"[{lo}, {hi}]" if closed else f"({lo}, {hi})"
                raise ModelError(f"SktFitter.{name} must be in {rng}, got {v!r}")

        positive("work_speed_quantile", 0.0, 1.0)
        positive("smooth_s", 0.0, math.inf, closed=True)
        if self.bandwidth_m != "auto":
            positive("bandwidth_m")
        positive("min_dwell_fraction", 0.0, 1.0, closed=True)
        positive("min_visits", 1, math.inf, closed=True)
        positive("visit_gap_s")
        if self.min_std_m != "auto":
            # The SKT bounds of the bundle's validator (cpp/model/bundle.h).
            positive("min_std_m", _model.MIN_SKT_SD_M, _model.MAX_SKT_SD_M, closed=True)
        positive("access_probability", 0.0, 1.0)
        if self.exit_speed_quantile is not None:
            positive("exit_speed_quantile", 0.0, 1.0, closed=True)

    def _exit_speed(self, trajectories: Sequence[Trajectory]) -> float:
        # The speed the tracker's gate sees (its own code, bound), at the quantile.
        if self.exit_speed_quantile is None:
            return math.inf
        speeds = np.concatenate(
            [_skt.wrist_speeds(tr.utime, tr.wrist, self.smooth_s) for tr in trajectories]
        )
        v = float(np.nanquantile(speeds, self.exit_speed_quantile))
        return v if v > 0.0 else math.inf

    def tracker_gate(self) -> dict[str, float]:
        """The tracker settings of the fitted exit speed; empty without one."""
        check_is_fitted(self)
        if not math.isfinite(self.exit_speed_mps_):
            return {}
        return {"exit_speed_mps": self.exit_speed_mps_, "speed_window_s": self.smooth_s}

    def work_mask(self, traj: Trajectory) -> np.ndarray:
        """Boolean (N,): the frames of ``traj`` that are work points (step 1)."""
        speed = wrist_speed(traj, self.smooth_s)
        return speed <= np.quantile(speed, self.work_speed_quantile)

    def fit(self, X, y=None, t=None, fps=None) -> SktFitter:
        """Fit the SKTs.

        Parameters
        ----------
        X : Trajectory, sequence of Trajectory, or array-like (N, 3)
            The demonstrations, in one frame of reference; an array is one trajectory of
            wrist positions [m].
        y : ignored
        t : array-like (N,), optional
            Frame times [s] of an array ``X``: a recording's own (``traj.t``), so the fit
            is the trajectory's.
        fps : float, optional
            Frame rate [Hz] of an array ``X`` whose frames are evenly spaced (frame i at
            ``i / fps`` s). Without ``t`` or ``fps``: ``DEFAULT_FPS``, with a warning
            (see Notes).

        Returns
        -------
        self
        """
        # Lazy: scikit-learn and SciPy take seconds to load; `import hrc_cpp` stays fast.
        from scipy.special import gammaincinv
        from sklearn.cluster import MeanShift
        from sklearn.mixture import GaussianMixture

        self._validate()
        trajectories = as_trajectories(X, t, estimator=self, fps=fps)
        pts, dts, ts, traj_id, masks = [], [], [], [], []
        for i, traj in enumerate(trajectories):
            if len(traj) < 10:
                raise InputError(
                    f"{traj.source or f'trajectory {i}'}: {len(traj)} frames is too short to "
                    "find work areas; record at least a few seconds"
                )
            mask = self.work_mask(traj)
            masks.append(mask)
            pts.append(traj.wrist[mask])
            dts.append(_frame_dt(traj)[mask])
            ts.append(traj.t[mask])
            traj_id.append(np.full(int(mask.sum()), i))
        points = np.concatenate(pts)
        dt = np.concatenate(dts)
        tt = np.concatenate(ts)
        tid = np.concatenate(traj_id)
        self.n_work_points_ = int(points.shape[0])
        self.n_features_in_ = 3
        self.exit_speed_mps_ = self._exit_speed(trajectories)

        self.noise_std_m_ = noise_std(trajectories, masks)
        sigma = max(self.noise_std_m_, MIN_NOISE_M)
        self.bandwidth_m_ = float(
            BANDWIDTH_PER_NOISE * sigma if self.bandwidth_m == "auto" else self.bandwidth_m
        )
        self.min_std_m_ = float(
            FLOOR_PER_NOISE * sigma if self.min_std_m == "auto" else self.min_std_m
        )

        # paper 000 §III.B: potential work areas by clustering the worker's moving points.
        ms = MeanShift(
            bandwidth=self.bandwidth_m_, bin_seeding=True, min_bin_freq=3, cluster_all=False
        )
        labels = ms.fit_predict(points)
        centres = ms.cluster_centers_
        n_areas = centres.shape[0]
        dwell = np.array([dt[labels == a].sum() for a in range(n_areas)])
        visits = np.zeros(n_areas, dtype=int)
        for a in range(n_areas):
            for i in range(len(trajectories)):
                sel = (labels == a) & (tid == i)
                if sel.any():
                    visits[a] += 1 + int(np.count_nonzero(np.diff(tt[sel]) > self.visit_gap_s))
        self.area_centers_ = centres
        self.area_dwell_s_ = dwell
        self.area_visits_ = visits

        # paper 000 §III.B: drop the potential work areas of low importance.
        total = float(dwell.sum())
        keep = np.flatnonzero(
            (dwell >= self.min_dwell_fraction * total) & (visits >= self.min_visits)
        )
        if keep.size == 0:
            raise ModelError(
                "SktFitter found no important work area: every area is under "
                f"min_dwell_fraction={self.min_dwell_fraction} of the work time or has fewer "
                f"than min_visits={self.min_visits} visits; lower them or record longer stays"
            )
        self.kept_areas_ = keep
        # The mixture sees the work points near a kept area, not only those inside the
        # bandwidth ball, so the area's spread and not the bandwidth sets the SKT's size.
        d = np.linalg.norm(points[:, None, :] - centres[keep][None, :, :], axis=2)
        near = np.isin(labels, keep) | (d.min(axis=1) <= AREA_REACH * self.bandwidth_m_)
        self.points_ = points[near]
        if self.points_.shape[0] < 2 * keep.size:
            raise ModelError("too few work points in the kept areas to fit a Gaussian mixture")

        # paper 000 §III.B: SKTs from a 3D Gaussian mixture over the kept areas' points.
        self.access_radius_ = float(math.sqrt(2.0 * gammaincinv(1.5, self.access_probability)))
        init = centres[keep]
        self.n_merged_ = 0
        while True:
            gmm = GaussianMixture(
                n_components=int(init.shape[0]),
                covariance_type="full",
                means_init=init,
                reg_covar=1e-6,
                max_iter=200,
                random_state=self.random_state,
            ).fit(self.points_)
            covs = self._floored(gmm.covariances_)
            pair = self._confusable(gmm.means_, covs)
            if pair is None:
                break
            # Two SKTs whose centres lie inside each other's access region cannot be told
            # apart by the access test (paper 000 §VI.C, false access between close SKTs):
            # merge them and refit.
            i, j = pair
            wi, wj = gmm.weights_[i], gmm.weights_[j]
            merged = (wi * gmm.means_[i] + wj * gmm.means_[j]) / (wi + wj)
            init = np.vstack([np.delete(gmm.means_, [i, j], axis=0), merged])
            self.n_merged_ += 1
        self.gmm_ = gmm
        self.means_ = np.array(gmm.means_)
        self.covariances_ = covs
        self.weights_ = np.array(gmm.weights_)
        self.at_floor_ = np.array(
            [np.linalg.eigvalsh(c).max() <= self.min_std_m_**2 for c in gmm.covariances_]
        )
        return self

    def skt_set(self):
        """The fitted SKTs as a C++ ``hrc_cpp._core.skt.SktSet``."""
        check_is_fitted(self)
        return _skt.SktSet(
            [
                _skt.Skt(np.array(m), np.array(c), self.access_radius_)
                for m, c in zip(self.means_, self.covariances_, strict=True)
            ]
        )

    def work_logs(self, X, t=None, tracker: Mapping[str, float] | None = None, fps=None):
        """Work logs of ``X`` (``t``, ``fps`` as in :meth:`fit`) under the fitted SKTs: one
        list of (skt, start_s, end_s) per trajectory (the C++ access tracker,
        ``DEFAULT_TRACKER`` parameters and the fitted exit speed, unless ``tracker`` says
        otherwise)."""
        cfg = {**DEFAULT_TRACKER, **self.tracker_gate(), **(tracker or {})}
        params = _skt.TrackerParams(**{k: float(v) for k, v in cfg.items()})
        skts = self.skt_set()
        return [track_trajectory(skts, params, tr) for tr in as_trajectories(X, t, fps=fps)]

    def predict(self, X, t=None, fps=None) -> np.ndarray:
        """Per frame of ``X`` (one trajectory or several, concatenated; ``t``, ``fps`` as in
        :meth:`fit`): the SKT the work log says is accessed, -1 outside every access
        interval."""
        check_is_fitted(self)
        out = []
        trajs = as_trajectories(X, t, estimator=self, reset=False, fps=fps)
        for traj, log in zip(trajs, self.work_logs(trajs), strict=True):
            lab = np.full(len(traj), -1, dtype=int)
            u = log_seconds(traj)
            for k, s, e in log:
                lab[(u >= s) & (u < e)] = k
            out.append(lab)
        return np.concatenate(out)

    def score(self, X, y=None, t=None, fps=None) -> float:
        """:func:`access_score` of the fitted SKTs on ``X`` (``t``, ``fps`` as in
        :meth:`fit`; higher is better)."""
        check_is_fitted(self)
        return access_score(self, as_trajectories(X, t, estimator=self, reset=False, fps=fps))

    def _floored(self, covariances: np.ndarray) -> np.ndarray:
        """Covariances with eigenvalues floored at min_std_m_² (no SKT too thin)."""
        floor = self.min_std_m_**2
        out = []
        for c in covariances:
            w, v = np.linalg.eigh(0.5 * (c + c.T))
            c = (v * np.maximum(w, floor)) @ v.T
            out.append(0.5 * (c + c.T))
        return np.array(out)

    def _confusable(self, means: np.ndarray, covs: np.ndarray) -> tuple[int, int] | None:
        """The closest pair (i, j) whose centres are inside each other's access region."""
        best, pair = math.inf, None
        inv = [np.linalg.inv(c) for c in covs]
        r = self.access_radius_
        for i in range(len(means)):
            for j in range(i + 1, len(means)):
                d = means[i] - means[j]
                dij = math.sqrt(float(d @ inv[j] @ d))  # centre i seen from SKT j
                dji = math.sqrt(float(d @ inv[i] @ d))
                if dij <= r and dji <= r and max(dij, dji) < best:
                    best, pair = max(dij, dji), (i, j)
        return pair


def _is_trajectories(X) -> bool:
    if isinstance(X, Trajectory):
        return True
    if isinstance(X, (list, tuple)) or (isinstance(X, np.ndarray) and X.dtype == object):
        return len(X) > 0 and all(isinstance(x, Trajectory) for x in X)
    return False


def as_trajectories(
    X, t=None, estimator=None, reset: bool = True, fps: float | None = None
) -> list[Trajectory]:
    """Demonstrations as a list of Trajectory: ``X`` a Trajectory, a sequence of them, or
    an array (N, 3) of wrist positions [m] with frame times ``t`` [s] or an even frame rate
    ``fps`` [Hz] (neither: ``DEFAULT_FPS``, with a warning; see :class:`SktFitter`). An
    array is checked by scikit-learn's ``validate_data`` against ``estimator``
    (``reset``: set its ``n_features_in_``)."""
    if isinstance(X, Trajectory) or _is_trajectories(X):
        if t is not None or fps is not None:
            # Ignoring them would fit on other times than the caller meant.
            given = " and ".join(n for n, v in (("t", t), ("fps", fps)) if v is not None)
            raise InputError(
                f"{given} given with Trajectory input: a Trajectory carries its own frame "
                f"times; pass {given} only with an (N, 3) array of wrist positions"
            )
        return [X] if isinstance(X, Trajectory) else list(X)
    if isinstance(X, (list, tuple)) and not X:
        raise InputError("need at least one demonstration: a Trajectory, a list of them, or (N, 3)")
    if estimator is not None:
        # A fit needs a few seconds of frames; 10 is the fewest the fitter works with.
        xyz = validate_data(
            estimator, X, reset=reset, dtype=np.float64, ensure_min_samples=10 if reset else 1
        )
    else:
        try:
            xyz = np.asarray(X, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise InputError(
                f"X must be a Trajectory, a list of them, or an (N, 3) array of wrist "
                f"positions [m]; got {type(X).__name__} ({e})"
            ) from None
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        n = xyz.shape[1] if xyz.ndim == 2 else "?"
        raise InputError(
            f"X must be an (N, 3) array of wrist positions (x, y, z) [m] or Trajectory "
            f"objects, got shape {xyz.shape}: {n} feature(s)"
        )
    n = xyz.shape[0]
    if t is not None and fps is not None:
        raise InputError(
            "give the frame times t or the frame rate fps of X, not both: t for a "
            "recording's own times (gaps included), fps for evenly spaced frames"
        )
    if t is not None:
        times = np.asarray(t, dtype=np.float64)
        if times.shape != (n,):
            raise InputError(
                f"t must hold one frame time [s] per row of X: shape ({n},), got {times.shape}"
            )
        return [Trajectory(t=times, wrist=xyz)]
    if fps is None:
        # Accepted, as scikit-learn wants of fit(X), but said: a recording's reader drops
        # frames (repeats, dropouts), and evenly spaced times then fit other SKTs.
        logger.warning(
            "SktFitter: X is an array of %d wrist positions without frame times, taken as "
            "evenly spaced at %g fps (DEFAULT_FPS). A recording's frames are not evenly "
            "spaced once its repeats and dropouts are dropped: pass the Trajectory itself, "
            "or its times as t=traj.t; for evenly spaced frames pass fps=RATE",
            n, DEFAULT_FPS,
        )  # fmt: skip
        fps = DEFAULT_FPS
    ok = isinstance(fps, (int, float, np.integer, np.floating)) and not isinstance(fps, bool)
    if not (ok and math.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive frame rate in Hz, got {fps!r}")
    return [Trajectory(t=np.arange(n) / float(fps), wrist=xyz)]


def access_score(estimator, X, y=None) -> float:
    """Work-log score of fitted SKTs on held-out demonstrations ``X`` (a scorer for
    ``GridSearchCV(scoring=access_score)``): the balanced accuracy of "in an access
    interval" as a classifier of dwell frames against transit frames,
    ``(dwell_in + 1 - transit_in) / 2`` averaged over the trajectories, with dwell and
    transit by the wrist-speed quantiles of :mod:`hrc_cpp.fitting.evaluate`."""
    # Lazy: hrc_cpp.fitting.evaluate imports this module.
    from hrc_cpp.fitting.evaluate import dwell_transit_shares

    fitter = estimator[0] if hasattr(estimator, "steps") else estimator
    trajs = as_trajectories(X)
    scores = []
    for traj, log in zip(trajs, fitter.work_logs(trajs), strict=True):
        dwell_in, transit_in = dwell_transit_shares(traj, log)
        scores.append(0.5 * (dwell_in + 1.0 - transit_in))
    return float(np.mean(scores))


def _strictly_ascending(values: Sequence[float]) -> list[float]:
    out: list[float] = []
    for v in values:
        v = float(v)
        if out and v <= out[-1]:
            v = float(np.nextafter(out[-1], math.inf)) if v == out[-1] else out[-1] * 1.0001
        out.append(v)
    return out


#: How far a fitted distribution may sum from 1 and still be one: hmmlearn's normalisation
#: is off by a few ulps, a state never left by a whole 1 (the bundle's validator allows 1e-6).
HMM_SUM_TOLERANCE = 1e-9


def _hmm_defect(
    startprob: np.ndarray, transmat: np.ndarray, means: np.ndarray, variances: np.ndarray
) -> str | None:
    """Why a fitted HMM is not a valid chain over all its states, or None if it is.

    Parameters
    ----------
    startprob : ndarray (S,)
    transmat : ndarray (S, S)
    means, variances : ndarray (S,)
        Per state, of the one feature.

    Returns
    -------
    str or None
    """
    arrays = (startprob, transmat, means, variances)
    if not all(np.all(np.isfinite(a)) for a in arrays) or np.any(variances <= 0.0):
        return "a state with no data (its mean or variance is not a finite number)"
    if np.any(startprob < 0.0) or abs(startprob.sum() - 1.0) > HMM_SUM_TOLERANCE:
        return "a start distribution that does not sum to 1"
    stuck = np.abs(transmat.sum(axis=1) - 1.0) > HMM_SUM_TOLERANCE
    if np.any(transmat < 0.0) or stuck.any():
        return f"{int(stuck.sum())} state(s) no sequence leaves (an all-zero transmat row)"
    reached = startprob > 0.0
    for _ in range(reached.size):
        reached = reached | ((reached.astype(float) @ (transmat > 0.0)) > 0.0)
    if not reached.all():
        return f"{int((~reached).sum())} state(s) no sequence reaches"
    return None


class _ToDebug(logging.Filter):
    """Passes hmmlearn's warnings on to this module's logger at DEBUG, instead of stderr."""

    def filter(self, record: logging.LogRecord) -> bool:
        logger.debug("hmmlearn: %s", record.getMessage())
        return False


@contextlib.contextmanager
def _hmmlearn_warnings_at_debug() -> Iterator[None]:
    log = logging.getLogger("hmmlearn.base")
    f = _ToDebug()
    log.addFilter(f)
    try:
        yield
    finally:
        log.removeFilter(f)


class WorkTimeFitter(BaseEstimator):
    """Fit per-SKT work-time classes and HMMs of log work time (paper 000 §III.C).

    The demonstrations are done without human errors (by a skilled operator's cell, paper
    000 §VI.B step 2), so the threshold is set at ``error_fraction`` of an SKT's median
    work time: a later stay that much shorter than usual did not get the work done. Class
    0 is under the threshold (human error: the task process does not advance); the
    remaining ``num_classes - 1`` classes split the normal work times at their quantiles.

    Each SKT's work times, one sequence per demonstration, are fitted by a Gaussian HMM of
    log work time (paper 000 §III.C; hmmlearn's ``GaussianHMM``). EM can end with a state
    that no sequence leaves — one seen only at the last access of each demonstration, such
    as the long second stay of an SKT visited short-then-long — whose transmat row hmmlearn
    returns as all zeros, which is no Markov chain (the bundle's validator refuses it); or
    with a state that no sequence reaches, which models none of the data. The data say
    nothing about where such a state goes, so rather than smoothing every fit towards
    transitions never seen, that SKT's HMM is refitted with one state fewer until every
    state is left and reached (one state always is: transmat ``[[1]]``). An HMM that needs
    no pruning is hmmlearn's fit unchanged.

    Parameters
    ----------
    num_classes : int, default 3
        Work-time classes C (>= 2), the same for every SKT.
    error_fraction : float, default 0.5
        Threshold = error_fraction × median work time of the SKT.
    n_states : int, default 2
        Hidden states of each SKT's Gaussian HMM, at most (see ``n_states_``).
    min_accesses : int, default 6
        Fewest accesses of an SKT to fit its HMM (otherwise ``None``); never fewer than
        the HMM's free parameters + 1.
    n_iter : int, default 100
        EM iterations of the HMM fit.
    random_state : int, default 0
        Seed of the HMM fits.

    Attributes
    ----------
    edges_ : list of list of float
        Per SKT, ascending class edges [s]; ``edges_[k][0]`` is the human-error threshold.
    thresholds_ : ndarray (K,)
        The human-error thresholds [s].
    hmms_ : list of dict or None
        Per SKT ``{"startprob", "transmat", "means", "vars"}`` of log work time [log s], or
        None.
    n_states_ : ndarray (K,) of int
        Per SKT, the states its HMM kept: ``n_states``, fewer when the data have fewer
        distinct work times or a state had to be pruned (above), 0 without an HMM.
    durations_ : list of ndarray
        The work times seen per SKT [s].
    """

    def __init__(
        self,
        num_classes: int = 3,
        error_fraction: float = 0.5,
        n_states: int = 2,
        min_accesses: int = 6,
        n_iter: int = 100,
        random_state: int = 0,
    ) -> None:
        self.num_classes = num_classes
        self.error_fraction = error_fraction
        self.n_states = n_states
        self.min_accesses = min_accesses
        self.n_iter = n_iter
        self.random_state = random_state

    def fit(
        self,
        X: Sequence[Sequence[tuple[int, float]]],
        y=None,
        num_skts: int | None = None,
    ) -> WorkTimeFitter:
        """Fit from work logs.

        Parameters
        ----------
        X : sequence of sequences of (skt, duration_s)
            One work log per demonstration, accesses in time order; an array (N, 2) of
            (skt, duration_s) rows is one work log.
        y : ignored
        num_skts : int, optional
            K, the number of SKTs (default: one more than the largest SKT in ``X``).

        Returns
        -------
        self
        """
        work_logs = _as_work_logs(X, self)
        self.n_features_in_ = 2
        if num_skts is None:
            num_skts = 1 + max((int(k) for log in work_logs for k, _ in log), default=-1)
        if not (isinstance(self.num_classes, int) and self.num_classes >= 2):
            raise ModelError(
                f"WorkTimeFitter.num_classes must be an int >= 2, got {self.num_classes!r}"
            )
        if not (0.0 < self.error_fraction < 1.0):
            raise ModelError(
                f"WorkTimeFitter.error_fraction must be in (0, 1), got {self.error_fraction!r}"
            )
        if not (isinstance(self.n_states, int) and self.n_states >= 1):
            raise ModelError(f"WorkTimeFitter.n_states must be an int >= 1, got {self.n_states!r}")
        if num_skts < 1:
            raise ModelError(f"num_skts must be >= 1, got {num_skts}")
        self.n_skts_ = int(num_skts)
        per_skt: list[list[list[float]]] = [[] for _ in range(num_skts)]
        for log in work_logs:
            seqs: list[list[float]] = [[] for _ in range(num_skts)]
            for skt, dur in log:
                skt, dur = int(skt), float(dur)
                if not (0 <= skt < num_skts):
                    raise InputError(f"work log names SKT {skt}, the model has {num_skts}")
                if not (math.isfinite(dur) and dur > 0):
                    raise InputError(f"work time must be a positive number of seconds, got {dur!r}")
                seqs[skt].append(float(dur))
            for k in range(num_skts):
                if seqs[k]:
                    per_skt[k].append(seqs[k])
        pooled = np.array([d for k in per_skt for s in k for d in s])
        if pooled.size == 0:
            raise ModelError(
                "no SKT was accessed in the demonstrations, so no work time can be fitted; "
                "check the SKTs (too small?) and the tracker parameters"
            )
        self.durations_ = [np.array([d for s in seqs for d in s]) for seqs in per_skt]
        self.edges_: list[list[float]] = []
        self.hmms_: list[dict[str, Any] | None] = []
        self.n_states_ = np.zeros(num_skts, dtype=int)
        levels = np.arange(1, self.num_classes - 1) / (self.num_classes - 1)
        for k in range(num_skts):
            d = self.durations_[k] if self.durations_[k].size else pooled
            # paper 000 §III.C: threshold on the work time for human-error recognition.
            threshold = self.error_fraction * float(np.median(d))
            normal = d[d >= threshold]
            rest = np.quantile(normal, levels).tolist() if levels.size else []
            self.edges_.append(_strictly_ascending([threshold, *rest]))
            # paper 000 §III.C: HMM of the work time at each SKT.
            # An HMM with S states of one feature has (S - 1) + S (S - 1) + 2 S free
            # parameters; fit only with more observations than that.
            n_free = (self.n_states - 1) + self.n_states * (self.n_states - 1) + 2 * self.n_states
            if self.durations_[k].size < max(self.min_accesses, n_free + 1):
                self.hmms_.append(None)
                continue
            hmm, kept = self._fit_hmm(per_skt[k], k)
            self.hmms_.append(hmm)
            self.n_states_[k] = kept
        self.thresholds_ = np.array([e[0] for e in self.edges_])
        return self

    def _fit_hmm(self, seqs: list[list[float]], skt: int) -> tuple[dict[str, Any] | None, int]:
        """The HMM of log work time of one SKT's sequences (paper 000 §III.C), pruned to
        the most states, at most ``n_states``, that make a valid chain; and its states
        (0: none)."""
        # Lazy: hmmlearn loads scikit-learn (seconds); `import hrc_cpp` stays fast.
        from hmmlearn.hmm import GaussianHMM

        x = np.log(np.concatenate([np.asarray(s) for s in seqs]))[:, None]
        lengths = [len(s) for s in seqs]
        for n_states in range(min(self.n_states, int(np.unique(x).size)), 0, -1):
            hmm = GaussianHMM(
                n_components=n_states,
                covariance_type="diag",
                n_iter=self.n_iter,
                min_covar=1e-3,
                random_state=self.random_state,
            )
            # A state that is given no data gets 0 / 0 for its mean in hmmlearn's M-step:
            # judged by _hmm_defect below, not a warning; so are hmmlearn's own warnings of
            # a zero transmat row and of a log-likelihood that fell by more than √eps
            # (EM's rounding at the covariance floor), kept at DEBUG here.
            with np.errstate(divide="ignore", invalid="ignore"), _hmmlearn_warnings_at_debug():
                hmm.fit(x, lengths=lengths)
            start, trans = hmm.startprob_, hmm.transmat_
            if n_states == 1:
                # Without a transition (one access per demonstration) hmmlearn's 1 x 1
                # transmat stays [[0]]; one state's only chain is [[1]].
                start, trans = np.ones(1), np.ones((1, 1))
            # hmmlearn 0.3.3 leaves a row of a state no sequence leaves at zero: utils.normalize
            # divides a zero sum by 1, and BaseHMM._do_mstep keeps a zero entry zero in every
            # later iteration (BaseHMM.fit only logs "Some rows of transmat_ have zero sum").
            why = _hmm_defect(start, trans, hmm.means_[:, 0], hmm.covars_[:, 0, 0])
            if why is None:
                order = np.argsort(hmm.means_[:, 0])
                return {
                    "startprob": [float(v) for v in start[order]],
                    "transmat": [[float(v) for v in row[order]] for row in trans[order]],
                    "means": [float(v) for v in hmm.means_[order, 0]],
                    "vars": [float(v) for v in hmm.covars_[order, 0, 0]],
                }, n_states
            logger.debug(
                "SKT %d: the %d-state work-time HMM has %s; refitting with %d",
                skt, n_states, why, n_states - 1,
            )  # fmt: skip
        return None, 0


def _as_work_logs(X, estimator=None) -> list[list[tuple[int, float]]]:
    """Work logs as lists of (skt, duration_s): ``X`` a sequence of them, or one array
    (N, 2) of rows (skt, duration_s) (checked by scikit-learn's ``validate_data`` against
    ``estimator``)."""
    if isinstance(X, np.ndarray) and X.dtype != object or hasattr(X, "tocsr"):
        if estimator is not None:
            X = validate_data(estimator, X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != 2:
            n = X.shape[1] if X.ndim == 2 else "?"
            raise InputError(
                f"a work log array must have shape (N, 2) of (skt, duration_s), got "
                f"{X.shape}: {n} feature(s)"
            )
        if not np.all(np.isfinite(X)) or np.any(X[:, 0] != np.round(X[:, 0])):
            raise InputError("a work log array needs whole SKT indices and finite durations")
        return [[(int(k), float(d)) for k, d in X]]
    try:
        return [[(int(k), float(d)) for k, d in log] for log in X]
    except (TypeError, ValueError) as e:
        raise InputError(
            f"work logs must be sequences of (skt, duration_s) pairs, got {type(X).__name__} ({e})"
        ) from None


def log_seconds(traj: Trajectory) -> np.ndarray:
    """Frame times [s] as the work log of :func:`track_trajectory` states them (its utimes ×
    1e-6), so a frame at an access's exit sample is outside it, as the tracker says."""
    return traj.utime * 1e-6


def track_trajectory(
    skt_set: _skt.SktSet, tracker_params: _skt.TrackerParams, traj: Trajectory
) -> list[tuple[int, float, float]]:
    """Run the C++ access tracker over a trajectory.

    Returns
    -------
    list of (skt, start_s, end_s)
        The work log (paper 000 §III.B), start and end in the trajectory's time [s].
    """
    out = _skt.track(skt_set, tracker_params, traj.utime, traj.wrist)
    return [
        (int(k), int(s) * 1e-6, int(e) * 1e-6)
        for k, s, e in zip(out["skt"], out["start_utime"], out["end_utime"], strict=True)
    ]


def fit_cell_model(
    trajectories: Sequence[Trajectory],
    *,
    skt_fitter: SktFitter | None = None,
    work_time_fitter: WorkTimeFitter | None = None,
    tracker: Mapping[str, float] | None = None,
    smoothing: float = 1.0,
    station_layout: Mapping[str, Sequence[float]] | None = None,
    fps: float | None = None,
    progress: bool = True,
) -> CellModel:
    """Fit a whole cell model from demonstrations (paper 000 §III.B-C).

    Parameters
    ----------
    trajectories : sequence of Trajectory
        Demonstrations, one task each, in one frame.
    skt_fitter, work_time_fitter : optional
        Configured fitters (defaults otherwise).
    tracker : mapping, optional
        Access tracker parameters ``hysteresis``, ``min_dwell_s``, ``max_gap_s``.
    smoothing : float
        Additive smoothing of the conditional Markov counts.
    station_layout : mapping of station name to (x, y, z) [m], optional
        When given, each SKT is labelled with the nearest station.
    fps : float, optional
        Recorded in the bundle's source metadata.
    progress : bool
        Log a progress line per stage (logger ``hrc_cpp.fitting.fit``, INFO).

    Returns
    -------
    hrc_cpp.bundle.model.CellModel
    """
    trajectories = list(trajectories)
    if not trajectories:
        raise InputError("fit_cell_model needs at least one trajectory")
    prog = Progress(4, enabled=progress)
    prog.stage(f"work areas and SKTs from {len(trajectories)} trajectories")
    sf = (skt_fitter if skt_fitter is not None else SktFitter()).fit(trajectories)
    k_skts = sf.means_.shape[0]
    if k_skts < 2:
        raise ModelError(
            f"found {k_skts} work area; the task-process model needs at least 2. Record "
            "demonstrations that visit several work places, or lower "
            "SktFitter.bandwidth_m / min_dwell_fraction"
        )
    stations: list[str | None] = [None] * k_skts
    if station_layout:
        names = list(station_layout)
        pos = np.array([np.asarray(station_layout[n], dtype=float) for n in names])
        if pos.shape != (len(names), 3) or not np.all(np.isfinite(pos)):
            raise InputError("station_layout must map station names to finite (x, y, z) in m")
        for k in range(k_skts):
            stations[k] = names[int(np.argmin(np.linalg.norm(pos - sf.means_[k], axis=1)))]
    skts = [
        SktParams(
            mean=sf.means_[k].copy(),
            covariance=sf.covariances_[k].copy(),
            access_radius=sf.access_radius_,
            station=stations[k],
            weight=float(sf.weights_[k]),
        )
        for k in range(k_skts)
    ]
    tracker_cfg = {k: v for k, v in DEFAULT_TRACKER.items() if k not in OPTIONAL_TRACKER}
    tracker_cfg.update(sf.tracker_gate())
    if tracker:
        tracker_cfg.update({k: float(v) for k, v in tracker.items()})
    partial = CellModel(
        skts=skts,
        tracker=tracker_cfg,
        work_time_edges=[[1.0, 2.0]] * k_skts,
        work_time_hmm=[None] * k_skts,
        markov_counts=np.zeros((k_skts + 1, k_skts, 3, k_skts)),
        markov_smoothing=smoothing,
    )
    prog.stage(f"work logs of {k_skts} SKTs (C++ access tracker)")
    skt_set, params = partial.skt_set(), partial.tracker_params()
    logs = [track_trajectory(skt_set, params, tr) for tr in trajectories]

    prog.stage("work-time thresholds and HMMs")
    wf = (work_time_fitter if work_time_fitter is not None else WorkTimeFitter()).fit(
        [[(k, e - s) for k, s, e in log] for log in logs], num_skts=k_skts
    )
    num_classes = len(wf.edges_[0]) + 1

    prog.stage("conditional Markov task-process model")
    classes = _est.WorkTimeClasses(wf.edges_)
    seqs = [[(k, int(classes.classify(k, e - s))) for k, s, e in log] for log in logs]
    markov = _est.ConditionalMarkov(k_skts, num_classes, smoothing)
    markov.fit(seqs)
    report = [tr.report for tr in trajectories]
    return CellModel(
        skts=skts,
        tracker=tracker_cfg,
        work_time_edges=wf.edges_,
        work_time_hmm=wf.hmms_,
        markov_counts=np.array(markov.counts, dtype=np.float64),
        markov_smoothing=smoothing,
        source={
            "inputs": [tr.source for tr in trajectories],
            "fps": fps,
            "frames_used": int(sum(r.frames_used for r in report)),
            "frames_skipped": int(sum(r.frames_skipped for r in report)),
            "accesses": [
                int(sum(1 for log in logs for a in log if a[0] == k)) for k in range(k_skts)
            ],
        },
        points=sf.points_,
    )
