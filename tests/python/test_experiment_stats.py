"""Known answers for the study's statistics (hrc_cpp.experiment.stats) and tables."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hrc_cpp import InputError
from hrc_cpp.experiment import stats


def test_kmeans_splits_clearly_separated_rates():
    # Six subjects near 0.9, four near 0.4 (the paper's 6 / 4), shuffled.
    means = [0.88, 0.41, 0.92, 0.375, 0.9, 0.86, 0.44, 0.94, 0.4, 0.875]
    groups = stats.group_by_achievement(means, seed=0)
    assert groups == ["high" if m > 0.6 else "low" for m in means]
    assert groups.count("high") == 6 and groups.count("low") == 4


def test_kmeans_grouping_is_seed_independent_for_separated_values():
    means = [0.1, 0.12, 0.11, 0.8, 0.82]
    assert len({tuple(stats.group_by_achievement(means, seed=s)) for s in range(5)}) == 1


def test_kmeans_one_distinct_value_is_one_group():
    assert stats.group_by_achievement([0.5, 0.5, 0.5], seed=1) == ["high"] * 3


@pytest.mark.parametrize("bad", [[], [0.5, math.nan], [[0.1, 0.2]]])
def test_kmeans_rejects_bad_input(bad):
    with pytest.raises(InputError, match="one finite mean"):
        stats.group_by_achievement(bad, seed=0)


def test_wilcoxon_all_positive_exact():
    # d = 1..6, all positive: W- = 0; exact P(W- <= 0) = 1 / 2^6, two-sided 2 / 64.
    t = stats.paired_test([0.0] * 6, [1, 2, 3, 4, 5, 6])
    assert t.n == 6 and t.statistic == 0.0
    assert t.p_value == pytest.approx(2 / 64, abs=1e-12)
    assert (t.before_mean, t.after_mean) == (0.0, 3.5)


def test_wilcoxon_one_negative_exact():
    # d = (1, -2, 3, 4, 5, 6): W- = 2. Subsets of ranks {1..6} with sum <= 2: {}, {1}, {2}
    # -> P(W- <= 2) = 3 / 64, two-sided 6 / 64.
    t = stats.paired_test([0.0] * 6, [1, -2, 3, 4, 5, 6])
    assert t.statistic == 2.0
    assert t.p_value == pytest.approx(6 / 64, abs=1e-12)


# Rates in eighths, as the study's; d = after - before has two zeros and tied |d|.
TIED_BEFORE = [0.5, 0.5, 0.625, 0.25, 0.375, 0.5, 0.75, 0.5, 0.25, 0.5]
TIED_AFTER = [0.625, 0.75, 0.625, 0.5, 0.5, 0.375, 0.875, 0.75, 0.375, 0.5]


def test_wilcoxon_ties_small_sample_sign_flip_enumeration_by_hand():
    # Non-zero d (8): +.125 x4, -.125 x1, +.25 x3 (two zeros dropped). Tied ranks: the five
    # .125s share ranks 1..5 -> 3, the three .25s share 6..8 -> 7. W- = 3.
    # Null: each of the 8 signs flips with p 1/2; W- = 3a + 7b, a of the five 3s and b of
    # the three 7s negative. W- <= 3: (a, b) = (0, 0) 1 way, (1, 0) 5 ways -> 6 / 256;
    # W+ <= 3 the same by symmetry -> two-sided p = 12 / 256.
    t = stats.paired_test(TIED_BEFORE, TIED_AFTER)
    assert t.n == 10 and t.statistic == 3.0
    assert t.p_value == pytest.approx(12 / 256, abs=1e-12)


def test_wilcoxon_ties_larger_sample_normal_approximation_by_hand():
    # The tied case twice: non-zero d (16): .125 x10 (2 negative), .25 x6, four zeros.
    # Ranks: .125s share 1..10 -> 5.5, .25s share 11..16 -> 13.5; W- = 2 * 5.5 = 11.
    # E = n(n+1)/4 = 68; Var = n(n+1)(2n+1)/24 - sum(t^3 - t)/48 = 374 - 1200/48 = 349.
    z = (11 - 68) / math.sqrt(349)
    p = math.erfc(abs(z) / math.sqrt(2))  # two-sided normal tail, no continuity correction
    t = stats.paired_test(TIED_BEFORE * 2, TIED_AFTER * 2)
    assert t.n == 20 and t.statistic == 11.0
    assert t.p_value == pytest.approx(p, rel=1e-9)


def test_wilcoxon_no_change_is_p_one():
    t = stats.paired_test([0.5, 0.25, 1.0], [0.5, 0.25, 1.0])
    assert (t.n, t.statistic, t.p_value) == (3, 0.0, 1.0)


def test_wilcoxon_drops_nan_pairs():
    t = stats.paired_test([0.0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0], [1, 9, 2, 3, 4, 5, 6])
    assert t.n == 6 and t.p_value == pytest.approx(2 / 64, abs=1e-12)


def test_wilcoxon_rejects_unpaired():
    with pytest.raises(InputError, match="equally long"):
        stats.paired_test([1.0, 2.0], [1.0])


def test_mean_sd_sample_sd_by_hand():
    # 2, 4, 4, 4, 5, 5, 7, 9: mean 5, sum of squares 32, sample var 32 / 7.
    m, sd = stats.mean_sd([2, 4, 4, 4, 5, 5, 7, 9])
    assert m == 5.0 and sd == pytest.approx(math.sqrt(32 / 7), rel=1e-12)
    assert math.isnan(stats.mean_sd([3])[1])


def test_table_rows_from_training_counts():
    from hrc_cpp.experiment.protocol import TaskRow
    from hrc_cpp.experiment.runner import training_counts

    def row(subject, phase, task, should, given, rev):
        return TaskRow(subject, phase, task, 0, 0.5, 0.5, should, given, rev, 0.0)

    rows = [
        row("S01", "training", 0, 3, 2, 0),
        row("S01", "training", 1, 1, 1, 1),
        row("S01", "before", 0, 9, 9, 9),  # not a training task
        row("S02", "training", 0, 0, 0, 0),
        row("S02", "training", 1, 2, 1, 0),
    ]
    counts = training_counts(rows)
    assert counts == {
        "S01": {"feedback_should": 4, "feedback_given": 3, "revisions": 1},
        "S02": {"feedback_should": 2, "feedback_given": 1, "revisions": 0},
    }
    m, sd = stats.mean_sd([c["feedback_should"] for c in counts.values()])
    assert (m, sd) == (3.0, pytest.approx(math.sqrt(2.0)))


def test_paired_test_random_sweep_matches_permutation_test():
    # Seeded sweep: without ties the exact two-sided p equals a brute-force sign-flip
    # permutation p over all 2^n sign patterns.
    import itertools

    rng = np.random.default_rng(7)
    for _ in range(5):
        d = rng.permutation(np.arange(1, 9)) * rng.choice([-1, 1], 8)
        t = stats.paired_test(np.zeros(8), d.astype(float))
        ranks = np.abs(d)  # |d| are 1..8: ranks equal magnitudes
        w_minus = ranks[d < 0].sum()
        obs = min(w_minus, ranks.sum() - w_minus)
        sums = [
            sum(r for r, s in zip(ranks, signs, strict=True) if s)
            for signs in itertools.product([0, 1], repeat=8)
        ]
        tail = sum(min(s, ranks.sum() - s) <= obs for s in sums) / 2**8
        assert t.p_value == pytest.approx(min(1.0, tail), abs=1e-12)


def test_rank_biserial_and_the_smallest_attainable_p_by_hand():
    """Differences +1, +2, +3, -4 (ranks 1, 2, 3, 4): r = (1 + 2 + 3 - 4) / 10 = 0.2; four
    non-zero pairs allow at best p = 2 / 2^4 = 0.125 (all of one sign)."""
    t = stats.paired_test([0, 0, 0, 4, 5], [1, 2, 3, 0, 5])
    assert t.effect_size == pytest.approx(0.2, abs=1e-12)
    assert t.min_p == pytest.approx(0.125, abs=1e-12)
    up = stats.paired_test([0.0] * 4, [0.25, 0.5, 0.75, 1.0])
    assert up.effect_size == 1.0 and up.p_value == pytest.approx(up.min_p, abs=1e-12)
    down = stats.paired_test([0.25, 0.5, 0.75, 1.0], [0.0] * 4)
    assert down.effect_size == -1.0


@pytest.mark.parametrize("seed", range(5))
def test_rank_biserial_equals_its_definition_from_scipys_rank_sums(seed):
    """Seeded sweep with ties: r = (T+ - T-) / (T+ + T-), with T+ the statistic scipy's
    one-sided signed-rank test reports and T+ + T- = m (m + 1) / 2 for m non-zero pairs; no
    p below the floor."""
    from scipy import stats as sps

    rng = np.random.default_rng(seed)
    b = rng.integers(0, 9, 30) / 8
    a = np.clip(b + rng.integers(-3, 5, 30) / 8, 0, 1)
    t = stats.paired_test(b, a)
    m = int(np.count_nonzero(a != b))
    total = m * (m + 1) / 2
    t_plus = sps.wilcoxon(a, b, zero_method="wilcox", alternative="greater").statistic
    assert t.statistic == pytest.approx(min(t_plus, total - t_plus))
    assert t.effect_size == pytest.approx((2 * t_plus - total) / total, abs=1e-12)
    assert t.nonzero == m and t.min_p <= t.p_value


def test_the_smallest_attainable_p_on_scipys_normal_path_by_hand():
    """60 distinct differences, one negative: scipy takes the normal approximation (n > 50),
    so the floor is not 2 / 2^60 but the normal tail at the extreme statistic T = 0:
    z = (60 * 61 / 4) / sqrt(60 * 61 * 121 / 24), min p = 2 (1 - Phi(z))."""
    from scipy import stats as sps

    d = np.arange(1.0, 61.0)
    d[10] = -d[10]
    t = stats.paired_test(np.zeros(60), d)
    z = (60 * 61 / 4) / math.sqrt(60 * 61 * 121 / 24)
    assert t.min_p == pytest.approx(2 * sps.norm.sf(z), rel=1e-9)
    assert t.nonzero == 60 and t.min_p < t.p_value


def test_a_significant_result_never_says_it_could_not_be():
    """Seen: 20 pairs, 15 of them equal (scipy's normal path): p = 0.043 while the floor of
    the exact path, 2 / 2^5 = 0.0625, was printed as unreachable."""
    from hrc_cpp.experiment import report

    t = stats.paired_test([0.0] * 20, [0.0] * 15 + [0.1, 0.2, 0.3, 0.4, 0.5])
    assert t.p_value < 0.05 and t.min_p <= t.p_value
    assert report.reach({"n": t.n, **t.__dict__}) == ""
