"""``hrc reproduce``: the papers' findings over seeds fixed in advance (1..N), each with its
spread over the seeds and the share of seeds on which it holds.

Per seed: the study of paper 000 §VI (:func:`hrc_cpp.experiment.run_study`), the same study
with the corrections removed (every subject's ``notice_prob`` 0: a worker who never tells
the robot it was wrong, beyond the paper), and Table 1 of paper 001 §IV (the three
re-planning cases, :func:`hrc_cpp.space.replan.run_case`). A finding is a yes/no statement
of a paper, tested on each seed on its own; a value (a mean, a p-value, a count) is reported
as its mean and 95 % interval over the seeds (Student's t on the per-seed values, N − 1
degrees of freedom, clipped to the value's range). Nothing here is tuned on these seeds:
the population, the protocol and the tests are the study's own.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hrc_cpp import InputError
from hrc_cpp.experiment import report
from hrc_cpp.experiment.protocol import Protocol
from hrc_cpp.experiment.runner import StudyResult, run_study, training_counts


@dataclass(frozen=True)
class Settings:
    """How large each seed's study is."""

    subjects: int
    tasks_per_phase: int
    duration_s: float = 300.0


#: The paper's study (§VI.B: 10 subjects, 8 tasks a phase, about 5 minutes a task).
FULL = Settings(subjects=10, tasks_per_phase=8)
#: The same subjects with 2 tasks a phase: a quarter of the tasks, the same tests.
QUICK = Settings(subjects=10, tasks_per_phase=2)
#: The ablation: the worker never notices a wrong robot action, so never corrects it.
ABLATION = (("notice_prob", 0.0),)
#: Paper 000 Table I (per subject over the 8 training tasks): feedback that should be given.
PAPER_FEEDBACK_SHOULD = 5.6
ALPHA = 0.05


@dataclass(frozen=True)
class Finding:
    """A statement of a paper, tested on one seed's values."""

    key: str
    paper: str  # what the paper says, and where
    test: str  # how it is decided on one seed
    holds: Callable[[dict[str, float]], bool]


def _t(v: dict[str, float], group: str, metric: str, what: str, ablation: bool = False) -> float:
    return v[f"{'ablation_' if ablation else ''}{group}_{metric}_{what}"]


def _rises(v: dict[str, float], group: str, ablation: bool = False) -> bool:
    p = _t(v, group, "achievement_rate", "p", ablation)
    gain = _t(v, group, "achievement_rate", "after", ablation) - _t(
        v, group, "achievement_rate", "before", ablation
    )
    return p < ALPHA and gain > 0


FINDINGS = (
    Finding(
        "low_group_improves",
        "the lower group's achievement rises after learning, p < 0.001 (paper 000 Fig. 9)",
        "lower group: after > before, Wilcoxon p < 0.05",
        lambda v: _rises(v, "low"),
    ),
    Finding(
        "high_group_unchanged",
        "the higher group's achievement shows no significant difference (Fig. 8)",
        "higher group: Wilcoxon p >= 0.05",
        lambda v: _t(v, "high", "achievement_rate", "p") >= ALPHA,
    ),
    Finding(
        "gain_needs_corrections",
        "(beyond the paper) the gain comes from the worker's corrections",
        "lower group with notice_prob = 0: no significant rise",
        lambda v: not _rises(v, "low", ablation=True),
    ),
    Finding(
        "access_accuracy_kept",
        "access accuracy shows no significant difference over all subjects (Fig. 6)",
        "all subjects: no significant fall of access accuracy (p >= 0.05 or after >= before)",
        lambda v: (
            not (
                _t(v, "all", "access_accuracy", "p") < ALPHA
                and _t(v, "all", "access_accuracy", "after")
                < _t(v, "all", "access_accuracy", "before")
            )
        ),
    ),
    Finding(
        "feedback_of_table_1_order",
        "5.6 corrections that should be given per subject over 8 training tasks (Table I)",
        "per subject over the training tasks, scaled to 8: within 2x of 5.6",
        lambda v: (
            PAPER_FEEDBACK_SHOULD / 2 <= v["all_feedback_should_per_8"] <= 2 * PAPER_FEEDBACK_SHOULD
        ),
    ),
    Finding(
        "lower_group_needs_more_feedback",
        "the lower group needs more corrections than the higher: 9.6 vs 2.8 (Tables II-III)",
        "mean corrections that should be given: lower group > higher group",
        lambda v: v["low_feedback_should_per_8"] > v["high_feedback_should_per_8"],
    ),
    Finding(
        "table_1_step_order",
        "steps to learn: case 2 > case 3 > case 1 (paper 001 Table 1: 238,092 / 154,043 / 33,666)",
        "this seed's steps in the same order",
        lambda v: v["case2_steps"] > v["case3_steps"] > v["case1_steps"],
    ),
    Finding(
        "table_1_episode_order",
        "episodes to learn: case 1 > case 3 > case 2 (Table 1: 1,041 / 886 / 854)",
        "this seed's episodes in the same order",
        lambda v: v["case1_episodes"] > v["case3_episodes"] > v["case2_episodes"],
    ),
    Finding(
        "table_1_steps_within_2x",
        "the steps of Table 1, case by case",
        "every case's steps within 2x of the paper's",
        lambda v: all(0.5 <= v[f"case{c}_steps_ratio"] <= 2.0 for c in (1, 2, 3)),
    ),
)

#: Values reported over the seeds: key -> (what it is, the paper's value or "").
VALUES = {
    "n_high": ("subjects in the higher group (k-means)", "6"),
    "n_low": ("subjects in the lower group", "4"),
    "low_achievement_rate_before": ("lower group, achievement before learning", ""),
    "low_achievement_rate_after": ("lower group, achievement after learning", ""),
    "low_achievement_rate_p": ("lower group, Wilcoxon p", "< 0.001"),
    "low_achievement_rate_r": ("lower group, rank-biserial r", ""),
    "low_achievement_rate_min_p": ("lower group, the smallest p its pairs allow", ""),
    "high_achievement_rate_before": ("higher group, achievement before", ""),
    "high_achievement_rate_after": ("higher group, achievement after", ""),
    "high_achievement_rate_p": ("higher group, Wilcoxon p", "n.s."),
    "ablation_low_achievement_rate_before": ("lower group without corrections, before", ""),
    "ablation_low_achievement_rate_after": ("lower group without corrections, after", ""),
    "ablation_low_achievement_rate_p": ("lower group without corrections, p", ""),
    "all_access_accuracy_before": ("all subjects, access accuracy before", ""),
    "all_access_accuracy_after": ("all subjects, access accuracy after", ""),
    "all_access_accuracy_p": ("all subjects, access accuracy p", "n.s."),
    # The same fall without any teaching says what causes it: the workers, not the robot.
    "ablation_all_access_accuracy_before": ("without corrections, access accuracy before", ""),
    "ablation_all_access_accuracy_after": ("without corrections, access accuracy after", ""),
    "all_feedback_should_per_8": ("corrections that should be given per subject (8 tasks)", "5.6"),
    "all_feedback_given_per_8": ("corrections given per subject (8 tasks)", "4.6"),
    "high_feedback_should_per_8": ("higher group, should be given per subject", "2.8"),
    "low_feedback_should_per_8": ("lower group, should be given per subject", "9.6"),
    "excluded": ("subjects excluded (no cell model)", "0"),
    "case1_steps": ("Table 1 case 1, steps", "33,666"),
    "case2_steps": ("Table 1 case 2, steps", "238,092"),
    "case3_steps": ("Table 1 case 3, steps", "154,043"),
    "case1_episodes": ("Table 1 case 1, episodes", "1,041"),
    "case2_episodes": ("Table 1 case 2, episodes", "854"),
    "case3_episodes": ("Table 1 case 3, episodes", "886"),
}


@dataclass
class SeedResult:
    """One seed's values and which findings held on it."""

    seed: int
    values: dict[str, float]
    holds: dict[str, bool] = field(default_factory=dict)
    wall_s: float = 0.0


def study_values(study: StudyResult, ablation: StudyResult) -> dict[str, float]:
    """The values of one seed's study and its ablation (the keys of :data:`VALUES`)."""
    v: dict[str, float] = {}
    for prefix, result in (("", study), ("ablation_", ablation)):
        for t in result.tests:
            base = f"{prefix}{t['group']}_{t['metric']}"
            v[f"{base}_before"] = t["before_mean"]
            v[f"{base}_after"] = t["after_mean"]
            v[f"{base}_p"] = t["p_value"]
            v[f"{base}_r"] = t["effect_size"]
            v[f"{base}_min_p"] = t["min_p"]
    groups = list(study.groups.values())
    v["n_high"], v["n_low"] = float(groups.count("high")), float(groups.count("low"))
    v["excluded"] = float(len(study.excluded))
    # Table I's unit is a subject's 8 training tasks: counts scaled from the tasks run.
    scale = 8.0 / study.protocol.tasks_per_phase
    counts = training_counts(study.rows)
    for group in ("all", "high", "low"):
        names = [s for s in counts if group == "all" or study.groups.get(s) == group]
        for key in ("feedback_should", "feedback_given"):
            vals = [counts[s][key] * scale for s in names]
            v[f"{group}_{key}_per_8"] = sum(vals) / len(vals) if vals else math.nan
    return v


def replan_values(seed: int) -> dict[str, float]:
    """Paper 001 Table 1 on this seed: steps and episodes of the three cases."""
    # Lazy: the space robot's module builds Bullet scenes; the study does not need it.
    from hrc_cpp.space import replan

    v: dict[str, float] = {}
    for case in (1, 2, 3):
        row: dict[str, Any] = replan.run_case(case, seed).row
        v[f"case{case}_steps"] = float(row["steps"])
        v[f"case{case}_episodes"] = float(row["episodes"])
        v[f"case{case}_steps_ratio"] = float(row["steps"]) / float(row["paper_steps"])
    return v


def run_seed(seed: int, out: Path, settings: Settings, jobs: int, progress: bool) -> SeedResult:
    """Every experiment on one seed; the studies' outputs in ``OUT/seed_K/``."""
    t0 = time.perf_counter()
    protocol = Protocol(
        seed=seed, tasks_per_phase=settings.tasks_per_phase, duration_s=settings.duration_s
    )
    ablated = dataclasses.replace(protocol, subject_overrides=ABLATION)
    where = out / f"seed_{seed}"
    # force: a rerun into the same OUT replaces its own earlier seed studies (and only
    # those: a folder without a tasks.csv is still refused). Each study gets its report.
    study, ablation = (
        run_study(
            settings.subjects,
            where / name,
            p,
            jobs=jobs,
            progress=progress,
            force=True,
            finish=report.write_report,
        )
        for name, p in (("study", protocol), ("ablation", ablated))
    )
    values = {**study_values(study, ablation), **replan_values(seed)}
    holds = {f.key: bool(f.holds(values)) for f in FINDINGS}
    return SeedResult(seed, values, holds, time.perf_counter() - t0)


def interval(
    values: Sequence[float], bounds: tuple[float, float] = (-math.inf, math.inf)
) -> tuple[float, float, float]:
    """Mean and 95 % interval (Student's t, N − 1 degrees of freedom) of the finite values,
    the interval clipped to ``bounds`` (a p-value's [0, 1]: t knows no bounds); NaN for
    fewer than two values."""
    x = [float(a) for a in values if math.isfinite(a)]
    if not x:
        return math.nan, math.nan, math.nan
    mean = sum(x) / len(x)
    if len(x) < 2:
        return mean, math.nan, math.nan
    # Lazy: SciPy takes seconds to load; `hrc` imports this module for every command.
    from scipy import stats

    sd = math.sqrt(sum((a - mean) ** 2 for a in x) / (len(x) - 1))
    half = float(stats.t.ppf(0.975, len(x) - 1)) * sd / math.sqrt(len(x))
    return mean, max(bounds[0], mean - half), min(bounds[1], mean + half)


def _bounds(key: str) -> tuple[float, float]:
    """The range a value can take: p-values in [0, 1], rank-biserial r in [-1, 1], counts,
    rates and steps >= 0."""
    if key.endswith("_p"):
        return 0.0, 1.0
    if key.endswith("_r"):
        return -1.0, 1.0
    return 0.0, math.inf


def reproduce(
    out: str | Path, seeds: int, settings: Settings, *, jobs: int = 1, progress: bool = True
) -> list[SeedResult]:
    """Seeds 1..``seeds``, each in ``OUT/seed_K/``; writes ``OUT/seeds.csv`` (one row a
    seed: every value and finding), ``OUT/report.md`` and ``OUT/report.html``."""
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise InputError(f"--seeds must be an integer >= 1, got {seeds!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = [run_seed(k, out, settings, jobs, progress) for k in range(1, seeds + 1)]
    write_seeds(out / "seeds.csv", results)
    write_report(out, results, settings)
    return results


def write_seeds(path: Path, results: Sequence[SeedResult]) -> Path:
    keys = sorted({k for r in results for k in r.values})
    header = ["seed", *keys, *(f.key for f in FINDINGS), "wall_s"]
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        for r in results:
            w.writerow(
                [r.seed, *(repr(round(r.values.get(k, math.nan), 12)) for k in keys)]
                + [int(r.holds[f.key]) for f in FINDINGS]
                + [round(r.wall_s, 1)]
            )
    tmp.replace(path)
    return path


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "-"
    if v != 0 and abs(v) < 0.01:
        return f"{v:.2g}"
    return f"{v:,.0f}" if abs(v) >= 100 else f"{v:.3f}"


def blocks(results: Sequence[SeedResult], settings: Settings) -> list[tuple[str, Any]]:
    """The report: findings with the share of seeds they hold on, then every value."""
    n = len(results)
    seeds = ", ".join(str(r.seed) for r in results)
    out: list[tuple[str, Any]] = [
        ("h1", "hrc reproduce: the papers' findings over seeds fixed in advance"),
        (
            "p",
            f"Seeds {seeds} (1..{n}, fixed before any was run). Per seed: the study of paper "
            f"000 §VI ({settings.subjects} subjects, {settings.tasks_per_phase} tasks a phase of "
            f"at most {settings.duration_s:g} s), the same study with every subject's "
            "notice_prob 0 (no corrections), and Table 1 of paper 001 §IV. A finding is "
            "decided on each seed alone; a value is given as its mean and 95 % interval over "
            f"the seeds (Student's t). {sum(r.wall_s for r in results):.0f} s in all.",
        ),
        ("h2", "Findings"),
        (
            "table",
            (
                ["finding", "the paper", "decided on a seed by", "holds on", "per seed"],
                [
                    [
                        f.key,
                        f.paper,
                        f.test,
                        f"{sum(r.holds[f.key] for r in results)} of {n}",
                        " ".join("yes" if r.holds[f.key] else "no" for r in results),
                    ]
                    for f in FINDINGS
                ],
            ),
        ),
        ("h2", "Values over the seeds"),
    ]
    rows = []
    for key, (what, paper) in VALUES.items():
        vals = [r.values.get(key, math.nan) for r in results]
        mean, lo, hi = interval(vals, _bounds(key))
        rows.append(
            [
                what,
                paper or "-",
                _fmt(mean),
                f"{_fmt(lo)} .. {_fmt(hi)}",
                " ".join(_fmt(v) for v in vals),
            ]
        )
    out.append(("table", (["value", "paper", "mean", "95 % interval", "per seed"], rows)))
    out.append(
        (
            "p",
            "Each seed's study, with its own report, tables and figures, is in seed_K/study "
            "and seed_K/ablation; seeds.csv holds every value and finding per seed. The "
            "differences from the paper and their causes are discussed in docs/study.md.",
        )
    )
    return out


def write_report(out: Path, results: Sequence[SeedResult], settings: Settings) -> tuple[Path, Path]:
    b = blocks(results, settings)
    md = out / "report.md"
    md.write_text(report.to_markdown(b))
    page = out / "report.html"
    page.write_text(report.to_html(b))
    return md, page
