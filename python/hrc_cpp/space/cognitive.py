"""Cognitive action by the learning space robot (paper 001 §V): the peg into the corner
learned on three state representations, the state-variable finder, the ``hrc cognitive``
command and the Gymnasium environment ``hrc/PegInCorner-v0``.

The physics, the controller (2), the state encoders and the Q-learning episode loop run in
C++ (``hrc_cpp._core.space``); this module drives them, chooses variables with the
decision-tree finder (hrc_cpp.space.cognitive_finder), writes the table, the LCM log of
the learned motion and the pictures.
"""

from __future__ import annotations

import argparse
import csv
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import lcm
import numpy as np

from hrc_cpp import InputError
from hrc_cpp._core import space as _space
from hrc_cpp._repr import short_repr
from hrc_cpp.analysis.logs import ROBOT_STATE
from hrc_cpp.msg import robot_state_t

#: Variables of the full state (1), in order.
STATE_VARIABLES: tuple[str, ...] = tuple(_space.STATE_VARIABLES)
#: The representations ``hrc cognitive --state`` learns on.
REPRESENTATIONS = ("full", "reduced", "finder", "categorized")
#: Convergence times of paper 001 §V.B–D (Pentium III 500 MHz / Matlab) [s]; None: not
#: converged in 50 h.
PAPER_SECONDS: dict[str, float | None] = {
    "full": None,
    "reduced": 4 * 3600.0,
    "finder": 5 * 3600.0,
    "categorized": 30 * 60.0,
}
PAPER_TIMES = {
    "full": "not converged in 50 h",
    "reduced": "4 h",
    "finder": "5 h (with the finder)",
    "categorized": "30 min",
}
TABLE_COLUMNS = (
    "state",
    "variables",
    "states",
    "steps",
    "episodes",
    "seconds",
    "converged",
    "cpu_seconds",
    "visited_states",
    "stop_reason",
    "paper",
)


# --- learning runs -------------------------------------------------------------------


@dataclass
class CognitiveRun:
    """One representation learned: the table row, the C++ result and its encoder."""

    __repr__ = short_repr

    state: str
    encoder: Any
    result: Any
    seconds: float  # wall-clock, including the finder's experience and fit [s]
    finder: Any | None = None  # the fitted StateVariableFinder
    finder_seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def row(self) -> dict[str, Any]:
        """The row of table.csv."""
        r = self.result
        variables = [STATE_VARIABLES[v] for v in self.encoder.variables]
        if self.state == "categorized":
            variables = ["SS1..SS9", "alpha", "fx", "fy"]
        return {
            "state": self.state,
            "variables": " ".join(variables),
            "states": self.encoder.num_states,
            "steps": r.steps,
            "episodes": r.episodes,
            "seconds": round(self.seconds, 2),
            "converged": bool(r.converged),
            "cpu_seconds": round(r.cpu_seconds + self.extra.get("finder_cpu_seconds", 0.0), 2),
            "visited_states": r.visited_states,
            "stop_reason": r.stop_reason,
            "paper": PAPER_TIMES[self.state],
        }


def find_state_variables(
    env: Any,
    episodes: int = 150,
    steps_per_episode: int = 25,
    seed: int = 1,
    start_margin: int = 2,
) -> Any:
    """Random-action experience near the corner (C++), then the decision-tree finder
    (a fitted hrc_cpp.space.cognitive_finder.StateVariableFinder)."""
    # Lazy: scikit-learn takes seconds to load; `hrc` imports this module for every command.
    from hrc_cpp.space.cognitive_finder import StateVariableFinder

    e = _space.collect_experience(
        env,
        episodes,
        steps_per_episode,
        env.params.settled_sampling_s,
        10.0,
        seed,
        start_margin,
    )
    return StateVariableFinder(random_state=seed).fit(
        e["state"], e["action"], e["reward"], e["next_state"]
    )


def learn(
    state: str,
    seed: int = 1,
    max_episodes: int = 100000,
    max_seconds: float = 600.0,
    env: Any | None = None,
    finder_episodes: int = 150,
) -> CognitiveRun:
    """Learn the peg into the corner on one representation (paper 001 §V.B–D).

    ``state`` is ``full`` (state (1), sampled every 20 ms), ``reduced`` (state (3), sampled
    after the controller settles), ``finder`` (the variables StateVariableFinder chooses,
    settled sampling) or ``categorized`` (contact subspaces SS1..SS9). The budget
    (``max_episodes``, ``max_seconds`` of learning) stops a run that has not converged.
    """
    if state not in REPRESENTATIONS:
        raise InputError(f"unknown state representation {state!r}: use one of {REPRESENTATIONS}")
    env = env if env is not None else _space.PegInCorner()
    t0 = time.perf_counter()
    finder = None
    extra: dict[str, Any] = {}
    if state == "full":
        encoder = _space.StateEncoder.full(env)
    elif state == "reduced":
        encoder = _space.StateEncoder.reduced(env)
    elif state == "categorized":
        encoder = _space.StateEncoder.categorized(env)
    else:
        c0 = time.process_time()
        finder = find_state_variables(env, episodes=finder_episodes, seed=seed)
        extra["finder_cpu_seconds"] = time.process_time() - c0
        encoder = _space.StateEncoder.from_variables(
            env, sorted(finder.selected_), env.params.settled_sampling_s, "finder"
        )
    finder_s = time.perf_counter() - t0
    params = _space.CognitiveLearningParams()
    params.seed = seed
    params.max_episodes = max_episodes
    params.max_seconds = max_seconds
    result = _space.learn_peg_in_corner(env, encoder, params)
    return CognitiveRun(
        state=state,
        encoder=encoder,
        result=result,
        seconds=time.perf_counter() - t0,
        finder=finder,
        finder_seconds=finder_s,
        extra=extra,
    )


# --- outputs -------------------------------------------------------------------------


def write_table(path: Path, runs: list[CognitiveRun]) -> None:
    """table.csv: one row per representation, the paper's time beside ours."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=TABLE_COLUMNS)
        w.writeheader()
        for run in runs:
            w.writerow(run.row())


def write_motion_log(path: Path, trace: dict[str, np.ndarray], every: int = 10) -> int:
    """The learned motion as robot_state_t on HRC_ROBOT_STATE (every ``every``-th control
    period: 100 Hz from the 1 kHz controller). Returns the number of messages."""
    log = lcm.EventLog(str(path), "w", overwrite=True)
    n = 0
    for i in range(0, len(trace["utime"]), every):
        m = robot_state_t()
        m.utime = int(trace["utime"][i])
        m.num_joints = 3
        for name in ("q", "qd", "tau", "y", "y_ref", "wrench"):
            setattr(m, name, [float(v) for v in trace[name][i]])
        m.task = 0
        m.motion = -1
        m.holding = True
        m.speed_scale = 1.0
        m.separation_m = float("inf")
        log.write_event(m.utime, ROBOT_STATE, m.encode())
        n += 1
    log.close()
    return n


def plot_motion(path: Path, env: Any, rollout: dict[str, Any], title: str) -> None:
    """Fig. 8 counterpart: the component's outline in the corner at every learning step,
    and the wall forces, moment and contact subspace over the motion."""
    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon, Rectangle

    p = env.params
    corner = np.asarray(env.corner)
    tr = rollout["trace"]
    t = (tr["utime"] - tr["utime"][0]) * 1e-6
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.6))
    span = p.wall_length_m * 0.45
    ax.add_patch(Rectangle((corner[0], corner[1] - span), 0.02, span + 0.02, color="0.6"))
    ax.add_patch(Rectangle((corner[0] - span, corner[1]), span + 0.02, 0.02, color="0.6"))
    l3, w = p.arm.link_length[2], 0.5 * p.arm.link_width
    states = rollout["states"]
    for k, s in enumerate(states):
        x, y, a = s[0], s[1], s[2]
        u, n = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
        tip = np.array([x, y])
        box = [tip + w * n, tip - w * n, tip - l3 * u - w * n, tip - l3 * u + w * n]
        shade = 0.25 + 0.75 * k / max(len(states) - 1, 1)
        ax.add_patch(Polygon(box, fill=False, color=plt.cm.viridis(shade), lw=1))
    ax.plot(tr["y"][:, 0], tr["y"][:, 1], "k-", lw=0.8, label="tool point")
    ax.plot(tr["y_ref"][:, 0], tr["y_ref"][:, 1], "r:", lw=0.8, label="reference $y_r$")
    ax.set_xlim(corner[0] - span, corner[0] + 0.02)
    ax.set_ylim(corner[1] - span, corner[1] + 0.02)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(title, fontsize=10)
    bx.plot(t, tr["wrench"][:, 0], label="$f_x$ [N]")
    bx.plot(t, tr["wrench"][:, 1], label="$f_y$ [N]")
    bx.plot(t, 10 * tr["wrench"][:, 2], label="10 $n_z$ [N m]")
    bx.axhline(-p.target_force_n, color="0.5", ls="--", lw=0.8, label="target $f$")
    step_t = np.arange(len(states)) * t[-1] / max(len(states) - 1, 1)
    cx = bx.twinx()
    cx.step(step_t, rollout["subspaces"], "k:", where="post", lw=0.8)
    cx.set_ylabel("contact subspace SS")
    cx.set_ylim(0.5, 9.5)
    bx.set_xlabel("time [s]")
    bx.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_subspaces(path: Path, transitions: np.ndarray) -> None:
    """Fig. 10 counterpart: how many learning steps moved from SSi to SSj."""
    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4.4))
    im = ax.imshow(np.log10(1 + transitions), cmap="Blues")
    labels = [f"SS{i}" for i in range(1, 10)]
    ax.set_xticks(range(9), labels, fontsize=8)
    ax.set_yticks(range(9), labels, fontsize=8)
    ax.set_xlabel("to")
    ax.set_ylabel("from")
    for i in range(9):
        for j in range(9):
            if transitions[i, j]:
                ax.text(j, i, str(int(transitions[i, j])), ha="center", va="center", fontsize=6)
    fig.colorbar(im, ax=ax, label="log10(1 + steps)")
    ax.set_title("Connections of the contact subspaces", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_cognitive(
    states: list[str],
    out: Path,
    seed: int = 1,
    max_episodes: int = 100000,
    max_seconds: float = 600.0,
    finder_episodes: int = 150,
) -> list[CognitiveRun]:
    """``hrc cognitive``: learn on each representation, write table.csv, and for each the
    LCM log and picture of the greedy motion from the first start cell."""
    out.mkdir(parents=True, exist_ok=True)
    env = _space.PegInCorner()
    runs = []
    for state in states:
        run = learn(state, seed, max_episodes, max_seconds, env, finder_episodes)
        runs.append(run)
        rollout = _space.greedy_rollout(
            env, run.encoder, run.result.q, env.start_cells[0], 60, True
        )
        run.extra["rollout_reached_goal"] = bool(rollout["reached_goal"])
        run.extra["messages"] = write_motion_log(out / f"motion_{state}.lcmlog", rollout["trace"])
        title = f"{state}: {'reached the goal' if rollout['reached_goal'] else 'not reached'}"
        plot_motion(out / f"fig8_{state}.png", env, rollout, title)
        if state == "categorized":
            plot_subspaces(out / "fig10_subspaces.png", np.asarray(run.result.subspace_transitions))
        write_table(out / "table.csv", runs)
    return runs


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hrc cognitive`` to the ``hrc`` parser."""
    p = sub.add_parser(
        "cognitive",
        help="paper 001 §V: learn the peg into the corner on a state representation",
        description="Learn the peg-into-corner task (paper 001 §V) by Q-learning on the "
        "full state (1), the reduced state (3), the variables a decision-tree finder "
        "chooses, or the contact subspaces SS1..SS9; write table.csv beside the paper's "
        "times, an LCM log and a picture of each learned motion.",
    )
    p.add_argument(
        "--state",
        nargs="+",
        choices=(*REPRESENTATIONS, "all"),
        default=["all"],
        metavar="STATE",
        help=f"representations to learn on: {', '.join(REPRESENTATIONS)} or all (the default)",
    )
    p.add_argument("--seed", type=int, default=1, help="seed of every random draw")
    p.add_argument("--out", type=Path, default=Path("out/cognitive"), help="output directory")
    p.add_argument(
        "--max-episodes", type=int, default=100000, help="episode budget per representation"
    )
    p.add_argument(
        "--max-seconds",
        type=float,
        default=600.0,
        metavar="S",
        help="wall-clock budget of learning per representation [s]",
    )
    p.add_argument(
        "--finder-episodes",
        type=int,
        default=150,
        help="random-action episodes (25 steps) the finder learns from",
    )
    p.set_defaults(func=cmd_cognitive)


def cmd_cognitive(args: argparse.Namespace) -> int:
    states = list(REPRESENTATIONS) if "all" in args.state else list(dict.fromkeys(args.state))
    runs = run_cognitive(
        states, args.out, args.seed, args.max_episodes, args.max_seconds, args.finder_episodes
    )
    for run in runs:
        r = run.row()
        print(
            f"{r['state']:>12}: {r['states']:>7} states, {r['episodes']} episodes, "
            f"{r['steps']} steps, {r['seconds']} s, "
            f"{'converged' if r['converged'] else 'NOT converged (' + r['stop_reason'] + ')'}"
            f"  [paper: {r['paper']}]"
        )
    print(f"wrote {args.out / 'table.csv'}")
    return 0


# --- Gymnasium -----------------------------------------------------------------------

#: Bounds of the observation (1) [m, m, rad, m/s, m/s, rad/s, N, N, N m].
OBS_HIGH = np.array([5.0, 5.0, 4 * np.pi, 20.0, 20.0, 200.0, 2000.0, 2000.0, 200.0])


class PegInCornerEnv(gymnasium.Env):
    """``hrc/PegInCorner-v0``: paper 001 §V.B as a Gymnasium environment.

    Observation: the state (1) [x, y, α, ẋ, ẏ, α̇, f_x, f_y, n_z] measured after each
    sampling time (Box, float64). Action: Discrete(6), δy_r = +x, −x, +y, −y, +α, −α.
    Reward 10 at the goal (paper 001 §IV.B: r = 10), which ends the episode.
    """

    metadata = {"render_modes": []}

    def __init__(self, sampling_s: float | None = None, params: Any | None = None) -> None:
        self._env = _space.PegInCorner(params if params is not None else _space.PegInCornerParams())
        self.sampling_s = float(sampling_s or self._env.params.settled_sampling_s)
        self.observation_space = gymnasium.spaces.Box(-OBS_HIGH, OBS_HIGH, dtype=np.float64)
        self.action_space = gymnasium.spaces.Discrete(6)
        self._starts = [np.asarray(c) for c in self._env.start_cells]

    def _obs(self, s: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(s, dtype=np.float64), -OBS_HIGH, OBS_HIGH)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        cell = (options or {}).get("cell")
        if cell is None:
            cell = self._starts[int(self.np_random.integers(len(self._starts)))]
        self._env.reset(np.asarray(cell, dtype=np.int32))
        return self._obs(self._env.observe()), {"cell": np.array(self._env.cell)}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise InputError(f"action {action!r} is not one of 0..5 (+x, -x, +y, -y, +a, -a)")
        s = self._env.step(int(action), self.sampling_s)
        goal = bool(self._env.at_goal(s))
        return self._obs(s), 10.0 if goal else 0.0, goal, False, {"cell": np.array(self._env.cell)}

    @property
    def peg(self) -> Any:
        """The C++ PegInCorner underneath."""
        return self._env


def register_environments() -> None:
    """Register ``hrc/PegInCorner-v0`` and ``hrc/FreeFlyingTruss-v0`` with Gymnasium (once)."""
    for env_id, entry in (
        ("hrc/PegInCorner-v0", "hrc_cpp.space.cognitive:PegInCornerEnv"),
        ("hrc/FreeFlyingTruss-v0", "hrc_cpp.space.truss:FreeFlyingTrussEnv"),
    ):
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry, max_episode_steps=200)


register_environments()
