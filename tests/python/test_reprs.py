"""Reprs a user meets at the prompt are short: arrays by shape, long lists by count, the
bound C++ types with their fields, never whole arrays."""

import numpy as np
import pytest
from hrc_cpp._core import runtime
from hrc_cpp._repr import short
from hrc_cpp.bundle.model import CellModel, SktParams
from hrc_cpp.recordings import io


def _model(n_points=2984):
    rng = np.random.default_rng(0)
    skts = [SktParams(rng.normal(size=3), np.eye(3) * 1.44e-4, 3.368, "WS2", 0.2) for _ in range(5)]
    return CellModel(
        skts=skts,
        tracker={"hysteresis": 0.15, "min_dwell_s": 0.2, "max_gap_s": 0.5},
        work_time_edges=[[3.4, 8.5]] * 5,
        work_time_hmm=[None] * 5,
        markov_counts=np.zeros((6, 5, 3, 5)),
        source={"inputs": ["a.lcmlog"], "fps": 30.0, "frames_used": 6111, "x": 1, "y": 2},
        points=rng.normal(size=(n_points, 3)),
    )


def test_short_values_known_answers():
    assert short(0.123456789) == "0.1235"
    assert short(np.float64(2.0)) == "2"
    assert short(np.int64(7)) == "7"
    assert short(np.array([1.0, 2.5, -0.25])) == "[1, 2.5, -0.25]"
    assert short(np.zeros((2984, 3))) == "array(shape=(2984, 3), dtype=float64)"
    assert short([1, 2]) == "[1, 2]"
    assert short(list(range(10))) == "[10 int]"
    assert short({"a": 1.0}) == "{'a': 1}"
    assert short({k: 0 for k in "abcdef"}) == "{6 keys: a, b, c, d, ...}"
    assert short("x" * 200).endswith("...>") and len(short("x" * 200)) == 60


def test_cell_model_repr_names_sizes_not_values():
    m = _model()
    text = repr(m)
    assert len(text) < 400, text
    assert text.startswith("CellModel(skts=[5 SktParams], tracker={'hysteresis': 0.15")
    assert "markov_counts=array(shape=(6, 5, 3, 5), dtype=float64)" in text
    assert "points=array(shape=(2984, 3), dtype=float64)" in text
    assert repr(m.skts[0]).startswith("SktParams(mean=[")
    assert "covariance=array(shape=(3, 3)" in repr(m.skts[0])
    # the repr does not grow with the data
    assert len(repr(_model(200_000))) == len(text) + 2  # "2984" -> "200000"


def test_trajectory_repr_is_short():
    tr = io.Trajectory(t=np.arange(9000) / 30.0, wrist=np.zeros((9000, 3)), source="a.txt")
    text = repr(tr)
    assert "t=array(shape=(9000,), dtype=float64)" in text and "source='a.txt'" in text
    assert len(text) < 400


def test_bound_types_have_field_reprs(tmp_path):
    rc = runtime.RunConfig()
    assert repr(rc).startswith("RunConfig(mode='rule_based'")
    m = _model()
    m.save(tmp_path / "model")
    cm = runtime.load_cell_model(str(tmp_path / "model"))
    assert repr(cm).startswith("CellModel(schema_version=")
    s = repr(cm.skts[0])
    mean = m.skts[0].mean
    assert s.startswith(
        f"SktModel(station='WS2', mean=[{mean[0]:.3f}, {mean[1]:.3f}, {mean[2]:.3f}] m, "
        "sd=[0.012, 0.012, 0.012] m, access_radius=3.368"
    ), s  # sd = sqrt(1.44e-4) = 0.012 m
    rc.duration_s = 5.0
    rc.mode = "operator"
    summary = runtime.EmbeddedRun(rc).run()
    assert repr(summary).startswith("TaskSummary(mode='operator'")
    assert repr(summary.access).startswith("AccessAccuracy(rate=")
    assert repr(summary.recognizer).startswith("RecognizerCounts(frames=")
    for obj in (rc, cm, summary, summary.access, summary.recognizer, cm.skts[0]):
        assert " object at 0x" not in repr(obj) and len(repr(obj)) < 500


@pytest.mark.parametrize("n", [0, 1, 5])
def test_lists_of_results_are_counted(n):
    from hrc_cpp.runs.study import ProfileResult

    r = ProfileResult("average", None)
    r.tasks.extend([object()] * n)
    assert f"tasks=[{n} object]" in repr(r) if n else "tasks=[]" in repr(r)
