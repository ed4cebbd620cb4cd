"""Run a study's subjects: in this process, on a pool of processes, or on a Dask cluster.

Subjects are independent (each has its own seeds, model and learning journal), so they are
the unit of work; the tasks of one subject run in order. Results are put back in subject
order, so the tables do not depend on how the subjects were spread.
"""

from __future__ import annotations

import contextlib
import csv
import logging
import multiprocessing as mp
import os
import queue
import shutil
import signal
import tempfile
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hrc_cpp import HrcError, InputError
from hrc_cpp._repr import short_repr
from hrc_cpp.bundle.model import check_output_dir, made_public, move_into_place, output_lock
from hrc_cpp.experiment import population, stats
from hrc_cpp.experiment.protocol import (
    PHASES,
    TASK_COLUMNS,
    Protocol,
    SubjectResult,
    TaskRow,
    run_subject,
)
from hrc_cpp.runs import study

logger = logging.getLogger(__name__)
#: The marker of a study that stopped before its last task.
PARTIAL = "PARTIAL"
#: What PARTIAL says while a study runs (a killed one keeps it in its ``.OUT.tmp-*``).
UNFINISHED = "This study did not finish: it was stopped or killed while it ran.\n"
#: Outputs of a whole study only: a partial one has none of them.
WHOLE_STUDY_FILES = (
    *("tests.csv", "subjects.csv", "report.md", "report.html", "report.png", "subjects.png"),
    *(f"fig{k}.png" for k in range(6, 10)),
)


@dataclass
class StudyResult:
    """What a study produced."""

    __repr__ = short_repr

    subjects: list[population.Subject]
    rows: list[TaskRow]  # subject order, then phase, then task (excluded subjects: none)
    groups: dict[str, str]  # subject -> high / low (excluded subjects: none)
    tests: list[dict[str, Any]]
    out_dir: Path
    wall_s: float
    protocol: Protocol
    excluded: dict[str, str]  # subject -> why it is out of the analysis
    fit_s: float = 0.0  # the subjects' fits, reading the operator logs included, summed [s]

    @property
    def included(self) -> list[population.Subject]:
        return [s for s in self.subjects if s.name not in self.excluded]


def _subject_job(
    protocol: Protocol, subject: population.Subject, out_dir: str, ticks: Any = None
) -> SubjectResult:
    on_task = ticks.put if ticks is not None else None
    return run_subject(protocol, subject, Path(out_dir), on_task)


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group: the parent alone decides, and stops workers.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _spawning_without_sigint() -> Iterator[None]:
    """Processes started inside begin with SIGINT ignored: an interpreter started with it
    ignored keeps ignoring it, so a Ctrl-C to the process group while they import cannot
    print their tracebacks (the initializer runs too late for that). The parent ignores a
    Ctrl-C in this short window too."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _run_local(
    protocol: Protocol,
    subjects: Sequence[population.Subject],
    out_dir: Path,
    jobs: int,
    finished: Callable[[TaskRow], None],
    hold: Callable[[], contextlib.AbstractContextManager[None]],
) -> list[SubjectResult]:
    if jobs == 1:
        return [run_subject(protocol, s, out_dir, finished, hold) for s in subjects]
    # Fresh interpreters (spawn): no LCM, Bullet or BLAS state inherited through fork.
    ctx = mp.get_context("spawn")
    with _spawning_without_sigint():
        manager = ctx.Manager()
    with manager:
        ticks = manager.Queue()
        done = threading.Event()

        def drain() -> None:
            while not done.is_set():
                try:
                    finished(ticks.get(timeout=0.2))
                except queue.Empty:
                    pass

        reader = threading.Thread(target=drain, daemon=True)
        reader.start()
        pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_ignore_sigint)
        try:
            with _spawning_without_sigint():  # submit starts the workers
                futures = [
                    pool.submit(_subject_job, protocol, s, str(out_dir), ticks) for s in subjects
                ]
            results = [f.result() for f in futures]
        except BaseException:
            # A task cannot be stopped midway: the workers' running tasks are abandoned.
            for proc in list(pool._processes.values()):
                proc.terminate()
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            done.set()
            reader.join()
            while not ticks.empty():
                finished(ticks.get())
    return results


#: Reruns of a subject whose job raised on a Dask worker (an error of a shared file system,
#: say) before the study fails. A subject whose worker died is rerun by the scheduler
#: instead, on another worker, up to its ``distributed.scheduler.allowed-failures`` (3).
DASK_RETRIES = 2


def _run_dask(
    protocol: Protocol,
    subjects: Sequence[population.Subject],
    out_dir: Path,
    scheduler: str,
    finished: Callable[[TaskRow], None],
) -> list[SubjectResult]:
    """Run each subject as one task on the Dask cluster at ``scheduler``.

    Parameters
    ----------
    protocol : Protocol
        The study's protocol.
    subjects : sequence of population.Subject
        The subjects, in study order.
    out_dir : Path
        ``OUT``; each worker writes ``OUT/subjects/NAME/`` at this path (made absolute).
    scheduler : str
        The scheduler's address, e.g. ``tcp://127.0.0.1:8786``.
    finished : callable
        Called with each task row of a subject as the subject finishes.

    Returns
    -------
    list of SubjectResult
        In the order of ``subjects``, however the cluster ran them.

    Raises
    ------
    hrc_cpp.HrcError
        The scheduler cannot be reached, or a subject failed after its retries (the
        message names the subject and gives the last error).
    """
    # Lazy: Dask is the optional `cluster` extra, and takes a second to load.
    from dask.distributed import Client, as_completed

    # A worker resolves a relative path against its own working folder, elsewhere.
    where = str(out_dir.resolve())
    # Keys unique to this study: the scheduler hands a key it already holds to whoever
    # asks, so two studies on one cluster must not share "S01".
    run = uuid.uuid4().hex[:8]
    try:
        client = Client(scheduler)
    except (OSError, ValueError) as e:
        raise HrcError(f"--scheduler {scheduler}: cannot reach the Dask scheduler: {e}") from e
    with client:
        futures = {
            client.submit(
                _subject_job,
                protocol,
                s,
                where,
                key=f"hrc-study-{s.name}-{run}",
                retries=DASK_RETRIES,
            ): s.name
            for s in subjects
        }
        results: dict[str, SubjectResult] = {}
        for future in as_completed(futures):
            name = futures[future]
            try:
                # Fetched as each ends, so a worker lost later holds no finished subject.
                results[name] = future.result()
            except Exception as e:
                raise HrcError(
                    f"subject {name} failed on the Dask cluster {scheduler} "
                    f"(retries exhausted): {type(e).__name__}: {e}"
                ) from e
            future.release()
            for row in results[name].rows:
                finished(row)
    return [results[s.name] for s in subjects]


def run_study(
    n_subjects: int,
    out_dir: str | os.PathLike,
    protocol: Protocol,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    progress: bool = True,
    force: bool = False,
    finish: Callable[[StudyResult], object] | None = None,
) -> StudyResult:
    """Draw ``n_subjects`` subjects, run the protocol for each, group them, test, and
    write ``OUT/tasks.csv``, ``OUT/tests.csv`` and ``OUT/subjects.csv``.

    The study writes into a new folder beside OUT (``.OUT.tmp-*``, holding a ``PARTIAL``
    marker from the start) and renames it to OUT only when everything is written, so OUT
    is always a whole study (docs/files.md), as with ``hrc run``.

    Parameters
    ----------
    n_subjects : int
        Subjects to draw (:func:`population.draw`).
    out_dir : path-like
        OUT. A non-empty OUT is refused unless ``force``; even then it must be an earlier
        study's output (it has a ``tasks.csv``), and it is replaced only by a whole study.
    protocol : Protocol
        The tasks, seeds and settings of every subject.
    jobs : int
        Processes to run subjects on (> 1: a pool of fresh interpreters).
    scheduler : str, optional
        A Dask scheduler address (e.g. ``tcp://127.0.0.1:8786``) to run the subjects on
        instead. The output is byte-identical however they were spread.
    progress : bool
        A progress bar on a terminal.
    force : bool
        Replace a non-empty OUT that holds an earlier study.
    finish : callable, optional
        Called with the result once the tables are written, before the study is moved
        into place; its ``out_dir`` is then the work folder, so whatever ``finish`` writes
        there (the report: ``hrc study`` passes one) moves into OUT with the tables. An
        error in it stops the study as any other does.

    Returns
    -------
    StudyResult
        Its ``out_dir`` is OUT.

    Raises
    ------
    hrc_cpp.InputError
        ``jobs`` is not an integer >= 1.
    hrc_cpp.HrcError
        OUT cannot be replaced (see ``out_dir``), another process is writing it, every
        subject is excluded, or the cluster failed.
    KeyboardInterrupt
        Ctrl-C or SIGTERM stopped the study (see Notes).

    Notes
    -----
    Ctrl-C (or SIGTERM) stops the study after the running task (with ``jobs`` > 1, the
    workers' running tasks are abandoned; with ``scheduler``, the subjects still on the
    cluster). That, or an error, leaves OUT as it was and the finished work in
    ``OUT.partial/``: ``tasks.csv`` holds the tasks finished so far (group empty),
    ``PARTIAL`` marks the study partial, and the outputs of a whole study (tests,
    subjects, report) are not there. A killed study leaves its ``.OUT.tmp-*``, removed by
    the next study into OUT.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError(f"--jobs must be an integer >= 1, got {jobs!r}")
    t0 = time.perf_counter()
    final = Path(out_dir)
    subjects = population.draw(n_subjects, protocol.seed)
    total = len(subjects) * protocol.tasks_per_phase * len(PHASES)
    where = f"dask {scheduler}" if scheduler else f"{jobs} process{'es' * (jobs > 1)}"
    with output_lock(final):
        check_output_dir(final, force, "tasks.csv", "study")
        # Beside OUT, so that the final rename stays on one file system; and the path the
        # subjects get, so that Dask workers write their folders into it too.
        top = final.resolve()
        out = made_public(tempfile.mkdtemp(prefix=f".{top.name}.tmp-", dir=top.parent))
        (out / PARTIAL).write_text(UNFINISHED)
        done: list[TaskRow] = []
        # On a terminal only (disable=None), so that a log file gets no bar.
        bar = tqdm(
            total=total, unit="task", desc=f"study ({where})", disable=None if progress else True
        )

        def finished(row: TaskRow) -> None:
            done.append(row)
            bar.update(1)

        with study.stop_signals() as hold:
            try:
                with bar:
                    if scheduler:
                        per_subject = _run_dask(protocol, subjects, out, scheduler, finished)
                    else:
                        per_subject = _run_local(protocol, subjects, out, jobs, finished, hold)
                result = _analyse(protocol, subjects, per_subject, out)
                result.wall_s = time.perf_counter() - t0  # the study's, not its report's
                if finish is not None:
                    finish(result)
                (out / PARTIAL).unlink()
            except BaseException as e:
                partial = final.with_name(final.name + ".partial")
                with hold():  # a second Ctrl-C does not cut the partial study short
                    _write_partial(out, subjects, done)
                    if partial.is_dir() and not partial.is_symlink():
                        shutil.rmtree(partial)
                    os.replace(out, partial)
                if isinstance(e, KeyboardInterrupt):
                    why = str(e) or "interrupted"
                else:
                    why = f"{type(e).__name__}: {e}"
                logger.warning(
                    "hrc study: stopped (%s); %s is unchanged, the %d finished task(s) are in "
                    "%s, marked %s",
                    why, final, len(done), partial / "tasks.csv", partial / PARTIAL,
                )  # fmt: skip
                raise
        move_into_place(out, final)  # crash-safe on its own: the old study or the new one
    result.out_dir = final
    return result


def _analyse(
    protocol: Protocol,
    subjects: Sequence[population.Subject],
    per_subject: Sequence[SubjectResult],
    out: Path,
) -> StudyResult:
    """Groups and tests of the finished subjects; writes the three tables into ``out``."""
    excluded = {r.name: r.excluded for r in per_subject if r.excluded}
    if len(excluded) == len(subjects):
        raise HrcError(f"every subject is excluded: {excluded[subjects[0].name]}")
    included = [s for s in subjects if s.name not in excluded]
    rows = [row for r in per_subject if not r.excluded for row in r.rows]
    groups = assign_groups(included, rows, protocol.seed)
    for r in rows:
        r.group = groups[r.subject]
    tests = run_tests(rows)
    write_tasks(out / "tasks.csv", rows)
    write_tests(out / "tests.csv", tests)
    write_subjects(out / "subjects.csv", subjects, groups, excluded)
    return StudyResult(
        subjects=list(subjects),
        rows=rows,
        groups=groups,
        tests=tests,
        out_dir=out,
        wall_s=0.0,  # set by run_study
        protocol=protocol,
        excluded=excluded,
        fit_s=sum(r.fit_s for r in per_subject),
    )


def _write_partial(
    out: Path, subjects: Sequence[population.Subject], rows: Sequence[TaskRow]
) -> None:
    """tasks.csv of the finished tasks in study order, and the PARTIAL marker; the
    outputs of a whole study, should the stop come after they were written, go."""
    who = {s.name: i for i, s in enumerate(subjects)}
    phase = {name: i for i, (name, _) in enumerate(PHASES)}
    # No group: groups belong to a whole study (the grouping may have run before the stop).
    rows = sorted(
        (replace(r, group="") for r in rows),
        key=lambda r: (who[r.subject], phase[r.phase], r.task),
    )
    for name in WHOLE_STUDY_FILES:
        (out / name).unlink(missing_ok=True)
    write_tasks(out / "tasks.csv", rows)
    (out / PARTIAL).write_text(
        f"This study did not finish: tasks.csv holds the {len(rows)} task(s) finished; "
        "groups, tests and the report are missing.\n"
    )


def phase_values(rows: Sequence[TaskRow], phase: str, attr: str) -> dict[str, list[float]]:
    """Per subject (in row order), the ``attr`` of its tasks of ``phase`` in task order."""
    out: dict[str, list[float]] = {}
    for r in rows:
        if r.phase == phase:
            out.setdefault(r.subject, []).append(float(getattr(r, attr)))
    return out


def assign_groups(
    subjects: Sequence[population.Subject], rows: Sequence[TaskRow], seed: int
) -> dict[str, str]:
    """k-means on each subject's mean before-learning achievement rate (§VI.B)."""
    before = phase_values(rows, "before", "achievement_rate")
    means = [sum(before[s.name]) / len(before[s.name]) for s in subjects]
    labels = stats.group_by_achievement(means, seed)
    return {s.name: g for s, g in zip(subjects, labels, strict=True)}


GROUPS = ("all", "high", "low")
METRICS = ("achievement_rate", "access_accuracy")
TEST_COLUMNS = (
    *("group", "metric", "n", "before_mean", "after_mean", "test", "statistic", "p_value"),
    *("effect_size", "min_p"),
)


def run_tests(rows: Sequence[TaskRow]) -> list[dict[str, Any]]:
    """Paired before/after tests per group and metric, pairing before task j with after
    task j of the same subject."""
    out = []
    for group in GROUPS:
        members = [r for r in rows if group == "all" or r.group == group]
        for metric in METRICS:
            before = phase_values(members, "before", metric)
            after = phase_values(members, "after", metric)
            b = [v for s in before for v in before[s]]
            a = [v for s in before for v in after[s]]
            t = stats.paired_test(b, a)
            out.append({"group": group, "metric": metric, **t.__dict__})
    return out


def training_counts(rows: Sequence[TaskRow]) -> dict[str, dict[str, int]]:
    """Per subject, feedback_should / feedback_given / revisions summed over the training
    tasks (the unit of Tables I–III)."""
    out: dict[str, dict[str, int]] = {}
    for r in rows:
        if r.phase == "training":
            c = out.setdefault(
                r.subject, {"feedback_should": 0, "feedback_given": 0, "revisions": 0}
            )
            for k in c:
                c[k] += int(getattr(r, k))
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(round(v, 12)) if v == v else "nan"
    return str(v)


def _write(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> Path:
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        for row in rows:
            w.writerow([_fmt(v) for v in row])
    tmp.replace(path)
    return path


def write_tasks(path: Path, rows: Sequence[TaskRow]) -> Path:
    return _write(path, TASK_COLUMNS, [[getattr(r, c) for c in TASK_COLUMNS] for r in rows])


def write_tests(path: Path, tests: Sequence[dict[str, Any]]) -> Path:
    return _write(path, TEST_COLUMNS, [[t[c] for c in TEST_COLUMNS] for t in tests])


def write_subjects(
    path: Path,
    subjects: Sequence[population.Subject],
    groups: dict[str, str],
    excluded: dict[str, str],
) -> Path:
    """Every subject's profile; the group of an excluded subject is ``excluded``."""
    keys = sorted({k for s in subjects for k in s.fields})
    header = ["subject", "group", "temperament", "causes", *keys]
    return _write(
        path,
        header,
        [
            [
                s.name,
                "excluded" if s.name in excluded else groups[s.name],
                s.temperament,
                s.cause_text(),
                *[s.fields[k] for k in keys],
            ]
            for s in subjects
        ],
    )
