"""hrc run end to end on the C++ runtime, and the access accuracy it reports."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hrc_cpp import InputError
from hrc_cpp._core import runtime
from hrc_cpp.analysis import logs
from hrc_cpp.bundle.model import CellModel
from hrc_cpp.cli import main as cli
from hrc_cpp.runs import study


def test_access_accuracy_known_answers():
    """The runtime's rule, by hand: a visit is recognized when an access of an SKT at its
    station overlaps it at all."""
    visits = [("WS1", 0.0, 4.0), ("WS2", 5.0, 30.0), ("WS3", 31.0, 33.0)]
    stations = ["WS1", "WS2", "WS3"]
    perfect = [(0, 0.0, 4.0), (1, 5.0, 30.0), (2, 31.0, 33.0)]

    def rate(visits, work_log, stations):
        return runtime.access_accuracy(visits, work_log, stations).rate

    assert rate(visits, perfect, stations) == 1.0
    assert rate(visits, [], stations) == 0.0
    assert math.isnan(rate([], perfect, stations))
    wrong = [(1, 0.0, 4.0), (0, 5.0, 30.0), (2, 31.0, 33.0)]
    assert rate(visits, wrong, stations) == pytest.approx(1 / 3)
    partly = [(0, 2.0, 4.0), (1, 5.0, 6.0), (2, 33.5, 34.0)]  # overlaps, 4 %, none
    assert rate(visits, partly, stations) == pytest.approx(2 / 3)
    assert math.isnan(rate(visits, perfect, [None, None, None]))
    acc = runtime.access_accuracy(visits, partly + [(1, 40.0, 41.0)], stations)
    assert (acc.visits, acc.recognized, acc.accesses, acc.false_accesses) == (3, 2, 4, 2)
    with pytest.raises(InputError, match="unknown station"):
        runtime.access_accuracy([("WS9", 0.0, 1.0)], [], stations)


def assert_trajectory_picture(png, num_skts):
    """The bundle's trajectory.png (docs/cell_model.md) shows each SKT in its tab10 colour."""
    from matplotlib import colormaps
    from matplotlib.image import imread

    rgb = (imread(png)[..., :3] * 255).round()
    for k in range(num_skts):
        want = np.array(colormaps["tab10"](k)[:3]) * 255
        assert (np.abs(rgb - want).max(axis=-1) < 3).sum() > 50, f"SKT {k} not drawn in {png}"


@pytest.mark.slow
def test_hrc_run_tiny_config(tmp_path, capsys):
    """hrc run on a tiny config: one operator task, a fit, one rule-based task."""
    import csv

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(
        'mode = "rule_based"\nseed = 3\ntask_time_limit_s = 90.0\nprofiles = ["skilled"]\n'
        "[tasks]\ndemonstration = 1\nevaluation = 1\n"
    )
    out = tmp_path / "out"
    assert cli.main(["run", "--config", str(cfg), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "skilled: demonstration task 0 (operator)" in captured.err  # progress: logged
    assert "skilled: rule_based task 0: access accuracy" in captured.err
    assert captured.out.split("\n")[1].split()[:2] == ["skilled", "1"]  # the results table
    demo_log = out / "skilled" / "demonstration" / "task_00.lcmlog"
    eval_log = out / "skilled" / "evaluation" / "task_00.lcmlog"
    assert (out / "skilled" / "model" / "cell_model.json").is_file()
    model = CellModel.load(out / "skilled" / "model")
    assert_trajectory_picture(out / "skilled" / "model" / "trajectory.png", model.num_skts)
    assert eval_log.with_suffix(".png").is_file()
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["phase"], r["mode"]) for r in rows] == [
        ("demonstration", "operator"),
        ("evaluation", "rule_based"),
    ]
    for r, log in zip(rows, (demo_log, eval_log), strict=True):
        s = logs.summary(log)
        assert s.events == int(r["logged_events"]) > 0
        assert s.decode_errors == 0
        names = {c.channel for c in s.channels}
        assert {"HRC_SKELETON", "HRC_CELL", "HRC_ROBOT_STATE", "HRC_DECISION"} <= names
        assert 0.0 <= float(r["achievement_rate"]) <= 1.0
        assert float(r["sim_duration_s"]) <= 90.0 + 1e-6
    sk = next(c for c in logs.summary(eval_log).channels if c.channel == "HRC_SKELETON")
    assert sk.rate_hz == pytest.approx(30.0, rel=0.02)
    acc = float(rows[1]["access_accuracy"])
    assert 0.0 <= acc <= 1.0


@pytest.mark.slow
def test_run_is_deterministic_for_a_seed(tmp_path):
    from hrc_cpp.runs import config

    cfg = config.loads(
        'mode = "operator"\nseed = 5\ntask_time_limit_s = 20.0\nprofiles = ["average"]\n'
        "[tasks]\ndemonstration = 0\nevaluation = 1\n"
    )
    a = study.run(cfg, tmp_path / "a", pictures=False, quiet=True)
    b = study.run(cfg, tmp_path / "b", pictures=False, quiet=True)
    la, lb = a[0].tasks[0].log, b[0].tasks[0].log
    assert la.read_bytes() == lb.read_bytes()


@pytest.mark.slow
def test_tasks_of_a_profile_differ(tmp_path):
    from hrc_cpp.runs import config

    cfg = config.loads(
        'mode = "operator"\nseed = 5\ntask_time_limit_s = 20.0\nprofiles = ["average"]\n'
        "[tasks]\ndemonstration = 0\nevaluation = 2\n"
    )
    (r,) = study.run(cfg, tmp_path, pictures=False, quiet=True)
    a, b = (t.log.read_bytes() for t in r.tasks)
    assert a != b
    assert r.tasks[0].seed != r.tasks[1].seed
