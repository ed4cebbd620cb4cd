"""Value iteration on mdptoolbox's layout: hand-solved MDPs, then mdptoolbox itself."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hiive.mdptoolbox import mdp as mdptoolbox
from hrc_cpp import InputError, ModelError
from hrc_cpp._core import learning


def random_mdp(states: int, actions: int, density: float, seed: int):
    """Random P (rows of about density * states successors) and R in [0, 1)."""
    rng = np.random.default_rng(seed)
    per_row = max(1, int(density * states))
    mats = []
    for _ in range(actions):
        rows = np.repeat(np.arange(states), per_row)
        cols = rng.integers(0, states, size=rows.size)
        vals = rng.random(rows.size)
        m = sp.csr_matrix((vals, (rows, cols)), shape=(states, states))
        m = sp.diags(1.0 / np.asarray(m.sum(axis=1)).ravel()) @ m
        mats.append(m.tocsr())
    return mats, rng.random((states, actions))


def test_two_state_mdp_solved_by_hand():
    # stay = 0, move = 1; A: stay → A r 0, move → B r 1; B: stay → B r 2, move → A r 0.
    # γ = 0.5: V(B) = 2/(1 − 0.5) = 4, V(A) = 1 + 0.5·4 = 3; policy (move, stay).
    p = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [1.0, 0.0]]])
    r = np.array([[0.0, 1.0], [2.0, 0.0]])
    res = learning.value_iteration(p, r, 0.5, epsilon=1e-9)
    np.testing.assert_array_equal(res.policy, [1, 0])
    # The span rule stops once V_k - V_k-1 is uniform: V* - V_k is then a constant (to
    # within epsilon, MacQueen's bounds), here 1, and at most gamma^k max|R| / (1 - gamma).
    gap = np.array([3.0, 4.0]) - res.value
    assert np.ptp(gap) < 1e-9
    assert 0.0 <= gap[0] <= 0.5**res.iterations * 2.0 / 0.5 + 1e-12


def test_three_state_chain_solved_by_hand_sparse():
    # s0: back → s0, on → s1; s1: back → s0, on → s2 (0.8) or s1 (0.2); s2 absorbing, R = 1.
    # γ = 0.9: V(s2) = 10, V(s1) = 0.9 (8 + 0.2 V(s1)) = 7.2/0.82, V(s0) = 0.9 V(s1).
    back = sp.csr_matrix(np.array([[1.0, 0, 0], [1.0, 0, 0], [0, 0, 1.0]]))
    on = sp.csr_matrix(np.array([[0, 1.0, 0], [0, 0.2, 0.8], [0, 0, 1.0]]))
    r = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    res = learning.value_iteration([back, on], r, 0.9, epsilon=1e-8)
    np.testing.assert_array_equal(res.policy, [1, 1, 0])
    v1 = 7.2 / 0.82
    # From V0 = 0, |V_k − V*| ≤ γ^k max|R| / (1 − γ).
    bound = 0.9**res.iterations / 0.1
    assert np.max(np.abs(res.value - [0.9 * v1, v1, 10.0])) <= bound + 1e-12


# mdptoolbox's own input check compares sparse matrices with 0, which scipy warns about.
@pytest.mark.filterwarnings("ignore::scipy.sparse.SparseEfficiencyWarning")
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("kind", ["sparse", "dense"])
def test_same_policy_value_and_sweeps_as_mdptoolbox(seed, kind):
    mats, r = random_mdp(60 + 20 * seed, 2 + seed % 3, 0.1, seed)
    p = mats if kind == "sparse" else np.stack([m.toarray() for m in mats])
    ref = mdptoolbox.ValueIteration(p, r, 0.95)
    ref.run()
    res = learning.value_iteration(p, r, 0.95)
    np.testing.assert_array_equal(res.policy, ref.policy)
    assert res.iterations == ref.iter
    np.testing.assert_allclose(res.value, ref.V, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("share", [1.0, 0.5])
def test_dense_matrices_with_few_zeros_as_mdptoolbox(seed, share):
    # Every entry (share 1) or about half of them (0.5) non-zero: too many to sweep as
    # CSR. With share 1, Puterman's h(j) >= 0.5 / states, so mdptoolbox's sweep bound
    # is not the trivial one; sweeps, policy and value as mdptoolbox's.
    rng = np.random.default_rng(seed)
    states, actions = 50 + 10 * seed, 3
    p = rng.random((actions, states, states)) * (rng.random((actions, states, states)) < share)
    p[:, np.arange(states), np.arange(states)] += 1e-3  # no empty row
    p /= p.sum(axis=2, keepdims=True)
    if share == 1.0:
        p = 0.5 * p + 0.5 / states
    r = rng.random((states, actions))
    ref = mdptoolbox.ValueIteration(p, r, 0.95)
    ref.run()
    res = learning.value_iteration(p, r, 0.95)
    np.testing.assert_array_equal(res.policy, ref.policy)
    assert res.iterations == ref.iter
    np.testing.assert_allclose(res.value, ref.V, rtol=1e-12, atol=1e-12)


def test_list_of_dense_matrices_and_other_index_types():
    mats, r = random_mdp(40, 3, 0.2, 1)
    dense = learning.value_iteration([m.toarray() for m in mats], r, 0.9)
    csr64 = []
    for m in mats:
        c = m.copy()
        c.indices = c.indices.astype(np.int64)
        c.indptr = c.indptr.astype(np.int64)
        csr64.append(c)
    coo = learning.value_iteration([m.tocoo() for m in csr64], r, 0.9)
    np.testing.assert_array_equal(dense.policy, coo.policy)
    np.testing.assert_allclose(dense.value, coo.value, rtol=1e-12)


def test_bad_input_says_what_is_wrong():
    mats, r = random_mdp(10, 2, 0.3, 0)
    with pytest.raises(ModelError, match="states x actions"):
        learning.value_iteration(mats, r.T, 0.9)
    bad = mats[0].toarray()
    bad[0, 0] += 0.5
    with pytest.raises(ModelError, match="row 0 of P"):
        learning.value_iteration([bad, mats[1].toarray()], r, 0.9)
    with pytest.raises(InputError, match="mixes dense and sparse"):
        learning.value_iteration([mats[0], mats[1].toarray()], r, 0.9)
    with pytest.raises(InputError, match="3-D"):
        learning.value_iteration(np.zeros((2, 2)), r, 0.9)
    with pytest.raises(ModelError, match="gamma"):
        learning.value_iteration(mats, r, 0.0)


def test_mdp_api_still_solves():
    m = learning.Mdp(1, 1)
    m.set_transition(0, 0, 0, 1.0, 1.0)
    res = learning.value_iteration(m, 0.5)
    assert res.value[0] == pytest.approx(2.0)
