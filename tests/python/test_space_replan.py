"""Re-planning cases of paper 001 §IV.B: the bindings, ``hrc replan``, the Gymnasium envs."""

from __future__ import annotations

import csv

import gymnasium
import hrc_cpp.space  # noqa: F401  (registers the environments)
import lcm
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hrc_cpp import InputError
from hrc_cpp._core import space
from hrc_cpp.cli import main as cli
from hrc_cpp.msg import robot_state_t
from hrc_cpp.space import replan


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_case1_lattice_and_notch_match_the_paper():
    scene = space.make_scene(1, 0, 0.0)
    assert scene.num_states == 9**3
    np.testing.assert_allclose(scene.spacing, [0.02, 0.02, np.radians(2.0)])
    table = space.build_table(scene)
    # The centre cell is the node pose: the component's tip meets the notch bottom.
    centre = (4 * 9 + 4) * 9 + 4
    assert table.goal[centre]
    assert table.blocked[centre + 81]  # one column over: into a side wall
    np.testing.assert_allclose(table.pose[centre], scene.true_node, atol=1e-12)


def test_case1_learns_and_reaches_the_goal_from_every_start():
    res = replan.run_case(1, seed=3)
    row = res.row
    assert row["states"] == 729 and row["actions"] == 6
    assert row["converged"] and row["goal_from_all_starts"]
    assert row["episodes"] >= 459  # epsilon 0.1 * 0.99^n <= 1e-3
    assert row["steps"] > row["episodes"]
    assert res.result.table.goal[res.result.path[-1]]
    assert (row["paper_steps"], row["paper_episodes"]) == (33666, 1041)


def test_cli_case1_writes_table_log_and_picture(tmp_path):
    out = tmp_path / "r"
    assert cli.main(["replan", "case1", "--seed", "2", "--out", str(out), "--quiet"]) == 0
    rows = read_rows(out / "table.csv")
    assert list(rows[0])[:8] == ["case", "states", "actions", "steps", "episodes", "seconds",
                                 "converged", "goal_from_all_starts"]  # fmt: skip
    assert rows[0]["case"] == "1" and rows[0]["converged"] == "True"
    assert rows[0]["paper_seconds"] == "3.0"
    events = list(lcm.EventLog(str(out / "case1_motion.lcmlog"), "r"))
    assert len(events) > 50 and {e.channel for e in events} == {"HRC_ROBOT_STATE"}
    last = robot_state_t.decode(events[-1].data)
    scene = space.make_scene(1, 2)
    assert last.num_joints == 3
    # The hand ends at the learned goal pose, in the node's notch.
    assert np.hypot(*(np.array(last.y[:2]) - scene.true_node[:2])) < 0.015
    assert (out / "case1_motion.png").stat().st_size > 10_000


def test_same_seed_same_table_and_spread_over_seeds(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    argv = ["replan", "case1", "--seed", "5", "--seeds", "2", "--no-motion", "--quiet",
            "--max-episodes", "700"]  # fmt: skip
    assert cli.main([*argv, "--out", str(a)]) == 0
    assert cli.main([*argv, "--out", str(b)]) == 0
    ra, rb = read_rows(a / "table.csv"), read_rows(b / "table.csv")
    assert len(ra) == 2 and ra[0]["seed"] == "5" and ra[1]["seed"] == "6"
    for x, y in zip(ra, rb, strict=True):
        x.pop("seconds"), y.pop("seconds"), x.pop("table_seconds"), y.pop("table_seconds")
        assert x == y
    assert ra[0]["steps"] != ra[1]["steps"]
    spread = read_rows(a / "spread.csv")
    assert {r["quantity"] for r in spread} == {"steps", "episodes", "seconds", "converged"}


def test_cli_flags_override_the_paper_parameters(tmp_path):
    out = tmp_path / "o"
    argv = ["replan", "case1", "--out", str(out), "--no-motion", "--quiet",
            "--max-episodes", "5"]  # fmt: skip
    assert cli.main(argv) == 0
    row = read_rows(out / "table.csv")[0]
    assert row["episodes"] == "5" and row["converged"] == "False"


def test_bad_case_is_a_clear_error():
    with pytest.raises(InputError, match="use 1, 2 or 3"):
        space.make_scene(7, 0)
    with pytest.raises(ValueError, match="use 1, 2 or 3"):
        replan.run_case(4)


@pytest.mark.parametrize("case", [1, 2, 3])
def test_gymnasium_environments_pass_the_checker(case):
    env = gymnasium.make(f"hrc/ReplanCase{case}-v0")
    check_env(env.unwrapped)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert set(info) == {"cell", "pose"}
    env.close()


def test_gymnasium_episode_ends_with_the_papers_reward():
    env = gymnasium.make("hrc/ReplanCase1-v0").unwrapped
    goal = int(np.flatnonzero(env.table.goal)[0])
    ix, iy, it = env._lattice.cell(goal)
    before = env._lattice.state_of([ix, iy - 1, it])  # the row before the notch bottom
    env.reset(seed=0, options={"state": before})
    obs, reward, terminated, truncated, _ = env.step(3)  # +y
    assert (obs, reward, terminated, truncated) == (goal, 10.0, True, False)
