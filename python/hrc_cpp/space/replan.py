"""Learn re-planning cases 1-3 (paper 001 §IV.B) and write Table 1, the motion's LCM log
and its picture.

The learning runs in C++ (hrc_cpp._core.space.run_replan): the case's table of blocked and
goal states is computed once with Bullet, then Q-learning episodes (paper 001 §IV.A eq. (1))
run on it until the convergence test of learning.EpisodeRunnerParams passes.
"""

from __future__ import annotations

import csv
import logging
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lcm
import numpy as np

from hrc_cpp._core import learning, space
from hrc_cpp._repr import short_repr
from hrc_cpp.analysis.logs import ROBOT_STATE
from hrc_cpp.msg import robot_state_t

logger = logging.getLogger(__name__)

CASES = (1, 2, 3)

#: Paper 001 §IV.B: alpha = 0.1, gamma = 0.6, r = 10, epsilon = 0.1 reduced gradually to
#: deterministic (by 0.99 per episode, until <= 1e-3).
PAPER_PARAMS = {
    "alpha": 0.1,
    "gamma": 0.6,
    "epsilon": 0.1,
    "epsilon_decay": 0.99,
    "deterministic_epsilon": 1e-3,
    "stable_episodes": 20,
    "max_episodes": 100_000,
    "measurement_error_mm": 2.0,
}

TABLE_COLUMNS = [
    "case", "states", "actions", "steps", "episodes", "seconds", "converged",
    "goal_from_all_starts", "seed", "shortest_from_starts", "table_seconds",
    "paper_states", "paper_steps", "paper_episodes", "paper_seconds",
]  # fmt: skip


@dataclass
class CaseResult:
    """One learned case: its Table 1 row and what is needed to show the motion."""

    __repr__ = short_repr

    row: dict[str, object]
    result: space.ReplanResult = field(repr=False)


def _params(overrides: dict[str, float] | None):
    p = dict(PAPER_PARAMS)
    p.update({k: v for k, v in (overrides or {}).items() if v is not None})
    q = learning.QLearningParams(
        alpha=p["alpha"], gamma=p["gamma"], epsilon_initial=p["epsilon"],
        epsilon_decay=p["epsilon_decay"], epsilon_min=0.0,
    )  # fmt: skip
    runner = learning.EpisodeRunnerParams(
        max_episodes=int(p["max_episodes"]), stable_episodes=int(p["stable_episodes"])
    )
    runner.deterministic_epsilon = p["deterministic_epsilon"]
    return p, q, runner


def lattice_of(scene, table) -> learning.LatticeEnvironment:
    """The C++ lattice environment of a scene's Bullet-built table."""
    return learning.LatticeEnvironment(
        list(scene.shape),
        table.blocked.tolist(),
        table.goal.tolist(),
        scene.goal_reward,
        table.blocked_moves.ravel().tolist(),
    )


def run_case(
    case: int,
    seed: int = 1,
    params: dict[str, float] | None = None,
    progress: Callable[[object], None] | None = None,
) -> CaseResult:
    """Learn case ``case`` (1, 2, 3) with the paper's parameters, or ``params`` overriding
    any of :data:`PAPER_PARAMS`; ``progress`` is called every 100 episodes with the run."""
    if case not in CASES:
        raise ValueError(f"case {case!r} does not exist: use 1, 2 or 3 (paper 001 §IV.B)")
    p, q, runner = _params(params)
    scene = space.make_scene(case, seed, p["measurement_error_mm"] * 1e-3)
    res = space.run_replan(scene, q, runner, seed, progress)
    run = res.run
    env = lattice_of(scene, res.table)
    dist = env.distances_to_goal()
    table = learning.QTable(res.q)
    starts = env.start_states
    shortest = sum(
        len(learning.greedy_path(env, table, int(s), scene.num_states)) - 1 == dist[s]
        for s in starts
    )
    paper = space.paper_table1(case)
    row = {
        "case": case,
        "states": scene.num_states,
        "actions": 6,
        "steps": run.steps,
        "episodes": run.episodes,
        "seconds": round(run.seconds, 4),
        "converged": run.converged,
        "goal_from_all_starts": run.goal_from_all_starts,
        "seed": seed,
        "shortest_from_starts": round(shortest / len(starts), 4),
        "table_seconds": round(res.table.seconds, 4),
        "paper_states": paper.states,
        "paper_steps": paper.steps,
        "paper_episodes": paper.episodes,
        "paper_seconds": paper.seconds,
    }
    return CaseResult(row=row, result=res)


def write_table(path: str | os.PathLike, rows: Sequence[dict[str, object]]) -> Path:
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=TABLE_COLUMNS)
        w.writeheader()
        w.writerows(rows)
    return path


def write_spread(path: str | os.PathLike, rows: Sequence[dict[str, Any]]) -> Path:
    """Mean, standard deviation, min and max over seeds of steps, episodes, seconds."""
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "seeds", "quantity", "mean", "std", "min", "max", "paper"])
        for case in sorted({r["case"] for r in rows}):
            mine = [r for r in rows if r["case"] == case]
            for q in ("steps", "episodes", "seconds"):
                v = np.array([float(r[q]) for r in mine])
                w.writerow([case, len(mine), q, f"{v.mean():.4g}", f"{v.std():.4g}",
                            f"{v.min():.4g}", f"{v.max():.4g}", mine[0][f"paper_{q}"]])  # fmt: skip
            conv = sum(bool(r["converged"]) for r in mine)
            w.writerow([case, len(mine), "converged", conv / len(mine), "", "", "", ""])
    return path


def write_motion_log(path: str | os.PathLike, execution) -> Path:
    """The executed motion as robot_state_t on HRC_ROBOT_STATE (lcm.EventLog)."""
    path = Path(path)
    series = {k: execution.series(k) for k in ("q", "qd", "tau", "y", "y_ref", "wrench")}
    log = lcm.EventLog(str(path), "w", overwrite=True)
    try:
        for i, utime in enumerate(execution.utime):
            m = robot_state_t()
            m.utime = int(utime)
            m.num_joints = 3
            m.q, m.qd, m.tau = (list(series[k][i]) for k in ("q", "qd", "tau"))
            m.y, m.y_ref, m.wrench = (list(series[k][i]) for k in ("y", "y_ref", "wrench"))
            m.task = 0
            m.motion = int(execution.waypoint[i])
            m.holding = True
            m.speed_scale = 1.0
            m.separation_m = math.inf
            log.write_event(m.utime, ROBOT_STATE, m.encode())
    finally:
        log.close()
    return path


def plot_motion(path: str | os.PathLike, res, execution) -> Path:
    """Counterpart of paper 001 Figs 4-7: the arm along the learned motion among the
    scene's bodies (left) and the hand's x, y, theta over the motion (right, Fig. 6)."""
    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    scene, table = res.scene, res.table
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5.5))
    colours = {"notch_bottom": "tab:gray", "notch_side": "tab:gray",
               "diagonal": "tab:red", "obstacle": "tab:red"}  # fmt: skip
    for b in scene.boxes:
        c, s = math.cos(b.yaw), math.sin(b.yaw)
        hx, hy = b.half_extents
        corners = [(sx * hx, sy * hy) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        pts = [(b.center[0] + c * x - s * y, b.center[1] + s * x + c * y) for x, y in corners]
        ax.add_patch(Polygon(pts, closed=True, color=colours.get(b.role, "k"), alpha=0.7))
    q = execution.series("q")
    picks = np.unique(np.linspace(0, len(q) - 1, 12).astype(int))
    for k, i in enumerate(picks):
        arm = space.arm_points(q[i])
        ax.plot(arm[:, 0], arm[:, 1], "-o", color=plt.cm.viridis(k / max(1, len(picks) - 1)),
                lw=1.5, ms=3)  # fmt: skip
    y = execution.series("y")
    ax.plot(y[:, 0], y[:, 1], "k-", lw=1, label="hand")
    poses = table.pose[res.path]
    ax.plot(poses[:, 0], poses[:, 1], "b.", label="learned lattice path")
    free = ~table.blocked
    ax.plot(table.pose[free, 0], table.pose[free, 1], ",", color="0.6")
    if scene.case_number == 1:
        ax.plot(*scene.measured_node[:2], "r+", ms=12, label="node measured by vision")
    ax.plot(*scene.true_node[:2], "gx", ms=10, label="node (true)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Case {scene.case_number}: learned motion")
    ax.legend(loc="lower left", fontsize=8)
    t = (execution.utime - execution.utime[0]) * 1e-6
    bx.plot(t, y[:, 0], label="x [m]")
    bx.plot(t, y[:, 1], label="y [m]")
    bx.plot(t, np.degrees(y[:, 2]) / 100.0, label="theta [100 deg]")
    bx.set_xlabel("time [s]")
    bx.set_title("Hand position and orientation (cf. Fig. 6)")
    bx.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_outputs(out: str | os.PathLike, case_result: CaseResult, stem: str) -> dict[str, Any]:
    """Execute the learned motion on the Bullet arm; write ``stem``.lcmlog and ``stem``.png."""
    out = Path(out)
    res = case_result.result
    ex = space.execute_path(res.scene, res.table, res.path.tolist())
    return {
        "log": write_motion_log(out / f"{stem}.lcmlog", ex),
        "png": plot_motion(out / f"{stem}.png", res, ex),
        "in_notch": ex.in_notch,
    }


def stderr_progress(case: int, seed: int) -> Callable[[object], None]:
    """A progress callback for run_replan logging each report at INFO."""

    def report(run) -> None:
        logger.info("case %d seed %d: %d episodes, %d steps, %.2f s",
                 case, seed, run.episodes, run.steps, run.seconds)  # fmt: skip

    return report
