"""Fitting SKTs, work times and the task-process model on seeded synthetic demonstrations."""

from __future__ import annotations

import logging
import math

import hrc_cpp
import numpy as np
import pytest
from conftest import CENTRES, synth_wrist, task_order
from hrc_cpp.fitting.fit import SktFitter, WorkTimeFitter, fit_cell_model, wrist_speed
from hrc_cpp.recordings.io import ReadReport, Trajectory


def traj(t, xyz, name="synthetic"):
    return Trajectory(t, xyz, source=name, report=ReadReport(frames_read=len(t)))


def match(found: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Index of the nearest found centre for every true centre."""
    return np.argmin(np.linalg.norm(found[None, :, :] - truth[:, None, :], axis=2), axis=1)


def test_speed_of_uniform_motion_is_known():
    t = np.arange(100) / 30.0
    xyz = np.outer(t, [0.3, 0.4, 0.0]) + [0, 0, 0.7]  # 0.5 m/s
    s = wrist_speed(traj(t, xyz), smooth_s=0.0)
    np.testing.assert_allclose(s, 0.5, rtol=1e-12)
    np.testing.assert_allclose(wrist_speed(traj(t, xyz), smooth_s=0.3), 0.5, rtol=1e-12)


def test_speed_uses_uneven_frame_times():
    t = np.array([0.0, 0.1, 0.3, 0.4, 0.8])
    xyz = np.outer(t, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(wrist_speed(traj(t, xyz), smooth_s=0.0), 1.0, rtol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_skt_centres_are_recovered(seed):
    rng = np.random.default_rng(seed)
    t, xyz, _ = synth_wrist(CENTRES, task_order(rng, 3), seed=seed)
    f = SktFitter(random_state=seed).fit([traj(t, xyz)])
    assert f.means_.shape == (4, 3)
    idx = match(f.means_, CENTRES)
    assert sorted(idx) == [0, 1, 2, 3]  # one SKT per work area
    err = np.linalg.norm(f.means_[idx] - CENTRES, axis=1)
    assert np.all(err < 0.01), err  # spots jitter by 4 mm, samples by 3 mm


def test_skt_covariances_are_floored_and_radius_is_chi2():
    rng = np.random.default_rng(3)
    t, xyz, _ = synth_wrist(CENTRES, task_order(rng, 3), seed=3, noise_m=0.0005)
    f = SktFitter(min_std_m=0.01, access_probability=0.9).fit([traj(t, xyz)])
    for c in f.covariances_:
        np.testing.assert_allclose(c, c.T)
        assert np.linalg.eigvalsh(c).min() >= 0.01**2 * (1 - 1e-9)
    # sqrt(chi2.ppf(0.9, 3)) = 2.50028...
    assert f.access_radius_ == pytest.approx(2.500278, rel=1e-5)
    assert f.weights_.sum() == pytest.approx(1.0)


def test_an_area_of_low_importance_is_dropped():
    rng = np.random.default_rng(5)
    t, xyz, _ = synth_wrist(CENTRES, task_order(rng, 3), seed=5)
    # one short stop (0.4 s) at a fifth place, far from the others
    stop = np.array([0.4, -0.2, 0.9]) + 0.002 * rng.standard_normal((12, 3))
    xyz = np.concatenate([xyz, np.linspace(xyz[-1], stop[0], 20), stop])
    t = np.arange(xyz.shape[0]) / 30.0
    f = SktFitter(min_dwell_fraction=0.04).fit([traj(t, xyz)])
    assert f.means_.shape[0] == 4
    assert np.min(np.linalg.norm(f.means_ - [0.4, -0.2, 0.9], axis=1)) > 0.1
    assert f.area_centers_.shape[0] > 4  # it was found, then judged unimportant


def test_fit_is_deterministic():
    rng = np.random.default_rng(1)
    t, xyz, _ = synth_wrist(CENTRES, task_order(rng, 2), seed=1)
    a = SktFitter(random_state=4).fit([traj(t, xyz)])
    b = SktFitter(random_state=4).fit([traj(t, xyz)])
    np.testing.assert_array_equal(a.means_, b.means_)
    np.testing.assert_array_equal(a.covariances_, b.covariances_)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"bandwidth_m": 0.0}, "bandwidth_m"),
        ({"work_speed_quantile": 1.5}, "quantile"),
        ({"access_probability": math.nan}, "access_probability"),
        ({"min_std_m": -1}, "min_std_m"),
        # below the validator's 1 mm: the bundle could not be saved
        ({"min_std_m": 1e-4}, r"min_std_m must be in \[0.001, 2.0\]"),
    ],
)
def test_bad_fitter_parameters(kw, match):
    t, xyz, _ = synth_wrist(CENTRES, [0, 1, 2], seed=0)
    with pytest.raises(hrc_cpp.ModelError, match=match):
        SktFitter(**kw).fit([traj(t, xyz)])


def test_too_short_or_no_input():
    with pytest.raises(hrc_cpp.InputError, match="at least one"):
        SktFitter().fit([])
    with pytest.raises(hrc_cpp.InputError, match="too short"):
        SktFitter().fit([traj(np.arange(5) / 30.0, np.zeros((5, 3)) + np.arange(5)[:, None])])


def test_work_time_known_answer():
    logs = [[(0, 2.0), (1, 1.0), (0, 2.0), (1, 1.2)], [(0, 4.0), (1, 1.1), (0, 4.0), (0, 2.0)]]
    f = WorkTimeFitter(num_classes=3, error_fraction=0.5, min_accesses=5).fit(logs, num_skts=2)
    # SKT 0: times 2, 2, 4, 4, 2 -> median 2 -> threshold 1; median of normal times 2
    assert f.edges_[0][0] == pytest.approx(1.0)
    assert f.edges_[0][1] > f.edges_[0][0]
    assert f.edges_[0][1] == pytest.approx(2.0)
    # SKT 1: 1.0, 1.2, 1.1 -> median 1.1 -> threshold 0.55
    assert f.thresholds_[1] == pytest.approx(0.55)
    assert f.hmms_[1] is None  # 3 accesses < min_accesses
    assert f.hmms_[0] is None  # 5 accesses: fewer than a 2-state HMM's 7 parameters + 1


def test_work_time_hmm_separates_two_regimes():
    rng = np.random.default_rng(0)
    seq = []
    for _ in range(40):
        seq.append((0, float(np.exp(rng.normal(np.log(2.0), 0.05)))))
    for _ in range(40):
        seq.append((0, float(np.exp(rng.normal(np.log(6.0), 0.05)))))
    seq += [(1, 1.0), (1, 1.5)]
    f = WorkTimeFitter(n_states=2, random_state=0).fit([seq], num_skts=2)
    h = f.hmms_[0]
    np.testing.assert_allclose(np.exp(h["means"]), [2.0, 6.0], rtol=0.05)
    np.testing.assert_allclose(np.sum(h["transmat"], axis=1), 1.0)
    assert h["transmat"][0][0] > 0.9  # the regimes persist


def test_work_time_errors():
    with pytest.raises(hrc_cpp.ModelError, match="no SKT was accessed"):
        WorkTimeFitter().fit([[], []], num_skts=3)
    with pytest.raises(hrc_cpp.InputError, match="names SKT 5"):
        WorkTimeFitter().fit([[(5, 1.0)]], num_skts=3)
    with pytest.raises(hrc_cpp.InputError, match="positive"):
        WorkTimeFitter().fit([[(0, -1.0)]], num_skts=3)
    with pytest.raises(hrc_cpp.ModelError, match="num_classes"):
        WorkTimeFitter(num_classes=1).fit([[(0, 1.0)]], num_skts=1)


def test_fit_cell_model_end_to_end(demo_trajectories):
    layout = {"WS1": CENTRES[0], "WS2": CENTRES[1], "WS3": CENTRES[2], "WS4": CENTRES[3]}
    m = fit_cell_model(demo_trajectories, station_layout=layout, fps=30.0, progress=False)
    assert m.num_skts == 4
    idx = match(np.array([s.mean for s in m.skts]), CENTRES)
    assert [m.skts[i].station for i in idx] == ["WS1", "WS2", "WS3", "WS4"]
    assert m.markov_counts.shape == (5, 4, m.num_classes, 4)
    # the task 0 -> 1 -> (2|3) -> 1 -> 0: from area 0 the next is always area 1
    a0, a1, a2, a3 = idx
    out0 = m.markov_counts[:, a0, :, :].sum(axis=(0, 1))
    assert out0[a1] > 0 and out0[a1] == out0.sum()
    out2 = m.markov_counts[:, a2, :, :].sum(axis=(0, 1))
    assert out2[a1] == out2.sum() > 0
    # after (prev = 2 or 3, cur = 1) the worker goes back to 0
    back = m.markov_counts[[a2, a3], a1, :, :].sum(axis=(0, 1))
    assert back[a0] == back.sum() > 0
    # thresholds well under the synthetic dwell times (1.5-3 s)
    assert all(0.4 < e[0] < 1.5 for e in m.work_time_edges)
    stays = sum(
        np.count_nonzero(np.diff(np.r_[-1, task_order(np.random.default_rng(100 + s), 4)]))
        for s in range(3)
    )
    # every stay gives an access; camera-like jitter may split a few stays in two
    assert stays <= sum(m.source["accesses"]) <= 1.5 * stays
    m.validate()


def test_fit_cell_model_logs_progress(demo_trajectories, caplog):
    with caplog.at_level(logging.INFO, logger="hrc_cpp.fitting.fit"):
        fit_cell_model(demo_trajectories[:1], progress=True)
    assert "[1/4]" in caplog.text and "[4/4]" in caplog.text


def test_one_area_is_not_enough():
    rng = np.random.default_rng(0)
    xyz = CENTRES[0] + 0.002 * rng.standard_normal((300, 3))
    with pytest.raises(hrc_cpp.ModelError, match="at least 2"):
        fit_cell_model([traj(np.arange(300) / 30.0, xyz)], progress=False)


def test_access_mask_known_answer():
    from hrc_cpp.fitting.evaluate import access_mask

    t = np.arange(10) * 0.1
    inside = access_mask(t, [(0, 0.2, 0.5), (1, 0.7, 0.8)])
    assert inside.tolist() == [False, False, True, True, True, False, False, True, False, False]


def test_coverage_on_synthetic_demonstrations(demo_trajectories):
    """True stays of a synthetic task are in accesses, the moves between them are not."""
    from hrc_cpp.fitting.evaluate import access_mask
    from hrc_cpp.fitting.fit import track_trajectory

    m = fit_cell_model(demo_trajectories[:2], progress=False)
    t, xyz, stays = synth_wrist(CENTRES, task_order(np.random.default_rng(102), 4), seed=2)
    tr = traj(t, xyz)  # the third demonstration, not fitted on
    inside = access_mask(t, track_trajectory(m.skt_set(), m.tracker_params(), tr))
    staying = np.zeros(t.shape[0], dtype=bool)
    for _, start, end in stays:
        staying |= (t >= start) & (t < end)
    assert inside[staying].mean() > 0.9
    # min-jerk moves start and end slowly inside the areas: about a third of their frames
    assert inside[~staying].mean() < 0.5


def test_confusable_skts_are_merged():
    """Two stay spots 1.2 cm apart: mean shift (5 mm bandwidth) splits them, but with a
    6 mm floor each centre lies inside the other's access region, so they become one SKT."""
    centres = np.vstack([CENTRES[:3], CENTRES[1] + [0.012, 0.0, 0.0]])
    order = [0, 1, 2, 3, 0, 1, 2, 3, 0, 3, 2, 1]
    t, xyz, _ = synth_wrist(centres, order, seed=11, noise_m=0.001)
    f = SktFitter(bandwidth_m=0.005, min_std_m=0.006).fit([traj(t, xyz)])
    assert f.area_centers_.shape[0] >= 4
    assert f.n_merged_ >= 1
    assert f.means_.shape[0] == 3
    idx = match(f.means_, CENTRES[:3])
    assert sorted(idx) == [0, 1, 2]
    assert np.linalg.norm(f.means_[idx[1]] - (CENTRES[1] + [0.006, 0, 0])) < 0.006
