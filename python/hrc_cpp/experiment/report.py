"""The study's report: our Figs 6–9 and Tables I–III beside the paper's (paper 000 §VI.B),
as Markdown and HTML with PNG figures, and a headless-browser screenshot of the HTML."""

from __future__ import annotations

import html
import math
import re
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cpp import HrcError
from hrc_cpp.experiment import stats
from hrc_cpp.experiment.runner import StudyResult, phase_values, training_counts

#: Tables I–III of paper 000 (mean, sd per subject over the 8 training tasks).
PAPER_TABLES = {
    "all": {
        "feedback_should": (5.6, 4.84),
        "feedback_given": (4.6, 4.84),
        "revisions": (0.5, 0.92),
    },
    "high": {"feedback_should": (2.8, 2.1), "feedback_given": (2.5, 2.3)},
    "low": {"feedback_should": (9.6, 4.8), "feedback_given": (8.0, 5.5)},
}
#: Group sizes the paper's k-means found (§VI.B: "six students ... and four").
PAPER_GROUP_SIZES = {"high": 6, "low": 4}
#: What the paper found before vs after learning (§VI.B, Figs 6–9).
PAPER_FINDINGS = {
    ("all", "access_accuracy"): "no significant difference (Fig. 6)",
    ("all", "achievement_rate"): "no significant difference (Fig. 7)",
    ("high", "access_accuracy"): "no significant difference (Fig. 8)",
    ("high", "achievement_rate"): "no significant difference (Fig. 8)",
    ("low", "access_accuracy"): "lower after, no significant difference (Fig. 9)",
    ("low", "achievement_rate"): "after > before, p < 0.001 (Fig. 9)",
}
ROW_NAMES = {
    "feedback_should": "Number of times feedback should be given",
    "feedback_given": "Number of feedbacks",
    "revisions": "Number of revisions",
}
METRIC_NAMES = {"access_accuracy": "access accuracy", "achievement_rate": "task achievement rate"}
FIGURES = {
    "fig6": ("all", ("access_accuracy",), "Fig. 6: access accuracy, all subjects"),
    "fig7": ("all", ("achievement_rate",), "Fig. 7: task achievement rate, all subjects"),
    "fig8": ("high", ("access_accuracy", "achievement_rate"), "Fig. 8: higher-achieving group"),
    "fig9": ("low", ("access_accuracy", "achievement_rate"), "Fig. 9: lower-achieving group"),
}


def _pyplot() -> Any:
    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def stars(p: float) -> str:
    """The paper's significance marks: *** p < 0.001, ** < 0.01, * < 0.05, else n.s."""
    if not math.isfinite(p):
        return "-"
    return "***" if p < 0.001 else "**" if p < 0.01 else "*" if p < 0.05 else "n.s."


def reach(t: dict) -> str:
    """A note when the test could not have reached p < 0.05 with its pairs: its "n.s."
    then says nothing about the effect."""
    min_p = t.get("min_p", math.nan)
    if not (min_p == min_p) or min_p < 0.05:
        return ""
    return f"; {t.get('nonzero', t['n'])} non-zero pairs cannot reach p < {min_p:.3g}"


def _members(result: StudyResult, group: str) -> list[str]:
    return [s.name for s in result.included if group == "all" or result.groups[s.name] == group]


def _test(result: StudyResult, group: str, metric: str) -> dict[str, Any]:
    return next(t for t in result.tests if t["group"] == group and t["metric"] == metric)


def _figure(result: StudyResult, key: str, path: Path) -> Path:
    group, metrics, title = FIGURES[key]
    plt = _pyplot()
    names = _members(result, group)
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.6), squeeze=False)
    rng = np.random.default_rng(0)  # jitter of the subject dots only
    for ax, metric in zip(axes[0], metrics, strict=True):
        per = [phase_values(result.rows, ph, metric) for ph in ("before", "after")]
        for i, (label, vals) in enumerate(zip(("before", "after"), per, strict=True)):
            x = np.array([v for s in names for v in vals.get(s, [])], dtype=float)
            x = x[np.isfinite(x)]
            mean = x.mean() if x.size else math.nan
            sd = x.std(ddof=1) if x.size > 1 else 0.0
            ax.bar(i, mean, 0.6, yerr=sd, capsize=6, color=("#9ab", "#e95")[i], label=label)
            subj = [np.nanmean(vals[s]) for s in names if s in vals and len(vals[s])]
            ax.scatter(i + rng.uniform(-0.15, 0.15, len(subj)), subj, s=14, color="k", zorder=3)
        t = _test(result, group, metric)
        ax.set_title(f"{METRIC_NAMES[metric]}  ({stars(t['p_value'])}, p = {t['p_value']:.3g})")
        ax.set_xticks([0, 1], ["before learning", "after learning"])
        ax.set_ylim(0, 1.15)
        ax.set_ylabel(METRIC_NAMES[metric])
    fig.suptitle(f"{title.split(': ', 1)[1]}, {len(names)} subjects", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _subjects_figure(result: StudyResult, path: Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(max(6.0, 0.6 * len(result.included) + 2), 3.6))
    names = [s.name for s in result.included]
    x = np.arange(len(names))
    for dx, phase, color in (
        (-0.27, "operator", "#bbb"),
        (0, "before", "#9ab"),
        (0.27, "after", "#e95"),
    ):
        vals = phase_values(result.rows, phase, "achievement_rate")
        ax.bar(x + dx, [np.mean(vals[n]) for n in names], 0.27, color=color, label=phase)
    ax.set_xticks(x, [f"{n}\n{result.groups[n]}" for n in names])
    ax.set_ylabel("mean task achievement rate")
    ax.set_ylim(0, 1.1)
    ax.legend(ncols=3, loc="upper right")
    ax.set_title("Per subject: operator, before and after learning")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _table_rows(result: StudyResult) -> list[tuple[str, str, float, float, float, float, int]]:
    """(group, row key, our mean, our sd, paper mean, paper sd, n subjects)."""
    counts = training_counts(result.rows)
    out = []
    for group in ("all", "high", "low"):
        names = [n for n in _members(result, group) if n in counts]
        for key in ("feedback_should", "feedback_given", "revisions"):
            mean, sd = stats.mean_sd([counts[n][key] for n in names])
            pm, psd = PAPER_TABLES[group].get(key, (math.nan, math.nan))
            out.append((group, key, mean, sd, pm, psd, len(names)))
    return out


def _num(v: float, fmt: str = ".2f") -> str:
    return "-" if not math.isfinite(v) else format(v, fmt)


def _sections(result: StudyResult, figs: dict[str, str]) -> list[tuple[str, Any]]:
    """The report as (kind, content) blocks, rendered by to_markdown / to_html."""
    p = result.protocol
    n_high = sum(g == "high" for g in result.groups.values())
    n_low = len(result.groups) - n_high
    blocks: list[tuple[str, Any]] = [("h1", "Study of paper 000 §VI: learning from the worker")]
    untaught = sorted(
        {r.subject for r in result.rows if r.phase == "after" and r.mode != "after_learning"}
    )
    modes = "operator, rule_based, training, after_learning" + (
        f" (rule_based after training for {', '.join(untaught)}: nothing was taught)"
        if untaught
        else ""
    )
    blocks.append(
        (
            "p",
            f"{len(result.subjects)} simulated subjects, seed {p.seed}, {p.tasks_per_phase} "
            f"task{'s' * (p.tasks_per_phase > 1)} per phase of at most {p.duration_s:g} s "
            f"simulated time; runtime modes: {modes}; "
            f"reteach {'on' if p.reteach else 'off'}, ask margin {p.ask_margin:g}. "
            f"{len(result.rows)} tasks in {result.wall_s:.0f} s wall time; the tasks' runs took "
            f"{sum(r.cpu_s for r in result.rows):.0f} s CPU time, "
            f"{sum(r.cpu_s for r in result.rows) / len(result.rows):.2f} s per task; the "
            f"fits {result.fit_s:.0f} s (reading the operator logs included).",
        )
    )
    blocks.append(("h2", "Subjects and groups"))
    blocks.append(
        (
            "p",
            f"k-means (2 clusters) on the mean before-learning achievement rate: {n_high} high, "
            f"{n_low} low (paper: {PAPER_GROUP_SIZES['high']} high, "
            f"{PAPER_GROUP_SIZES['low']} low).",
        )
    )
    if result.excluded:
        blocks.append(
            (
                "ul",
                [f"{n} excluded from the analysis: {why}" for n, why in result.excluded.items()],
            )
        )
    rows = []
    ach = {
        ph: phase_values(result.rows, ph, "achievement_rate")
        for ph in ("operator", "before", "training", "after")
    }
    acc = {ph: phase_values(result.rows, ph, "access_accuracy") for ph in ("before", "after")}
    counts = training_counts(result.rows)
    fa = {ph: phase_values(result.rows, ph, "false_accesses") for ph in ("before", "after")}
    asks = phase_values(result.rows, "after", "asks")
    for s in result.included:
        rows.append(
            [
                s.name,
                result.groups[s.name],
                s.temperament,
                s.cause_text(),
                *[_num(float(np.mean(ach[ph][s.name]))) for ph in ach],
                *[
                    _num(
                        float(np.nanmean(acc[ph][s.name]))
                        if np.isfinite(acc[ph][s.name]).any()
                        else math.nan
                    )
                    for ph in acc
                ],
                str(counts[s.name]["feedback_should"]),
                str(counts[s.name]["feedback_given"]),
                str(counts[s.name]["revisions"]),
                *[_num(float(np.mean(fa[ph][s.name])), ".1f") for ph in fa],
                str(int(sum(asks[s.name]))),
            ]
        )
    blocks.append(
        (
            "table",
            (
                [
                    "subject",
                    "group",
                    "temperament",
                    "failure causes (severity)",
                    "achv. operator",
                    "achv. before",
                    "achv. training",
                    "achv. after",
                    "access before",
                    "access after",
                    "fb should",
                    "fb given",
                    "revisions",
                    "false acc. / task before",
                    "false acc. / task after",
                    "asks after",
                ],
                rows,
            ),
        )
    )
    blocks.append(("img", (figs["subjects"], "Per-subject achievement")))
    blocks.append(("h2", "Access accuracy and task achievement rate (Figs 6–9)"))
    for key in ("fig6", "fig7", "fig8", "fig9"):
        group, metrics, title = FIGURES[key]
        blocks.append(("h3", title))
        blocks.append(("img", (figs[key], title)))
        lines = []
        for m in metrics:
            t = _test(result, group, m)
            lines.append(
                f"{METRIC_NAMES[m]}: before {_num(t['before_mean'], '.3f')}, after "
                f"{_num(t['after_mean'], '.3f')}, Wilcoxon signed-rank over {t['n']} task pairs "
                f"W = {_num(t['statistic'], '.1f')}, p = {_num(t['p_value'], '.3g')} "
                f"({stars(t['p_value'])}{reach(t)}), rank-biserial r = "
                f"{_num(t['effect_size'], '+.2f')}; paper: {PAPER_FINDINGS[(group, m)]}."
            )
        blocks.append(("ul", lines))
    blocks.append(("h2", "Paired tests (tests.csv)"))
    blocks.append(
        (
            "table",
            (
                [
                    "group",
                    "metric",
                    "pairs",
                    "before",
                    "after",
                    "W",
                    "p",
                    "",
                    "r",
                    "min p",
                    "paper",
                ],
                [
                    [
                        t["group"],
                        t["metric"],
                        str(t["n"]),
                        _num(t["before_mean"], ".3f"),
                        _num(t["after_mean"], ".3f"),
                        _num(t["statistic"], ".1f"),
                        _num(t["p_value"], ".3g"),
                        stars(t["p_value"]),
                        _num(t["effect_size"], "+.2f"),
                        _num(t["min_p"], ".3g"),
                        PAPER_FINDINGS[(t["group"], t["metric"])],
                    ]
                    for t in result.tests
                ],
            ),
        )
    )
    blocks.append(("h2", "Training experiments (Tables I–III)"))
    blocks.append(
        (
            "p",
            f"Per subject, summed over the {p.tasks_per_phase} training tasks; mean ± sample sd "
            "over the subjects of the group.",
        )
    )
    titles = {
        "all": "Table I: all subjects",
        "high": "Table II: higher-achieving group",
        "low": "Table III: lower-achieving group",
    }
    table = _table_rows(result)
    for group in ("all", "high", "low"):
        rows = [
            [
                ROW_NAMES[key],
                f"{_num(m)} ± {_num(sd)}",
                f"{_num(pm, '.2g')} ± {_num(psd, '.3g')}" if math.isfinite(pm) else "not given",
            ]
            for g, key, m, sd, pm, psd, n in table
            if g == group
        ]
        n = next(n for g, *_, n in table if g == group)
        blocks.append(("h3", f"{titles[group]} (ours: {n} subjects)"))
        blocks.append(("table", (["", "ours", "paper"], rows)))
    blocks.append(("h2", "How to read this"))
    blocks.append(
        (
            "ul",
            [
                "Achievement rate = (assemblies made + assemblies the robot carried to Storage) "
                "/ 8 per task; access accuracy = true work visits recognised / visits (§VI.B).",
                "Bars are the mean over every task of the group, whiskers its sd; dots are "
                "subjects' means. Stars: *** p < 0.001, ** p < 0.01, * p < 0.05, n.s. otherwise.",
                "Tests pair before-learning task j with after-learning task j of the same "
                "subject (two-sided Wilcoxon signed-rank, zero differences dropped).",
                "Feedback should = wrong robot actions the worker should have corrected; "
                "given = corrections entered; revisions = late corrections of what was taught; "
                "false accesses = recognized accesses that overlap no true visit there "
                "(cause 2); asks = after-learning decisions that asked the worker.",
                "tasks.csv has every task, tests.csv every test, subjects.csv every profile.",
            ],
        )
    )
    return blocks


def _md_cell(s: str) -> str:
    return s.replace("|", "\\|")


def to_markdown(blocks: Sequence[tuple[str, Any]]) -> str:
    out = []
    for kind, c in blocks:
        if kind in ("h1", "h2", "h3"):
            out.append("#" * int(kind[1]) + " " + c)
        elif kind == "p":
            out.append(c)
        elif kind == "ul":
            out.append("\n".join(f"- {x}" for x in c))
        elif kind == "img":
            out.append(f"![{c[1]}]({c[0]})")
        elif kind == "table":
            head, rows = c
            lines = ["| " + " | ".join(_md_cell(h) for h in head) + " |"]
            lines.append("|" + "---|" * len(head))
            lines += ["| " + " | ".join(_md_cell(x) for x in r) + " |" for r in rows]
            out.append("\n".join(lines))
    return "\n\n".join(out) + "\n"


_CSS = """body{font-family:sans-serif;max-width:1150px;margin:1em auto;color:#222}
table{border-collapse:collapse;margin:.5em 0;font-size:13px}
td,th{border:1px solid #bbb;padding:3px 7px;text-align:left}
th{background:#eee}td.n{text-align:right}
img{max-width:100%;border:1px solid #ddd}"""


def _td(text: str) -> str:
    numeric = re.fullmatch(r"-?[\d.]+( ± -?[\d.]+)?|-", text) is not None
    return f"<td class='n'>{html.escape(text)}</td>" if numeric else f"<td>{html.escape(text)}</td>"


def to_html(blocks: Sequence[tuple[str, Any]]) -> str:
    e = html.escape
    out = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>hrc study</title>"
        f"<style>{_CSS}</style></head><body>"
    ]
    for kind, c in blocks:
        if kind in ("h1", "h2", "h3", "p"):
            out.append(f"<{kind}>{e(c)}</{kind}>")
        elif kind == "ul":
            out.append("<ul>" + "".join(f"<li>{e(x)}</li>" for x in c) + "</ul>")
        elif kind == "img":
            out.append(f"<p><img src='{e(c[0])}' alt='{e(c[1])}'></p>")
        elif kind == "table":
            head, rows = c
            out.append(
                "<table><tr>"
                + "".join(f"<th>{e(h)}</th>" for h in head)
                + "</tr>"
                + "".join("<tr>" + "".join(_td(x) for x in r) + "</tr>" for r in rows)
                + "</table>"
            )
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def write_report(result: StudyResult) -> tuple[Path, Path]:
    """Figures ``fig6.png`` … ``fig9.png``, ``subjects.png``, ``report.md`` and
    ``report.html`` in the study's output directory."""
    out = result.out_dir
    figs = {key: _figure(result, key, out / f"{key}.png").name for key in FIGURES}
    figs["subjects"] = _subjects_figure(result, out / "subjects.png").name
    blocks = _sections(result, figs)
    md = out / "report.md"
    md.write_text(to_markdown(blocks))
    page = out / "report.html"
    page.write_text(to_html(blocks))
    return md, page


def browser() -> str:
    """The headless browser the screenshot uses (Debian's chromium)."""
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    raise HrcError(
        "no chromium on PATH: install it (apt-get install -y chromium, as "
        "scripts/setup.sh --tests does) to screenshot the report"
    )


def screenshot(page: Path, png: Path, size: tuple[int, int] = (1200, 2000)) -> Path:
    """Open ``page`` in headless chromium and save what it shows as ``png``."""
    png.unlink(missing_ok=True)
    cmd = [
        browser(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        f"--screenshot={png.resolve()}",
        f"--window-size={size[0]},{size[1]}",
        page.resolve().as_uri(),
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if not png.is_file():
        raise HrcError(f"chromium wrote no screenshot (exit {r.returncode}): {r.stderr[-500:]}")
    return png
