"""Benchmark: the SCARA arm under the task-space PD law (paper 001 §V.B eq. (2)) at 1 kHz.

Peer: the same arm in pybullet (URDF with the same links, fixed 1 ms step, the controller
computed in Python with numpy every step, torques by TORQUE_CONTROL). Ours: the bound
hrc_cpp._core.robot controller stepping its Bullet world. Prints µs/step for each and the
ratio, then the wall time of a simulated 5-minute cell task (the executor running tasks
about half of the time and idle the rest).

    PYTHONPATH=build/robot/stage .venv/bin/python bench/bench_arm.py [--steps N]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np
import pybullet as pb
from hrc_cpp import _core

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


def scara_urdf(arm) -> str:
    """A URDF of the same three links: boxes, masses and inertias of ScaraParams."""
    lengths = np.asarray(arm.link_length)
    m = np.asarray(arm.link_mass)
    inertia = np.asarray(arm.link_inertia)
    w, h = arm.link_width, arm.link_height
    links = [
        '<link name="base"><inertial><mass value="1"/>'
        '<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    ]
    joints = []
    for i in range(3):
        ixx, iyy, izz = inertia[i]
        links.append(
            f"""<link name="link{i}">
  <inertial><origin xyz="{lengths[i] / 2} 0 0"/><mass value="{m[i]}"/>
    <inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>
  <collision><origin xyz="{lengths[i] / 2} 0 0"/>
    <geometry><box size="{lengths[i]} {w} {h}"/></geometry></collision>
</link>"""
        )
        parent = "base" if i == 0 else f"link{i - 1}"
        offset = 0.0 if i == 0 else lengths[i - 1]
        joints.append(
            f"""<joint name="j{i}" type="continuous">
  <parent link="{parent}"/><child link="link{i}"/>
  <origin xyz="{offset} 0 0"/><axis xyz="0 0 1"/><dynamics damping="0" friction="0"/></joint>"""
        )
    return '<robot name="scara">' + "\n".join(links + joints) + "</robot>"


def min_jerk(phase: float) -> float:
    t = min(max(phase, 0.0), 1.0)
    return t**3 * (10 - 15 * t + 6 * t * t)


def targets(arm):
    return [np.array([-0.35, 0.25, -2.3]), np.asarray(robot.home_pose(arm))]


def run_pybullet(arm, gains, steps: int) -> float:
    cid = pb.connect(pb.DIRECT)
    pb.setGravity(0, 0, -9.81, physicsClientId=cid)
    pb.setTimeStep(1e-3, physicsClientId=cid)
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
        f.write(scara_urdf(arm))
        path = f.name
    body = pb.loadURDF(
        path, basePosition=list(arm.base_position), useFixedBase=True, physicsClientId=cid
    )
    os.unlink(path)
    joints = [0, 1, 2]
    q0 = robot.home_joint_angles(arm)
    for j in joints:
        pb.resetJointState(body, j, q0[j], 0.0, physicsClientId=cid)
        pb.changeDynamics(body, j, linearDamping=0, angularDamping=0, physicsClientId=cid)
    pb.setJointMotorControlArray(
        body, joints, pb.VELOCITY_CONTROL, forces=[0, 0, 0], physicsClientId=cid
    )
    kp, kd = np.asarray(gains.k_p), np.asarray(gains.k_d)
    damping = np.asarray(arm.joint_damping)
    lengths = np.asarray(arm.link_length)
    base = np.asarray(arm.base_position)
    y_ref = np.asarray(robot.home_pose(arm))
    start, goals, seg, k_seg = y_ref.copy(), targets(arm), 3000, 0
    t0 = time.perf_counter()
    for k in range(steps):
        if k % seg == 0:
            start, goal = y_ref.copy(), goals[k_seg % 2]
            k_seg += 1
        y_ref = start + min_jerk((k % seg + 1) / 2500) * (goal - start)
        states = pb.getJointStates(body, joints, physicsClientId=cid)
        q = np.array([s[0] for s in states])
        qd = np.array([s[1] for s in states])
        a = np.cumsum(q)
        y = np.array([base[0] + lengths @ np.cos(a), base[1] + lengths @ np.sin(a), a[-1]])
        s = np.cumsum((lengths * np.sin(a))[::-1])[::-1]
        c = np.cumsum((lengths * np.cos(a))[::-1])[::-1]
        jac = np.vstack([-s, c, np.ones(3)])
        tau = -jac.T @ (kp @ (y - y_ref)) - kd @ qd - damping * qd  # paper 001 eq. (2)
        pb.setJointMotorControlArray(
            body, joints, pb.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=cid
        )
        pb.stepSimulation(physicsClientId=cid)
    elapsed = time.perf_counter() - t0
    pb.disconnect(cid)
    return elapsed / steps * 1e6


def run_ours(arm, gains, steps: int, python_loop: bool) -> tuple[float, int]:
    world = robot.ScaraWorld(arm)
    ctrl = robot.TaskSpaceController(arm, gains)
    ctrl.idle_skip = False  # time the physics every step, as the peer does
    ctrl.set_reference(world.y)
    goals, seg = targets(arm), 3000
    t0 = time.perf_counter()
    for k_seg in range(steps // seg):
        ctrl.move_to(goals[k_seg % 2], 2.5)
        if python_loop:
            for _ in range(seg):
                ctrl.step(world)
        else:
            ctrl.run(world, seg)
    elapsed = time.perf_counter() - t0
    return elapsed / (steps // seg * seg) * 1e6, world.fast_step_count


def five_minute_task(arm, gains) -> tuple[float, float, dict]:
    world = robot.ScaraWorld(arm)
    ctrl = robot.TaskSpaceController(arm, gains)
    ex = robot.RobotTaskExecutor(world, ctrl, robot.ExecutorParams(), stations=STATIONS)
    wrist = np.array([0.0, -0.1, 0.9])  # the worker at WS2
    tasks, k, busy_s = [1, 3, 2, 4], 0, 0.0
    t0 = time.perf_counter()
    while world.time_s < 300.0:
        task = tasks[k % 4]
        if task == 3:
            world.add_object(robot.ObjectKind.PRODUCT7, STATIONS[2, :2])
        if task == 4:
            world.add_object(robot.ObjectKind.PRODUCT13, STATIONS[3, :2])
        start = world.time_s
        ex.start(task)
        ex.run_to_completion(60.0, wrist)
        busy = world.time_s - start
        busy_s += busy
        idle = min(int(round(busy * 1000)), int(round((300.0 - world.time_s) * 1000)))
        ex.run(max(idle, 0), wrist)
        k += 1
    wall = time.perf_counter() - t0
    info = {
        "tasks": k,
        "busy_s": busy_s,
        "steps": world.step_count,
        "physics": world.physics_step_count,
        "fast": world.fast_step_count,
        "skipped": ctrl.skipped_steps,
    }
    return wall, time.process_time(), info


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--steps", type=int, default=30000, help="control steps per run (default 30000)"
    )
    args = parser.parse_args()
    arm, gains = robot.ScaraParams(), robot.ControllerParams()
    peer = run_pybullet(arm, gains, args.steps)
    ours_c, fast = run_ours(arm, gains, args.steps, python_loop=False)
    ours_py, _ = run_ours(arm, gains, args.steps, python_loop=True)
    print(f"moving arm, 1 kHz, {args.steps} steps, load average {os.getloadavg()[0]:.1f}")
    print(f"  peer  pybullet + numpy controller : {peer:8.2f} us/step")
    print(
        f"  ours  controller.run (C++ loop)   : {ours_c:8.2f} us/step   ratio {peer / ours_c:6.1f}x"
    )
    print(
        f"  ours  controller.step from Python : {ours_py:8.2f} us/step   "
        f"ratio {peer / ours_py:6.1f}x"
    )
    print(f"        (contact-free fast steps: {fast} of {args.steps // 3000 * 3000})")
    world = robot.ScaraWorld(arm)
    ex = robot.RobotTaskExecutor(world, robot.TaskSpaceController(arm, gains))
    ex.run(2000, np.array([0.0, -0.1, 0.9]))  # comes to rest at home
    t0 = time.perf_counter()
    ex.run(args.steps * 10, np.array([0.0, -0.1, 0.9]))
    idle = (time.perf_counter() - t0) / (args.steps * 10) * 1e6
    print(f"  ours  idle arm (executor.run)     : {idle:8.3f} us/step")
    cpu0 = time.process_time()
    wall, cpu1, info = five_minute_task(arm, gains)
    print(
        f"5-minute cell task: {info['tasks']} tasks, busy {info['busy_s']:.0f} s of 300 s; "
        f"wall {wall:.3f} s ({300.0 / wall:.0f}x real time), cpu {cpu1 - cpu0:.3f} s; "
        f"steps {info['steps']}, physics {info['physics']} (fast {info['fast']}), "
        f"idle-skipped {info['skipped']}"
    )


if __name__ == "__main__":
    main()
