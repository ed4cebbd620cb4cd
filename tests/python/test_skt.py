"""hrc_cpp._core.skt: SKT access against a numpy reference, shapes, copies, tracking."""

from pathlib import Path

import numpy as np
import pytest
from conftest import require_shared_data
from hrc_cpp import _core

skt = _core.skt


def random_skts(rng: np.random.Generator, k: int) -> list:
    out = []
    for _ in range(k):
        q, _r = np.linalg.qr(rng.normal(size=(3, 3)))
        sd = rng.uniform(0.02, 0.2, size=3)
        cov = q @ np.diag(sd**2) @ q.T
        cov = 0.5 * (cov + cov.T)
        out.append(skt.Skt(rng.uniform(-0.5, 0.5, size=3), cov, rng.uniform(1.0, 3.0)))
    return out


def random_points(rng: np.random.Generator, skts: list, n: int) -> np.ndarray:
    near = np.array([s.mean for s in skts])[rng.integers(0, len(skts), size=n)]
    near += rng.normal(scale=0.15, size=(n, 3))
    far = rng.uniform(-0.8, 0.8, size=(n, 3))
    return np.where(rng.uniform(size=(n, 1)) < 0.7, near, far)


def numpy_access(skts: list, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    means = np.array([s.mean for s in skts])
    inv = np.array([np.linalg.inv(s.covariance) for s in skts])
    radius = np.array([s.access_radius for s in skts])
    diff = points[:, None, :] - means[None, :, :]
    d = np.sqrt(np.einsum("nki,kij,nkj->nk", diff, inv, diff))
    masked = np.where(d <= radius, d, np.inf)
    idx = np.argmin(masked, axis=1)
    idx[~np.isfinite(masked[np.arange(len(points)), idx])] = -1
    return idx, d


def test_known_answer_axis_aligned():
    s = skt.Skt([1.0, 2.0, 3.0], np.diag([4.0, 1.0, 0.25]), 1.0)
    assert s.mahalanobis([3.0, 2.0, 3.0]) == pytest.approx(1.0)
    assert s.mahalanobis([3.0, 3.0, 3.5]) == pytest.approx(np.sqrt(3.0))
    assert s.contains([3.0, 2.0, 3.0])
    assert not s.contains([3.0, 3.0, 3.5])
    assert "access_radius=1" in repr(s)
    np.testing.assert_array_equal(s.mean, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(s.covariance, np.diag([4.0, 1.0, 0.25]))


@pytest.mark.parametrize("k", range(1, 17))
def test_access_matches_numpy_reference(k):
    rng = np.random.default_rng(1000 + k)
    skts = random_skts(rng, k)
    points = random_points(rng, skts, 5000)
    dut = skt.SktSet(skts)
    assert len(dut) == k
    expected, d_ref = numpy_access(skts, points)
    d = dut.mahalanobis(points)
    assert d.shape == (5000, k)
    np.testing.assert_allclose(d, d_ref, rtol=1e-9, atol=1e-12)
    got = dut.access(points)
    assert got.dtype == np.int32
    assert got.shape == (5000,)
    # Points within rounding of a boundary or of a tie may differ; there are none here
    # unless the reference distances say so.
    unsure = np.isclose(d_ref, [s.access_radius for s in skts], rtol=1e-9).any(axis=1)
    np.testing.assert_array_equal(got[~unsure], expected[~unsure])
    assert (got >= 0).sum() > 100  # not vacuous: many points are inside
    for i in range(0, 5000, 997):
        assert dut.access(points[i]) == got[i]


def test_bad_models_and_shapes():
    with pytest.raises(_core.ModelError, match="not positive definite"):
        skt.SktSet([skt.Skt([0, 0, 0], np.diag([1.0, -1.0, 1.0]), 1.0)])
    with pytest.raises(ValueError, match="access_radius"):
        skt.Skt([0, 0, 0], np.eye(3), -1.0).validate()
    with pytest.raises(_core.InputError, match=r"mean must have shape \(3,\), got \(2,\)"):
        skt.Skt([0, 0], np.eye(3), 1.0)
    with pytest.raises(_core.InputError, match=r"covariance must have shape \(3, 3\)"):
        skt.Skt([0, 0, 0], np.eye(2), 1.0)
    dut = skt.SktSet([skt.Skt([0, 0, 0], np.eye(3), 1.0)])
    with pytest.raises(ValueError, match=r"\(N, 3\) array.*got shape \(10, 2\)"):
        dut.access(np.zeros((10, 2)))
    with pytest.raises(ValueError, match=r"got shape \(2, 3, 3\)"):
        dut.mahalanobis(np.zeros((2, 3, 3)))
    pts = np.zeros((20, 3))
    pts[12, 1] = np.nan
    with pytest.raises(_core.InputError, match="row 12 has NaN; drop missing frames first"):
        dut.access(pts)
    with pytest.raises(IndexError):
        dut[1]
    assert dut[-1].access_radius == 1.0
    assert [s.access_radius for s in dut] == [1.0]


def _peak_rss_growth(f) -> int:
    """By how many bytes the process's peak resident memory rose while f() ran: Linux's
    VmHWM, reset to the current size first (clear_refs 5). Sees every copy, numpy's or the
    C++ heap's, once its pages are touched."""

    def status(key: str) -> int:
        line = next(
            x for x in Path("/proc/self/status").read_text().splitlines() if x.startswith(key)
        )
        return int(line.split()[1]) * 1024

    Path("/proc/self/clear_refs").write_text("5")
    before = status("VmRSS:")
    f()
    return status("VmHWM:") - before


def test_zero_copy_for_contiguous_and_copy_otherwise():
    rng = np.random.default_rng(3)
    skts = random_skts(rng, 4)
    dut = skt.SktSet(skts)
    points = random_points(rng, skts, 2_000_000)  # 48 MB
    dut.access(points[:10])  # warm up
    result: list[np.ndarray] = []
    grew = _peak_rss_growth(lambda: result.append(dut.access(points)))
    got = result[0]
    # The int32 result is 8 MB; a copy of the input would add 48 MB.
    assert grew < 16_000_000, grew
    # The copy a Fortran-ordered input needs is seen, so the measurement can see one.
    fortran = np.asfortranarray(points)
    assert _peak_rss_growth(lambda: dut.access(fortran)) > 40_000_000

    # Non-contiguous and non-float64 inputs are copied, not refused.
    wide = np.zeros((len(points), 6))
    wide[:, ::2] = points
    strided = wide[:, ::2]
    assert not strided.flags.c_contiguous
    np.testing.assert_array_equal(dut.access(strided), got)
    np.testing.assert_array_equal(dut.access(fortran), got)
    np.testing.assert_array_equal(
        dut.mahalanobis(points[::7]), dut.mahalanobis(np.ascontiguousarray(points[::7]))
    )
    as_f32 = points[:1000].astype(np.float32)
    np.testing.assert_array_equal(dut.access(as_f32), dut.access(as_f32.astype(np.float64)))


def test_tracker_events_and_fields():
    dut = skt.AccessTracker(
        skt.SktSet([skt.Skt([0, 0, 0], np.eye(3), 1.0)]),
        skt.TrackerParams(hysteresis=0.15, min_dwell_s=0.2, max_gap_s=0.5),
    )
    events = []
    for i, x in enumerate([3.0, 0.9, 0.5, 0.0, 1.1, 1.2]):
        events += dut.update(i * 100_000, [x, 0.0, 0.0])
    assert [e.kind for e in events] == [skt.AccessEvent.ENTER, skt.AccessEvent.EXIT]
    assert skt.AccessEvent.ENTER == 1 and skt.AccessEvent.EXIT == 2
    assert events[0].utime == 100_000
    assert events[1].utime == 500_000
    assert events[1].duration_s == pytest.approx(0.4)
    np.testing.assert_array_equal(events[1].position, [1.2, 0.0, 0.0])
    with pytest.raises(AttributeError):
        events[0].utime = 5
    assert [(a.skt, a.start_utime, a.end_utime) for a in dut.work_log] == [(0, 100_000, 500_000)]
    assert dut.work_log[0].duration_s == pytest.approx(0.4)
    dut.update(600_000, [np.nan, np.nan, np.nan])
    assert dut.skipped == 1
    assert dut.current == -1
    with pytest.raises(_core.InputError, match="timestamps must increase: got 5 after 600000"):
        dut.update(5, [0.0, 0.0, 0.0])
    with pytest.raises(_core.InputError, match=r"wrist must have shape \(3,\)"):
        dut.update(700_000, [0.0, 0.0])
    with pytest.raises(_core.ModelError, match="hysteresis"):
        skt.TrackerParams(hysteresis=-1.0).validate()
    assert "min_dwell_s=0.2" in repr(skt.TrackerParams())


def test_track_equals_tracker_loop():
    rng = np.random.default_rng(11)
    skts = random_skts(rng, 6)
    params = skt.TrackerParams(hysteresis=0.2, min_dwell_s=0.15, max_gap_s=0.3)
    n = 4000
    # A wrist that wanders between SKT means, with dropouts and missing frames.
    means = np.array([s.mean for s in skts])
    target = np.repeat(rng.integers(0, 6, size=n // 100 + 1), 100)[:n]
    pos = np.zeros((n, 3))
    p = means[0].copy()
    for i in range(n):
        p += 0.2 * (means[target[i]] - p) + rng.normal(scale=0.01, size=3)
        pos[i] = p
    pos[rng.uniform(size=n) < 0.05] = np.nan
    steps = rng.integers(20_000, 50_000, size=n) + (rng.uniform(size=n) < 0.01) * 400_000
    utimes = np.cumsum(steps).astype(np.int64)  # 20-50 ms frames, some 0.4 s dropouts

    out = skt.track(skt.SktSet(skts), params, utimes, pos)
    dut = skt.AccessTracker(skt.SktSet(skts), params)
    for t, w in zip(utimes, pos, strict=True):
        dut.update(int(t), w)
    dut.finish(int(utimes[-1]))
    log = dut.work_log
    assert len(log) > 10
    assert out["skt"].dtype == np.int32 and out["start_utime"].dtype == np.int64
    np.testing.assert_array_equal(out["skt"], [a.skt for a in log])
    np.testing.assert_array_equal(out["start_utime"], [a.start_utime for a in log])
    np.testing.assert_array_equal(out["end_utime"], [a.end_utime for a in log])
    assert out["skipped"] == dut.skipped == int(np.isnan(pos[:, 0]).sum())

    with pytest.raises(ValueError, match=r"utimes must have shape \(4000,\)"):
        skt.track(skt.SktSet(skts), params, utimes[:-1], pos)
    with pytest.raises(_core.InputError, match="row 1: timestamps must increase"):
        skt.track(skt.SktSet(skts), params, np.array([5, 5]), np.zeros((2, 3)))


@pytest.mark.parametrize("trial", ["Human1/trial1", "Human2/trial2"])
def test_real_wrist_recording(trial):
    """SKTs fitted by a GaussianMixture to a recorded right wrist (paper 000 §III.B), then
    the work log of the same recording. The frame rate is not stated by the source; 30 Hz
    is assumed."""
    path = require_shared_data() / "Task1" / f"{trial}.txt"
    assert path.is_file(), f"{path}: the recorded data is incomplete"
    from sklearn.mixture import GaussianMixture

    wrist = np.ascontiguousarray(np.loadtxt(path)[:, 3:6])  # right wrist XYZ [m]
    gmm = GaussianMixture(5, covariance_type="full", random_state=0).fit(wrist)
    skts = [skt.Skt(m, c, 2.0) for m, c in zip(gmm.means_, gmm.covariances_, strict=True)]
    dut = skt.SktSet(skts)
    got = dut.access(wrist)
    expected, _ = numpy_access(skts, wrist)
    np.testing.assert_array_equal(got, expected)
    # Most frames lie within two sigma of the component that generated them.
    assert (got >= 0).mean() > 0.5

    utimes = np.arange(len(wrist), dtype=np.int64) * 33_333
    params = skt.TrackerParams(hysteresis=0.15, min_dwell_s=0.2, max_gap_s=0.5)
    log = skt.track(dut, params, utimes, wrist)
    assert log["skipped"] == 0
    # Most work areas are visited; a wide, diffuse component (transit) may never hold the
    # wrist for min_dwell_s, as paper 000 §VII.B reports for SKTs too small to be accessed.
    assert len(set(log["skt"].tolist())) >= 3
    durations = (log["end_utime"] - log["start_utime"]) * 1e-6
    assert durations.min() >= params.min_dwell_s - 1e-9
    assert np.all(log["start_utime"][1:] >= log["end_utime"][:-1])
    # Hysteresis and the dwell make the log no longer than the raw frame-by-frame changes.
    raw_changes = int(np.count_nonzero(np.diff(got) != 0))
    assert len(log["skt"]) <= raw_changes
