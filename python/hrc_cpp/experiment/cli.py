"""``hrc study``: the 10-subject study of paper 000 §VI on simulated subjects."""

from __future__ import annotations

import argparse
import logging
import subprocess
from pathlib import Path

from hrc_cpp import HrcError
from hrc_cpp.experiment import report
from hrc_cpp.experiment.protocol import Protocol
from hrc_cpp.experiment.runner import StudyResult, run_study

logger = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``study`` to the ``hrc`` parser."""
    p = sub.add_parser(
        "study",
        help="run the study of paper 000 §VI on simulated subjects and report it",
        description="Draw N simulated subjects; per subject: operator tasks, SKTs fitted "
        "from their logs, tasks before learning, training tasks with feedback, tasks after "
        "learning; k-means groups, paired Wilcoxon tests, Figs 6-9 and Tables I-III beside "
        "the paper's. Writes tasks.csv, tests.csv, subjects.csv, report.md, report.html. "
        "The study is written beside --out and moved into place when its report is written; "
        "Ctrl-C (or SIGTERM) stops it after the running task and leaves OUT as it was, the "
        "finished tasks in OUT.partial/tasks.csv, marked PARTIAL.",
    )
    p.add_argument("--subjects", type=int, default=10, metavar="N", help="subjects")
    p.add_argument("--seed", type=int, default=1, help="seed of the population and every task")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier study in --out (only once the new study is complete)",
    )
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="processes")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run subjects on this Dask scheduler (e.g. tcp://127.0.0.1:8786) instead",
    )
    p.add_argument(
        "--tasks-per-phase", type=int, default=8, metavar="N", help="tasks in each phase"
    )
    p.add_argument("--duration", type=float, default=300.0, metavar="S", help="task time limit [s]")
    p.add_argument(
        "--reteach", action="store_true", help="after learning, keep learning from feedback"
    )
    p.add_argument(
        "--ask-margin",
        type=float,
        default=0.0,
        metavar="M",
        help="after learning, ask the worker when the best two tasks' values are within M",
    )
    p.add_argument(
        "--keep-logs", action="store_true", help="keep the operator tasks' LCM logs after the fit"
    )
    p.add_argument("--no-screenshot", action="store_true", help="skip the browser screenshot")
    p.set_defaults(func=cmd_study)

    r = sub.add_parser(
        "reproduce",
        help="the papers' findings over seeds 1..N, with their spread",
        description="For seeds 1..N (fixed in advance): the study of paper 000 §VI, the same "
        "study without the worker's corrections (notice_prob 0), and Table 1 of paper 001 "
        "§IV; each finding decided per seed, the share of seeds it holds on, every value as "
        "mean and 95%% interval over the seeds. Writes OUT/seeds.csv, OUT/report.md, "
        "OUT/report.html and each seed's studies in OUT/seed_K/. A full seed (10 subjects, 8 "
        "tasks a phase, twice) takes 7-9 minutes on 2 cores with --jobs 2; --quick (2 "
        "tasks a phase) about 1.5.",
    )
    r.add_argument("--seeds", type=int, default=5, metavar="N", help="seeds 1..N")
    r.add_argument("--quick", action="store_true", help="2 tasks a phase instead of 8")
    r.add_argument("--subjects", type=int, default=10, metavar="N", help="subjects per study")
    r.add_argument("--duration", type=float, default=300.0, metavar="S", help="task time limit [s]")
    r.add_argument("--jobs", type=int, default=1, metavar="N", help="processes")
    r.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    r.set_defaults(func=cmd_reproduce)


def cmd_study(args: argparse.Namespace) -> int:
    protocol = Protocol(
        seed=args.seed,
        tasks_per_phase=args.tasks_per_phase,
        duration_s=args.duration,
        reteach=args.reteach,
        ask_margin=args.ask_margin,
        keep_logs=args.keep_logs,
    )

    def finish(result: StudyResult) -> None:
        # In the study's work folder (result.out_dir): OUT gets the report with the tables.
        for name, why in result.excluded.items():
            logger.warning("hrc study: %s excluded from the analysis: %s", name, why)
        _, page = report.write_report(result)
        if args.no_screenshot:
            return
        try:
            report.screenshot(page, result.out_dir / "report.png")
        except (HrcError, OSError, subprocess.SubprocessError) as e:
            # The tables and the report are whole; a missing picture must not cost the study.
            logger.warning("hrc study: report.png not taken: %s", e)

    result = run_study(
        args.subjects,
        args.out,
        protocol,
        jobs=args.jobs,
        scheduler=args.scheduler,
        progress=not args.quiet,
        force=args.force,
        finish=finish,
    )
    for t in result.tests:
        print(
            f"{t['group']:<5} {t['metric']:<17} n={t['n']:<4} before {t['before_mean']:.3f} "
            f"after {t['after_mean']:.3f} p={t['p_value']:.3g} {report.stars(t['p_value'])} "
            f"r={t['effect_size']:+.2f}{report.reach(t)}"
        )
    logger.info(
        "hrc study: %d tasks in %.1f s; report -> %s, %s",
        len(result.rows), result.wall_s, result.out_dir / "report.html",
        result.out_dir / "report.md",
    )  # fmt: skip
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    # Lazy: the space robot's modules load only for this command.
    from hrc_cpp.experiment import reproduce

    base = reproduce.QUICK if args.quick else reproduce.FULL
    settings = reproduce.Settings(args.subjects, base.tasks_per_phase, args.duration)
    results = reproduce.reproduce(
        args.out, args.seeds, settings, jobs=args.jobs, progress=not args.quiet
    )
    n = len(results)
    for f in reproduce.FINDINGS:
        held = sum(r.holds[f.key] for r in results)
        print(f"{f.key:<32} holds on {held} of {n} seeds   paper: {f.paper}")
    print(f"report -> {args.out / 'report.html'}, {args.out / 'report.md'}")
    return 0
