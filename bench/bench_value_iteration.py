"""Benchmark value iteration on mdptoolbox's layout: ours vs mdptoolbox-hiive.

Ours: hrc_cpp._core.learning.value_iteration(P, R, gamma) (C++ CSR or dense sweeps).
Peer: hiive.mdptoolbox.mdp.ValueIteration(P, R, gamma) with its own defaults
(epsilon 0.01, span stopping rule, Puterman's iteration bound), built and run as a user
would. Random MDPs of 10^3 and 10^4 states, sparse (CSR, `--successors` per row), dense
(the same P as an ndarray: ours sweeps it as CSR after its one checking pass) and full
(dense, every entry non-zero: swept dense); the same policy and sweep count are asserted.
"total" times construction + solve (mdptoolbox checks P and bounds the sweeps in
__init__); "solve" times its run() alone against our whole call.
Prints ours, peer and the ratio peer / ours (> 1: ours is faster). Not a timed test.

    PYTHONPATH=build/NAME/stage .venv/bin/python bench/bench_value_iteration.py
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import scipy.sparse as sp
from hiive.mdptoolbox import mdp as mdptoolbox
from hrc_cpp._core import learning


def random_mdp(states: int, actions: int, successors: int, seed: int):
    rng = np.random.default_rng(seed)
    mats = []
    for _ in range(actions):
        rows = np.repeat(np.arange(states), successors)
        cols = rng.integers(0, states, size=rows.size)
        m = sp.csr_matrix((rng.random(rows.size), (rows, cols)), shape=(states, states))
        mats.append((sp.diags(1.0 / np.asarray(m.sum(axis=1)).ravel()) @ m).tocsr())
    return mats, rng.random((states, actions))


def full_mdp(states: int, actions: int, seed: int):
    """Dense P with every entry non-zero, R in [0, 1)."""
    rng = np.random.default_rng(seed)
    p = rng.random((actions, states, states))
    return p / p.sum(axis=2, keepdims=True), rng.random((states, actions))


clock = time.perf_counter  # --cpu: time.process_time (all threads, steadier when shared)


def best_of(fn, repeats: int):
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = clock()
        out = fn()
        best = min(best, clock() - t0)
    return best, out


def peer_total(p, r, gamma):
    vi = mdptoolbox.ValueIteration(p, r, gamma)
    vi.run()
    return vi


def peer_solve_only(p, r, gamma, repeats):
    best, vi = float("inf"), None
    for _ in range(repeats):
        vi = mdptoolbox.ValueIteration(p, r, gamma)
        t0 = clock()
        vi.run()
        best = min(best, clock() - t0)
    return best, vi


def main() -> None:
    # mdptoolbox's input check compares sparse matrices with 0; scipy warns each time.
    warnings.filterwarnings("ignore", category=sp.SparseEfficiencyWarning)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--actions", type=int, default=4)
    ap.add_argument("--successors", type=int, default=10, help="non-zeros per sparse row")
    ap.add_argument("--gamma", type=float, default=0.95)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--dense-max", type=int, default=10_000, help="largest dense MDP")
    ap.add_argument("--full-max", type=int, default=1_000, help="largest full MDP")
    ap.add_argument("--sizes", default="1000,10000", help="state counts, comma-separated")
    ap.add_argument("--cpu", action="store_true", help="time CPU (all threads), not wall")
    args = ap.parse_args()
    if args.cpu:
        global clock
        clock = time.process_time
    print(
        f"{'case':<16}{'sweeps':>7}{'ours [s]':>11}{'peer [s]':>11}{'ratio':>8}"
        f"{'ours solve':>12}{'peer solve':>12}{'ratio':>8}"
    )
    for states in (int(n) for n in args.sizes.split(",")):
        for kind in ("sparse", "dense", "full"):
            if states > {"sparse": states, "dense": args.dense_max, "full": args.full_max}[kind]:
                continue
            actions = args.actions if kind == "sparse" or states <= 1_000 else 2
            if kind == "full":
                p, r = full_mdp(states, actions, states)
            else:
                mats, r = random_mdp(states, actions, args.successors, states)
                p = mats if kind == "sparse" else np.stack([m.toarray() for m in mats])
            repeats = args.repeats if states <= 1_000 else 1
            t_ours, ours = best_of(
                lambda p=p, r=r: learning.value_iteration(p, r, args.gamma), repeats
            )
            t_peer, peer = best_of(lambda p=p, r=r: peer_total(p, r, args.gamma), repeats)
            s_peer, _ = peer_solve_only(p, r, args.gamma, repeats)
            assert np.array_equal(ours.policy, peer.policy), f"{kind} {states}: policies differ"
            assert ours.iterations == peer.iter, f"{kind} {states}: sweeps differ"
            # Ours has no separate construction: its total is its solve.
            print(
                f"{kind + ' ' + str(states) + 'x' + str(actions):<16}{ours.iterations:>7}"
                f"{t_ours:>11.4f}{t_peer:>11.4f}{t_peer / t_ours:>8.1f}"
                f"{t_ours:>12.4f}{s_peer:>12.4f}{s_peer / t_ours:>8.1f}"
            )


if __name__ == "__main__":
    main()
