"""Runtime benchmarks: ours, the peer a user would otherwise use, the ratio.

1. Lockstep round trip through LCM's Java TCP hub (tcpq://). Peer: a plain LCM client
   (PyPI ``lcm``) ping-pong through the same hub, what each lockstep tick costs without
   our socket options. Ours: ``hrc_runtime`` processes in lockstep (worker + operator,
   robot; a clock owner), wall time per tick; each tick is two owner -> followers ->
   owner round trips (PREPARE, then RUN: cpp/bus/clock.h), compared per round trip.
   Also our tick with TCP_QUICKACK off (HRC_NO_QUICKACK=1) for reference.
2. The embedded run: one task, every component in one process, 1 kHz Bullet control.
   Peer: pybullet stepping a 3-link SCARA arm at 1 kHz under the same Jacobian-transpose
   PD law (paper 001 §V.B eq. (2)) from a Python loop, for the same simulated time.

    PYTHONPATH=build/rt/stage .venv/bin/python bench/bench_runtime.py [--sim-s 300]
"""

from __future__ import annotations

import argparse
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "python"))
from lcm_hub import free_port, start_hub  # noqa: E402  (the tests' hub helpers)


def start_java_hub() -> tuple[subprocess.Popen, int]:
    port = free_port()
    return start_hub("java", port), port


ECHO = """
import sys, lcm
lc = lcm.LCM(sys.argv[1])
lc.subscribe("PING", lambda ch, data: lc.publish("PONG", data))
while True:
    lc.handle()
"""


def peer_ping_pong(url: str, n: int) -> float:
    """Mean round trip [s] of a plain LCM ping-pong through the hub."""
    import lcm

    echo = subprocess.Popen([sys.executable, "-c", ECHO, url])
    try:
        lc = lcm.LCM(url)
        got: list[bytes] = []
        lc.subscribe("PONG", lambda ch, data: got.append(data))
        # Warm up until the echo answers (it subscribes after connecting).
        for _ in range(100):
            lc.publish("PING", b"w")
            if lc.handle_timeout(100) > 0:
                break
        while lc.handle_timeout(50) > 0:
            pass
        got.clear()
        t0 = time.perf_counter()
        for i in range(n):
            lc.publish("PING", i.to_bytes(8, "little"))
            while len(got) <= i:
                lc.handle_timeout(1000)
        return (time.perf_counter() - t0) / n
    finally:
        echo.kill()
        echo.wait()


def ours_lockstep(exe: str, url: str, sim_s: float, quickack: bool) -> float:
    """Wall time per lockstep tick [s] of hrc_runtime processes through the hub."""
    env = dict(os.environ)
    if not quickack:
        env["HRC_NO_QUICKACK"] = "1"
    common = [
        "--lcm",
        url,
        "--mode",
        "operator",
        "--seed",
        "3",
        "--duration",
        str(sim_s),
        "--no-early-stop",
    ]
    followers = [
        subprocess.Popen([exe, "--component", c, *common], env=env, stderr=subprocess.DEVNULL)
        for c in ("worker", "robot")
    ]
    try:
        t0 = time.perf_counter()
        owner = subprocess.run(
            [
                exe,
                "--clock-owner",
                "--component",
                "none",
                "--expect",
                "worker+operator,robot",
                *common,
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        wall = time.perf_counter() - t0
        if owner.returncode != 0:
            raise RuntimeError(owner.stderr)
        m = re.search(r"(\d+) ticks", owner.stderr)
        ticks = int(m.group(1)) if m else round(sim_s / 0.01)
        return wall / ticks
    finally:
        for f in followers:
            try:
                f.wait(timeout=30)
            except subprocess.TimeoutExpired:
                f.kill()


def ours_embedded(sim_s: float) -> tuple[float, object]:
    from hrc_cpp._core import runtime

    cfg = runtime.RunConfig()
    cfg.mode = "operator"
    cfg.profile = {"base": "average", "name": "average"}
    cfg.seed = 3
    cfg.duration_s = sim_s
    cfg.stop_when_finished = False
    t0 = time.perf_counter()
    s = runtime.EmbeddedRun(cfg).run()
    return time.perf_counter() - t0, s


def peer_pybullet(sim_s: float, moves: list[tuple[float, float, float]]) -> float:
    """pybullet: 3-link SCARA at 1 kHz under tau = -J^T K_P (y - y_r) - K_D qd."""
    import numpy as np
    import pybullet as p

    cid = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setTimeStep(1e-3, physicsClientId=cid)
        lengths = [0.40, 0.35, 0.10]
        masses = [4.0, 2.5, 0.8]
        shapes = [
            p.createCollisionShape(
                p.GEOM_BOX, halfExtents=[ln / 2, 0.03, 0.025], physicsClientId=cid
            )
            for ln in lengths
        ]
        arm = p.createMultiBody(
            baseMass=0,
            basePosition=[0, 0.6, 0.95],
            linkMasses=masses,
            linkCollisionShapeIndices=shapes,
            linkVisualShapeIndices=[-1] * 3,
            linkPositions=[[0, 0, 0], [lengths[0], 0, 0], [lengths[1], 0, 0]],
            linkOrientations=[[0, 0, 0, 1]] * 3,
            linkInertialFramePositions=[[ln / 2, 0, 0] for ln in lengths],
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 3,
            linkParentIndices=[0, 1, 2],
            linkJointTypes=[p.JOINT_REVOLUTE] * 3,
            linkJointAxis=[[0, 0, 1]] * 3,
            physicsClientId=cid,
        )
        for j in range(3):
            p.setJointMotorControl2(arm, j, p.VELOCITY_CONTROL, force=0, physicsClientId=cid)
            p.resetJointState(arm, j, [math.pi / 2, 0.3, -0.3][j], physicsClientId=cid)
        kp = np.diag([2000.0, 2000.0, 60.0])
        kd = np.diag([40.0, 20.0, 2.0])
        l1, l2, l3 = lengths
        steps = int(round(sim_s * 1000))
        goal_i, goal = 0, np.array(moves[0])
        t0 = time.perf_counter()
        for k in range(steps):
            if k % 4000 == 0:
                goal = np.array(moves[goal_i % len(moves)])
                goal_i += 1
            st = p.getJointStates(arm, [0, 1, 2], physicsClientId=cid)
            q = np.array([s[0] for s in st])
            qd = np.array([s[1] for s in st])
            a1, a12, a = q[0], q[0] + q[1], q.sum()
            y = np.array(
                [
                    l1 * math.cos(a1) + l2 * math.cos(a12) + l3 * math.cos(a),
                    l1 * math.sin(a1) + l2 * math.sin(a12) + l3 * math.sin(a),
                    a,
                ]
            )
            jac = np.array(
                [
                    [
                        -l1 * math.sin(a1) - l2 * math.sin(a12) - l3 * math.sin(a),
                        -l2 * math.sin(a12) - l3 * math.sin(a),
                        -l3 * math.sin(a),
                    ],
                    [
                        l1 * math.cos(a1) + l2 * math.cos(a12) + l3 * math.cos(a),
                        l2 * math.cos(a12) + l3 * math.cos(a),
                        l3 * math.cos(a),
                    ],
                    [1.0, 1.0, 1.0],
                ]
            )
            tau = -jac.T @ kp @ (y - goal) - kd @ qd
            p.setJointMotorControlArray(
                arm, [0, 1, 2], p.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=cid
            )
            p.stepSimulation(physicsClientId=cid)
        return time.perf_counter() - t0
    finally:
        p.disconnect(cid)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-s", type=float, default=300.0, help="simulated task time [s]")
    ap.add_argument("--lockstep-s", type=float, default=5.0, help="simulated lockstep time [s]")
    ap.add_argument("--pings", type=int, default=40)
    args = ap.parse_args()
    import hrc_cpp

    exe = str(Path(hrc_cpp.__file__).parent / "bin" / "hrc_runtime")

    hub, port = start_java_hub()
    url = f"tcpq://127.0.0.1:{port}"
    try:
        peer = peer_ping_pong(url, args.pings)
        ours = ours_lockstep(exe, url, args.lockstep_s, quickack=True)
        ours_plain = ours_lockstep(exe, url, min(args.lockstep_s, 2.0), quickack=False)
    finally:
        hub.kill()
        hub.wait()
    print("lockstep through the LCM TCP hub [ms per round trip; a tick is two]")
    print(f"  ours (hrc_runtime lockstep, NODELAY+QUICKACK): {1e3 * ours / 2:8.2f}")
    print(f"  ours without QUICKACK:                         {1e3 * ours_plain / 2:8.2f}")
    print(f"  peer (plain lcm ping-pong):                    {1e3 * peer:8.2f}")
    print(f"  ratio peer / ours:                             {peer / (ours / 2):8.1f}x")
    print(f"  ours per tick:                                 {1e3 * ours:8.2f}")

    wall, s = ours_embedded(args.sim_s)
    moves = [(-0.40, 0.20, -2.36), (0.0, 1.0, 1.57), (0.40, 0.20, -0.79), (0.0, 0.9, 1.57)]
    peer_wall = peer_pybullet(args.sim_s, moves)
    print(f"embedded run, {args.sim_s:.0f} s task, 1 kHz control [s wall]")
    print(
        f"  ours (EmbeddedRun, all components): {wall:8.3f}  (CPU {s.cpu_s:.3f} s; "
        f"physics steps {s.physics_steps}, control periods {s.control_steps}, "
        f"messages {sum(c.published for c in s.messages.values())})"
    )
    print(f"  peer (pybullet arm + PD loop only): {peer_wall:8.3f}")
    print(f"  ratio peer / ours:                  {peer_wall / wall:8.1f}x")
    print(
        f"  target <= 0.5 s: wall {'met' if wall <= 0.5 else 'NOT met'}, "
        f"CPU {'met' if s.cpu_s <= 0.5 else 'NOT met'} (wall includes time the shared "
        f"machine gave to other processes)"
    )


if __name__ == "__main__":
    main()
