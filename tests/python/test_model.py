"""The cell-model bundle: exact round trip, validation with named fields, atomic save."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import hrc_cpp
import numpy as np
import pytest
from hrc_cpp.bundle.model import SCHEMA_VERSION, CellModel, SktParams


def random_model(seed: int, k: int = 3, c: int = 3) -> CellModel:
    rng = np.random.default_rng(seed)
    skts = []
    for _ in range(k):
        a = rng.standard_normal((3, 3)) * 0.02
        skts.append(
            SktParams(
                mean=rng.uniform(-0.5, 0.5, 3),
                covariance=a @ a.T + 1e-4 * np.eye(3),
                access_radius=float(rng.uniform(1.5, 3.0)),
                station=str(rng.choice(["WS1", "WS2", "WS3"])) if seed % 2 else None,
                weight=1.0 / k,
            )
        )
    edges = [list(np.cumsum(rng.uniform(0.1, 3.0, c - 1))) for _ in range(k)]
    hmm = []
    for j in range(k):
        if j == 0:
            hmm.append(None)
            continue
        t = rng.dirichlet(np.ones(2), size=2)
        hmm.append(
            {
                "startprob": list(rng.dirichlet(np.ones(2))),
                "transmat": t.tolist(),
                "means": list(rng.normal(0, 1, 2)),
                "vars": list(rng.uniform(0.01, 1, 2)),
            }
        )
    counts = rng.integers(0, 5, (k + 1, k, c, k)).astype(float)
    for j in range(k):
        counts[:, j, :, j] = 0.0  # no self-transitions in the conditional Markov model
    return CellModel(
        skts=skts,
        tracker={"hysteresis": 0.15, "min_dwell_s": 0.2, "max_gap_s": 0.5},
        work_time_edges=edges,
        work_time_hmm=hmm,
        markov_counts=counts,
        markov_smoothing=float(rng.uniform(0.1, 2)),
        source={"inputs": ["a.txt"], "fps": 30.0, "frames_used": 10, "frames_skipped": 1},
        points=rng.standard_normal((50, 3)),
    )


def assert_same(a: CellModel, b: CellModel) -> None:
    assert a.to_json() == b.to_json()
    for sa, sb in zip(a.skts, b.skts, strict=True):
        assert np.array_equal(sa.mean, sb.mean)
        assert np.array_equal(sa.covariance, sb.covariance)
    assert np.array_equal(a.markov_counts, b.markov_counts)
    assert np.array_equal(a.points, b.points)


@pytest.mark.parametrize("seed", range(6))
def test_round_trip_is_exact(tmp_path, seed):
    m = random_model(seed, k=2 + seed % 3, c=2 + seed % 2)
    m.save(tmp_path / "bundle")
    back = CellModel.load(tmp_path / "bundle")
    assert_same(m, back)
    # floats are bit-identical
    assert [float(v).hex() for v in back.skts[0].covariance.ravel()] == [
        float(v).hex() for v in m.skts[0].covariance.ravel()
    ]


def test_saved_json_follows_the_schema(tmp_path):
    m = random_model(1)
    m.save(tmp_path / "b")
    doc = json.loads((tmp_path / "b" / "cell_model.json").read_text())
    assert doc["schema_version"] == SCHEMA_VERSION
    assert set(doc) == {
        "schema_version",
        "hrc_version",
        "source",
        "skts",
        "tracker",
        "work_time",
        "markov",
    }
    assert set(doc["skts"][0]) == {"mean", "covariance", "access_radius", "station", "weight"}
    assert np.array(doc["markov"]["counts"]).shape == (4, 3, 3, 3)
    assert doc["markov"]["num_classes"] == 3
    assert doc["work_time"]["hmm"][0] is None


def _write(tmp_path, doc):
    d = tmp_path / "b"
    d.mkdir(exist_ok=True)
    (d / "cell_model.json").write_text(json.dumps(doc))
    return d


def _doc(seed=0):
    return random_model(seed).to_json()


def test_corrupt_json_is_a_model_error(tmp_path):
    d = tmp_path / "b"
    d.mkdir()
    (d / "cell_model.json").write_text('{"schema_version": 1, "skts": [')
    with pytest.raises(hrc_cpp.ModelError, match="not valid JSON"):
        CellModel.load(d)


def test_nan_in_json_is_rejected(tmp_path):
    d = tmp_path / "b"
    d.mkdir()
    text = json.dumps(_doc()).replace('"access_radius": ', '"access_radius": NaN, "x": ', 1)
    (d / "cell_model.json").write_text(text)
    with pytest.raises(hrc_cpp.ModelError, match="not valid JSON"):
        CellModel.load(d)


def test_newer_schema_is_rejected(tmp_path):
    doc = _doc()
    doc["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(hrc_cpp.ModelError, match="newer"):
        CellModel.load(_write(tmp_path, doc))


def test_missing_bundle_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="cell_model.json"):
        CellModel.load(tmp_path / "nothing")


DATA = Path(__file__).resolve().parents[1] / "data"
BAD = json.loads((DATA / "bad_bundles" / "index.json").read_text())


def test_the_shared_good_bundle_loads():
    m = CellModel.load(DATA / "good_bundle")
    assert (m.num_skts, m.num_classes, m.hrc_version) == (3, 3, "0.1.0")
    assert [s.station for s in m.skts] == ["WS1", None, "Storage"]
    assert m.work_time_hmm[1] is None and m.work_time_hmm[2]["vars"] == [0.2]
    assert m.markov_counts[0, 1, 0, 1] == 0.0  # no self-transition
    assert m.markov_counts[3, 2, 1, 0] == 1 + (3 + 1 + 0) % 3


@pytest.mark.parametrize("name", sorted(BAD))
def test_each_shared_bad_bundle_is_refused_with_its_message(tmp_path, name):
    # The same files and fragments as tests/cpp/model/bad_bundles_test.cc.
    d = tmp_path / "b"
    d.mkdir()
    shutil.copy(DATA / "bad_bundles" / f"{name}.json", d / "cell_model.json")
    with pytest.raises(hrc_cpp.ModelError) as e:
        CellModel.load(d)
    assert BAD[name] in str(e.value)
    assert str(e.value).startswith(f"{d / 'cell_model.json'}: ")
    assert "hrc fit" in str(e.value)


def test_an_implausible_model_in_memory_is_refused_by_the_same_validator(tmp_path):
    m = random_model(0)
    m.skts[1].covariance = np.diag([1e300, 1e-3, 1e-3])
    with pytest.raises(hrc_cpp.ModelError, match=r"'skts\[1\].covariance' has standard dev"):
        m.validate()
    m = random_model(0)
    m.tracker["max_gap_s"] = float("nan")
    with pytest.raises(
        hrc_cpp.ModelError, match=r"'tracker.max_gap_s' must be a number, got \"nan\""
    ):
        m.to_json()
    m = random_model(0)
    m.points = np.zeros((5, 2))  # not in the JSON: checked on the Python side
    with pytest.raises(hrc_cpp.ModelError, match=r"points must have shape \(M, 3\)"):
        m.save(tmp_path / "b")
    assert not (tmp_path / "b").exists()


def test_save_replaces_an_existing_bundle_whole(tmp_path):
    d = tmp_path / "b"
    random_model(0).save(d, extra_files={"stale.txt": b"old"})
    random_model(1).save(d)
    assert not (d / "stale.txt").exists()
    assert_same(CellModel.load(d), random_model(1))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]  # no temp dirs left


def test_failing_save_leaves_the_old_bundle_intact(tmp_path, monkeypatch):
    d = tmp_path / "b"
    old = random_model(0)
    old.save(d)
    before = (d / "cell_model.json").read_bytes()

    bad = random_model(1)
    with pytest.raises(ValueError, match="bad bundle file name"):
        bad.save(d, extra_files={"../escape": b"x"})
    assert (d / "cell_model.json").read_bytes() == before

    # a crash while writing the new files: the old bundle stays
    import hrc_cpp.bundle.model as model_mod

    real_write = model_mod._write_synced

    def failing_write(path, data):
        if path.name == "cell_model.json":
            real_write(path, data[: len(data) // 2])
            raise OSError("disk full")
        return real_write(path, data)

    monkeypatch.setattr(model_mod, "_write_synced", failing_write)
    with pytest.raises(OSError, match="disk full"):
        bad.save(d)
    monkeypatch.undo()
    assert (d / "cell_model.json").read_bytes() == before

    # the swap itself fails (no renameat2 and the final rename fails): rolled back
    monkeypatch.setattr(model_mod, "_exchange", lambda a, b: False)
    real_replace = os.replace

    def failing_replace(src, dst):
        if ".tmp-" in str(src) and str(dst) == str(d):
            raise OSError("rename failed")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="rename failed"):
        bad.save(d)
    monkeypatch.undo()
    assert (d / "cell_model.json").read_bytes() == before
    assert_same(CellModel.load(d), old)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]


def test_save_without_renameat2_also_replaces_whole(tmp_path, monkeypatch):
    import hrc_cpp.bundle.model as model_mod

    monkeypatch.setattr(model_mod, "_exchange", lambda a, b: False)
    d = tmp_path / "b"
    random_model(0).save(d, extra_files={"stale.txt": b"old"})
    random_model(2).save(d)
    assert not (d / "stale.txt").exists()
    assert_same(CellModel.load(d), random_model(2))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]


def test_invalid_model_is_not_written(tmp_path):
    m = random_model(0)
    m.markov_counts = m.markov_counts[:, :, :, :1]
    with pytest.raises(hrc_cpp.ModelError, match="markov.counts"):
        m.save(tmp_path / "b")
    assert not (tmp_path / "b").exists()


def test_save_refuses_to_replace_a_non_bundle(tmp_path):
    d = tmp_path / "precious"
    d.mkdir()
    (d / "thesis.tex").write_text("x")
    with pytest.raises(OSError, match="not a cell-model bundle"):
        random_model(0).save(d)
    assert (d / "thesis.tex").exists()


def test_cpp_objects_from_the_model():
    m = random_model(2)
    skts = m.skt_set()
    assert len(skts) == 3
    # the access test of the C++ set agrees with the stored Gaussian
    s = m.skts[1]
    inside = s.mean + 0.5 * np.linalg.cholesky(s.covariance) @ np.array([1.0, 0, 0])
    d = skts.mahalanobis(inside[None, :])[0, 1]
    assert d == pytest.approx(0.5, rel=1e-9)
    classes = m.work_time_classes()
    assert classes.num_classes() == 3
    assert classes.classify(0, m.work_time_edges[0][0] * 0.99) == 0
    assert classes.classify(0, m.work_time_edges[0][1] + 1) == 2
    mk = m.markov()
    np.testing.assert_array_equal(np.asarray(mk.counts), m.markov_counts)
    p = mk.next_distribution(0, 3, 1)
    assert p[0] == 0 and sum(p) == pytest.approx(1.0)
    tp = m.tracker_params()
    assert tp.hysteresis == 0.15 and tp.min_dwell_s == 0.2


@pytest.mark.parametrize("seed", range(3))
def test_cpp_runtime_reads_the_saved_bundle_exactly(tmp_path, seed):
    """The C++ reader (hrc::model::load_cell_model) sees the same numbers."""
    from hrc_cpp._core import runtime

    m = random_model(seed, k=2 + seed, c=2 + seed % 2)
    m.save(tmp_path / "b")
    cpp = runtime.load_cell_model(str(tmp_path / "b"))
    assert cpp.num_skts == m.num_skts
    assert cpp.markov_num_classes == m.num_classes
    assert cpp.markov_smoothing == m.markov_smoothing
    assert (cpp.hysteresis, cpp.min_dwell_s, cpp.max_gap_s) == (0.15, 0.2, 0.5)
    assert [list(e) for e in cpp.work_time_edges] == m.work_time_edges
    np.testing.assert_array_equal(np.ravel(cpp.markov_counts), m.markov_counts.ravel())
    k = m.num_skts
    for prev, cur, cls, nxt in [(k, 0, 0, 1), (0, 1, m.num_classes - 1, 0)]:
        assert cpp.count(prev, cur, cls, nxt) == m.markov_counts[prev, cur, cls, nxt]
