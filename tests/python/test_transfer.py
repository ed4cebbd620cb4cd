"""Fits that transfer: the noise-set floor, registration of a moved camera, sklearn API."""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest
from conftest import CENTRES, REPO, shared_data_dir, synth_wrist, task_order
from hrc_cpp import ModelError
from hrc_cpp._core import sim
from hrc_cpp._core import skt as _skt
from hrc_cpp.bundle.model import CellModel
from hrc_cpp.fitting.fit import (
    BANDWIDTH_PER_NOISE,
    FLOOR_PER_NOISE,
    SktFitter,
    WorkTimeFitter,
    access_score,
    fit_cell_model,
    noise_std,
)
from hrc_cpp.recordings import register
from hrc_cpp.recordings.io import ReadReport, Trajectory
from sklearn.utils.estimator_checks import parametrize_with_checks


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
    t, xyz, _ = synth_wrist(CENTRES, task_order(rng, 3), seed=3, noise_m=0.002)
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
    from hrc_cpp.fitting.evaluate import coverage

    raw, _, _ = coverage(model, rec)
    fixed, transit, _ = coverage(model, reg.apply_trajectory(rec))
    # As good as the same demonstration seen by the camera that did not move (better,
    # even: the transform also absorbs where this session's visits sat).
    still, _, _ = coverage(model, _moved_demo(2, CENTRES))
    assert raw < 0.2
    assert fixed >= still - 0.05 and transit < fixed, (fixed, still, transit)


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


def test_the_fitted_exit_speed_is_what_predict_and_the_score_use(demo_trajectories):
    tr = demo_trajectories[0]
    plain = SktFitter().fit(demo_trajectories)
    gated = SktFitter(exit_speed_quantile=0.3).fit(demo_trajectories)
    assert math.isinf(plain.exit_speed_mps_) and gated.exit_speed_mps_ > 0.0
    np.testing.assert_array_equal(plain.means_, gated.means_)  # the SKTs are the same
    fast = _skt.wrist_speeds(tr.utime, tr.wrist) > gated.exit_speed_mps_
    labelled = gated.predict(tr) >= 0
    assert fast.any() and not (labelled & fast).any()  # no access while faster
    assert labelled.sum() < (plain.predict(tr) >= 0).sum()
    assert gated.score(tr) != plain.score(tr)


# -- real recordings -------------------------------------------------------------------

DATA = shared_data_dir()


@pytest.mark.skipif(DATA is None, reason="recorded data not found: set HRC_SHARED_DATA")
def test_transfer_between_trials_of_one_person():
    sys.path.insert(0, str(REPO / "scripts"))
    import transfer

    rows = transfer.transfer_rows(DATA, exit_speed_quantile=transfer.EXIT_SPEED_QUANTILE)
    print(transfer.to_markdown(rows))
    assert len(rows) == 4  # two people, both directions
    dwell = np.mean([r.dwell_in for r in rows])
    transit = np.mean([r.transit_in for r in rows])
    raw = np.mean([r.dwell_raw for r in rows])
    # The goal, with the exit gate (past the paper) and the SKTs widened by the residual.
    assert dwell >= 0.70 and transit <= 0.40, (dwell, transit)
    assert dwell > raw + 0.4  # registration moves Human2's trials onto each other
    assert all(r.residual_mm < 30.0 for r in rows)
    # The paper's access by region alone reaches the dwell but passes too many transit
    # frames through (docs/cell_model.md): the gate, not the widening, keeps them out.
    paper = transfer.transfer_rows(DATA)
    assert np.mean([r.dwell_in for r in paper]) >= 0.70
    assert np.mean([r.transit_in for r in paper]) > 0.40


def test_the_exit_speed_is_fitted_kept_in_the_bundle_and_checked(demo_trajectories, tmp_path):
    plain = fit_cell_model(demo_trajectories, progress=False)
    assert "exit_speed_mps" not in plain.to_json()["tracker"]  # the paper's tracker
    assert math.isinf(plain.tracker_params().exit_speed_mps)
    gated = fit_cell_model(
        demo_trajectories, skt_fitter=SktFitter(exit_speed_quantile=0.8), progress=False
    )
    v = gated.tracker["exit_speed_mps"]
    speeds = np.concatenate([_skt.wrist_speeds(tr.utime, tr.wrist) for tr in demo_trajectories])
    assert v == pytest.approx(np.nanquantile(speeds, 0.8))
    back = CellModel.load(gated.save(tmp_path / "m"))
    assert back.tracker_params().exit_speed_mps == pytest.approx(v)
    doc = gated.to_json()
    doc["tracker"]["exit_speed_mps"] = -1.0
    with pytest.raises(ModelError, match="tracker.exit_speed_mps"):
        CellModel.from_json(doc)
    with pytest.raises(ModelError, match="exit_speed_quantile"):
        SktFitter(exit_speed_quantile=1.5).fit(demo_trajectories)


# -- scikit-learn's estimator checks -----------------------------------------------------

NOT_3D = (
    "the check fits on 2, 4, 5 or 10 columns of random numbers; SktFitter's X is (N, 3) "
    "wrist positions (x, y, z) [m]"
)
TIME_SERIES = (
    "predict labels the frames of one trajectory by the access tracker (hysteresis, least "
    "dwell, gap bridging): a frame's label depends on its neighbours in time, so reordered "
    "or subset frames are labelled differently"
)
NOT_A_WORK_LOG = (
    "the check fits on random real numbers in 3-10 columns; WorkTimeFitter's X is a work "
    "log, rows of (SKT index, duration [s]) with whole indices and positive durations"
)
SKT_FITTER_XFAIL = {
    name: NOT_3D
    for name in [
        "check_dtype_object",
        "check_estimators_dtypes",
        "check_estimators_fit_returns_self",
        "check_estimators_overwrite_params",
        "check_fit_check_is_fitted",
        "check_fit_idempotent",
        "check_n_features_in",
        "check_n_features_in_after_fitting",
        "check_positive_only_tag_during_fit",
        "check_readonly_memmap_input",
    ]
} | {
    "check_methods_sample_order_invariance": TIME_SERIES,
    "check_methods_subset_invariance": TIME_SERIES,
}
WORK_TIME_FITTER_XFAIL = {
    name: NOT_A_WORK_LOG
    for name in [
        "check_dict_unchanged",
        "check_dont_overwrite_parameters",
        "check_dtype_object",
        "check_estimators_dtypes",
        "check_estimators_fit_returns_self",
        "check_estimators_nan_inf",
        "check_estimators_overwrite_params",
        "check_estimators_pickle",
        "check_f_contiguous_array_estimator",
        "check_fit2d_1sample",
        "check_fit2d_predict1d",
        "check_fit_check_is_fitted",
        "check_fit_idempotent",
        "check_fit_score_takes_y",
        "check_methods_sample_order_invariance",
        "check_methods_subset_invariance",
        "check_n_features_in",
        "check_n_features_in_after_fitting",
        "check_pipeline_consistency",
        "check_positive_only_tag_during_fit",
        "check_readonly_memmap_input",
    ]
}


def _expected_failed(estimator):
    return SKT_FITTER_XFAIL if isinstance(estimator, SktFitter) else WORK_TIME_FITTER_XFAIL


@parametrize_with_checks([SktFitter(), WorkTimeFitter()], expected_failed_checks=_expected_failed)
def test_sklearn_estimator_checks(estimator, check):
    name = getattr(check, "func", check).__name__
    if name == "check_array_api_input" and os.environ.get("SCIPY_ARRAY_API") != "1":
        # sklearn skips it unless SCIPY_ARRAY_API=1 was set before scipy was imported,
        # which would change scipy for the whole session; the fitters take numpy only.
        pytest.xfail("array-API dispatch is not checked: SCIPY_ARRAY_API is not set")
    check(estimator)


# -- hrc fit / hrc worklog --register ---------------------------------------------------


def _csv(path, tr):
    rows = np.column_stack([tr.t, tr.wrist])
    np.savetxt(path, rows, delimiter=",", header="t,x,y,z", comments="", fmt="%.6f")
    return str(path)


def test_hrc_fit_settings_and_degenerate_fit_warning(tmp_path, capsys):
    from hrc_cpp.bundle.model import CellModel
    from hrc_cpp.cli import main as cli

    demo = _csv(tmp_path / "demo.csv", _moved_demo(1, CENTRES))
    assert cli.main(["fit", demo, "--out", str(tmp_path / "a"), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert "noise sd" in out and "covariance floor" not in err
    assert "exit speed" not in out  # the paper's access unless asked
    args = ["fit", demo, "--out", str(tmp_path / "g"), "--quiet", "--exit-speed-quantile", "0.8"]
    assert cli.main(args) == 0
    assert "quantile 0.8 of the wrist's speed" in capsys.readouterr().out
    assert CellModel.load(tmp_path / "g").tracker_params().exit_speed_mps > 0.0
    # A 5 cm floor swallows every area's spread: the floor, not the data, sets the size.
    args = ["fit", demo, "--out", str(tmp_path / "b"), "--quiet", "--min-std-m", "0.05"]
    assert cli.main([*args, "--access-probability", "0.95", "--min-accesses", "99"]) == 0
    err = capsys.readouterr().err
    assert "every SKT is at the 50.0 mm covariance floor" in err
    assert "no work-time HMM fitted" in err
    m = CellModel.load(tmp_path / "b")
    assert all(np.allclose(s.axes_m(), m.skts[0].access_radius * 0.05) for s in m.skts)
    assert m.skts[0].access_radius == pytest.approx(2.7955, abs=1e-3)  # sqrt(chi2.ppf(.95, 3))
    with pytest.raises(SystemExit) as e:
        cli.main(["fit", demo, "--out", str(tmp_path / "c"), "--min-std-m", "wide"])
    assert e.value.code == 2
    assert "--min-std-m: expected a length in m or 'auto', got 'wide'" in capsys.readouterr().err


def test_hrc_worklog_register(tmp_path, capsys):
    from hrc_cpp.cli import main as cli

    demo = _csv(tmp_path / "demo.csv", _moved_demo(1, CENTRES))
    assert cli.main(["fit", demo, "--out", str(tmp_path / "m"), "--quiet"]) == 0
    r_true, t_true = rot_z(np.radians(-40.0)), np.array([-0.1, 0.05, 0.0])
    moved = _csv(tmp_path / "moved.csv", _moved_demo(2, (CENTRES - t_true) @ r_true))
    capsys.readouterr()
    base = ["worklog", "--model", str(tmp_path / "m"), "--out", str(tmp_path / "w.csv")]
    assert cli.main([*base, moved]) == 0
    assert "0 accesses" in capsys.readouterr().out  # unregistered: nowhere near the SKTs
    assert cli.main([*base, moved, "--register"]) == 0
    out = capsys.readouterr().out
    assert "rotation 40." in out or "rotation 39." in out, out
    assert "RMS residual" in out and "0 accesses" not in out
    assert cli.main([*base, moved, "--register", "--max-residual", "1e-6"]) == 1
    assert "best RMS residual" in capsys.readouterr().err
    assert cli.main([*base, moved, "--max-residual", "0.01"]) == 1


def test_hrc_fit_on_simulated_demonstration_logs_finds_every_station(tmp_path):
    """One set of fitter defaults: ``hrc fit`` on the study's demonstration logs (the C++
    runtime's simulated worker) finds the study's four stations, one SKT each (it used to
    find 3 SKTs at 2 places with camera settings)."""
    from hrc_cpp.bundle.model import CellModel
    from hrc_cpp.cli import main as cli
    from hrc_cpp.runs import config, study

    cfg = config.loads(
        'profiles = ["average"]\nseed = 1\n[tasks]\ndemonstration = 2\nevaluation = 1\n', "d.toml"
    )
    logs = [
        study.run_task(
            cfg,
            cfg.profiles[0],
            0,
            "demonstration",
            j,
            "operator",
            None,
            tmp_path / "d" / f"task_{j:02d}.lcmlog",
        ).log
        for j in range(2)
    ]
    assert cli.main(["fit", *map(str, logs), "--out", str(tmp_path / "m"), "--quiet"]) == 0
    m = CellModel.load(tmp_path / "m")
    nearest = {}
    for name, pos in study.STATIONS.items():
        work = np.asarray(pos) + [0, 0, study.WORK_HEIGHT]
        d = [np.linalg.norm(np.asarray(s.mean) - work) for s in m.skts]
        nearest[name] = int(np.argmin(d))
        assert d[nearest[name]] < 0.03, (name, d)
    assert len(set(nearest.values())) == 4  # one SKT per station
    # Besides them at most one: where the simulated wrist waits between reaches.
    rest = np.asarray(sim.SimulatedWorker(sim.profile("average"), 1).rest_position)
    others = [s for k, s in enumerate(m.skts) if k not in set(nearest.values())]
    assert len(others) <= 1
    for s in others:
        assert np.linalg.norm(np.asarray(s.mean) - rest) < 0.03, (s.mean, rest)


def test_fitter_options_name_every_setting_and_hrc_starts_without_sklearn():
    import subprocess

    from hrc_cpp.cli.model import FITTER_OPTIONS

    seeds_and_loops = {"random_state", "n_iter"}
    names = set(SktFitter().get_params()) | set(WorkTimeFitter().get_params())
    assert set(FITTER_OPTIONS) == names - seeds_and_loops
    for name, (estimator, _, _) in FITTER_OPTIONS.items():
        assert (
            name
            in {"SktFitter": SktFitter, "WorkTimeFitter": WorkTimeFitter}[estimator]().get_params()
        )
    # hrc_cpp.fitting.fit (scikit-learn, seconds to import) loads on first use, not with hrc.
    code = (
        "import sys, hrc_cpp, hrc_cpp.cli.main; hrc_cpp.cli.main.build_parser();"
        " assert 'sklearn' not in sys.modules; assert hrc_cpp.SktFitter.__name__ == 'SktFitter'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
