"""Re-planning in the cell through the bindings: a box across a robot task's path."""

from __future__ import annotations

import numpy as np
import pytest
from hrc_cpp import ModelError
from hrc_cpp._core import robot, space
from hrc_cpp.cli import main as cli
from hrc_cpp.space import cell_replan


@pytest.fixture(scope="module")
def run():
    return cell_replan.run_cell_detour(seed=1)


def test_blocked_task_replans_around_the_box_and_ends_done(run):
    assert run.status == "DONE", run.message
    assert run.replans == 2  # the approach, and the carry back past the box
    assert run.episodes > 0
    assert "re-planned 2x" in run.message
    assert not run.touched_box
    # Each detour ends at its motion's target; the first at the pick pose over WS3.
    ws3 = robot.cell_layout()["stations"][2]
    np.testing.assert_allclose(run.detours[0][-1][:2], ws3[:2], atol=1e-9)
    # The tool passed the box's bearing tucked inside it (0.47 m from the base), where the
    # path without the box swept through it.
    base = np.asarray(robot.ScaraParams().base_position)
    rel = run.tool_path[:, :2] - base[:2]
    bearing = np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))
    at_box = np.abs(bearing - cell_replan.BOX_BEARING_DEG) < 1.0
    assert at_box.any()
    assert np.linalg.norm(rel[at_box], axis=1).max() < 0.47
    nominal = run.nominal_path[:, :2] - base[:2]
    nb = np.degrees(np.arctan2(nominal[:, 1], nominal[:, 0]))
    assert (
        np.linalg.norm(nominal[np.abs(nb - cell_replan.BOX_BEARING_DEG) < 1.0], axis=1).min() > 0.47
    )


def test_same_seed_same_run(run):
    again = cell_replan.run_cell_detour(seed=1)
    assert again.message == run.message
    np.testing.assert_array_equal(again.tool_path, run.tool_path)


def test_without_a_planner_the_blocked_task_fails():
    arm = robot.ScaraParams()
    world = robot.ScaraWorld(arm)
    ex = robot.RobotTaskExecutor(world, robot.TaskSpaceController(arm, robot.ControllerParams()))
    world.add_object(robot.ObjectKind.PRODUCT7, robot.cell_layout()["stations"][2][:2])
    b = np.radians(cell_replan.BOX_BEARING_DEG)
    center = np.asarray(arm.base_position) + cell_replan.BOX_DISTANCE_M * np.array(
        [np.cos(b), np.sin(b), 0.0]
    )
    world.add_wall(center, cell_replan.BOX_HALF_M, b)
    ex.start(cell_replan.RETRIEVE_WS3)
    assert ex.run_to_completion(60.0) == robot.ExecStatus.FAILED
    assert "blocked" in ex.progress.message
    assert ex.progress.replans == 0


def test_bad_detour_params_raise_model_error():
    p = space.DetourParams()
    p.theta_cells = 2
    arm = robot.ScaraParams()
    world = robot.ScaraWorld(arm)
    ex = robot.RobotTaskExecutor(world, robot.TaskSpaceController(arm, robot.ControllerParams()))
    with pytest.raises(ModelError, match="theta_cells"):
        space.set_detour_planner(ex, p)


def test_hrc_replan_cell_writes_the_picture(tmp_path, capsys):
    assert cli.main(["replan", "cell", "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "DONE, 2 re-plans" in out
    assert (tmp_path / "cell_detour.png").stat().st_size > 10_000
