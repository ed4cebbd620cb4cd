"""The protocol of paper 000 §VI.B for one subject, on the C++ runtime.

(1) tasks with the robot run by a skilled operator (mode ``operator``), (2) SKTs and
thresholds fitted from their skeleton logs, (3) tasks before learning (``rule_based``,
§IV), (4) training tasks: the rule-based robot learns from the worker's corrections
(``training``, Q-learning with α = 0.1, γ = 0.9, §V–§VI.A), journaled in the subject's
learning file, (5) tasks after learning (``after_learning``, the MDP of §V.C built from
that journal). Each task lasts ``duration_s`` of simulated time (about 5 minutes, §VI.A).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hrc_cpp import InputError, ModelError
from hrc_cpp._repr import short_repr
from hrc_cpp.experiment.population import Subject
from hrc_cpp.runs import config, study

#: Study phases and the runtime mode each runs in.
PHASES = (
    ("operator", "operator"),
    ("before", "rule_based"),
    ("training", "training"),
    ("after", "after_learning"),
)
#: Columns of tasks.csv.
TASK_COLUMNS = (
    "subject",
    "group",
    "phase",
    "task",
    "seed",
    "achievement_rate",
    "access_accuracy",
    "feedback_should",
    "feedback_given",
    "revisions",
)


@dataclass(frozen=True)
class Protocol:
    """How every subject is run.

    Attributes
    ----------
    seed : int
        Base seed of the study (subjects and task seeds derive from it).
    tasks_per_phase : int
        Tasks in each of the four phases (paper: 8).
    duration_s : float
        Simulated time limit of a task [s] (paper: about 5 minutes).
    reteach : bool
        After learning, keep learning from the worker's corrections (beyond the paper,
        which found the after-learning system "unable to re-teach", §VI.B).
    ask_margin : float
        After learning, ask the worker when the value margin between the two best robot
        tasks is below this [-]; 0 never asks (the paper's system).
    lcm_url : str
        LCM URL of every task's bus.
    keep_logs : bool
        Keep the operator tasks' LCM logs (about 8 MB per 5-minute task) after the fit;
        the same seed writes them again.
    subject_overrides : tuple of (str, float)
        Worker-profile fields set to the same value for every subject, after the draw (an
        ablation: ``(("notice_prob", 0.0),)`` is a worker who never corrects the robot).
    """

    seed: int = 1
    tasks_per_phase: int = 8
    duration_s: float = 300.0
    reteach: bool = False
    ask_margin: float = 0.0
    lcm_url: str = "memq://"
    keep_logs: bool = False
    subject_overrides: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"the study seed must be an integer >= 0, got {self.seed!r}")
        if not 1 <= self.tasks_per_phase <= config.MAX_TASKS_PER_PHASE:
            raise InputError(
                f"tasks per phase must be in [1, {config.MAX_TASKS_PER_PHASE}], "
                f"got {self.tasks_per_phase}"
            )
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise InputError(f"the task duration must be > 0 s, got {self.duration_s}")
        if not (math.isfinite(self.ask_margin) and self.ask_margin >= 0):
            raise InputError(f"the ask margin must be >= 0, got {self.ask_margin}")
        config.check_lcm_url(self.lcm_url, "study", "lcm_url")
        for key, value in self.subject_overrides:
            if not (isinstance(key, str) and isinstance(value, (int, float))):
                raise InputError(
                    f"a subject override is a (profile field, number) pair, got {(key, value)!r}"
                )

    def profile(self, subject: Subject) -> dict[str, str]:
        """The worker profile of ``subject`` for this protocol's tasks (its overrides set);
        the C++ profile parser names a field that does not exist."""
        kv = subject.profile_kv(demo_tasks=self.tasks_per_phase)
        kv.update({k: repr(float(v)) for k, v in self.subject_overrides})
        return kv

    def task_seed(self, subject: Subject, task_index: int) -> int:
        """The seed of one task: the same derivation as ``hrc run``
        (config.RunConfig.task_seed), the subject's index as the profile index."""
        return config.task_seed(self.seed, subject.index, task_index)


#: The TaskRow fields that come from a task's summary, by the C++ summary JSON's names.
SUMMARY_FIELDS = (
    "achievement_rate",
    "access_accuracy",
    "feedback_should",
    "feedback_given",
    "revisions",
    "wall_s",
    "false_accesses",
    "asks",
    "journal_steps",
    "cpu_s",
)


@dataclass
class TaskRow:
    """One task of one subject: a row of tasks.csv (group set after grouping) plus its
    wall time."""

    subject: str
    phase: str
    task: int
    seed: int
    achievement_rate: float
    access_accuracy: float
    feedback_should: int
    feedback_given: int
    revisions: int
    wall_s: float
    group: str = ""
    mode: str = ""  # the runtime mode it ran in
    false_accesses: int = 0  # recognized accesses overlapping no true visit (cause 2)
    asks: int = 0  # decisions that asked the worker (after learning, --ask-margin)
    journal_steps: int = 0  # steps in the subject's teaching journal after the task
    cpu_s: float = 0.0  # CPU time of the task's run [s]


def run_task(
    protocol: Protocol,
    subject: Subject,
    phase: str,
    task: int,
    subject_dir: Path,
    model_dir: Path | None,
    log_path: Path | None,
    mode: str | None = None,
) -> TaskRow:
    """One task of one subject on the embedded C++ runtime (as study.run_task does, plus
    the learning modes' settings); ``mode`` overrides the phase's."""
    phase_index = [p for p, _ in PHASES].index(phase)
    task_index = phase_index * protocol.tasks_per_phase + task
    rc = study.task_config(
        profile=protocol.profile(subject),
        seed=protocol.task_seed(subject, task_index),
        task_index=task_index,
        mode=mode or dict(PHASES)[phase],
        duration_s=protocol.duration_s,
        lcm_url=protocol.lcm_url,
        model_dir=model_dir,
        log_path=log_path,
        learning_path=subject_dir / "learning.journal",
        reteach=protocol.reteach,
        ask_margin=protocol.ask_margin,
    )
    summary = study.run_task_config(rc)
    return TaskRow(
        subject=subject.name,
        phase=phase,
        task=task,
        seed=int(rc.seed),
        mode=rc.mode,
        **{k: summary[k] for k in SUMMARY_FIELDS},
    )


@dataclass
class SubjectResult:
    """One subject's tasks, or why the subject is out of the study."""

    __repr__ = short_repr

    name: str
    rows: list[TaskRow]
    excluded: str = ""  # non-empty: no cell model could be fitted from its demonstrations
    fit_s: float = 0.0  # wall time of the fit from the operator logs, reading them included [s]


def run_subject(
    protocol: Protocol,
    subject: Subject,
    out_dir: Path,
    on_task: Callable[[TaskRow], None] | None = None,
    hold: Callable[[], contextlib.AbstractContextManager[None]] = contextlib.nullcontext,
) -> SubjectResult:
    """Every phase of one subject, in order; writes ``OUT/subjects/NAME/`` (the fitted
    model, the learning journal, the operator logs if kept). ``on_task`` is called with
    each finished task's row; each task runs within ``hold()`` (a signal waits for the
    task's end, see hrc_cpp.runs.study). A subject whose demonstrations give no valid cell
    model (ModelError from the fit) is excluded after its operator tasks, as a real study
    would re-record it."""
    sdir = Path(out_dir) / "subjects" / subject.name
    sdir.mkdir(parents=True, exist_ok=True)
    (sdir / "learning.journal").unlink(missing_ok=True)  # a rerun starts untaught
    rows: list[TaskRow] = []
    model_dir: Path | None = None
    fit_s = 0.0
    for phase, mode in PHASES:
        if phase == "after" and rows[-1].journal_steps == 0:
            # Nothing was taught, so there is no after-learning MDP (the runtime refuses
            # an empty journal): the robot still has only the rule.
            mode = "rule_based"
        logs = []
        for j in range(protocol.tasks_per_phase):
            log = sdir / "operator" / f"task_{j:02d}.lcmlog" if phase == "operator" else None
            if log is not None:
                log.parent.mkdir(parents=True, exist_ok=True)
                logs.append(log)
            with hold():
                rows.append(run_task(protocol, subject, phase, j, sdir, model_dir, log, mode))
                if on_task is not None:
                    on_task(rows[-1])
        if phase == "operator":
            model_dir = sdir / "model"
            t0 = time.perf_counter()
            try:
                study.fit_from_logs(logs, model_dir, quiet=True)
            except ModelError as e:
                return SubjectResult(subject.name, rows, f"cell model fit failed: {e}")
            finally:
                if not protocol.keep_logs:
                    for log in logs:
                        log.unlink()
                    (sdir / "operator").rmdir()
            fit_s = time.perf_counter() - t0
    return SubjectResult(subject.name, rows, fit_s=fit_s)
