"""hrc_cpp._core.robot: kinematics against numpy, the controller, grasping, tasks, safety."""

import numpy as np
import pytest
from hrc_cpp import InputError, ModelError, _core

robot = _core.robot

STATIONS = np.array(
    [
        [-0.40, 0.20, 0.80],
        [0.00, -0.10, 0.80],
        [0.40, 0.20, 0.80],
        [0.30, -0.05, 0.80],
        [0.00, 1.00, 0.80],
    ]
)


def numpy_fk(arm, q: np.ndarray) -> np.ndarray:
    a = np.cumsum(q)
    lengths = np.asarray(arm.link_length)
    b = np.asarray(arm.base_position)
    return np.array([b[0] + lengths @ np.cos(a), b[1] + lengths @ np.sin(a), a[-1]])


def test_kinematics_match_numpy_and_finite_differences():
    arm = robot.ScaraParams()
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, size=3)
        np.testing.assert_allclose(robot.forward_kinematics(arm, q), numpy_fk(arm, q), atol=1e-12)
        h = 1e-6
        fd = np.column_stack(
            [(numpy_fk(arm, q + h * e) - numpy_fk(arm, q - h * e)) / (2 * h) for e in np.eye(3)]
        )
        np.testing.assert_allclose(robot.jacobian(arm, q), fd, atol=1e-8)
    y = np.array([0.3, 0.3, -0.8])
    np.testing.assert_allclose(
        robot.forward_kinematics(arm, robot.inverse_kinematics(arm, y)), y, atol=1e-9
    )


def test_straight_arm_known_answer():
    arm = robot.ScaraParams()
    arm.base_position = [0.0, 0.0, 1.0]
    np.testing.assert_allclose(
        robot.forward_kinematics(arm, [0.0, 0.0, 0.0]), [0.85, 0.0, 0.0], atol=1e-12
    )


def test_bad_input_raises_project_errors():
    arm = robot.ScaraParams()
    with pytest.raises(InputError, match=r"shape \(3,\)"):
        robot.forward_kinematics(arm, [0.0, 1.0])
    with pytest.raises(InputError, match="not finite"):
        robot.forward_kinematics(arm, [np.nan, 0.0, 0.0])
    with pytest.raises(InputError, match="out of reach"):
        robot.inverse_kinematics(arm, [3.0, 3.0, 0.0])
    bad = robot.ScaraParams()
    bad.link_mass = [1.0, -1.0, 1.0]
    with pytest.raises(ModelError, match="link_mass"):
        robot.ScaraWorld(bad)
    gains = robot.ControllerParams()
    gains.k_p = np.diag([100.0, -1.0, 1.0])
    with pytest.raises(ModelError, match="positive definite"):
        robot.TaskSpaceController(arm, gains)
    with pytest.raises(InputError, match=r"\(3, 3\)"):
        gains.k_d = np.eye(2)
    assert "ScaraParams(" in repr(arm)


def test_controller_reaches_target_and_world_accessors():
    arm = robot.ScaraParams()
    world = robot.ScaraWorld(arm)
    ctrl = robot.TaskSpaceController(arm, robot.ControllerParams())
    ctrl.set_reference(world.y)
    target = np.array([0.35, 0.30, -0.7])
    ctrl.move_to(target, 2.0)
    ctrl.run(world, 3500)
    assert not ctrl.motion_active
    assert np.linalg.norm(world.y[:2] - target[:2]) < 0.002
    assert abs(world.y[2] - target[2]) < np.radians(1)
    np.testing.assert_allclose(world.tool_point_bullet()[:2], world.y[:2], atol=1e-9)
    assert world.q.shape == (3,) and world.qd.shape == (3,) and world.wrench.shape == (3,)
    assert world.step_count == 3500
    assert world.time_s == pytest.approx(3.5)
    assert ctrl.skipped_steps > 0  # at rest after arriving


def test_wall_push_wrench_equals_kp_error():
    arm = robot.ScaraParams()
    gains = robot.ControllerParams()
    q0 = robot.inverse_kinematics(arm, [0.41, 0.45, 0.0])
    world = robot.ScaraWorld(arm, q0=q0)
    world.add_wall([0.50, 0.45, 0.95], [0.05, 0.15, 0.2])
    ctrl = robot.TaskSpaceController(arm, gains)
    ctrl.set_reference(world.y)
    ctrl.move_to([0.46, 0.45, 0.0], 1.0, robot.PathShape.LINEAR)
    ctrl.run(world, 3000)
    expected = gains.k_p @ (world.y - ctrl.y_ref)
    assert world.end_effector_contacts() > 0
    assert expected[0] == pytest.approx(-20.0, rel=0.05)
    np.testing.assert_allclose(world.wrench, expected, rtol=0.01, atol=0.05)


def test_grasp_carries_and_release_drops():
    arm = robot.ScaraParams()
    world = robot.ScaraWorld(arm)
    ctrl = robot.TaskSpaceController(arm, robot.ControllerParams())
    oid = world.add_object(robot.ObjectKind.BLOCKS, [0.30, 0.35])
    world.step(1000)
    ctrl.set_reference(world.y)
    alpha = np.arctan2(0.35 - 0.60, 0.30)
    ctrl.move_to([0.30, 0.35, alpha], 2.0)
    ctrl.run(world, 2500)
    world.grasp(oid)
    assert world.held_object == oid
    for i in range(1, 301):
        world.set_grasp_lift(0.03 * i / 300)
        ctrl.step(world)
    dest = np.array([-0.30, 0.30])
    ctrl.move_to([dest[0], dest[1], np.arctan2(0.30 - 0.60, -0.30)], 3.0)
    ctrl.run(world, 3500)
    for i in range(1, 301):
        world.set_grasp_lift(0.03 - 0.028 * i / 300)
        ctrl.step(world)
    world.release()
    ctrl.run(world, 1000)
    obj = world.object(oid)
    assert not obj.held
    assert np.linalg.norm(obj.position[:2] - dest) < 0.01
    assert obj.position[2] == pytest.approx(0.80 + obj.half_extents[2], abs=3e-3)


def test_every_task_completes_and_reports_deliveries():
    arm = robot.ScaraParams()
    world = robot.ScaraWorld(arm)
    ctrl = robot.TaskSpaceController(arm, robot.ControllerParams())
    ex = robot.RobotTaskExecutor(world, ctrl, robot.ExecutorParams(), stations=STATIONS)
    world.add_object(robot.ObjectKind.PRODUCT7, STATIONS[2, :2])
    world.add_object(robot.ObjectKind.PRODUCT13, STATIONS[3, :2])
    seen = []
    ex.set_event_callback(seen.append)
    wrist = np.array([-0.1, -0.3, 0.9])
    for task, pick, place in [(1, 4, 0), (2, 4, 0), (3, 2, 4), (4, 3, 4)]:
        ex.start(task)
        assert ex.busy
        with pytest.raises(InputError, match="busy"):
            ex.start(1)
        status = ex.run_to_completion(40.0, wrist)
        assert status == robot.ExecStatus.DONE, ex.progress.message
        assert 8.0 <= ex.progress.elapsed_s <= 15.0
        events = ex.take_events()
        assert [e.event for e in events] == [robot.ObjectEvent.PICKED, robot.ObjectEvent.PLACED]
        assert (events[0].station, events[1].station) == (pick, place)
        assert all(e.task == task for e in events)
        state = ex.state()
        assert state.task == 0 and state.motion == -1 and not state.holding
        assert 0.0 <= state.speed_scale <= 1.0 and state.separation_m > 0.1
    assert len(seen) == 8
    with pytest.raises(InputError, match="invalid task number"):
        ex.start(9)
    ex.start(3)  # nothing left at WS3
    assert ex.progress.status == robot.ExecStatus.FAILED
    assert "WS3" in ex.progress.message


def test_safety_property_random_wrist_paths():
    """While the arm moves it is at least S_p from the wrist, or it approaches the wrist no
    faster than the power-and-force-limiting speed (docs/safety.md). Separations and speeds
    come from safety_check's own forward kinematics and dense sampling, and the monitor's
    closed-form separation must agree with them."""
    from safety_check import ARM_SAMPLES, Limits, geometry

    arm = robot.ScaraParams()
    params = robot.ExecutorParams()
    vmax = params.safety.human_speed_mps
    lim = Limits.for_run(10000, 30.0, 1000.0)
    sampling = 0.5 * max(arm.link_length) / ARM_SAMPLES  # how far samples can overestimate
    world = robot.ScaraWorld(arm)
    ctrl = robot.TaskSpaceController(arm, robot.ControllerParams())
    ex = robot.RobotTaskExecutor(world, ctrl, params)
    rng = np.random.default_rng(77)
    wrist = np.array([0.0, -0.1, 0.9])
    goal = wrist.copy()
    ex.start(1)
    inside_sp = compared = 0
    for k in range(12000):
        if np.linalg.norm(goal - wrist) < 1e-3:
            goal = np.array(
                [rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.9), rng.uniform(0.85, 1.0)]
            )
            speed = rng.uniform(0.1, vmax)
        d = goal - wrist
        step = min(np.linalg.norm(d), speed * 1e-3)
        wrist = wrist + d / max(np.linalg.norm(d), 1e-12) * step
        # The monitor sees the arm as it is before the step.
        q, qd, holding = np.array(world.q), np.array(world.qd), world.held_object >= 0
        ex.step(wrist)
        if not ex.busy:
            ex.start(int(rng.integers(1, 3)))
        if k % 5 == 0:
            g = geometry(lim, q, qd, holding, wrist, wrist)
            assert g.separation - 1e-9 <= ex.separation_m <= g.separation + sampling + 1e-9, (
                k,
                g,
                ex.separation_m,
            )
            compared += 1
            if g.v_r > 0.02:
                inside_sp += g.separation < lim.s_p(g.v_r)
                assert g.separation >= lim.s_p(g.v_r) or g.toward <= lim.v_pfl, (k, g)
    assert compared == 2400
    assert inside_sp > 50  # the arm does move within S_p of the wrist: the PFL limit is tested
