"""Readers of wrist trajectories: fixtures with known defects, edge cases, errors."""

from __future__ import annotations

import math

import hrc_cpp
import numpy as np
import pytest
from conftest import TEST_DATA
from hrc_cpp.recordings import io


def test_right_wrist_is_joint_4_of_the_one_joint_list():
    from hrc_cpp._core import sim

    assert io.RIGHT_WRIST == 4  # COCO-18 order (paper 000 §III.A)
    assert sim.JOINT_NAMES[io.RIGHT_WRIST] == "r_wrist"
    assert not hasattr(io, "COCO18_JOINTS")  # one list of joint names: sim.JOINT_NAMES


def test_human_assembly_fixture_counts_each_defect():
    tr = io.read_human_assembly(TEST_DATA / "wrist_small.txt", fps=30.0)
    r = tr.report
    assert (r.frames_read, r.nan_rows, r.repeated, r.dropouts) == (40, 1, 1, 1)
    assert r.frames_used == 37 == len(tr)
    raw = np.loadtxt(TEST_DATA / "wrist_small.txt")
    keep = [i for i in range(40) if i not in (10, 20, 30)]
    np.testing.assert_array_equal(tr.wrist, raw[keep, 3:6])
    np.testing.assert_allclose(tr.t, np.array(keep) / 30.0)


def test_human_assembly_fps_scales_time():
    a = io.read_human_assembly(TEST_DATA / "wrist_small.txt", fps=30.0)
    b = io.read_human_assembly(TEST_DATA / "wrist_small.txt", fps=15.0)
    np.testing.assert_allclose(b.t, 2 * a.t)


def test_csv_fixture_with_times_and_empty_cell():
    tr = io.read_csv(TEST_DATA / "wrist_small.csv")
    assert tr.report.frames_read == 30
    assert tr.report.nan_rows == 1
    assert 5 / 25.0 not in tr.t
    assert tr.t[0] == 0.0 and tr.t[-1] == pytest.approx(29 / 25.0)


def test_csv_without_time_column_uses_fps(tmp_path):
    p = tmp_path / "w.csv"
    p.write_text("x,y,z\n0,0,0\n0.01,0,0\n0.02,0,0\n")
    tr = io.read_csv(p, fps=10.0)
    np.testing.assert_allclose(tr.t, [0.0, 0.1, 0.2])


def test_lcm_log_fixture():
    tr = io.read_lcm_log(TEST_DATA / "skeleton_small.lcmlog")
    r = tr.report
    assert r.frames_read == 31  # 30 skeletons + 1 undecodable on the channel
    assert r.decode_errors == 1
    assert r.nan_rows == 2  # low confidence + NaN wrist
    assert len(tr) == 28
    assert tr.t[0] == pytest.approx(1.0)
    assert np.all(np.diff(tr.t) > 0)


def test_lcm_log_other_channel_is_empty_error():
    with pytest.raises(hrc_cpp.InputError, match="no messages on channel"):
        io.read_lcm_log(TEST_DATA / "skeleton_small.lcmlog", channel="NOPE")


def test_lcm_log_out_of_order_is_an_error(tmp_path):
    import lcm
    from hrc_cpp.msg import skeleton_t

    path = tmp_path / "bad.lcmlog"
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for utime in (2_000_000, 1_000_000):
        m = skeleton_t()
        m.utime, m.num_joints = utime, 18
        m.position = [[0.0, 0.0, 1.0]] * 18
        m.confidence = [1.0] * 18
        log.write_event(utime, "HRC_SKELETON", m.encode())
    log.close()
    with pytest.raises(hrc_cpp.InputError, match="out of order"):
        io.read_lcm_log(path)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "no rows"),
        ("1 2 3\n", "expected 18 numbers"),
        (" ".join(["1"] * 17) + " x\n", "not a number"),
        ((" ".join(["nan"] * 18) + "\n") * 5, "no usable wrist frames"),
    ],
)
def test_human_assembly_bad_files(tmp_path, text, match):
    p = tmp_path / "trial.txt"
    p.write_text(text)
    with pytest.raises(hrc_cpp.InputError, match=match):
        io.read_human_assembly(p)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty"),
        ("a,b,c\n1,2,3\n", "lacks column"),
        ("t,x,y,z\n", "no data rows"),
        ("t,x,y,z\n0,1,2\n", "3 columns"),
        ("t,x,y,z\n0.1,0,0,0\n0.0,0,0,0\n", "strictly increase"),
        ("t,x,y,z\n0.1,0,zero,0\n", "not a number"),
    ],
)
def test_csv_bad_files(tmp_path, text, match):
    p = tmp_path / "w.csv"
    p.write_text(text)
    with pytest.raises(hrc_cpp.InputError, match=match):
        io.read_csv(p)


def test_bad_fps_is_rejected():
    with pytest.raises(hrc_cpp.InputError, match="fps"):
        io.read_human_assembly(TEST_DATA / "wrist_small.txt", fps=math.nan)
    with pytest.raises(hrc_cpp.InputError, match="fps"):
        io.read_human_assembly(TEST_DATA / "wrist_small.txt", fps=-1)


def test_read_any_dispatches_by_suffix(tmp_path):
    assert io.read_any(TEST_DATA / "wrist_small.txt").report.frames_read == 40
    assert io.read_any(TEST_DATA / "wrist_small.csv").report.frames_read == 30
    assert io.read_any(TEST_DATA / "skeleton_small.lcmlog").report.decode_errors == 1
    with pytest.raises(hrc_cpp.InputError, match="unknown input type"):
        io.read_any(tmp_path / "x.parquet")


def test_trajectory_validates():
    with pytest.raises(hrc_cpp.InputError, match="shape"):
        io.Trajectory(np.arange(3.0), np.zeros((3, 2)))
    with pytest.raises(hrc_cpp.InputError, match="NaN"):
        io.Trajectory(np.arange(2.0), np.array([[0, 0, 0], [np.nan, 0, 0]]))
    with pytest.raises(hrc_cpp.InputError, match="strictly increase"):
        io.Trajectory(np.array([0.0, 0.0]), np.zeros((2, 3)))


@pytest.mark.parametrize("seed", range(8))
def test_clean_random_defects_are_all_found(seed):
    """Seeded sweep: planted NaN rows, repeats and spikes are counted exactly."""
    rng = np.random.default_rng(seed)
    n = 300
    t = np.arange(n) / 30.0
    xyz = np.cumsum(0.002 * rng.standard_normal((n, 3)), axis=0) + [0, 0, 0.7]
    idx = rng.permutation(np.arange(5, n - 5))
    spikes = np.sort(idx[:6])
    spikes = spikes[np.concatenate([[True], np.diff(spikes) > 3])]
    rest = np.setdiff1d(idx[6:], np.concatenate([spikes - 1, spikes, spikes + 1]))
    nans, reps = rest[:10], rest[10:20]
    reps = reps[~np.isin(reps - 1, nans) & ~np.isin(reps - 1, reps)]
    for i in spikes:
        xyz[i] += rng.choice([-1.0, 1.0]) * np.array([0.0, 0.0, 0.25])
    for i in reps:
        xyz[i] = xyz[i - 1]
    xyz[nans] = np.nan
    r = io.ReadReport(frames_read=n)
    tr = io.clean_wrist(t, xyz, r)
    assert r.nan_rows == len(nans)
    assert r.repeated == len(reps)
    assert r.dropouts == len(spikes)
    assert len(tr) == n - len(nans) - len(reps) - len(spikes)
    assert np.all(np.isfinite(tr.wrist))


def _reference_wrist_frames(path, person_id=0, min_confidence=0.3):
    """What read_lcm_log must find before cleaning, by lcm-gen's own decoder one message
    at a time (independent of the reader's array decoding)."""
    import lcm
    from hrc_cpp.msg import skeleton_t

    utimes, xyz, errors, others = [], [], 0, 0
    for ev in lcm.EventLog(str(path), "r"):
        if ev.channel != "HRC_SKELETON":
            continue
        try:
            m = skeleton_t.decode(ev.data)
        except Exception:  # lcm-gen raises ValueError, struct.error, ...
            errors += 1
            continue
        if m.person_id != person_id:
            others += 1
            continue
        if m.num_joints <= io.RIGHT_WRIST:
            utimes.append(None)
            xyz.append(None)
            continue
        utimes.append(m.utime)
        c = m.confidence[io.RIGHT_WRIST]
        xyz.append(m.position[io.RIGHT_WRIST] if c >= min_confidence else [math.nan] * 3)
    return utimes, xyz, errors, others


@pytest.mark.parametrize("seed", range(6))
def test_lcm_log_reader_matches_lcm_gen_decoding_of_mixed_frames(tmp_path, seed):
    """Seeded sweep: skeletons of several sizes (some without a right wrist), other
    persons, low confidences, foreign and cut payloads on the channel, other channels
    between; the wrist frames read equal lcm-gen's decoding message by message."""
    import lcm
    from hrc_cpp.msg import feedback_t, skeleton_t

    rng = np.random.default_rng(seed)
    path = tmp_path / "mixed.lcmlog"
    log = lcm.EventLog(str(path), "w", overwrite=True)
    utime = 1_000_000
    for _ in range(400):
        utime += int(rng.integers(1, 40_000))
        kind = rng.random()
        if kind < 0.05:
            fb = feedback_t()
            fb.utime = utime
            log.write_event(utime, "HRC_SKELETON", fb.encode())  # a foreign type
            continue
        if kind < 0.1:
            log.write_event(utime, "HRC_FEEDBACK", b"\x00" * 9)  # another channel
            continue
        m = skeleton_t()
        m.utime, m.frame = utime, utime // 1000
        m.person_id = int(rng.random() < 0.1)
        m.num_joints = int(rng.choice([18, 18, 18, 25, 3]))
        m.position = rng.normal(0.0, 0.5, (m.num_joints, 3)).tolist()
        m.confidence = rng.uniform(0.0, 1.0, m.num_joints).astype(np.float32).tolist()
        data = m.encode()
        if kind < 0.13:
            data = data[: int(rng.integers(1, len(data)))]  # cut short
        log.write_event(utime, "HRC_SKELETON", data)
    log.close()
    utimes, xyz, errors, others = _reference_wrist_frames(path)
    tr = io.read_lcm_log(path, spike_m=1e9)
    r = tr.report
    assert r.decode_errors == errors
    assert r.frames_read == errors + len(utimes)  # other persons are not frames of this one
    seen = [(u, p) for u, p in zip(utimes, xyz, strict=True) if u is not None]
    kept = [(u, p) for u, p in seen if np.all(np.isfinite(p))]
    assert r.nan_rows == len(utimes) - len(kept)
    np.testing.assert_array_equal(tr.utime, [u for u, _ in kept])
    np.testing.assert_array_equal(tr.wrist, np.array([p for _, p in kept]).reshape(-1, 3))
    assert others > 0 and errors > 0
