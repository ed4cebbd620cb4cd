"""Benchmark the Q-learning episode loop: ours (C++) vs straightforward pure-Python tabular
Q-learning, on re-planning case 1 of paper 001 §IV.B (729 states, 6 actions).

Both run the same number of episodes (`--episodes`, no early stop) with the paper's
alpha = 0.1, gamma = 0.6, r = 10 and epsilon = 0.1 reduced by 0.99 per episode, from random
start states, on the same Bullet-built table of blocked and goal states. Their random
streams differ, so their step counts differ a little: the ratio is of time per step
(and of total time), in wall time and in CPU time (steadier on a shared machine); then
ours to convergence on the paper's schedule. Prints ours, peer and peer / ours. Not a
timed test.

    PYTHONPATH=build/NAME/stage .venv/bin/python bench/bench_q_learning.py
"""

from __future__ import annotations

import argparse
import random
import time

import numpy as np
from hrc_cpp._core import learning, space
from hrc_cpp.space.replan import lattice_of


def python_q_learning(
    table, shape, starts, episodes: int, seed: int, alpha=0.1, gamma=0.6, eps0=0.1, decay=0.99
):
    """Tabular Q-learning as one would write it in Python: lists, random, a lattice step."""
    nx, ny, nz = shape
    n = nx * ny * nz
    blocked = table.blocked.tolist()
    goal = table.goal.tolist()
    stuck = table.blocked_moves.tolist()
    starts = [int(s) for s in starts]  # free states from which the goal can be reached
    q = [[0.0] * 6 for _ in range(n)]
    rng = random.Random(seed)
    steps = 0

    def neighbour(s: int, a: int) -> int:
        if stuck[s][a]:
            return s
        ix, iy, iz = s // (ny * nz), (s // nz) % ny, s % nz
        c = [ix, iy, iz]
        c[a // 2] += 1 if a % 2 else -1
        if not (0 <= c[0] < nx and 0 <= c[1] < ny and 0 <= c[2] < nz):
            return s
        t = (c[0] * ny + c[1]) * nz + c[2]
        return s if blocked[t] else t

    for episode in range(episodes):
        eps = eps0 * decay**episode
        s = rng.choice(starts)
        while True:
            row = q[s]
            if rng.random() < eps:
                a = rng.randrange(6)
            else:
                best = max(row)
                a = rng.choice([i for i in range(6) if row[i] == best])
            t = neighbour(s, a)
            done = goal[t]
            target = 10.0 if done else gamma * max(q[t])
            row[a] += alpha * (target - row[a])  # paper 001 §IV.A eq. (1)
            steps += 1
            s = t
            if done:
                break
    return np.array(q), steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    scene = space.make_scene(1, args.seed)
    table = space.build_table(scene)
    env = lattice_of(scene, table)
    learner = learning.QLearning(729, 6, learning.QLearningParams(), args.seed)
    runner = learning.EpisodeRunnerParams(max_episodes=args.episodes, stop_on_convergence=False)
    t0, c0 = time.perf_counter(), time.process_time()
    ours = learning.run_q_learning(env, learner, runner, args.seed)
    t_ours, c_ours = time.perf_counter() - t0, time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    q_peer, steps_peer = python_q_learning(
        table, scene.shape, env.start_states, args.episodes, args.seed
    )
    t_peer, c_peer = time.perf_counter() - t0, time.process_time() - c0
    reach_ours = learning.greedy_reaching_starts(env, learner.q_table)
    reach_peer = learning.greedy_reaching_starts(env, learning.QTable(q_peer))
    starts = len(env.start_states)
    print(f"case 1, {args.episodes} episodes (table built in {table.seconds:.3f} s)")
    print(f"{'':<10}{'steps':>10}{'seconds':>10}{'us/step':>10}{'greedy reaches':>16}")
    print(f"{'ours':<10}{ours.steps:>10}{t_ours:>10.4f}{1e6 * t_ours / ours.steps:>10.3f}"
          f"{reach_ours:>10}/{starts}")  # fmt: skip
    print(f"{'python':<10}{steps_peer:>10}{t_peer:>10.4f}{1e6 * t_peer / steps_peer:>10.3f}"
          f"{reach_peer:>10}/{starts}")  # fmt: skip
    per_step = (t_peer / steps_peer) / (t_ours / ours.steps)
    print(f"ratio python / ours: {per_step:.1f}x per step, {t_peer / t_ours:.1f}x total")
    # CPU time is steadier than wall time on a shared machine.
    cpu_ours, cpu_peer = c_ours / ours.steps, c_peer / steps_peer
    print(f"CPU time: ours {1e6 * cpu_ours:.3f} us/step, python {1e6 * cpu_peer:.3f} us/step, "
          f"ratio {cpu_peer / cpu_ours:.1f}x per step")  # fmt: skip
    learner = learning.QLearning(729, 6, learning.QLearningParams(), args.seed)
    t0 = time.perf_counter()
    run = learning.run_q_learning(env, learner, learning.EpisodeRunnerParams(), args.seed)
    print(f"to convergence (paper schedule, stop when every start's greedy path reaches the "
          f"goal): {run.episodes} episodes, {run.steps} steps, converged {run.converged}, "
          f"{1e3 * (time.perf_counter() - t0):.1f} ms wall (table built once before)")  # fmt: skip


if __name__ == "__main__":
    main()
