"""The study's simulated subjects (hrc_cpp.experiment.population)."""

from __future__ import annotations

import pytest
from hrc_cpp import InputError
from hrc_cpp._core import sim
from hrc_cpp.experiment import population


def test_same_seed_same_subjects_other_seed_others():
    assert population.draw(10, 3) == population.draw(10, 3)
    assert population.draw(10, 3) != population.draw(10, 4)


def test_every_subject_is_a_valid_profile():
    for s in population.draw(25, 11):
        p = sim.parse_profile(s.profile_kv(demo_tasks=8))
        assert p.name == s.name
        fields = p.to_map()
        for k, v in s.fields.items():
            assert fields[k] == pytest.approx(v, rel=1e-12), k
        assert fields["demo_tasks"] == 8


def test_ten_subjects_carry_the_papers_failure_causes():
    # §VI.B: cause 1 in eight subjects, cause 2 in three, cause 3 in two.
    subjects = population.draw(10, 1)
    counts = {c: sum(c in s.causes for s in subjects) for c in population.CAUSES}
    assert counts == {"small_skt": 8, "close_skts": 3, "late_error": 2}
    assert all(0.3 <= v <= 1.0 for s in subjects for v in s.causes.values())


def test_three_subjects_carry_every_cause():
    subjects = population.draw(3, 2)
    assert all(any(c in s.causes for s in subjects) for c in population.CAUSES)


def test_cause_fields_are_where_the_shipped_profile_differs_from_average():
    assert population.cause_fields("small_skt") == [
        "drift_max",
        "drift_per_task",
        "scatter_after_demo",
        "station_offset",
        "visit_scatter",
    ]
    assert population.cause_fields("late_error") == [
        "error_dwell_fraction.median",
        "error_dwell_fraction.spread",
        "error_rate",
    ]
    with pytest.raises(InputError, match="no shipped profile"):
        population.cause_fields("clumsy")


def test_a_cause_moves_its_fields_by_its_severity():
    # No temperament drifts (drift 0, scatter factor 1); small_skt drifts 0.03 m per task
    # and triples the scatter: severity s gives 0.03 s and 1 + 2 s.
    shipped = sim.profiles()
    assert {shipped[t].drift_per_task for t in population.TEMPERAMENTS} == {0.0}
    for s in population.draw(20, 5):
        sev = s.causes.get("small_skt", 0.0)
        assert s.fields["drift_per_task"] == pytest.approx(0.03 * sev, abs=1e-15)
        assert s.fields["scatter_after_demo"] == pytest.approx(1 + 2 * sev, rel=1e-12)
        assert s.fields["pass_over_prob"] == pytest.approx(0.6 * s.causes.get("close_skts", 0.0))


def test_population_varies_people():
    subjects = population.draw(10, 1)
    speeds = {round(s.fields["hand_speed"], 6) for s in subjects}
    notice = [s.fields["notice_prob"] for s in subjects]
    assert len(speeds) == 10
    assert all(0.0 < p < 1.0 for p in notice) and max(notice) - min(notice) > 0.05


@pytest.mark.parametrize("n", [0, -1, 2.5, True])
def test_bad_subject_count(n):
    with pytest.raises(InputError, match="at least 1 subject"):
        population.draw(n, 1)
