"""Re-planning in the cell: a robot task blocked by a box on its path re-plans around it.

The robot task executor of the cell (hrc_cpp._core.robot.RobotTaskExecutor) stops a
motion whose arm comes near a wall and asks the detour planner of paper 001 §IV
(hrc_cpp._core.space.set_detour_planner: Q-learning on a lattice of hand poses, collisions
from the arm's own Bullet world) for a way around; :func:`run_cell_detour` runs the
scenario of docs/space.md (a box across the arc from home to WS3, task "retrieve WS3") and
records the tool's path and each detour, :func:`plot_cell_detour` draws them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hrc_cpp import _core

robot = _core.robot
space = _core.space

#: The box of the scenario: bearing from the arm's base [deg], distance [m], half extents [m].
BOX_BEARING_DEG = -25.0
BOX_DISTANCE_M = 0.62
BOX_HALF_M = (0.15, 0.03, 0.2)
RETRIEVE_WS3 = 3


@dataclass
class CellDetourRun:
    """What the task did: its outcome, the tool's path and the detours it followed."""

    status: str
    message: str
    replans: int
    episodes: int
    replan_seconds: float  # wall clock of the re-plans [s]
    elapsed_s: float  # simulated task time [s]
    touched_box: bool  # the arm's links ever touched the box (Bullet contact test)
    tool_path: np.ndarray = field(repr=False)  # (N, 3) tool pose every 10 ms
    motions: np.ndarray = field(repr=False)  # (N,) motion index (-1 idle)
    detours: list[np.ndarray] = field(repr=False)  # waypoints of each re-plan
    arms_at_replan: list[np.ndarray] = field(repr=False)  # (4, 3) joint points
    box: tuple[np.ndarray, np.ndarray, float] = field(repr=False)  # centre, half, yaw
    nominal_path: np.ndarray = field(repr=False)  # the tool's path without the box


def _run(with_box: bool, params, seed: int, timeout_s: float):
    arm = robot.ScaraParams()
    world = robot.ScaraWorld(arm)
    controller = robot.TaskSpaceController(arm, robot.ControllerParams())
    executor = robot.RobotTaskExecutor(world, controller)
    p = space.DetourParams() if params is None else params
    p.seed = seed
    space.set_detour_planner(executor, p)
    world.add_object(robot.ObjectKind.PRODUCT7, robot.cell_layout()["stations"][2][:2])
    bearing = np.radians(BOX_BEARING_DEG)
    base = np.asarray(arm.base_position)
    center = base + BOX_DISTANCE_M * np.array([np.cos(bearing), np.sin(bearing), 0.0])
    box = world.add_wall(center, BOX_HALF_M, bearing) if with_box else -1
    executor.start(RETRIEVE_WS3)
    path, motions, detours, arms = [], [], [], []
    replans, touched = 0, False
    while executor.busy and world.time_s < timeout_s:
        executor.run(10)
        path.append(world.y)
        motions.append(executor.progress.motion)
        touched |= box >= 0 and box in world.walls_touched(world.q, 0.0)
        if executor.progress.replans > replans:
            replans = executor.progress.replans
            detours.append(np.asarray(executor.detour))
            arms.append(robot.joint_points(arm, world.q))
    return executor, np.asarray(path), np.asarray(motions), detours, arms, touched, center, bearing


def run_cell_detour(
    seed: int = 1, params: object | None = None, timeout_s: float = 90.0
) -> CellDetourRun:
    """Runs "retrieve WS3" with the box across its path (and once without, for the
    nominal path); ``params`` is a hrc_cpp._core.space.DetourParams."""
    nominal = _run(False, params, seed, timeout_s)[1]
    ex, path, motions, detours, arms, touched, center, bearing = _run(True, params, seed, timeout_s)
    p = ex.progress
    return CellDetourRun(
        status=p.status.name,
        message=p.message,
        replans=p.replans,
        episodes=p.replan_episodes,
        replan_seconds=p.replan_seconds,
        elapsed_s=p.elapsed_s,
        touched_box=touched,
        tool_path=path,
        motions=motions,
        detours=detours,
        arms_at_replan=arms,
        box=(center, np.asarray(BOX_HALF_M), bearing),
        nominal_path=nominal,
    )


def plot_cell_detour(path: str | os.PathLike, run: CellDetourRun) -> Path:
    """Top view: the box, the nominal and the re-planned tool paths, each detour's
    waypoints and the arm where it stopped."""
    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    center, half, yaw = run.box
    c, s = np.cos(yaw), np.sin(yaw)
    corners = [center[:2] + np.array([[c, -s], [s, c]]) @ np.array([sx * half[0], sy * half[1]])
               for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]  # fmt: skip
    ax.add_patch(Polygon(corners, closed=True, color="0.35", label="box (Bullet wall)"))
    ax.plot(*run.nominal_path[:, :2].T, "--", color="0.6", lw=1, label="tool path without the box")
    ax.plot(*run.tool_path[:, :2].T, color="tab:blue", lw=1.4, label="tool path, re-planned")
    for k, (wp, arm) in enumerate(zip(run.detours, run.arms_at_replan, strict=True)):
        colour = ("tab:orange", "tab:green", "tab:red")[k % 3]
        ax.plot(*arm[:, :2].T, "-o", color=colour, lw=3, ms=4, alpha=0.8)
        if len(wp):
            ax.plot(*wp[:, :2].T, ":", marker=".", color=colour,
                    label=f"re-plan {k + 1}: detour waypoints")  # fmt: skip
    stations = robot.cell_layout()["stations"]
    for i, name in enumerate(("WS1", "WS2", "WS3", "WS4", "Storage")):
        ax.plot(*stations[i][:2], "k+", ms=8)
        ax.annotate(name, stations[i][:2], textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"retrieve WS3 around a box: {run.replans} re-plans, {run.episodes} episodes",
                 fontsize=10)  # fmt: skip
    ax.legend(fontsize=7, loc="center left")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
