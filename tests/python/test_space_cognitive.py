"""Paper 001 §V from Python: the state-variable finder on synthetic data with known
informative variables, the peg-into-corner Gymnasium environment, and ``hrc cognitive``."""

from __future__ import annotations

import csv

import gymnasium
import hrc_cpp.space  # noqa: F401  (registers hrc/PegInCorner-v0)
import lcm
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hrc_cpp import InputError
from hrc_cpp._core import space as core
from hrc_cpp.cli.main import main
from hrc_cpp.space.cognitive import REPRESENTATIONS, TABLE_COLUMNS
from hrc_cpp.space.cognitive_finder import StateVariableFinder
from hypothesis import given, settings
from hypothesis import strategies as st


def synthetic_experience(seed: int, n: int = 1500, d: int = 7, informative=(2, 5)):
    """A chain in which only two variables matter: the reward is given when variable
    ``informative[0]`` of the next state is high; it moves by the action and is pushed by
    ``informative[1]``, which the action drives too. The other variables are noise (some
    of it predictable noise: an AR(1) process independent of the task)."""
    rng = np.random.default_rng(seed)
    a_var, b_var = informative
    s = rng.uniform(-1, 1, (n, d))
    a = rng.integers(0, 4, n)
    nxt = rng.uniform(-1, 1, (n, d))
    for v in range(d):
        if v not in informative:
            nxt[:, v] = 0.5 * s[:, v] + 0.1 * rng.standard_normal(n)  # self-predictable
    step = np.select([a == 0, a == 1], [0.2, -0.2], 0.0)
    nxt[:, b_var] = np.clip(s[:, b_var] + np.select([a == 2, a == 3], [0.2, -0.2], 0.0), -1, 1)
    nxt[:, a_var] = np.clip(s[:, a_var] + step + 0.3 * s[:, b_var], -1, 1)
    reward = (nxt[:, a_var] > 0.6).astype(float)
    return s, a, reward, nxt


def test_finder_recovers_the_informative_variables():
    s, a, r, nxt = synthetic_experience(seed=0)
    dut = StateVariableFinder(random_state=0).fit(s, a, r, nxt)
    assert dut.selected_[0] == 2  # the reward's own variable first
    assert sorted(dut.selected_) == [2, 5]
    assert set(dut.scores_) == {"reward", "next[2]", "next[5]"}


@settings(max_examples=5, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    informative=st.lists(st.integers(0, 6), min_size=2, max_size=2, unique=True),
)
def test_finder_recovers_any_informative_pair(seed, informative):
    s, a, r, nxt = synthetic_experience(seed=seed, informative=tuple(informative))
    dut = StateVariableFinder(random_state=seed).fit(s, a, r, nxt)
    assert sorted(dut.selected_) == sorted(informative)


def test_finder_rejects_unusable_experience():
    s, a, r, nxt = synthetic_experience(seed=1, n=200)
    with pytest.raises(InputError, match="same"):
        StateVariableFinder().fit(s, a, np.zeros_like(r), nxt)
    with pytest.raises(InputError, match="shape"):
        StateVariableFinder().fit(s, a, r, nxt[:, :3])


def test_gym_environment_passes_the_checker_and_its_scripted_push_reaches_the_goal():
    env = gymnasium.make("hrc/PegInCorner-v0")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0, options={"cell": np.array([-3, -3, 0])})
    assert obs.shape == (9,) and env.observation_space.contains(obs)
    # Five +x then five +y steps of 5 mm: 2 cells past the contact on both walls, 20 N.
    rewards, terminated = [], False
    for action in [0] * 5 + [2] * 5:
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
    assert rewards == [0.0] * 9 + [10.0]
    assert terminated and not truncated
    np.testing.assert_allclose(obs[6:8], [-20.0, -20.0], atol=2.0)  # f_x, f_y [N]
    assert list(info["cell"]) == [2, 2, 0]
    with pytest.raises(InputError):
        env.unwrapped.step(7)
    env.close()


def test_same_seed_same_episode():
    def run() -> np.ndarray:
        env = gymnasium.make("hrc/PegInCorner-v0")
        obs, _ = env.reset(seed=4)
        out = [obs]
        for a in [0, 2, 4, 0]:
            out.append(env.step(a)[0])
        return np.array(out)

    np.testing.assert_array_equal(run(), run())


def test_cli_writes_table_log_and_pictures(tmp_path):
    out = tmp_path / "cog"
    rc = main(
        ["cognitive", "--state", "categorized", "full", "--max-seconds", "2", "--out", str(out)]
    )
    assert rc == 0
    with open(out / "table.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == TABLE_COLUMNS
    assert [r["state"] for r in rows] == ["categorized", "full"]
    full = rows[1]
    assert full["converged"] == "False" and full["stop_reason"] == "time budget"
    assert int(full["states"]) == core.StateEncoder.full(core.PegInCorner()).num_states
    assert full["paper"] == "not converged in 50 h"
    assert float(full["seconds"]) < 10.0
    # The learned motion: robot_state_t on HRC_ROBOT_STATE at 100 Hz.
    from hrc_cpp.msg import robot_state_t

    events = list(lcm.EventLog(str(out / "motion_categorized.lcmlog"), "r"))
    assert len(events) > 10
    assert {e.channel for e in events} == {"HRC_ROBOT_STATE"}
    msgs = [robot_state_t.decode(e.data) for e in events]
    assert all(m.num_joints == 3 and m.holding for m in msgs)
    assert np.all(np.diff([m.utime for m in msgs]) == 10_000)
    for name in ("fig8_categorized.png", "fig8_full.png", "fig10_subspaces.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_rejects_an_unknown_state(capsys):
    with pytest.raises(SystemExit):
        main(["cognitive", "--state", "partial"])
    assert "invalid choice" in capsys.readouterr().err
    assert "finder" in REPRESENTATIONS


def test_cli_truss_writes_its_log_and_picture(tmp_path):
    from hrc_cpp.msg import robot_state_t

    out = tmp_path / "truss"
    assert main(["truss", "--out", str(out), "--press-force", "8"]) == 0
    with open(out / "truss.csv") as f:
        rows = list(csv.DictReader(f))
    phases = [r["phase"] for r in rows]
    assert list(dict.fromkeys(phases)) == ["reach", "berthed", "carry", "insert", "latched"]
    # The base recoils while the right hand reaches, then stays berthed.
    reach = [r for r in rows if r["phase"] == "reach"]
    berthed = [r for r in rows if r["phase"] != "reach"]
    assert abs(float(reach[-1]["base_0"]) - float(reach[0]["base_0"])) > 0.005
    assert {round(float(r["base_0"]), 9) for r in berthed} == {
        round(float(berthed[0]["base_0"]), 9)
    }
    # …while the centre of mass stayed where it was (no external force before berthing).
    assert abs(float(reach[-1]["com_0"]) - float(reach[0]["com_0"])) < 1e-4
    # Pressed at 8 N before latching: the wall pushes back along −x.
    insert = [float(r["member_wrench_0"]) for r in rows if r["phase"] == "insert"]
    assert min(insert[-20:]) == pytest.approx(-8.0, abs=0.5)
    events = list(lcm.EventLog(str(out / "truss.lcmlog"), "r"))
    assert {e.channel for e in events} == {"HRC_SPACE_RIGHT_ARM", "HRC_SPACE_LEFT_ARM"}
    left = [robot_state_t.decode(e.data) for e in events if e.channel == "HRC_SPACE_LEFT_ARM"]
    assert left[0].holding and not left[-1].holding
    assert (out / "truss.png").read_bytes()[:4] == b"\x89PNG"


def test_truss_gym_environment_berths_after_reaching_the_handle():
    env = gymnasium.make("hrc/FreeFlyingTruss-v0")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (12,) and not info["berthed"]
    # The hand starts 0.22 m short of the handle's face, straight ahead in x.
    rewards = []
    for _ in range(30):
        obs, reward, terminated, truncated, info = env.step(0 if len(rewards) < 22 else 1)
        rewards.append(reward)
        if terminated:
            break
    assert terminated and info["berthed"] and rewards[-1] == 10.0
    assert len(rewards) == 22
    assert obs[0] < -0.005  # the base recoiled from the reach
    env.close()
