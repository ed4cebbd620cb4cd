"""``hrc reproduce``: the interval and the findings by hand, and a small run end to end."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from hrc_cpp import InputError
from hrc_cpp.cli import main as cli
from hrc_cpp.experiment import reproduce


@pytest.mark.parametrize("seed", range(4))
def test_interval_is_students_t_interval_of_scipy(seed):
    from scipy import stats

    x = np.random.default_rng(seed).normal(3.0, 2.0, 3 + seed)
    mean, lo, hi = reproduce.interval(list(x))
    ref = stats.t.interval(0.95, x.size - 1, loc=x.mean(), scale=stats.sem(x))
    assert mean == pytest.approx(x.mean()) and (lo, hi) == pytest.approx(ref)


def test_interval_is_clipped_to_the_values_range():
    mean, lo, hi = reproduce.interval([0.001, 0.9, 0.002], (0.0, 1.0))
    assert lo == 0.0 and hi == 1.0 and mean == pytest.approx(0.301)


def test_interval_of_one_value_has_no_width_and_nan_is_left_out():
    assert reproduce.interval([2.0])[0] == 2.0 and math.isnan(reproduce.interval([2.0])[1])
    assert reproduce.interval([1.0, math.nan, 3.0])[0] == 2.0


def _values(**kw):
    v = {
        **{
            f"{g}_achievement_rate_{w}": 0.5
            for g in ("low", "high", "all")
            for w in ("before", "after")
        },
        **{f"ablation_low_achievement_rate_{w}": 0.5 for w in ("before", "after")},
        **{f"all_access_accuracy_{w}": 0.5 for w in ("before", "after")},
        "low_achievement_rate_p": 1.0,
        "high_achievement_rate_p": 1.0,
        "ablation_low_achievement_rate_p": 1.0,
        "all_access_accuracy_p": 1.0,
        "all_feedback_should_per_8": 5.6,
        "low_feedback_should_per_8": 9.6,
        "high_feedback_should_per_8": 2.8,
        **{f"case{c}_steps": s for c, s in ((1, 33666), (2, 238092), (3, 154043))},
        **{f"case{c}_episodes": e for c, e in ((1, 1041), (2, 854), (3, 886))},
        **{f"case{c}_steps_ratio": 1.0 for c in (1, 2, 3)},
    }
    v.update(kw)
    return v


def _holds(v):
    return {f.key: f.holds(v) for f in reproduce.FINDINGS}


def test_the_papers_own_figures_hold_every_finding_but_the_gain():
    h = _holds(_values())
    assert not h["low_group_improves"]  # no gain given
    assert all(ok for k, ok in h.items() if k != "low_group_improves")


def test_each_finding_is_decided_by_its_own_values():
    gain = {"low_achievement_rate_after": 0.8, "low_achievement_rate_p": 0.001}
    assert _holds(_values(**gain))["low_group_improves"]
    assert not _holds(_values(low_achievement_rate_after=0.8))["low_group_improves"]  # p
    assert not _holds(_values(high_achievement_rate_p=0.01))["high_group_unchanged"]
    ablated = {"ablation_low_achievement_rate_after": 0.9, "ablation_low_achievement_rate_p": 0.01}
    assert not _holds(_values(**ablated))["gain_needs_corrections"]
    fell = {"all_access_accuracy_after": 0.3, "all_access_accuracy_p": 0.01}
    assert not _holds(_values(**fell))["access_accuracy_kept"]
    assert _holds(_values(all_access_accuracy_p=0.01))["access_accuracy_kept"]  # no fall
    assert not _holds(_values(all_feedback_should_per_8=11.3))["feedback_of_table_1_order"]
    assert _holds(_values(all_feedback_should_per_8=11.2))["feedback_of_table_1_order"]
    assert not _holds(_values(high_feedback_should_per_8=9.6))["lower_group_needs_more_feedback"]
    assert not _holds(_values(case1_episodes=800))["table_1_episode_order"]
    assert not _holds(_values(case3_steps=300000))["table_1_step_order"]
    assert not _holds(_values(case2_steps_ratio=2.1))["table_1_steps_within_2x"]


def test_seeds_must_be_positive(tmp_path):
    with pytest.raises(InputError, match="--seeds must be an integer >= 1"):
        reproduce.reproduce(tmp_path, 0, reproduce.QUICK)


@pytest.mark.slow
def test_a_small_reproduction_writes_every_seed_value_and_finding(tmp_path):
    out = tmp_path / "rep"
    args = ["reproduce", "--seeds", "1", "--quick", "--subjects", "3", "--duration", "60"]
    args += ["--out", str(out), "-q"]
    assert cli.main(args) == 0
    with open(out / "seeds.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["seed"] for r in rows] == ["1"]
    for f in reproduce.FINDINGS:
        assert rows[0][f.key] in ("0", "1")
    for key in reproduce.VALUES:
        assert key in rows[0], key
    assert float(rows[0]["excluded"]) == 0.0
    assert (out / "seed_1" / "study" / "tasks.csv").is_file()
    assert (out / "seed_1" / "ablation" / "tasks.csv").is_file()
    md = (out / "report.md").read_text()
    assert "holds on" in md and "95 % interval" in md
    # The ablation is the same subjects without corrections: no correction was given.
    with open(out / "seed_1" / "ablation" / "tasks.csv", newline="") as fh:
        given = [int(r["feedback_given"]) for r in csv.DictReader(fh) if r["phase"] == "training"]
    assert given and sum(given) == 0
