"""The conditional Markov model, work-time classes and the task-process estimator through
the Python bindings: hand-computed values, a numpy reference on random logs, errors."""

from __future__ import annotations

import math

import hrc_cpp
import numpy as np
import pytest
from hmmlearn import hmm as hl
from hrc_cpp._core import estimation as est

# paper 000 §III.C: an access of class 0 (under the threshold) is a human error and is
# removed from the chain; repeats merge. See tests/cpp/estimation/markov_test.cc.
HAND_LOG = [
    [(0, 1), (1, 2), (2, 0), (1, 1), (2, 1), (0, 1), (1, 1)],
    [(0, 2), (2, 1)],
    [(0, 1), (2, 1)],
    [(0, 1), (1, 1)],
]


def _reference_counts(k: int, c: int, log) -> np.ndarray:
    counts = np.zeros((k + 1, k, c, k))
    for seq in log:
        chain: list[list[int]] = []
        for skt, cls in seq:
            if cls == 0:
                continue
            if chain and chain[-1][0] == skt:
                chain[-1][1] = max(chain[-1][1], cls)
            else:
                chain.append([skt, cls])
        for i in range(len(chain) - 1):
            prev = k if i == 0 else chain[i - 1][0]
            counts[prev, chain[i][0], chain[i][1], chain[i + 1][0]] += 1
    return counts


def _reference_next(counts: np.ndarray, cur: int, prev: int, cls: int, s: float) -> np.ndarray:
    k = counts.shape[1]
    prev = k if prev < 0 else prev
    for n in (
        counts[prev, cur, cls],
        counts[:, cur, cls].sum(axis=0),
        counts[:, cur].sum(axis=(0, 1)),
    ):
        if n.sum() > 0:
            p = (n + s) / (n.sum() + s * (k - 1))
            break
    else:
        p = np.full(k, 1.0 / (k - 1))
    p[cur] = 0.0
    return p


def test_hand_log_counts_and_back_off() -> None:
    m = est.ConditionalMarkov(4, 3, 1.0)
    m.fit(HAND_LOG)
    counts = m.counts
    assert counts.shape == (5, 4, 3, 4)
    assert counts.sum() == 7
    assert counts[4, 0, 1, 1] == 2 and counts[4, 0, 1, 2] == 1
    assert counts[0, 1, 2, 2] == 1
    np.testing.assert_allclose(m.next_distribution(0, -1, 1), [0, 3 / 6, 2 / 6, 1 / 6])
    np.testing.assert_allclose(m.next_distribution(0, 1, 1), [0, 4 / 7, 2 / 7, 1 / 7])
    np.testing.assert_allclose(m.next_distribution(0, -1, 0), [0, 4 / 8, 3 / 8, 1 / 8])
    np.testing.assert_allclose(m.next_distribution(3, 0, 1), [1 / 3, 1 / 3, 1 / 3, 0])


def test_counts_round_trip_through_numpy() -> None:
    m = est.ConditionalMarkov(4, 3, 0.5)
    m.fit(HAND_LOG)
    again = est.ConditionalMarkov(m.counts, smoothing=0.5)
    assert (again.num_skts, again.num_classes) == (4, 3)
    for cur in range(4):
        for prev in range(-1, 4):
            for cls in range(3):
                np.testing.assert_array_equal(
                    again.next_distribution(cur, prev, cls), m.next_distribution(cur, prev, cls)
                )


@pytest.mark.parametrize("seed", range(10))
def test_random_logs_match_numpy_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k, c = int(rng.integers(2, 7)), int(rng.integers(2, 5))
    log = [
        [
            (int(s), int(x))
            for s, x in zip(rng.integers(0, k, n), rng.integers(0, c, n), strict=True)
        ]
        for n in rng.integers(0, 60, size=4)
    ]
    smoothing = float(rng.uniform(0.0, 2.0))
    m = est.ConditionalMarkov(k, c, smoothing)
    m.fit(log)
    ref = _reference_counts(k, c, log)
    np.testing.assert_array_equal(m.counts, ref)
    for cur in range(k):
        for prev in range(-1, k):
            for cls in range(c):
                np.testing.assert_allclose(
                    m.next_distribution(cur, prev, cls),
                    _reference_next(ref, cur, prev, cls, smoothing),
                    rtol=0,
                    atol=1e-14,
                )


def test_markov_errors() -> None:
    m = est.ConditionalMarkov(3, 2)
    with pytest.raises(hrc_cpp.InputError, match="sequence 1 access 0"):
        m.fit([[(0, 1)], [(5, 1)]])
    with pytest.raises(hrc_cpp.InputError):
        m.next_distribution(3, 0, 1)
    with pytest.raises(hrc_cpp.InputError):
        m.add(-1, 0, 1, 0)
    with pytest.raises(hrc_cpp.ModelError, match="shape"):
        est.ConditionalMarkov(np.zeros((3, 3, 2, 3)))
    bad = np.zeros((4, 3, 2, 3))
    bad[0, 1, 1, 1] = 2.0
    with pytest.raises(hrc_cpp.ModelError, match="self-transition"):
        est.ConditionalMarkov(bad)
    bad[0, 1, 1, 1] = np.nan
    with pytest.raises(hrc_cpp.ModelError):
        est.ConditionalMarkov(bad)


def test_work_time_classes() -> None:
    wc = est.WorkTimeClasses([[0.8, 6.0], [1.0]])
    assert wc.num_classes() == 3 and wc.num_skts() == 2
    assert [wc.classify(0, d) for d in (0.5, 0.8, 5.9, 6.0)] == [0, 1, 1, 2]
    assert wc.threshold(1) == 1.0
    with pytest.raises(hrc_cpp.ModelError):
        est.WorkTimeClasses([[6.0, 0.8]])
    with pytest.raises(hrc_cpp.InputError):
        wc.classify(0, math.nan)


def _fitted_work_time_hmm(seed: int) -> tuple[est.WorkTimeHmm, hl.GaussianHMM]:
    # Log work times of two regimes (short and long assemblies), fitted by hmmlearn.
    rng = np.random.default_rng(seed)
    regime = np.repeat(rng.integers(0, 2, 20), 3)
    log_t = np.where(regime == 0, np.log(3.0), np.log(9.0)) + rng.normal(0, 0.15, regime.size)
    ref = hl.GaussianHMM(n_components=2, covariance_type="diag", n_iter=50, random_state=seed)
    ref.fit(log_t[:, None])
    return est.WorkTimeHmm(
        est.Hmm(ref.startprob_, ref.transmat_), ref.means_[:, 0], ref.covars_[:, 0, 0]
    ), ref


def test_task_process_estimator_with_fitted_hmm() -> None:
    wt, ref = _fitted_work_time_hmm(11)
    m = est.ConditionalMarkov(3, 3, 1.0)
    m.fit([[(0, 2), (1, 1), (2, 1), (0, 1), (1, 2), (2, 1)]])
    dut = est.TaskProcessEstimator(m, est.WorkTimeClasses([[1.0, 5.0]] * 3), [wt, None, None])
    e = dut.on_enter(0, 0)
    expected = float(np.sum(ref.startprob_ * np.exp(ref.means_[:, 0] + ref.covars_[:, 0, 0] / 2)))
    assert e.expected_work_time_s == pytest.approx(expected, rel=1e-12)
    assert e.current_skt == 0 and e.previous_skt == -1
    e = dut.on_exit(4_000_000, 0, 4.0)
    # After one log work time the next access's regime is hmmlearn's posterior, propagated.
    post = ref.predict_proba(np.array([[math.log(4.0)]]))[-1]
    nxt = post @ ref.transmat_
    expected = float(np.sum(nxt * np.exp(ref.means_[:, 0] + ref.covars_[:, 0, 0] / 2)))
    assert dut.expected_work_time(0) == pytest.approx(expected, rel=1e-9)
    assert e.previous_skt == 0 and e.work_time_class == 1 and not e.human_error
    np.testing.assert_array_equal(e.next_skt_prob, m.next_distribution(0, -1, 1))
    dut.on_enter(5_000_000, 1)
    e = dut.on_exit(5_300_000, 1, 0.3)
    assert e.human_error and e.estimated_next_skt == 1 and e.previous_skt == 0
    with pytest.raises(hrc_cpp.InputError):
        dut.on_enter(4_000_000, 2)
    with pytest.raises(hrc_cpp.ModelError):
        est.TaskProcessEstimator(m, est.WorkTimeClasses([[1.0, 5.0]] * 2), [None, None])
