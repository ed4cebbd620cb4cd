"""Re-planning cases 1-3 (paper 001 §IV.B) as Gymnasium environments.

A state is a lattice cell of the hand pose (x, y, theta), an action one step to a
neighbour along x, y or theta (6 actions); a step into a body or out of reach leaves the
state unchanged; reaching the notch gives r = 10 and ends the episode. The per-state table
comes from the Bullet world once (hrc_cpp._core.space.build_table); steps run in C++
(learning.LatticeEnvironment).
"""

from __future__ import annotations

from typing import Any

import gymnasium
from gymnasium import spaces

from hrc_cpp._core import space
from hrc_cpp.space.replan import lattice_of


class ReplanEnv(gymnasium.Env):
    """Case ``case`` (1, 2 or 3) of paper 001 §IV.B; ``scene_seed`` draws case 1's
    measurement error. Observations are state indices (Discrete), info carries the cell
    and the hand pose."""

    metadata = {"render_modes": []}

    def __init__(self, case: int = 1, scene_seed: int = 0, measurement_error_m: float = 0.002):
        self.scene = space.make_scene(case, scene_seed, measurement_error_m)
        self.table = space.build_table(self.scene)
        self._lattice = lattice_of(self.scene, self.table)
        self._starts = self._lattice.start_states
        self._poses = self.table.pose
        self.observation_space = spaces.Discrete(self.scene.num_states)
        self.action_space = spaces.Discrete(self._lattice.num_actions)

    def _info(self, state: int) -> dict[str, Any]:
        return {"cell": tuple(self._lattice.cell(state)), "pose": self._poses[state].copy()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        state = int(self._starts[self.np_random.integers(len(self._starts))])
        if options and "state" in options:
            state = int(options["state"])
        self._lattice.set_state(state)
        return state, self._info(state)

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not one of 0..5")
        r = self._lattice.step(int(action))
        return int(r.next_state), float(r.reward), bool(r.done), False, self._info(r.next_state)
