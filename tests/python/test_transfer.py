"""Fits that transfer: the noise-set floor, registration of a moved camera, sklearn API."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import CENTRES, REPO, shared_data_dir, synth_wrist, task_order
from hrc_cpp import ModelError, register
from hrc_cpp.fit import (
    BANDWIDTH_PER_NOISE,
    FLOOR_PER_NOISE,
    SktFitter,
    WorkTimeFitter,
    access_score,
    fit_cell_model,
    noise_std,
)
from hrc_cpp.io import ReadReport, Trajectory


def traj(t, xyz, name="synthetic"):
    return Trajectory(t, xyz, source=name, report=ReadReport(frames_read=len(t)))


def rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# -- noise floor -----------------------------------------------------------------------


@pytest.mark.parametrize("sigma", [0.001, 0.003, 0.008])
def test_noise_of_a_moving_wrist_is_recovered(sigma):
    # A smooth reach pattern (20 cm, 0.5 Hz) at uneven frame times plus white noise.
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.02, 0.045, 3000))
    smooth = 0.1 * np.stack([np.sin(np.pi * t), np.cos(0.7 * t), 0.3 * np.sin(0.3 * t)], 1)
    xyz = smooth + [0, 0, 0.8] + sigma * rng.standard_normal((t.size, 3))
    assert noise_std([traj(t, xyz)]) == pytest.approx(sigma, rel=0.08)


def test_noise_sets_the_floor_and_bandwidth():
    rng = np.random.default_rng(2)
    t, xyz, _ = synth_wrist(CENTRES, task_order(rng, 3), seed=2, noise_m=0.001)
    f = SktFitter().fit(traj(t, xyz))
    # Still frames jitter by 1 mm per axis (conftest.synth_wrist): recovered to 10 %.
    assert f.noise_std_m_ == pytest.approx(0.001, rel=0.1)
    assert f.min_std_m_ == pytest.approx(FLOOR_PER_NOISE * f.noise_std_m_)
    assert f.bandwidth_m_ == pytest.approx(BANDWIDTH_PER_NOISE * f.noise_std_m_)
    assert f.means_.shape == (4, 3)
    # The spread of the visits' spots (4 mm) exceeds the 2 mm floor: the data set the size.
    assert not f.at_floor_.all()
    for c in f.covariances_:
        assert np.linalg.eigvalsh(c).min() >= f.min_std_m_**2 * (1 - 1e-9)


def test_a_fixed_floor_is_kept_and_reported():
    rng = np.random.default_rng(3)
    t, xyz, _ = synth_wrist(CENTRES, task_order(rng, 3), seed=3, noise_m=0.0005)
    f = SktFitter(min_std_m=0.02).fit(traj(t, xyz))
    assert f.min_std_m_ == 0.02 and f.at_floor_.all()


# -- registration ----------------------------------------------------------------------


def test_kabsch_known_answer():
    src = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    r, t, rms = register.kabsch(src, src @ rot_z(np.pi / 2).T + [1.0, 2.0, 3.0])
    np.testing.assert_allclose(r, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(t, [1, 2, 3], atol=1e-12)
    assert rms < 1e-12
    # A mirror image is not a rotation: the best proper rotation leaves a residual.
    _, _, rms = register.kabsch(src, src * [1, 1, -1])
    assert rms > 0.1


@pytest.mark.parametrize("seed", range(6))
def test_matching_recovers_a_random_rigid_transform(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 7))
    skts = rng.uniform([-0.3, -0.3, 0.7], [0.3, 0.3, 0.9], (n, 3))
    r_true, t_true = rot_z(rng.uniform(-np.pi, np.pi)), rng.uniform(-0.2, 0.2, 3)
    perm = rng.permutation(n)
    areas = (skts[perm] - t_true) @ r_true  # recording = inverse transform, shuffled
    areas += 0.001 * rng.standard_normal(areas.shape)
    reg = register.match_areas(areas, skts, prior_m2=0.0)
    np.testing.assert_allclose(reg.rotation, r_true, atol=0.02)
    np.testing.assert_allclose(reg.translation, t_true, atol=0.01)
    assert sorted(reg.pairs) == sorted((i, int(perm[i])) for i in range(n))
    assert reg.residual_m < 0.003


def _moved_demo(seed, layout):
    rng = np.random.default_rng(seed)
    t, xyz, _ = synth_wrist(layout, task_order(rng, 3), seed=seed)
    return traj(t, xyz, f"moved-{seed}")


def test_register_trajectory_undoes_a_moved_camera():
    model = fit_cell_model([_moved_demo(1, CENTRES)], progress=False)
    r_true, t_true = rot_z(np.radians(25.0)), np.array([0.05, -0.08, 0.02])
    # The camera moved: the recording sees the same layout through the inverse transform.
    rec = _moved_demo(2, (CENTRES - t_true) @ r_true)
    reg = register.register_trajectory(rec, model)
    assert reg.angle_deg == pytest.approx(25.0, abs=2.0)
    np.testing.assert_allclose(reg.apply((CENTRES - t_true) @ r_true), CENTRES, atol=0.01)
    assert reg.residual_m < 0.01
    from hrc_cpp.evaluate import coverage

    raw, _, _ = coverage(model, rec)
    fixed, transit, _ = coverage(model, reg.apply_trajectory(rec))
    # As good as the same demonstration seen by the camera that did not move.
    still, still_transit, _ = coverage(model, _moved_demo(2, CENTRES))
    assert raw < 0.2
    assert fixed >= still - 0.05 and transit <= still_transit + 0.05, (fixed, still)


def test_register_refuses_a_non_rigid_layout():
    model = fit_cell_model([_moved_demo(1, CENTRES)], progress=False)
    # The same number of areas, but their distances scrambled (x stretched, y squeezed,
    # one area moved): no rotation and translation maps them onto the model's.
    scrambled = CENTRES * [2.0, 0.4, 1.0] + [[0, 0, 0], [0, 0, 0], [0, 0, 0], [0.1, 0.15, 0]]
    with pytest.raises(ModelError, match=r"residual \d+\.\d mm > 30\.0 mm"):
        register.register_trajectory(_moved_demo(2, scrambled), model)


# -- scikit-learn ----------------------------------------------------------------------


def test_fitters_are_sklearn_estimators():
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError
    from sklearn.utils.validation import check_is_fitted

    f = SktFitter(bandwidth_m=0.02, random_state=3)
    g = clone(f)
    assert g.get_params() == f.get_params() and g is not f
    assert g.set_params(min_std_m=0.01).min_std_m == 0.01
    assert repr(f) == "SktFitter(bandwidth_m=0.02, random_state=3)"
    assert repr(WorkTimeFitter()) == "WorkTimeFitter()"
    with pytest.raises(NotFittedError):
        check_is_fitted(f)
    with pytest.raises(NotFittedError):
        f.predict(np.zeros((20, 3)))
    w = WorkTimeFitter(min_accesses=3).fit(np.array([[0, 1.0], [1, 2.0], [0, 1.2], [1, 2.5]]))
    check_is_fitted(w)
    assert w.n_skts_ == 2


def test_fit_takes_an_array_with_times(demo_trajectories):
    tr = demo_trajectories[0]
    a = SktFitter().fit(tr.wrist, t=tr.t)
    b = SktFitter().fit([tr])
    np.testing.assert_array_equal(a.means_, b.means_)
    labels = a.predict(tr)
    assert labels.shape == (len(tr),) and set(np.unique(labels)) <= {-1, 0, 1, 2, 3}
    assert 0.5 < a.score(tr) <= 1.0


def test_grid_search_over_fitter_settings(demo_trajectories):
    from sklearn.model_selection import GridSearchCV, KFold

    # An access radius enclosing 10 % of an SKT's Gaussian leaves most dwell frames out.
    grid = {"access_probability": [0.1, 0.9]}
    gs = GridSearchCV(SktFitter(), grid, scoring=access_score, cv=KFold(3)).fit(demo_trajectories)
    assert gs.best_params_ == {"access_probability": 0.9}
    assert gs.cv_results_["mean_test_score"][1] > gs.cv_results_["mean_test_score"][0] + 0.1
    assert gs.best_estimator_.means_.shape == (4, 3)


# -- real recordings -------------------------------------------------------------------

DATA = shared_data_dir()


@pytest.mark.skipif(DATA is None, reason="recorded data not found: set HRC_SHARED_DATA")
def test_transfer_between_trials_of_one_person():
    sys.path.insert(0, str(REPO / "scripts"))
    import transfer

    rows = transfer.transfer_rows(DATA)
    print(transfer.to_markdown(rows))
    assert len(rows) == 4  # two people, both directions
    dwell = np.mean([r.dwell_in for r in rows])
    transit = np.mean([r.transit_in for r in rows])
    raw = np.mean([r.dwell_raw for r in rows])
    # Measured level (the goal, 70 % / 40 %, is not reached: docs/cell_model.md).
    assert dwell >= 0.45 and transit <= 0.25, (dwell, transit)
    assert dwell > raw + 0.15  # registration moves Human2's trials onto each other
    assert all(r.residual_mm < 30.0 for r in rows)
