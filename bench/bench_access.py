"""Batch SKT access test: hrc_cpp vs numpy einsum vs scikit-learn GaussianMixture.predict.

10^6 wrist points, K = 4, 8, 16 SKTs. The SKTs are the components of a GaussianMixture
fitted once to samples from K work areas (paper 000 §III.B places SKTs by a GMM fit), with
an access radius of 2.5 (Mahalanobis). Peers:

- numpy whitened: a tuned numpy variant (a loop over SKTs, inverse Cholesky whitening by
  BLAS), for reference.
- numpy einsum: the natural vectorised numpy test, d^2 = einsum over (x - mu)^T Sigma^-1
  (x - mu), then argmin over the SKTs that contain the point. Its answer must equal ours.
- sklearn: GaussianMixture.predict on the same points (a user's other choice; it answers
  "most probable component", without an access radius, so only its time is compared).

Prints best-of-N wall times, ours / peer ratios and the agreement with numpy.

    PYTHONPATH=build/skt/stage .venv/bin/python bench/bench_access.py [--n 1000000]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from hrc_cpp import _core
from sklearn.mixture import GaussianMixture

skt = _core.skt
RADIUS = 2.5


def best_time(fn, repeats: int) -> tuple[float, object]:
    best = np.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def make_cell(rng: np.random.Generator, k: int, n: int) -> tuple[GaussianMixture, np.ndarray]:
    """Fit a K-component GMM to wrist samples from K work areas; return it and n points."""
    centres = rng.uniform([-0.6, -0.4, 0.6], [0.6, 0.4, 1.0], size=(k, 3))
    scales = rng.uniform(0.02, 0.08, size=(k, 3))
    labels = rng.integers(0, k, size=20_000)
    train = centres[labels] + rng.normal(size=(20_000, 3)) * scales[labels]
    gmm = GaussianMixture(k, covariance_type="full", random_state=0, means_init=centres)
    gmm.fit(train)
    # Test points: 70 % near work areas, 30 % in transit across the cell.
    labels = rng.integers(0, k, size=n)
    near = centres[labels] + rng.normal(size=(n, 3)) * 1.5 * scales[labels]
    transit = rng.uniform([-0.7, -0.5, 0.5], [0.7, 0.5, 1.1], size=(n, 3))
    points = np.where(rng.uniform(size=(n, 1)) < 0.7, near, transit)
    return gmm, np.ascontiguousarray(points)


def numpy_access(means, inv_cov, radius, points) -> np.ndarray:
    diff = points[:, None, :] - means[None, :, :]
    d2 = np.einsum("nki,kij,nkj->nk", diff, inv_cov, diff)
    inside = d2 <= radius**2
    masked = np.where(inside, d2, np.inf)
    idx = np.argmin(masked, axis=1).astype(np.int32)
    idx[~inside.any(axis=1)] = -1
    return idx


def numpy_whitened_access(means, inv_chol, radius, points) -> np.ndarray:
    """A tuned numpy variant: per SKT, whiten with the inverse Cholesky factor (one BLAS
    (N, 3) x (3, 3) product), sum squares, keep the nearest inside."""
    best = np.full(len(points), np.inf)
    idx = np.full(len(points), -1, dtype=np.int32)
    for k in range(len(means)):
        y = (points - means[k]) @ inv_chol[k].T
        d2 = np.einsum("ni,ni->n", y, y)
        take = (d2 <= radius**2) & (d2 < best)
        best[take] = d2[take]
        idx[take] = k
    return idx


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="points")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args()

    print(
        f"OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', '(unset)')}, "
        f"numpy {np.__version__}, N={args.n}, best of {args.repeats}"
    )
    print(
        f"{'K':>3} {'ours ms':>9} {'numpy ms':>9} {'ratio':>7} {'np-whiten ms':>13} "
        f"{'ratio':>7} {'sklearn ms':>11} {'ratio':>7} {'accessed':>9} {'agree':>7}"
    )
    for k in (4, 8, 16):
        rng = np.random.default_rng(args.seed + k)
        gmm, points = make_cell(rng, k, args.n)
        skts = [skt.Skt(m, c, RADIUS) for m, c in zip(gmm.means_, gmm.covariances_, strict=True)]
        dut = skt.SktSet(skts)
        means = np.array([s.mean for s in skts])
        inv_cov = np.linalg.inv(np.array([s.covariance for s in skts]))
        inv_chol = np.linalg.inv(np.linalg.cholesky(np.array([s.covariance for s in skts])))

        t_ours, ours = best_time(lambda: dut.access(points), args.repeats)  # noqa: B023
        t_np, ref = best_time(
            lambda: numpy_access(means, inv_cov, RADIUS, points),  # noqa: B023
            args.repeats,
        )
        t_wh, ref_wh = best_time(
            lambda: numpy_whitened_access(means, inv_chol, RADIUS, points),  # noqa: B023
            args.repeats,
        )
        t_sk, _ = best_time(lambda: gmm.predict(points), args.repeats)  # noqa: B023
        agree = int((ours == ref).sum())
        agree_wh = int((ours == ref_wh).sum())
        print(
            f"{k:>3} {1e3 * t_ours:>9.1f} {1e3 * t_np:>9.1f} {t_np / t_ours:>6.1f}x "
            f"{1e3 * t_wh:>13.1f} {t_wh / t_ours:>6.1f}x {1e3 * t_sk:>11.1f} "
            f"{t_sk / t_ours:>6.1f}x {(ours >= 0).mean():>9.3f} "
            f"{agree / args.n:>7.5f}"
        )
        if agree != args.n:
            print(f"    {args.n - agree} points differ from numpy (boundary rounding)")
        if agree_wh != args.n:
            print(f"    {args.n - agree_wh} points differ from whitened numpy")


if __name__ == "__main__":
    main()
