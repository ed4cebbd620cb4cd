"""Benchmark the learning core against what a user would otherwise write with numpy.

1. Value iteration (paper 000 eqs. (1)-(2)) on a random dense MDP: ours
   (hrc_cpp._core.learning.value_iteration) vs a vectorised numpy implementation of the
   same sweep and stopping rule. Both must give the same V.
2. Tabular Q-learning updates (paper 000 eq. (3)) driven from Python: ours
   (QLearning.update through the binding) vs the same update on a numpy array.

Prints ours, peer and the ratio peer / ours (> 1: ours is faster). Not a timed test.

    PYTHONPATH=build/NAME/stage .venv/bin/python bench/bench_learning.py [--states 300]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from hrc_cpp._core import learning


def numpy_value_iteration(p: np.ndarray, r: np.ndarray, gamma: float, tol: float) -> np.ndarray:
    expected_r = np.einsum("ask,ask->as", p, r)
    v = np.zeros(p.shape[1])
    while True:
        q = expected_r + gamma * (p @ v)
        v_next = q.max(axis=0)
        residual = np.abs(v_next - v).max()
        v = v_next
        if residual < tol:
            return v


def best_of(fn, repeats: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=300)
    ap.add_argument("--actions", type=int, default=8)
    ap.add_argument("--gamma", type=float, default=0.95)
    ap.add_argument("--updates", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)

    ns, na = args.states, args.actions
    p = rng.random((na, ns, ns))
    p /= p.sum(axis=2, keepdims=True)
    r = rng.uniform(-1.0, 1.0, (na, ns, ns))
    mdp = learning.Mdp(p, r)
    tol = 1e-8
    t_ours, res = best_of(lambda: learning.value_iteration(mdp, args.gamma, tol), args.repeats)
    t_peer, v_peer = best_of(lambda: numpy_value_iteration(p, r, args.gamma, tol), args.repeats)
    err = float(np.abs(res.value - v_peer).max())
    print(
        f"value iteration {ns} states x {na} actions, gamma {args.gamma}: "
        f"ours {t_ours * 1e3:.1f} ms, numpy {t_peer * 1e3:.1f} ms, "
        f"ratio {t_peer / t_ours:.2f}, max |dV| {err:.1e}, sweeps {res.iterations}"
    )

    n = args.updates
    s = rng.integers(0, ns, n)
    a = rng.integers(0, na, n)
    s2 = rng.integers(0, ns, n)
    rew = rng.uniform(-1.0, 1.0, n)
    params = learning.QLearningParams(alpha=0.1, gamma=0.6)  # paper 001 §IV.A
    s_l, a_l, s2_l, r_l = s.tolist(), a.tolist(), s2.tolist(), rew.tolist()

    def ours() -> np.ndarray:
        dut = learning.QLearning(ns, na, params, seed=args.seed)
        update = dut.update
        for i in range(n):
            update(s_l[i], a_l[i], r_l[i], s2_l[i])
        return dut.q

    def peer() -> np.ndarray:
        q = np.zeros((ns, na))
        alpha, gamma = params.alpha, params.gamma
        for i in range(n):
            si, ai = s_l[i], a_l[i]
            q[si, ai] += alpha * (r_l[i] + gamma * q[s2_l[i]].max() - q[si, ai])
        return q

    t_ours, q_ours = best_of(ours, args.repeats)
    t_peer, q_peer = best_of(peer, args.repeats)
    err = float(np.abs(q_ours - q_peer).max())
    print(
        f"Q-learning {n} updates from Python: ours {t_ours * 1e3:.0f} ms, "
        f"numpy {t_peer * 1e3:.0f} ms, ratio {t_peer / t_ours:.2f}, max |dQ| {err:.1e}"
    )


if __name__ == "__main__":
    main()
