"""Figures fit for a paper: runs of waits for a human error are bands (not a hatch of
lines), and trajectory.png keeps few ticks per axis at equal aspect."""

import lcm
import numpy as np
from hrc_cpp.analysis import plots, timeline
from hrc_cpp.bundle.model import CellModel, SktParams
from hrc_cpp.msg import selection_decision_t
from matplotlib.patches import Patch, Polygon, Rectangle


def test_bursts_known_answers():
    assert timeline.bursts([], 10) == []
    assert timeline.bursts([0, 5, 9, 30, 45, 100], 16) == [(0, 9, 3), (30, 45, 2), (100, 100, 1)]
    assert timeline.bursts([0, 10], 10) == [(0, 0, 1), (10, 10, 1)]  # the gap must be shorter


def _decision_log(path, decisions):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for i, (t_s, task, human_error) in enumerate(decisions):
        d = selection_decision_t()
        d.utime = round(t_s * 1e6)
        d.decision_id = i + 1
        d.mode = selection_decision_t.RULE_BASED
        d.task = task
        d.human_error = human_error
        d.num_tasks = 4
        d.executable = [True] * 4
        d.priority = [0.0] * 4
        log.write_event(d.utime, "HRC_DECISION", d.encode())
    log.close()
    return path


def test_waits_for_a_human_error_are_one_band_per_run(tmp_path):
    # 21 waits 0.5 s apart over 10-20 s (the selector's re-decisions), a task at 25 s, one
    # lone wait at 40 s, plain waits (no human error) that are not drawn, the end at 60 s.
    waits = [(10.0 + 0.5 * k, 0, True) for k in range(21)]
    plain = [(30.0 + k, 0, False) for k in range(5)]
    decisions = [(0.0, 0, False), *waits, (25.0, 2, False), *plain, (40.0, 0, True)]
    log = _decision_log(tmp_path / "d.lcmlog", [*decisions, (60.0, 0, False)])
    fig = timeline.task_figure(log)
    for ax in fig.axes[:3]:
        bands = [p for p in ax.patches if isinstance(p, (Polygon, Rectangle))]
        bands = [
            p for p in bands if np.allclose(p.get_facecolor()[:3], (0.839, 0.153, 0.157), 0.01)
        ]
        spans = sorted(
            (round(p.get_bbox().x0, 3), round(p.get_bbox().x1, 3)) for p in bands
        )  # data x: the axvspan's extent [s]
        assert len(spans) == 2, spans
        assert spans[0] == (10.0, 20.0)
        assert spans[1][0] == 40.0 and 40.0 < spans[1][1] < 40.5  # a lone wait: a thin band
        # the task decision is one line; no line per wait
        vlines = [ln for ln in ax.get_lines() if len(set(ln.get_xdata())) == 1]
        assert [ln.get_xdata()[0] for ln in vlines] == [25.0]
    legend = fig.axes[1].get_legend()
    names = [t.get_text() for t in legend.texts]
    assert "waiting: human error" in names and "decision: task 2 supply container" in names
    assert isinstance(legend.legend_handles[names.index("waiting: human error")], Patch)


def test_trajectory_tick_labels_do_not_overlap():
    # The simulated cell's stations: 0.9 m in x, 0.6 m in y, 0.15 m in z. At equal aspect
    # z is short; its ticks must stay apart.
    means = [(-0.37, 0.22, 0.86), (-0.02, -0.12, 0.85), (0.0, -0.32, 0.9), (0.4, 0.21, 0.86)]
    skts = [SktParams(np.array(m), np.eye(3) * 1.5e-4, 3.4, None, 0.25) for m in means]
    rng = np.random.default_rng(1)
    points = rng.uniform((-0.4, -0.35, 0.8), (0.45, 0.3, 0.96), size=(500, 3))
    model = CellModel(
        skts=skts,
        tracker={},
        work_time_edges=[[1.0, 2.0]] * 4,
        work_time_hmm=[None] * 4,
        markov_counts=np.zeros((5, 4, 3, 4)),
        points=points,
    )
    fig = plots.trajectory_figure(model)
    fig.canvas.draw()
    ax = fig.axes[0]
    # 3D tick labels have no reliable window extents: count them. On the short z axis, ten
    # labels of 0.02 m (matplotlib's default there) run into each other; five fit.
    for axis, (lo, hi) in zip(
        (ax.xaxis, ax.yaxis, ax.zaxis), (ax.get_xlim(), ax.get_ylim(), ax.get_zlim()), strict=True
    ):
        ticks = [t for t in axis.get_majorticklocs() if lo - 1e-9 <= t <= hi + 1e-9]
        assert 2 <= len(ticks) <= 5, ticks
