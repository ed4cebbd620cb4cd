"""hrc_cpp.fitting.hmm against hmmlearn on seeded random models, plus property tests."""

from __future__ import annotations

import hrc_cpp
import numpy as np
import pytest
from hmmlearn import hmm as hl
from hrc_cpp._core import estimation as est
from hrc_cpp.fitting.hmm import CategoricalHmm, GaussianHmm
from hypothesis import given, settings
from hypothesis import strategies as st

TOL = 1e-9


def _stochastic(rng: np.random.Generator, shape: tuple[int, ...], zeros: bool) -> np.ndarray:
    p = rng.uniform(0.05, 1.0, size=shape)
    if zeros:
        mask = rng.uniform(size=shape) < 0.3
        mask[..., 0] = False  # keep every row non-empty
        p[mask] = 0.0
    return p / p.sum(axis=-1, keepdims=True)


def _gaussian_pair(seed: int, n: int, d: int, zeros: bool = False):
    rng = np.random.default_rng(seed)
    ref = hl.GaussianHMM(n_components=n, covariance_type="diag", random_state=seed)
    ref.startprob_ = _stochastic(rng, (n,), zeros)
    ref.transmat_ = _stochastic(rng, (n, n), zeros)
    ref.n_features = d
    ref.means_ = rng.normal(0.0, 3.0, size=(n, d))
    ref.covars_ = rng.uniform(0.2, 2.0, size=(n, d))
    return ref, GaussianHmm.from_hmmlearn(ref)


def _categorical_pair(seed: int, n: int, m: int, zeros: bool = False):
    rng = np.random.default_rng(seed)
    ref = hl.CategoricalHMM(n_components=n, random_state=seed)
    ref.n_features = m
    ref.startprob_ = _stochastic(rng, (n,), zeros)
    ref.transmat_ = _stochastic(rng, (n, n), zeros)
    ref.emissionprob_ = _stochastic(rng, (n, m), False)
    return ref, CategoricalHmm.from_hmmlearn(ref)


def _assert_matches(ref, ours, X: np.ndarray) -> None:
    s_ref, s_ours = ref.score(X), ours.score(X)
    assert abs(s_ours - s_ref) <= max(1e-9, 1e-12 * abs(s_ref))
    lp_ref, path_ref = ref.decode(X, algorithm="viterbi")
    lp_ours, path_ours = ours.decode(X)
    assert abs(lp_ours - lp_ref) <= max(1e-9, 1e-12 * abs(lp_ref))
    np.testing.assert_array_equal(path_ours, path_ref)
    np.testing.assert_allclose(ours.predict_proba(X), ref.predict_proba(X), rtol=0, atol=TOL)


@pytest.mark.parametrize("seed", range(12))
def test_gaussian_matches_hmmlearn(seed: int) -> None:
    n, d = 2 + seed % 4, 1 + seed % 3
    ref, ours = _gaussian_pair(seed, n, d, zeros=seed % 3 == 0)
    X, _ = ref.sample(50 + 20 * seed, random_state=seed)
    _assert_matches(ref, ours, X)
    np.testing.assert_allclose(
        est.gaussian_log_emission(X, ours.means_, ours.covars_),
        ref._compute_log_likelihood(X),
        rtol=1e-13,
        atol=1e-12,
    )


@pytest.mark.parametrize("seed", range(12))
def test_categorical_matches_hmmlearn(seed: int) -> None:
    n, m = 2 + seed % 3, 2 + seed % 5
    ref, ours = _categorical_pair(seed, n, m, zeros=seed % 2 == 0)
    X, _ = ref.sample(40 + 25 * seed, random_state=seed)
    _assert_matches(ref, ours, X)


def test_lengths_match_hmmlearn() -> None:
    ref, ours = _gaussian_pair(3, 3, 2)
    X, _ = ref.sample(120, random_state=3)
    lengths = [30, 50, 40]
    assert abs(ours.score(X, lengths) - ref.score(X, lengths)) < 1e-9
    np.testing.assert_allclose(
        ours.predict_proba(X, lengths), ref.predict_proba(X, lengths), atol=TOL
    )
    np.testing.assert_array_equal(ours.predict(X, lengths), ref.predict(X, lengths))
    with pytest.raises(hrc_cpp.InputError):
        ours.score(X, [30, 50])


@pytest.mark.parametrize("seed", range(4))
def test_online_filter_matches_predict_proba_prefixes(seed: int) -> None:
    ref, ours = _gaussian_pair(100 + seed, 3, 2, zeros=seed == 1)
    X, _ = ref.sample(60, random_state=seed)
    f = ours.online()
    batch = ours.filter(X)
    for t in range(len(X)):
        p = f.update(X[t])
        np.testing.assert_allclose(p, ref.predict_proba(X[: t + 1])[-1], atol=TOL)
        np.testing.assert_allclose(p, batch[t], atol=1e-12)
        assert abs(f.log_likelihood() - ref.score(X[: t + 1])) < 1e-9
    assert f.count() == len(X)
    np.testing.assert_allclose(f.predict(), batch[-1] @ ref.transmat_, atol=1e-12)
    f.reset()
    assert f.count() == 0
    np.testing.assert_allclose(f.predict(), ref.startprob_)


def test_online_categorical_matches_predict_proba_prefixes() -> None:
    ref, ours = _categorical_pair(7, 3, 4, zeros=True)
    X, _ = ref.sample(40, random_state=7)
    f = ours.online()
    for t in range(len(X)):
        p = f.update(int(X[t, 0]))
        np.testing.assert_allclose(p, ref.predict_proba(X[: t + 1])[-1], atol=TOL)


def test_online_scalar_update_for_one_feature() -> None:
    ref, ours = _gaussian_pair(5, 2, 1)
    X, _ = ref.sample(10, random_state=5)
    f, g = ours.online(), ours.online()
    for x in X[:, 0]:
        np.testing.assert_array_equal(f.update(float(x)), g.update(np.array([x])))


def test_invalid_input_raises_project_errors() -> None:
    _, ours = _gaussian_pair(1, 2, 2)
    with pytest.raises(hrc_cpp.InputError, match="X"):
        ours.score(np.array([[0.0, np.nan]]))
    with pytest.raises(hrc_cpp.InputError):
        ours.score(np.zeros((4, 3)))
    with pytest.raises(hrc_cpp.InputError):
        ours.online().update(np.array([1.0, np.inf]))
    with pytest.raises(hrc_cpp.ModelError, match="transmat row 1"):
        GaussianHmm([0.5, 0.5], [[0.5, 0.5], [0.5, 0.6]], [[0.0], [1.0]], [[1.0], [1.0]])
    with pytest.raises(hrc_cpp.ModelError):
        GaussianHmm([0.5, 0.5], [[0.5, 0.5], [0.5, 0.5]], [[0.0], [1.0]], [[1.0], [0.0]])
    _, cat = _categorical_pair(1, 2, 3)
    with pytest.raises(hrc_cpp.InputError):
        cat.score(np.array([[0], [3]]))
    with pytest.raises(hrc_cpp.InputError):
        cat.score(np.array([[0.0], [np.nan]]))
    with pytest.raises(hrc_cpp.InputError):
        cat.online().update(-1)
    with pytest.raises(hrc_cpp.InputError):
        est.Hmm(np.array([0.5, 0.5]), np.eye(2)).viterbi(np.zeros((0, 2)))


def test_wikipedia_viterbi_example() -> None:
    model = CategoricalHmm([0.6, 0.4], [[0.7, 0.3], [0.4, 0.6]], [[0.5, 0.4, 0.1], [0.1, 0.3, 0.6]])
    logprob, states = model.decode(np.array([[0], [1], [2]]))
    assert np.exp(logprob) == pytest.approx(0.01512, abs=1e-12)
    assert states.tolist() == [0, 0, 1]
    assert np.exp(model.score(np.array([[0], [1], [2]]))) == pytest.approx(0.03628, abs=1e-12)


@st.composite
def _models(draw):
    n = draw(st.integers(2, 5))
    t = draw(st.integers(1, 30))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    start = _stochastic(rng, (n,), draw(st.booleans()))
    trans = _stochastic(rng, (n, n), draw(st.booleans()))
    log_b = rng.normal(0.0, draw(st.floats(0.1, 30.0)), size=(t, n))
    return est.Hmm(start, trans), start, trans, log_b


@settings(max_examples=60, deadline=None)
@given(_models())
def test_posterior_rows_sum_to_one(model) -> None:
    hmm, _, _, log_b = model
    post = hmm.posteriors(log_b)
    np.testing.assert_allclose(post.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(post >= 0.0)
    np.testing.assert_allclose(post[-1], hmm.filter(log_b)[-1], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(_models())
def test_filter_is_normalised_forward(model) -> None:
    hmm, start, trans, log_b = model
    # Scaled forward recursion written independently in numpy.
    b = np.exp(log_b - log_b.max(axis=1, keepdims=True))
    alpha = start * b[0]
    expected = [alpha / alpha.sum()]
    for row in b[1:]:
        alpha = (expected[-1] @ trans) * row
        expected.append(alpha / alpha.sum())
    np.testing.assert_allclose(hmm.filter(log_b), np.array(expected), atol=1e-10)
    f = est.HmmFilter(hmm)
    for row in log_b:
        f.update(row)
    np.testing.assert_allclose(f.state, expected[-1], atol=1e-10)
    assert f.log_likelihood() == pytest.approx(hmm.log_likelihood(log_b), rel=1e-12, abs=1e-9)


def test_from_hmmlearn_with_hand_set_parameters_and_fitted_model() -> None:
    # Parameters set by hand (no n_features attribute) and a model fitted by hmmlearn.
    ref = hl.GaussianHMM(n_components=2, covariance_type="diag")
    ref.startprob_ = np.array([0.3, 0.7])
    ref.transmat_ = np.array([[0.8, 0.2], [0.3, 0.7]])
    ref.means_ = np.array([[0.0, 1.0], [3.0, -1.0]])
    ref.covars_ = np.array([[1.0, 0.5], [0.7, 2.0]])
    ours = GaussianHmm.from_hmmlearn(ref)
    np.testing.assert_array_equal(ours.covars_, [[1.0, 0.5], [0.7, 2.0]])
    X, _ = ref.sample(80, random_state=0)
    fitted = hl.GaussianHMM(n_components=2, covariance_type="diag", n_iter=20, random_state=0)
    fitted.fit(X)
    _assert_matches(fitted, GaussianHmm.from_hmmlearn(fitted), X)
    with pytest.raises(hrc_cpp.InputError, match="diag"):
        GaussianHmm.from_hmmlearn(hl.GaussianHMM(n_components=2, covariance_type="full"))
