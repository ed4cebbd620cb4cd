"""WorkTimeFitter's HMMs of log work time (paper 000 §III.C) are always valid models: a
hidden state no sequence leaves, or one never reached, is pruned by a refit with fewer
states, and a fit that needs no pruning is hmmlearn's own."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import TEST_DATA
from hmmlearn.hmm import GaussianHMM
from hrc_cpp.bundle.model import CellModel, SktParams
from hrc_cpp.fitting.fit import WorkTimeFitter
from hypothesis import given, settings
from hypothesis import strategies as st

#: The simulated study's subject S06 (seed 90817), whose fit once failed with an all-zero
#: transmat row at SKT 2 and dropped the subject from the analysis.
S06 = TEST_DATA / "work_logs_s06_seed90817.json"
TOL = 1e-9


def assert_valid_hmm(h: dict) -> None:
    """A Gaussian HMM the bundle's validator accepts, with every state reachable."""
    start = np.asarray(h["startprob"], dtype=float)
    trans = np.asarray(h["transmat"], dtype=float)
    means = np.asarray(h["means"], dtype=float)
    var = np.asarray(h["vars"], dtype=float)
    n = start.size
    assert n >= 1
    assert trans.shape == (n, n) and means.shape == (n,) and var.shape == (n,)
    for a in (start, trans, means, var):
        assert np.all(np.isfinite(a))
    assert np.all(start >= 0.0) and abs(start.sum() - 1.0) <= TOL
    assert np.all(trans >= 0.0) and np.all(np.abs(trans.sum(axis=1) - 1.0) <= TOL)
    assert np.all(var > 0.0)
    reached = start > 0.0
    for _ in range(n):
        reached = reached | ((reached.astype(float) @ (trans > 0.0)) > 0.0)
    assert reached.all(), f"unreachable state(s) {np.flatnonzero(~reached).tolist()}"


def cell_model(wf: WorkTimeFitter) -> CellModel:
    """A bundle around a fitted WorkTimeFitter: K separated SKTs, empty Markov counts."""
    k = wf.n_skts_
    c = len(wf.edges_[0]) + 1
    skts = [
        SktParams(
            mean=np.array([0.3 * j, 0.0, 0.8]),
            covariance=0.02**2 * np.eye(3),
            access_radius=2.0,
            weight=1.0 / k,
        )
        for j in range(k)
    ]
    return CellModel(
        skts=skts,
        tracker={"hysteresis": 0.15, "min_dwell_s": 0.2, "max_gap_s": 0.5},
        work_time_edges=wf.edges_,
        work_time_hmm=wf.hmms_,
        markov_counts=np.zeros((k + 1, k, c, k)),
    )


def direct_fit(seqs: list[list[float]], n_states: int) -> GaussianHMM:
    """hmmlearn's fit with WorkTimeFitter's default settings."""
    x = np.log(np.concatenate([np.asarray(s) for s in seqs]))[:, None]
    hmm = GaussianHMM(
        n_components=n_states,
        covariance_type="diag",
        n_iter=100,
        min_covar=1e-3,
        random_state=0,
    )
    with np.errstate(divide="ignore", invalid="ignore"):  # a state without data: 0 / 0
        return hmm.fit(x, lengths=[len(s) for s in seqs])


def short_then_long(n_logs: int = 8, seed: int = 0) -> list[list[float]]:
    """Per demonstration, a short stay at the SKT then a long one (S06's SKT 2)."""
    rng = np.random.default_rng(seed)
    return [
        [float(np.exp(rng.normal(np.log(0.3), 0.1))), float(np.exp(rng.normal(np.log(10.0), 0.1)))]
        for _ in range(n_logs)
    ]


def test_s06_work_logs_fit_to_valid_hmms_the_bundle_accepts(tmp_path):
    doc = json.loads(S06.read_text())
    wf = WorkTimeFitter().fit(doc["logs"], num_skts=doc["num_skts"])
    assert wf.hmms_[2] is not None
    for h in wf.hmms_:
        if h is not None:
            assert_valid_hmm(h)
    # SKT 2 is visited twice a demonstration, short then long: the long stay's state is
    # never left, so one state is kept there.
    assert wf.n_states_[2] == 1
    assert wf.n_states_.tolist() == [0 if h is None else len(h["startprob"]) for h in wf.hmms_]
    path = cell_model(wf).save(tmp_path / "model")
    assert CellModel.load(path).work_time_hmm == wf.hmms_


@pytest.mark.parametrize("n_states", [2, 3])
def test_a_state_no_sequence_leaves_is_pruned(n_states):
    seqs = short_then_long()
    ref = direct_fit(seqs, n_states)
    # hmmlearn leaves the long stay's row at zero (and with 3 states one state is never
    # reached): the model the fitter must not return.
    assert np.any(ref.transmat_.sum(axis=1) == 0.0)
    wf = WorkTimeFitter(n_states=n_states).fit([[(0, d) for d in s] for s in seqs])
    assert_valid_hmm(wf.hmms_[0])
    assert wf.n_states_[0] < n_states
    assert len(wf.hmms_[0]["startprob"]) == wf.n_states_[0]


def test_one_state_without_transitions_is_a_valid_chain():
    # One access per demonstration: no transition at all, which hmmlearn leaves as the
    # 1x1 transmat [[0]]; the only row-stochastic 1x1 matrix is [[1]].
    rng = np.random.default_rng(3)
    seqs = [[float(d)] for d in np.exp(rng.normal(0.0, 0.3, 10))]
    assert direct_fit(seqs, 1).transmat_.tolist() == [[0.0]]
    wf = WorkTimeFitter().fit([[(0, s[0])] for s in seqs])
    h = wf.hmms_[0]
    assert_valid_hmm(h)
    assert wf.n_states_[0] == 1
    assert h["transmat"] == [[1.0]] and h["startprob"] == [1.0]
    x = np.log([s[0] for s in seqs])
    assert h["means"][0] == pytest.approx(x.mean(), rel=1e-9)


def test_a_valid_fit_is_hmmlearns_unchanged():
    # Two regimes that alternate within every demonstration: every state is left and
    # entered, so nothing is pruned and the fit is hmmlearn's, bit for bit.
    rng = np.random.default_rng(1)
    seqs = []
    for _ in range(4):
        s: list[float] = []
        for r in range(6):
            m = 2.0 if r % 2 == 0 else 6.0
            s += [float(np.exp(rng.normal(np.log(m), 0.05))) for _ in range(rng.integers(3, 7))]
        seqs.append(s)
    ref = direct_fit(seqs, 2)
    assert np.all(ref.transmat_ > 0.0)
    order = np.argsort(ref.means_[:, 0])
    wf = WorkTimeFitter(n_states=2).fit([[(0, d) for d in s] for s in seqs])
    h = wf.hmms_[0]
    assert h["startprob"] == ref.startprob_[order].tolist()
    assert h["transmat"] == ref.transmat_[order][:, order].tolist()
    assert h["means"] == ref.means_[order, 0].tolist()
    assert h["vars"] == ref.covars_[order, 0, 0].tolist()
    assert wf.n_states_.tolist() == [2]


# Work times on a 30 fps camera's frame grid [s], at one or two SKTs, a few demonstrations.
_durations = st.integers(1, 900).map(lambda n: n / 30.0)


@st.composite
def _work_logs(draw) -> list[list[tuple[int, float]]]:
    """Half the time one visit pattern repeated by every demonstration with jittered stays
    (a task's fixed order, which is what leaves a state never left), else free logs."""
    n_logs = draw(st.integers(1, 10))
    if draw(st.booleans()):
        pattern = draw(
            st.lists(
                st.tuples(st.integers(0, 1), st.sampled_from([9, 60, 300])), min_size=1, max_size=4
            )
        )
        return [
            [(k, (f + draw(st.integers(0, 6))) / 30.0) for k, f in pattern] for _ in range(n_logs)
        ]
    logs = st.lists(st.tuples(st.integers(0, 1), _durations), max_size=12)
    return draw(st.lists(logs, min_size=n_logs, max_size=n_logs).filter(any))


@settings(max_examples=60, deadline=None)
@given(logs=_work_logs(), n_states=st.integers(1, 3))
def test_the_fit_always_gives_valid_hmms_or_none(logs, n_states):
    wf = WorkTimeFitter(n_states=n_states, min_accesses=1).fit(logs, num_skts=2)
    for h, kept in zip(wf.hmms_, wf.n_states_, strict=True):
        if h is None:
            assert kept == 0
        else:
            assert_valid_hmm(h)
            assert 1 <= kept <= n_states and len(h["startprob"]) == kept
    cell_model(wf).validate()  # and the bundle's validator agrees


def test_hmmlearns_warnings_during_the_fit_go_to_debug(caplog):
    """Seen in `hrc reproduce -q`: hmmlearn's "Model is not converging" (a log-likelihood
    that fell by 9e-7, EM's rounding at the covariance floor) printed between the results.
    During the fit they go to this module's logger at DEBUG; outside it hmmlearn's stay."""
    import logging

    from hrc_cpp.fitting import fit

    # Its own logger's level: an earlier test's `hrc -q` may have raised hrc_cpp's.
    caplog.set_level(logging.DEBUG, logger="hrc_cpp.fitting.fit")
    with fit._hmmlearn_warnings_at_debug():
        logging.getLogger("hmmlearn.base").warning("Model is not converging.")
    logging.getLogger("hmmlearn.base").warning("after the fit")
    got = [(r.name, r.levelname, r.getMessage()) for r in caplog.records]
    assert ("hrc_cpp.fitting.fit", "DEBUG", "hmmlearn: Model is not converging.") in got
    assert ("hmmlearn.base", "WARNING", "Model is not converging.") not in got
    assert ("hmmlearn.base", "WARNING", "after the fit") in got
