"""Registering a recording to a cell model's frame when the camera moved (paper 000 §VI.C).

The paper's first failure cause is work done away from where the SKTs were generated; a
camera or table moved between the demonstration and the work is that cause for every
SKT at once. The recording's own work areas (the means of an :class:`~hrc_cpp.fitting.fit.SktFitter`
fitted to it) are matched to the model's SKT means and the rigid transform between them
(rotation and translation, no scale: the camera measures metres) is estimated by the
Kabsch / Umeyama SVD; the correspondence is searched over every assignment of the
``MAX_AREAS`` heaviest areas of each side. The transform is refused when its RMS residual
exceeds a threshold: the work areas then do not form the model's layout.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hrc_cpp import InputError, ModelError
from hrc_cpp.recordings.io import Trajectory

if TYPE_CHECKING:
    from hrc_cpp._core import skt as _skt
    from hrc_cpp.bundle.model import CellModel

__all__ = [
    "MAX_AREAS",
    "MAX_RESIDUAL_M",
    "Registration",
    "kabsch",
    "match_areas",
    "register_trajectory",
]

#: Areas of each side taken into the exhaustive correspondence search (6! = 720 assignments).
MAX_AREAS = 6
#: Least dwell share of an area taken into the correspondence search: the brief stops a
#: wrist makes on the way are not the layout (Human2's 4-6 % areas misled the rotation).
MIN_AREA_WEIGHT = 0.1
#: Default largest RMS residual of an accepted registration [m].
MAX_RESIDUAL_M = 0.03
#: Weight of "no rotation" in the fit [m²]: (1 cm)², so a rotation must be borne out by
#: areas spread over more than about a centimetre across its axis.
PRIOR_M2 = 1e-4


@dataclass
class Registration:
    """A rigid transform ``x_model = rotation @ x_recording + translation``.

    Attributes
    ----------
    rotation : ndarray (3, 3)
        Proper rotation (det +1).
    translation : ndarray (3,)
        [m].
    residual_m : float
        RMS distance of the matched areas after the transform [m].
    pairs : list of (int, int)
        (recording area, model SKT) matched.
    """

    rotation: np.ndarray
    translation: np.ndarray
    residual_m: float
    pairs: list[tuple[int, int]]

    def apply(self, xyz: np.ndarray) -> np.ndarray:
        """Points (N, 3) of the recording's frame in the model's frame."""
        return np.asarray(xyz, dtype=np.float64) @ self.rotation.T + self.translation

    def apply_trajectory(self, traj: Trajectory) -> Trajectory:
        """``traj`` with its wrist in the model's frame."""
        return Trajectory(
            t=traj.t, wrist=self.apply(traj.wrist), source=traj.source, report=traj.report
        )

    def skt_set(self, model: CellModel) -> _skt.SktSet:
        """``model``'s SKTs widened by the residual, Σ + r² I: after the transform a work
        area of the recording still sits about r from its SKT (the areas' RMS misfit), so
        the SKT is where the area is only up to that."""
        return model.skt_set(widen_m=self.residual_m)

    @property
    def angle_deg(self) -> float:
        """Rotation angle [deg]."""
        c = (float(np.trace(self.rotation)) - 1.0) / 2.0
        return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def kabsch(
    src: np.ndarray,
    dst: np.ndarray,
    weights: np.ndarray | None = None,
    prior_m2: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares rigid transform (no scale) taking ``src`` (N, 3) onto ``dst`` (N, 3).

    Kabsch / Umeyama: the SVD of the weighted cross-covariance ``H`` of the centred
    points, with the sign of the last singular vector flipped when it would give a
    reflection. ``prior_m2`` > 0 adds ``prior_m2 · I`` to ``H``, which minimises
    ``Σ w |R a + t - b|² + prior_m2 |R - I|²_F``: a rotation about an axis the points do
    not pin down (three areas nearly in a line) stays at none instead of following noise.

    Returns
    -------
    (R, t, rms)
        ``dst ≈ src @ R.T + t``; weighted rms of the residual distances [m].
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3 or src.shape[0] < 3:
        raise InputError(
            f"kabsch needs two (N, 3) point sets with N >= 3, got {src.shape} and {dst.shape}"
        )
    w = np.ones(src.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    cs, cd = w @ src, w @ dst
    h = ((src - cs) * w[:, None]).T @ (dst - cd) + prior_m2 * np.eye(3)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    t = cd - r @ cs
    rms = float(np.sqrt(w @ np.sum((src @ r.T + t - dst) ** 2, axis=1)))
    return r, t, rms


def _heaviest(points: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
    """Indices of the areas taken into the search: at least ``MIN_AREA_WEIGHT`` of the
    dwell (all without weights), the ``MAX_AREAS`` heaviest of them."""
    if weights is None:
        return np.arange(points.shape[0])
    w = np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    order = [int(i) for i in np.argsort(-w) if w[i] >= MIN_AREA_WEIGHT][:MAX_AREAS]
    if len(order) < 3:  # three areas are needed for a rotation; take the heaviest three
        order = [int(i) for i in np.argsort(-w)[:3]]
    return np.sort(order)


def match_areas(
    areas: np.ndarray,
    skt_means: np.ndarray,
    area_weights: np.ndarray | None = None,
    skt_weights: np.ndarray | None = None,
    prior_m2: float = PRIOR_M2,
) -> Registration:
    """The rigid transform of the best correspondence of recording areas to model SKTs.

    Of each side the areas of at least ``MIN_AREA_WEIGHT`` of the dwell are used (all when
    no weights are given), at most ``MAX_AREAS``; every injective assignment of the
    smaller side to the larger is tried and the one of least cost kept: the weighted
    squared residual of :func:`kabsch` (a pair weighs the smaller of its two dwell shares)
    plus ``prior_m2 |R - I|²``.

    Parameters
    ----------
    areas : ndarray (A, 3)
        Work-area centres of the recording [m].
    skt_means : ndarray (K, 3)
        SKT means of the model [m].
    area_weights, skt_weights : ndarray, optional
        Dwell shares of the areas and SKTs.
    prior_m2 : float
        Weight of "no rotation" [m²] (see :func:`kabsch`).

    Returns
    -------
    Registration
        Not yet checked against a residual threshold (see :func:`register_trajectory`).
    """
    areas = np.asarray(areas, dtype=np.float64).reshape(-1, 3)
    skt_means = np.asarray(skt_means, dtype=np.float64).reshape(-1, 3)
    ia, ik = _heaviest(areas, area_weights), _heaviest(skt_means, skt_weights)
    if len(ia) > MAX_AREAS or len(ik) > MAX_AREAS:
        raise InputError(
            f"more than {MAX_AREAS} areas: give their weights so the heaviest are matched"
        )
    n = min(len(ia), len(ik))
    if n < 3:
        raise ModelError(
            f"registration needs at least 3 work areas on each side, got {len(ia)} in the "
            f"recording and {len(ik)} SKTs in the model"
        )

    def shares(w, m):
        return np.ones(m) / m if w is None else np.asarray(w, dtype=np.float64) / np.sum(w)

    wa, wk = shares(area_weights, len(areas)), shares(skt_weights, len(skt_means))
    best: Registration | None = None
    best_cost = math.inf
    # Every injective map of the smaller side into the larger (at most 6!/0! = 720).
    if len(ia) <= len(ik):
        cands = ((tuple(ia), p) for p in itertools.permutations(ik, n))
    else:
        cands = ((p, tuple(ik)) for p in itertools.permutations(ia, n))
    for a_tuple, k_tuple in cands:
        a_idx, k_idx = list(a_tuple), list(k_tuple)
        w = np.minimum(wa[a_idx], wk[k_idx])
        r, t, rms = kabsch(areas[a_idx], skt_means[k_idx], w, prior_m2)
        # The objective kabsch minimised (its weights normalised to sum 1).
        cost = rms**2 + prior_m2 * float(np.sum((r - np.eye(3)) ** 2))
        if cost < best_cost - 1e-15:
            best_cost = cost
            best = Registration(
                r, t, rms, [(int(a), int(k)) for a, k in zip(a_idx, k_idx, strict=True)]
            )
    assert best is not None
    return best


def register_trajectory(
    traj: Trajectory, model, fitter=None, max_residual_m: float = MAX_RESIDUAL_M
) -> Registration:
    """Estimate the transform from ``traj``'s frame to ``model``'s.

    Parameters
    ----------
    traj : Trajectory
        The recording.
    model : hrc_cpp.bundle.model.CellModel
        The fitted model (its SKT means and weights).
    fitter : SktFitter, optional
        Finds the recording's work areas (default settings otherwise).
    max_residual_m : float
        Largest accepted RMS residual [m].

    Raises
    ------
    ModelError
        When the best transform's residual exceeds ``max_residual_m``.
    """
    # Lazy: hrc_cpp.fitting.fit imports scikit-learn (seconds); `hrc` imports this module for every
    # command.
    from hrc_cpp.fitting.fit import SktFitter

    if not (math.isfinite(max_residual_m) and max_residual_m > 0):
        raise InputError(f"max_residual_m must be a positive length in m, got {max_residual_m!r}")
    f = (fitter if fitter is not None else SktFitter()).fit(traj)
    means = np.array([s.mean for s in model.skts])
    weights = np.array([s.weight if s.weight is not None else 1.0 for s in model.skts])
    reg = match_areas(f.means_, means, f.weights_, weights)
    if reg.residual_m > max_residual_m:
        raise ModelError(
            f"{traj.source or 'recording'}: no rigid transform maps its {f.means_.shape[0]} "
            f"work areas onto the model's {len(means)} SKTs: best RMS residual "
            f"{reg.residual_m * 1000:.1f} mm > {max_residual_m * 1000:.1f} mm. The work is "
            "laid out differently, not just seen from a moved camera"
        )
    return reg
