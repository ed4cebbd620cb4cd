"""The papers' findings on seeds 1..5 (fixed in advance), quick settings: each claim must
hold on most seeds (at least 3 of 5, one threshold for all). A finding the reproduction does
not reach is a strict expected failure with the figures that broke it: the day it starts to
hold, the test says so.

About 8 minutes on 2 cores, so not in scripts/test.sh; run by hand:
    .venv/bin/python -m pytest -m reproduce tests/python/test_reproduce_findings.py
"""

from __future__ import annotations

import pytest
from hrc_cpp.experiment import reproduce

pytestmark = pytest.mark.reproduce

SEEDS = 5
MOST = 3  # of SEEDS


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    return reproduce.reproduce(out, SEEDS, reproduce.QUICK, jobs=2, progress=False)


def held(seeds, key):
    return sum(r.holds[key] for r in seeds)


@pytest.mark.parametrize(
    "key", ["high_group_unchanged", "gain_needs_corrections", "table_1_steps_within_2x"]
)
def test_a_finding_holds_on_most_seeds(seeds, key):
    assert held(seeds, key) >= MOST, [r.holds[key] for r in seeds]


def test_the_lower_group_gains_on_most_seeds(seeds):
    gains = [
        r.values["low_achievement_rate_after"] - r.values["low_achievement_rate_before"]
        for r in seeds
    ]
    assert sum(g > 0 for g in gains) >= MOST, gains


@pytest.mark.parametrize(
    ("key", "seen"),
    [
        ("low_group_improves", "significant on 2 of 5 (p 0.012, 0.0039, 1.0, 0.67, 0.072)"),
        ("access_accuracy_kept", "falls significantly on 5 of 5 (0.677 -> 0.394)"),
        ("feedback_of_table_1_order", "18.2 per subject (15.5-21.0), paper 5.6"),
        ("lower_group_needs_more_feedback", "on 2 of 5 (lower 16.9, higher 19.9)"),
        ("table_1_episode_order", "0 of 5 (case 1 / 3 / 2: 2,305 / 5,321 / 7,667)"),
    ],
)
def test_a_finding_not_reproduced_yet(seeds, key, seen):
    if held(seeds, key) < MOST:
        pytest.xfail(f"{key} not reproduced: {seen}")
    pytest.fail(f"{key} now holds on {held(seeds, key)} of {SEEDS} seeds: make it a test")
