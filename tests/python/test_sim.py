"""The simulated worker, cell and oracle through hrc_cpp._core.sim (paper 000 §VI)."""

import hrc_cpp
import numpy as np
import pytest
from hrc_cpp._core import sim


def run_with_oracle(worker, task_index=0, robot_task_s=10.0, dt=1.0 / 30.0):
    """A worker with a perfect robot: the oracle's task completes after robot_task_s."""
    cell = sim.Inventory()
    worker.begin_task(task_index, cell, 0)
    oracle = sim.Oracle()
    busy, busy_until = 0, 0
    while not cell.state(worker.utime).finished:
        now = worker.utime
        if busy and now >= busy_until:
            assert cell.apply(busy)
            busy = 0
        if not busy:
            busy = oracle.decide(cell, worker.truth())
            busy_until = now + int(robot_task_s * 1e6)
        worker.step(dt, cell)
    return cell


def test_shipped_profiles():
    names = set(sim.profiles())
    assert names == {
        "skilled",
        "average",
        "slow",
        "small_skt",
        "close_skts",
        "late_error",
        "careless",
        "fast_reach",
    }
    p = sim.profile("slow")
    assert p.dwell_ws2_large.median > p.dwell_ws2_small.median
    assert "hand_speed" in repr(p)


def test_profile_fields_are_writable_and_validated():
    p = sim.profile("average")
    p.hand_speed = 1.1
    p.dwell_ws1.median = 5.0
    assert p.hand_speed == 1.1
    assert p.dwell_ws1.median == 5.0
    p.validate()
    p.notice_prob = 1.5
    with pytest.raises(hrc_cpp.ModelError, match="notice_prob"):
        p.validate()


def test_parse_profile_from_dict():
    p = sim.parse_profile({"base": "skilled", "name": "s1", "hand_speed": 0.8, "demo_tasks": 4})
    assert (p.name, p.hand_speed, p.demo_tasks) == ("s1", 0.8, 4)
    with pytest.raises(hrc_cpp.InputError, match="hand_sped"):
        sim.parse_profile({"hand_sped": 1.0})
    with pytest.raises(hrc_cpp.ModelError, match="error_rate"):
        sim.parse_profile({"error_rate": 1.2})
    q = sim.WorkerProfile.from_dict({**p.to_dict(), "base": "average", "name": "s1"})
    assert q.to_dict() == p.to_dict()


def test_cell_arithmetic_and_tasks():
    cell = sim.Inventory()
    assert cell.useful_tasks() == []
    cell.collect(13)
    assert cell.useful_tasks() == [1, 2]
    cell.finish_assembly(13)
    cell.place(13)
    assert cell.product_station(13) == 3
    assert cell.useful(4) and not cell.can_place(13)
    assert cell.apply(4)
    s = cell.state(0)
    assert (s.assemblies_made, s.stored, s.achievement_rate) == (1, 1, 0.25)
    assert sim.achievement_rate(3, 1) == 0.5
    with pytest.raises(hrc_cpp.InputError):
        cell.apply(7)
    with pytest.raises(hrc_cpp.ModelError):
        cell.place(7)


@pytest.mark.parametrize("name", ["skilled", "average", "slow", "close_skts"])
def test_worker_finishes_with_the_oracle(name):
    worker = sim.SimulatedWorker(sim.profile(name), 5)
    cell = run_with_oracle(worker)
    s = cell.state(worker.utime)
    assert s.achievement_rate == 1.0
    assert worker.utime < 300e6
    assert worker.done()
    log = worker.work_log
    assert sum(1 for w in log if not w.was_error and w.station == 1) >= 4
    assert all(w.end_utime > w.start_utime for w in log)


def test_skeleton_stream_is_deterministic_and_shaped():
    def record(seed):
        w = sim.SimulatedWorker(sim.profile("average"), seed)
        cell = sim.Inventory()
        w.begin_task(0, cell, 0)
        return w.record(cell, 600)

    ut, pos, conf = record(3)
    ut2, pos2, conf2 = record(3)
    _, pos3, _ = record(4)
    assert pos.shape == (600, 18, 3) and conf.shape == (600, 18) and ut.shape == (600,)
    assert np.all(np.diff(ut) > 0)
    np.testing.assert_array_equal(pos, pos2)
    np.testing.assert_array_equal(conf, conf2)
    assert np.abs(pos - pos3).max() > 0.01
    assert np.isfinite(pos).all()
    assert sim.JOINT_NAMES[sim.RIGHT_WRIST] == "r_wrist"


def test_single_skeleton_matches_the_true_wrist_without_noise():
    p = sim.profile("average")
    p.wrist_noise = 0.0
    w = sim.SimulatedWorker(p, 1)
    cell = sim.Inventory()
    w.begin_task(0, cell, 0)
    for _ in range(90):
        w.step(1 / 30, cell)
    pos, conf = w.skeleton(w.utime)
    assert pos.shape == (18, 3) and conf.shape == (18,)
    np.testing.assert_allclose(pos[sim.RIGHT_WRIST], w.wrist, atol=1e-12)
    np.testing.assert_allclose(sim.pose_body(w.wrist), pos, atol=1e-12)


def test_notice_and_truth():
    w = sim.SimulatedWorker(sim.profile("skilled"), 2)
    assert w.notice(0, 1, 1) is None
    fbs = [w.notice(i * 1_000_000, 3, 1) for i in range(500)]
    hits = [f for f in fbs if f is not None]
    assert 0.9 < len(hits) / 500 <= 1.0
    assert all(f.task == 1 and f.utime > 0 for f in hits)
    with pytest.raises(hrc_cpp.InputError):
        w.notice(0, 9, 1)
    cell = sim.Inventory()
    w.begin_task(0, cell, 0)
    w.step(0.5, cell)
    t = w.truth()
    assert t.phase == sim.Phase.MOVING
    assert t.next_station == 0 and t.current_station is None
    assert sim.Oracle().decide(cell, t) == 0


def test_bad_step_is_an_input_error():
    w = sim.SimulatedWorker(sim.profile("average"), 1)
    cell = sim.Inventory()
    with pytest.raises(hrc_cpp.InputError, match="begin_task"):
        w.step(0.1, cell)
    w.begin_task(0, cell, 0)
    with pytest.raises(hrc_cpp.InputError, match="dt"):
        w.step(float("nan"), cell)
