"""HMM kernels of hrc against hmmlearn, in the same run.

(1) Online filtering: ours folds in one new observation (GaussianHmmFilter.update); a
    hmmlearn user re-runs predict_proba on the whole sequence so far and takes the last row.
(2) Viterbi decoding of 10^6 observations, N = 4 Gaussian states: GaussianHmm.decode vs
    hmmlearn GaussianHMM.decode (both include the emission log-likelihoods).
(3) score and predict_proba on the same 10^6 observations.

Prints ours, peer and the ratio peer / ours (> 1: ours is faster). Every draw is seeded.

    PYTHONPATH=build/NAME/stage .venv/bin/python bench/bench_hmm.py [--length 1000]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from hmmlearn import hmm as hl
from hrc_cpp.fitting.hmm import GaussianHmm


def _model(seed: int, n: int = 4, d: int = 1) -> hl.GaussianHMM:
    rng = np.random.default_rng(seed)
    ref = hl.GaussianHMM(n_components=n, covariance_type="diag", random_state=seed)
    ref.startprob_ = np.full(n, 1.0 / n)
    t = rng.uniform(0.1, 1.0, (n, n)) + 5.0 * np.eye(n)
    ref.transmat_ = t / t.sum(axis=1, keepdims=True)
    ref.n_features = d
    ref.means_ = np.arange(n, dtype=float)[:, None] * 2.0 + rng.normal(0, 0.1, (n, d))
    ref.covars_ = rng.uniform(0.5, 1.5, (n, d))
    return ref


def _best_of(fn: Callable[[], object], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _row(name: str, ours: float, peer: float, unit: str) -> None:
    print(
        f"{name:<44} ours {ours:12.3f} {unit}  peer {peer:12.3f} {unit}  ratio {peer / ours:10.1f}x"
    )


def bench_online(length: int, updates: int) -> None:
    ref = _model(1)
    ours = GaussianHmm.from_hmmlearn(ref)
    X, _ = ref.sample(length, random_state=1)
    f = ours.online()
    for x in X[:-1]:
        f.update(x)
    p = f.update(X[-1])
    assert np.allclose(p, ref.predict_proba(X)[-1], atol=1e-9)

    f = ours.online()
    rows = [np.ascontiguousarray(x) for x in X]

    def run_ours() -> None:
        for i in range(updates):
            f.update(rows[i % length])

    ours_s = _best_of(run_ours, 3) / updates
    calls = 50

    def run_peer() -> None:
        for _ in range(calls):
            ref.predict_proba(X)[-1]

    peer_s = _best_of(run_peer, 3) / calls
    _row(f"(1) online update at length {length}", ours_s * 1e6, peer_s * 1e6, "us")


def bench_batch(length: int) -> None:
    ref = _model(2)
    ours = GaussianHmm.from_hmmlearn(ref)
    X, _ = ref.sample(length, random_state=2)
    lp_o, s_o = ours.decode(X)
    lp_r, s_r = ref.decode(X, algorithm="viterbi")
    assert abs(lp_o - lp_r) <= 1e-12 * abs(lp_r) + 1e-9 and np.array_equal(s_o, s_r)
    _row(
        f"(2) viterbi decode, T = {length}, N = 4",
        _best_of(lambda: ours.decode(X), 3),
        _best_of(lambda: ref.decode(X, algorithm="viterbi"), 3),
        "s ",
    )
    _row(
        f"(3) score, T = {length}, N = 4",
        _best_of(lambda: ours.score(X), 3),
        _best_of(lambda: ref.score(X), 3),
        "s ",
    )
    _row(
        f"(3) predict_proba, T = {length}, N = 4",
        _best_of(lambda: ours.predict_proba(X), 3),
        _best_of(lambda: ref.predict_proba(X), 3),
        "s ",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--length", type=int, default=1000, help="online sequence length")
    parser.add_argument("--updates", type=int, default=200_000, help="online updates timed")
    parser.add_argument("--batch", type=int, default=1_000_000, help="batch sequence length")
    args = parser.parse_args()
    bench_online(args.length, args.updates)
    bench_batch(args.batch)


if __name__ == "__main__":
    main()
