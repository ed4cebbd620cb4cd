"""The statistics of paper 000 §VI.B: k-means grouping, paired tests, Tables I–III.

- Grouping (§VI.B "non-hierarchical clustering (k-means clustering) on the results of task
  achievement rates in the before-learning system"): scikit-learn KMeans, 2 clusters, on
  each subject's mean before-learning achievement rate; ``high`` is the cluster with the
  larger centre.
- Paired test, before vs after, per group and metric, over the paired tasks (before task j
  and after task j of the same subject): the Wilcoxon signed-rank test (scipy.stats.wilcoxon,
  two-sided). Achievement rates are steps of 1/8 bounded in [0, 1] and access accuracies
  ratios of small counts: many ties, many zero differences, far from normal, so a paired
  t-test's normality does not hold; the signed-rank test needs only a symmetric
  distribution of differences under H0. Zero differences are dropped (Wilcoxon's own
  treatment, scipy's default). scipy then takes the exact null distribution without ties or
  zeros (n <= 50), the exact sign-flip distribution of the tied ranks for n <= 13, else the
  normal approximation with the tie correction (no continuity correction).
- Effect size: the matched-pairs rank-biserial correlation r = (T+ − T−) / (T+ + T−) over
  the ranks of the non-zero |differences| (Kerby 2014, the simple difference formula; +1:
  every pair rose, −1: every pair fell), beside the smallest p the test could give with
  these pairs (the same differences all of one sign; 2 / 2^m on the exact paths for m
  non-zero pairs): 4 pairs cannot reach p < 0.125, so "n.s." there says nothing about the
  effect.
- Tables: mean and sample standard deviation (ddof = 1) per subject of the counts summed
  over the training tasks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hrc_cpp import InputError

#: The test named in tests.csv.
TEST_NAME = "wilcoxon_signed_rank"
#: Runs of k-means from different centroid seeds; the best (least inertia) is kept.
KMEANS_N_INIT = 10


def group_by_achievement(before_means: Sequence[float], seed: int) -> list[str]:
    """``high`` / ``low`` per subject by 2-means on the before-learning achievement rates.

    With fewer than two distinct values there are no two groups: every subject is ``high``.
    """
    x = np.asarray(before_means, dtype=float)
    if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)):
        raise InputError(
            "grouping needs one finite mean before-learning achievement rate per subject, "
            f"got {before_means!r}"
        )
    if np.unique(x).size < 2:
        return ["high"] * x.size
    # Lazy: scikit-learn takes seconds to load; `hrc` imports this module for every command.
    from sklearn.cluster import KMeans

    km = KMeans(n_clusters=2, n_init=KMEANS_N_INIT, random_state=seed).fit(x.reshape(-1, 1))
    high = int(np.argmax(km.cluster_centers_[:, 0]))
    return ["high" if label == high else "low" for label in km.labels_]


@dataclass(frozen=True)
class PairedTest:
    """A before / after comparison over paired observations."""

    n: int  # pairs with both values finite
    before_mean: float
    after_mean: float
    test: str
    statistic: float
    p_value: float
    effect_size: float = math.nan  # matched-pairs rank-biserial r in [-1, 1]: after vs before
    min_p: float = math.nan  # the smallest p the test allows with these pairs (all one sign)
    nonzero: int = 0  # pairs with a non-zero difference (the ones the test ranks)


def paired_test(before: Sequence[float], after: Sequence[float]) -> PairedTest:
    """Two-sided Wilcoxon signed-rank test of ``after`` vs ``before`` (paired by position).

    Pairs with a NaN are left out. Without a single non-zero difference the data show no
    change: statistic 0, p = 1 (scipy would return NaN). With no pairs: NaN.
    """
    b = np.asarray(before, dtype=float)
    a = np.asarray(after, dtype=float)
    if b.shape != a.shape or b.ndim != 1:
        raise InputError(
            f"paired test needs two equally long 1-D series, got {b.shape} and {a.shape}"
        )
    keep = np.isfinite(a) & np.isfinite(b)
    a, b = a[keep], b[keep]
    n = int(a.size)
    if n == 0:
        return PairedTest(0, math.nan, math.nan, TEST_NAME, math.nan, math.nan)
    if not np.any(a != b):
        return PairedTest(n, float(b.mean()), float(a.mean()), TEST_NAME, 0.0, 1.0, 0.0, 1.0, 0)
    # Lazy: SciPy takes seconds to load; `hrc` imports this module for every command.
    from scipy import stats

    r = stats.wilcoxon(a, b, zero_method="wilcox", alternative="two-sided")
    d = (a - b)[a != b]
    ranks = stats.rankdata(np.abs(d))
    effect = float((ranks[d > 0].sum() - ranks[d < 0].sum()) / ranks.sum())
    return PairedTest(
        n,
        float(b.mean()),
        float(a.mean()),
        TEST_NAME,
        float(r.statistic),
        float(r.pvalue),
        effect,
        # The same differences all of one sign: the most extreme statistic, through the
        # same path of scipy's (exact, sign-flip or normal approximation with ties).
        float(stats.wilcoxon(np.abs(a - b), zero_method="wilcox").pvalue),
        int(d.size),
    )


def mean_sd(values: Sequence[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof = 1; NaN for one value)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return math.nan, math.nan
    sd = float(x.std(ddof=1)) if x.size > 1 else math.nan
    return float(x.mean()), sd
