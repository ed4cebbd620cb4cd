"""The study protocol in small (paper 000 §VI): demonstrate, fit, run, measure.

Per worker profile, demonstration tasks with the robot run by the skilled operator
(§VI.B step (1)) on the C++ runtime (``hrc_cpp._core.runtime.EmbeddedRun`` with the
simulated worker of ``hrc_cpp._core.sim``), the cell model fitted from those logs'
skeletons, then evaluation tasks in the configured mode (before learning: rule-based,
§IV); access accuracy and task achievement rate per profile; logs and timelines in the
output dir.
"""

from __future__ import annotations

import contextlib
import csv
import json
import logging
import math
import os
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrc_cpp import InputError
from hrc_cpp._core import robot as _robot
from hrc_cpp._core import runtime
from hrc_cpp._core import selection as _selection
from hrc_cpp._repr import short_repr
from hrc_cpp.bundle.model import (
    CellModel,
    add_file,
    check_output_dir,
    made_public,
    move_into_place,
    output_lock,
)
from hrc_cpp.recordings import io
from hrc_cpp.runs import config

# Work positions of the work stations, cell frame [m] (cpp/common/cell.h CellLayout), and
# the height above them the wrist works at.
_LAYOUT = _robot.cell_layout()
STATIONS = {
    name: tuple(float(x) for x in pos)
    for name, pos in zip(_LAYOUT["names"], _LAYOUT["stations"], strict=True)
    if name != "Storage"
}
WORK_HEIGHT = 0.06  # [m]


logger = logging.getLogger(__name__)


def _say(msg: str) -> None:
    logger.info("%s", msg)


# -- runs on the C++ runtime --------------------------------------------------------------


@dataclass
class TaskResult:
    """One task of a run: where its log is and what its summary said."""

    __repr__ = short_repr

    profile: str
    phase: str  # "demonstration" or "evaluation"
    mode: str
    task_index: int  # within the phase: the NN of PHASE/task_NN.lcmlog
    sim_task_index: int  # the sim's (demonstrations first, then evaluation tasks)
    seed: int
    log: Path
    achievement_rate: float
    access_accuracy: float  # NaN without a cell model (no recognizer)
    visits: int
    decisions: int
    wrong_decisions: int
    feedback: int
    sim_duration_s: float
    wall_s: float
    decode_errors: int
    logged_events: int
    picture: Path | None = None


@dataclass
class ProfileResult:
    """Per profile: its tasks and the model it ran with."""

    __repr__ = short_repr

    name: str
    model_dir: Path | None
    tasks: list[TaskResult] = field(default_factory=list)

    def mean(self, phase: str, attr: str) -> float:
        vals = [getattr(t, attr) for t in self.tasks if t.phase == phase]
        vals = [v for v in vals if not math.isnan(v)]
        return float(np.mean(vals)) if vals else math.nan


#: The results.csv columns that come from a task's summary: column -> field of the C++
#: summary JSON (cpp/runs/process_run.cc, the one place its names are written).
SUMMARY_COLUMNS = {
    "achievement_rate": "achievement_rate",
    "access_accuracy": "access_accuracy",
    "visits": "access_visits",
    "decisions": "decisions",
    "wrong_decisions": "wrong_decisions",
    "feedback": "feedback",
    "sim_duration_s": "sim_duration_s",
    "wall_s": "wall_s",
    "decode_errors": "decode_errors",
    "logged_events": "logged_events",
}


def summary_fields(summary: Any) -> dict[str, Any]:
    """A TaskSummary as the JSON hrc_runtime --summary writes (TaskSummary.to_json), parsed;
    a null (no value, e.g. access accuracy without visits) is NaN."""

    def value(v: Any) -> Any:
        if v is None:
            return math.nan
        return {k: value(x) for k, x in v.items()} if isinstance(v, dict) else v

    return value(json.loads(summary.to_json()))


def task_config(
    *,
    profile: dict[str, str],
    seed: int,
    task_index: int,
    mode: str,
    duration_s: float,
    lcm_url: str = "memq://",
    model_dir: Path | None = None,
    log_path: Path | None = None,
    learning_path: Path | None = None,
    reteach: bool = False,
    ask_margin: float = 0.0,
    runtime_fields: dict[str, Any] | None = None,
) -> runtime.RunConfig:
    """The C++ RunConfig of one task: the one place ``hrc run`` and ``hrc study`` fill
    it. ``profile`` is the worker (``sim.parse_profile``'s table), ``seed`` the task's own
    (:func:`config.task_seed`), ``task_index`` the sim's (indices from the profile's
    ``demo_tasks`` on are after the demonstrations, §VI.B); ``learning_path`` is used in
    the learning modes only; ``runtime_fields`` are further RunConfig fields by name (the
    TOML's passthrough keys)."""
    rc = runtime.RunConfig()
    for k, v in (runtime_fields or {}).items():
        setattr(rc, k, v)
    rc.profile = profile
    rc.seed = seed
    rc.task_index = task_index
    rc.mode = mode
    rc.lcm_url = lcm_url
    rc.duration_s = duration_s
    rc.model_dir = str(model_dir) if model_dir is not None else ""
    rc.log_path = str(log_path) if log_path is not None else ""
    if mode in _selection.LEARNING_MODES and learning_path is not None:
        rc.learning_path = str(learning_path)
        rc.reteach = reteach
        rc.ask_margin = ask_margin
    return rc


def run_task_config(rc: runtime.RunConfig) -> dict[str, Any]:
    """Runs one task (EmbeddedRun: every component on the run's LCM URL, simulated clock)
    and returns its summary's fields (:func:`summary_fields`)."""
    if rc.learning_path:
        Path(rc.learning_path).parent.mkdir(parents=True, exist_ok=True)
    if rc.log_path:
        Path(rc.log_path).parent.mkdir(parents=True, exist_ok=True)
    return summary_fields(runtime.EmbeddedRun(rc).run())


def task_run_config(
    cfg: Any,
    spec: Any,
    profile_index: int,
    task_index: int,
    mode: str,
    model_dir: Path | None,
    log_path: Path,
    sim_task_index: int | None = None,
) -> runtime.RunConfig:
    """The C++ RunConfig of one task of ``hrc run`` (config.STUDY_RUN_FIELDS says where
    each field comes from; the others are the TOML's own keys, ``cfg.runtime``)."""
    kv = spec.as_kv()
    # The sim treats task indices >= demo_tasks as after the demonstrations (§VI.B).
    kv.setdefault("demo_tasks", str(cfg.demonstration_tasks))
    sim_index = task_index if sim_task_index is None else sim_task_index
    return task_config(
        profile=kv,
        seed=cfg.task_seed(profile_index, sim_index),
        task_index=sim_index,
        mode=mode,
        duration_s=cfg.task_time_limit_s,
        lcm_url=cfg.lcm_url,
        model_dir=model_dir,
        log_path=log_path,
        learning_path=cfg.journal(spec.name, log_path.parents[2]),
        reteach=cfg.reteach,
        ask_margin=cfg.ask_margin,
        runtime_fields=getattr(cfg, "runtime", {}),
    )


def run_task(
    cfg: Any,
    spec: Any,
    profile_index: int,
    phase: str,
    task_index: int,
    mode: str,
    model_dir: Path | None,
    log_path: Path,
    sim_task_index: int | None = None,
) -> TaskResult:
    """One task on the C++ runtime (EmbeddedRun: every component on the run's LCM URL,
    simulated clock) writing its LCM log. ``task_index`` counts within the phase;
    ``sim_task_index`` (default ``task_index``) is the sim's, which seeds the task."""
    rc = task_run_config(
        cfg, spec, profile_index, task_index, mode, model_dir, log_path, sim_task_index
    )
    sim_index = rc.task_index
    summary = run_task_config(rc)
    return TaskResult(
        profile=spec.name,
        phase=phase,
        mode=mode,
        task_index=task_index,
        sim_task_index=sim_index,
        seed=rc.seed,
        log=log_path,
        **{col: summary[key] for col, key in SUMMARY_COLUMNS.items()},
    )


_FIT_LOCK = threading.Lock()


def fit_from_logs(log_paths: Sequence[Path], model_dir: Path, quiet: bool) -> Any:
    """Fit SKTs and thresholds from the demonstration logs' skeletons (§III.B-C)."""
    # Lazy: hrc_cpp.fitting.fit imports scikit-learn (seconds); `hrc` imports this module for every
    # command.
    from threadpoolctl import threadpool_limits

    from hrc_cpp.fitting import fit

    trajs = [io.read_lcm_log(p) for p in log_paths]
    # One BLAS and OpenMP thread, limited after scikit-learn is loaded (threadpoolctl limits
    # only the pools loaded when it is called): the same bits in any process, and J
    # subjects on J cores without each fit spinning up a pool per core (2.0 -> 0.7 s). The
    # limit is process-wide, so fits in threads of one process (a Dask worker with several
    # threads) take turns: one's end must not lift the limit under another.
    with _FIT_LOCK, threadpool_limits(1):
        model = fit.fit_cell_model(trajs, station_layout=STATIONS, fps=30.0, progress=not quiet)
    model.save(model_dir)
    return model


def _add_trajectory_picture(model: Any, log_paths: Sequence[Path], model_dir: Path) -> Path:
    """The bundle's trajectory.png (docs/cell_model.md): the demonstrations' wrist paths and
    the fitted SKTs, added after the bundle is saved."""
    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    from hrc_cpp.analysis import plots

    trajs = [io.read_lcm_log(p) for p in log_paths]
    return add_file(model_dir, "trajectory.png", plots.trajectory_png(model, trajs))


def _write_results(path: Path, results: Sequence[ProfileResult], status: str = "complete") -> Path:
    """results.csv: one row per finished task (``task_index`` is the NN of its log's
    ``task_NN.lcmlog``); ``status`` says whether the run finished (``complete``) or
    stopped before its last task (``partial``)."""
    cols = [
        "profile",
        "phase",
        "mode",
        "task_index",
        "sim_task_index",
        "seed",
        "achievement_rate",
        "access_accuracy",
        "visits",
        "decisions",
        "wrong_decisions",
        "feedback",
        "sim_duration_s",
        "wall_s",
        "decode_errors",
        "logged_events",
        "log",
    ]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*cols, "status"])
        for r in results:
            for t in r.tasks:
                w.writerow([*(getattr(t, c) for c in cols), status])
        fh.flush()
        os.fsync(fh.fileno())
    return path


def run(
    cfg: Any,
    out_dir: str | os.PathLike | None = None,
    *,
    pictures: bool = True,
    quiet: bool = False,
    force: bool = False,
    on_task: Callable[[TaskResult], None] | None = None,
) -> list[ProfileResult]:
    """``hrc run``: the phases a RunConfig describes (hrc_cpp.runs.config), per profile.

    Per profile: the demonstration phase (mode operator) unless ``model_dir`` is set,
    a cell model fitted from its skeleton logs into ``OUT/PROFILE/model``, then the
    evaluation phase in ``cfg.mode``. Writes ``OUT/PROFILE/PHASE/task_NN.lcmlog``,
    a timeline picture per evaluation task and ``OUT/results.csv``; logs (logger
    ``hrc_cpp.runs.study``, INFO, unless ``quiet``) a line per task; calls ``on_task`` with
    each finished task (of :func:`task_count`). :func:`format_results` gives the access
    accuracy and task achievement rate per profile (paper 000 §VI.C).

    The run writes into a new folder beside OUT (``.OUT.tmp-*``, holding a ``PARTIAL``
    marker) and renames it to OUT when every task is done, so OUT is always a whole
    run. A non-empty OUT is refused unless ``force`` (then it is replaced at the end).
    A run stopped by an error, Ctrl-C or SIGTERM leaves its finished tasks in
    ``OUT.partial`` (marked PARTIAL, results.csv status ``partial``); a killed one leaves
    its ``.OUT.tmp-*``, removed by the next run to OUT. A signal that comes while a task
    runs on the C++ runtime (which cannot be stopped midway) takes effect when that task
    is done, so the task is kept.
    """
    # Lazy: matplotlib takes a second to load; `hrc` imports this module for every command.
    from hrc_cpp.analysis import timeline

    say = (lambda s: None) if quiet else _say
    final = Path(out_dir) if out_dir is not None else cfg.out_dir
    results: list[ProfileResult] = []
    with output_lock(final):
        check_output_dir(final, force, "results.csv", "run")
        where = final.resolve()
        out = made_public(tempfile.mkdtemp(prefix=f".{where.name}.tmp-", dir=where.parent))
        marker = out / "PARTIAL"
        unfinished = (
            "This run did not finish: the tasks in results.csv are complete, the rest is missing.\n"
        )
        marker.write_text(unfinished)

        def moved(p: Path | None, dst: Path) -> Path | None:
            return None if p is None or not p.is_relative_to(out) else dst / p.relative_to(out)

        def relocate(dst: Path) -> None:
            for r in results:
                r.model_dir = moved(r.model_dir, dst) or r.model_dir
                for t in r.tasks:
                    t.log = moved(t.log, dst) or t.log
                    t.picture = moved(t.picture, dst)

        def finished(t: TaskResult) -> None:
            if on_task is not None:
                on_task(t)

        stack = contextlib.ExitStack()
        hold = stack.enter_context(stop_signals())
        try:
            for pi, spec in enumerate(cfg.profiles):
                pdir = out / spec.name
                if pdir.resolve().parent != out.resolve():  # config.name_problem says why
                    raise InputError(f"profile name {spec.name!r} is not a plain folder name")
                res = ProfileResult(spec.name, cfg.model_dir)
                results.append(res)
                demo_logs = []
                n_demo = cfg.demonstration_tasks if cfg.model_dir is None else 0
                for j in range(n_demo):
                    with hold():
                        t = run_task(
                            cfg,
                            spec,
                            pi,
                            "demonstration",
                            j,
                            "operator",
                            None,
                            pdir / "demonstration" / f"task_{j:02d}.lcmlog",
                        )
                        res.tasks.append(t)
                    demo_logs.append(t.log)
                    say(
                        f"{spec.name}: demonstration task {j} (operator): achievement "
                        f"{t.achievement_rate:.3f}, {t.sim_duration_s:.0f} s simulated in "
                        f"{t.wall_s:.1f} s"
                    )
                    finished(t)
                if cfg.model_dir is None and demo_logs:
                    res.model_dir = pdir / "model"
                    model = fit_from_logs(demo_logs, res.model_dir, quiet)
                    if pictures:
                        _add_trajectory_picture(model, demo_logs, res.model_dir)
                    say(
                        f"{spec.name}: cell model of {len(model.skts)} SKTs at "
                        f"{', '.join(s.station or '-' for s in model.skts)}"
                    )
                labels = None
                if res.model_dir is not None and cfg.evaluation_tasks:
                    skts = CellModel.load(res.model_dir).skts
                    labels = [f"SKT {k} {s.station or ''}" for k, s in enumerate(skts)]
                for j in range(cfg.evaluation_tasks):
                    with hold():
                        t = run_task(
                            cfg,
                            spec,
                            pi,
                            "evaluation",
                            j,
                            cfg.mode,
                            res.model_dir,
                            pdir / "evaluation" / f"task_{j:02d}.lcmlog",
                            sim_task_index=n_demo + j,
                        )
                        res.tasks.append(t)  # its log is whole: listed even if its picture is not
                    if pictures:
                        fig = timeline.task_figure(
                            t.log, profile=spec.name, mode=cfg.mode, task=j, skt_labels=labels
                        )
                        t.picture = timeline.save(fig, t.log.with_suffix(".png"))
                    # The counts as the C++ summary makes them (docs/frames.md, results.csv):
                    # every decision published, one a decision period while the arm is idle,
                    # so mostly waits; and those sim::Oracle::acceptable refuses. "N wrong"
                    # beside a good achievement rate read as a broken run.
                    period = getattr(cfg, "runtime", {}).get(
                        "decision_period_s", runtime.RunConfig().decision_period_s
                    )
                    say(
                        f"{spec.name}: {cfg.mode} task {j}: access accuracy "
                        f"{t.access_accuracy:.3f} ({t.visits} visits), achievement "
                        f"{t.achievement_rate:.3f}, {t.decisions} robot decisions (one per "
                        f"{period:g} s while the arm is idle, waits included), "
                        f"{t.wrong_decisions} of them ones the skilled operator would not "
                        f"accept, {t.wall_s:.1f} s wall"
                    )
                    finished(t)
            relocate(final)
            _write_results(out / "results.csv", results)
            marker.unlink()
        except BaseException as e:
            partial = final.with_name(final.name + ".partial")
            with hold():  # a second Ctrl-C does not cut the partial run short
                relocate(partial)
                marker.write_text(unfinished)
                _write_results(out / "results.csv", results, status="partial")
                if partial.exists():
                    shutil.rmtree(partial)
                os.replace(out, partial)
            done = sum(len(r.tasks) for r in results)
            why = "interrupted" if isinstance(e, KeyboardInterrupt) else type(e).__name__
            logger.warning(
                "hrc run: stopped (%s: %s); %s is unchanged, the %d finished task(s) are in "
                "%s (marked PARTIAL)",
                why, e, final, done, partial,
            )  # fmt: skip
            raise
        finally:
            stack.close()
        move_into_place(out, final)  # crash-safe on its own: the old run or the new one
    return results


def task_count(cfg: Any) -> int:
    """Tasks :func:`run` runs for ``cfg``: per profile, the demonstrations (none with a
    given model) and the evaluation tasks."""
    n_demo = cfg.demonstration_tasks if cfg.model_dir is None else 0
    return len(cfg.profiles) * (n_demo + cfg.evaluation_tasks)


def format_results(results: Sequence[ProfileResult], out_dir: str | os.PathLike) -> str:
    """Access accuracy and task achievement rate per profile of a run (paper 000 §VI.C),
    over its evaluation tasks (its demonstrations when it has none)."""
    final = Path(out_dir)
    evaluated = any(t.phase == "evaluation" for r in results for t in r.tasks)
    phase = "evaluation" if evaluated else "demonstration"
    lines = [f"{'profile':<16} {'tasks':>5} {'access accuracy':>16} {'achievement rate':>17}"]
    for r in results:
        n = sum(t.phase == phase for t in r.tasks)
        acc = r.mean(phase, "access_accuracy")
        acc_text = "- (no model)" if math.isnan(acc) else f"{acc:.3f}"
        lines.append(
            f"{r.name:<16} {n:>5} {acc_text:>16} {r.mean(phase, 'achievement_rate'):>17.3f}"
        )
    lines.append(
        f"logs, models and pictures -> {final}/PROFILE/; results -> {final / 'results.csv'}"
    )
    return "\n".join(lines)


@contextlib.contextmanager
def stop_signals() -> Iterator[Callable[[], contextlib.AbstractContextManager[None]]]:
    """SIGINT and SIGTERM end the run as KeyboardInterrupt (in the main thread). Yields
    ``hold``: within ``with hold():`` (a task on the C++ runtime, which cannot be stopped
    midway) a signal is kept and raised as the block ends, so the finished task is
    recorded first."""
    held: list[int] = []
    holding = False

    def on_signal(signum: int, frame: Any) -> None:
        if holding:
            held.append(signum)
        else:
            raise KeyboardInterrupt(f"signal {signum}")

    @contextlib.contextmanager
    def hold() -> Iterator[None]:
        nonlocal holding
        holding = True
        try:
            yield
        finally:
            holding = False
        if held:
            signum = held[0]
            held.clear()
            raise KeyboardInterrupt(f"signal {signum}")

    if threading.current_thread() is not threading.main_thread():
        yield contextlib.nullcontext
        return
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield hold
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def demo(out_dir: str | os.PathLike, *, seed: int = 1, tasks: int | None = None) -> Any:
    """``hrc demo``: the runtime study in small.

    Profiles ``skilled``, ``average`` and ``small_skt`` (failure cause 1), ``tasks``
    demonstration (operator) and ``tasks`` before-learning (rule-based) tasks each.
    """
    t0 = time.perf_counter()
    cfg = config.from_dict(
        {
            "seed": seed,
            "mode": "rule_based",
            "out_dir": str(out_dir),
            "task_time_limit_s": 300.0,
            "tasks": {"demonstration": tasks or DEMO_TASKS, "evaluation": tasks or DEMO_TASKS},
            "profiles": list(DEMO_PROFILES),
        },
        "hrc demo",
    )
    result = run(cfg)
    _say(format_results(result, cfg.out_dir))
    logger.info("hrc demo: done in %.1f s, output in %s", time.perf_counter() - t0, out_dir)
    return result


DEMO_PROFILES = ("skilled", "average", "small_skt")
DEMO_TASKS = 2
