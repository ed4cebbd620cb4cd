"""Fit quality on the recorded human-assembly wrist data (paper 000 §III.B).

Targets (averaged over trials fitted and evaluated on themselves): at least 80 % of dwell
frames and at most 40 % of transit frames inside access intervals. Found at
$HRC_SHARED_DATA or data/ in the repository; missing, these tests fail under CI
(HRC_CI=1) and skip elsewhere.
"""

from __future__ import annotations

import pytest
from conftest import require_shared_data
from hrc_cpp.fitting import evaluate
from hrc_cpp.recordings.io import read_human_assembly


@pytest.fixture(scope="module")
def data():
    return require_shared_data()


@pytest.fixture(scope="module")
def rows(data):
    return evaluate.fit_quality(data)


def test_reading_real_trials_skips_few_frames(data):
    for f in sorted(data.rglob("trial*.txt")):
        tr = read_human_assembly(f)
        r = tr.report
        assert r.frames_used >= 0.95 * r.frames_read, r.summary()
        assert 0.3 < tr.wrist[:, 2].mean() < 1.5  # depth of a table top seen by the camera


def test_fit_quality_targets_hold(rows):
    s = evaluate.summary(rows)
    print(evaluate.to_markdown(rows))
    assert s["self_dwell_in"] >= evaluate.DWELL_TARGET
    assert s["self_transit_in"] <= evaluate.TRANSIT_TARGET


def test_every_trial_gives_several_skts_and_accesses(rows):
    for r in rows:
        if r.self_fit:
            assert r.num_skts >= 2
            assert r.accesses >= r.num_skts
            assert r.dwell_in > r.transit_in


def test_cross_trial_rows_exist(rows):
    cross = [r for r in rows if not r.self_fit]
    assert len(cross) == sum(1 for r in rows if r.self_fit)  # two trials per person
    for r in cross:
        assert 0.0 <= r.transit_in <= 1.0 and 0.0 <= r.dwell_in <= 1.0
