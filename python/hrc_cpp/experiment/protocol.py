"""The protocol of paper 000 §VI.B for one subject, on the C++ runtime.

(1) tasks with the robot run by a skilled operator (mode ``operator``), (2) SKTs and
thresholds fitted from their skeleton logs, (3) tasks before learning (``rule_based``,
§IV), (4) training tasks: the rule-based robot learns from the worker's corrections
(``training``, Q-learning with α = 0.1, γ = 0.9, §V–§VI.A), journaled in the subject's
learning file, (5) tasks after learning (``after_learning``, the MDP of §V.C built from
that journal). Each task lasts ``duration_s`` of simulated time (about 5 minutes, §VI.A).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hrc_cpp import InputError, config, study
from hrc_cpp.experiment.population import Subject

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


def learning_modes_available() -> bool:
    """True when the runtime has the training and after-learning modes (RunConfig has a
    ``learning_path``)."""
    from hrc_cpp._core import runtime

    return hasattr(runtime.RunConfig(), "learning_path")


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
    """

    seed: int = 1
    tasks_per_phase: int = 8
    duration_s: float = 300.0
    reteach: bool = False
    ask_margin: float = 0.0
    lcm_url: str = "memq://"
    keep_logs: bool = False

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

    def task_seed(self, subject: Subject, task_index: int) -> int:
        """The seed of one task: the same derivation as ``hrc run``
        (config.RunConfig.task_seed), the subject's index as the profile index."""
        return config.RunConfig(profiles=(), seed=self.seed).task_seed(subject.index, task_index)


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
    false_accesses: int = 0  # recognized accesses overlapping no true visit (cause 2)
    asks: int = 0  # decisions that asked the worker (after learning, --ask-margin)


def _summary_count(s: Any, name: str, fallback: str | None) -> int:
    # New summary fields of the learning modes; before they exist, the nearest old one.
    if hasattr(s, name):
        return int(getattr(s, name))
    return int(getattr(s, fallback)) if fallback else 0


def run_task(
    protocol: Protocol,
    subject: Subject,
    phase: str,
    task: int,
    subject_dir: Path,
    model_dir: Path | None,
    log_path: Path | None,
) -> TaskRow:
    """One task of one subject on the embedded C++ runtime (as study.run_task does, plus
    the learning modes' settings)."""
    from hrc_cpp._core import runtime

    phase_index = [p for p, _ in PHASES].index(phase)
    mode = dict(PHASES)[phase]
    learning = learning_modes_available()
    if not learning and mode in ("training", "after_learning"):
        mode = "rule_based"
    task_index = phase_index * protocol.tasks_per_phase + task
    rc = runtime.RunConfig()
    rc.profile = subject.profile_kv(demo_tasks=protocol.tasks_per_phase)
    rc.seed = protocol.task_seed(subject, task_index)
    rc.task_index = task_index
    rc.mode = mode
    rc.lcm_url = protocol.lcm_url
    rc.duration_s = protocol.duration_s
    rc.model_dir = str(model_dir) if model_dir is not None else ""
    rc.log_path = str(log_path) if log_path is not None else ""
    if learning:
        rc.learning_path = str(subject_dir / "learning.journal")
        rc.reteach = protocol.reteach
        rc.ask_margin = protocol.ask_margin
    s = runtime.EmbeddedRun(rc).run()
    return TaskRow(
        subject=subject.name,
        phase=phase,
        task=task,
        seed=int(rc.seed),
        achievement_rate=float(s.achievement_rate),
        access_accuracy=study._rate(s.access),
        feedback_should=_summary_count(s, "feedback_should", "wrong_decisions"),
        feedback_given=_summary_count(s, "feedback_given", "feedback"),
        revisions=_summary_count(s, "revisions", None),
        wall_s=float(s.wall_s),
        false_accesses=int(getattr(s.access, "false_accesses", 0)),
        asks=_summary_count(s, "asks", None),
    )


def run_subject(
    protocol: Protocol,
    subject: Subject,
    out_dir: Path,
    on_task: Callable[[], None] | None = None,
) -> list[TaskRow]:
    """Every phase of one subject, in order; writes ``OUT/subjects/NAME/`` (the fitted
    model, the learning journal, the operator logs if kept). ``on_task`` is called after
    each task."""
    from threadpoolctl import threadpool_limits

    sdir = Path(out_dir) / "subjects" / subject.name
    sdir.mkdir(parents=True, exist_ok=True)
    (sdir / "learning.journal").unlink(missing_ok=True)  # a rerun starts untaught
    rows: list[TaskRow] = []
    model_dir: Path | None = None
    # One BLAS thread: the fit gives the same bits in any process, and J subjects use J cores.
    with threadpool_limits(1):
        for phase, _ in PHASES:
            logs = []
            for j in range(protocol.tasks_per_phase):
                log = sdir / "operator" / f"task_{j:02d}.lcmlog" if phase == "operator" else None
                if log is not None:
                    log.parent.mkdir(parents=True, exist_ok=True)
                    logs.append(log)
                rows.append(run_task(protocol, subject, phase, j, sdir, model_dir, log))
                if on_task is not None:
                    on_task()
            if phase == "operator":
                model_dir = sdir / "model"
                study._fit_from_logs(logs, model_dir, quiet=True)
                if not protocol.keep_logs:
                    for log in logs:
                        log.unlink()
                    (sdir / "operator").rmdir()
    return rows
