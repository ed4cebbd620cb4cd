"""The study protocol in small (paper 000 §VI): demonstrate, fit, run, measure.

Two paths:

- **runtime** (when ``hrc_cpp._core.runtime.EmbeddedRun`` and ``hrc_cpp._core.sim`` are
  built): per worker profile, demonstration tasks with the robot run by the skilled
  operator (§VI.B step (1)), the cell model fitted from those logs' skeletons, then
  evaluation tasks in the configured mode (before learning: rule-based, §IV); access
  accuracy and task achievement rate per profile; logs and timelines in the output dir.
- **synthetic** (always available): a wrist visiting the cell's work stations as one task
  of §VI.A asks (collect at WS1, assemble at WS2, place at WS3 / WS4), with camera noise,
  written as ``skeleton_t`` LCM logs, read back, fitted; the SKTs, the work log and the
  access accuracy against the known visits are printed.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lcm
import numpy as np

from hrc_cpp import InputError
from hrc_cpp._core import robot as _robot
from hrc_cpp._core import selection as _selection
from hrc_cpp._core import sim as _sim
from hrc_cpp._repr import short_repr

# Work positions of the work stations, cell frame [m] (cpp/common/cell.h CellLayout), and
# the height above them the wrist works at.
_LAYOUT = _robot.cell_layout()
STATIONS = {
    name: tuple(float(x) for x in pos)
    for name, pos in zip(_LAYOUT["names"], _LAYOUT["stations"], strict=True)
    if name != "Storage"
}
WORK_HEIGHT = 0.06  # [m]
# COCO-18 joints of skeleton_t (cpp/common/skeleton.h).
NUM_JOINTS = _sim.NUM_JOINTS
RIGHT_WRIST, RIGHT_ELBOW, RIGHT_SHOULDER = _sim.RIGHT_WRIST, _sim.RIGHT_ELBOW, _sim.RIGHT_SHOULDER


logger = logging.getLogger(__name__)


def _say(msg: str) -> None:
    logger.info("%s", msg)


# -- synthetic demonstration -----------------------------------------------------------


@dataclass
class SyntheticWorker:
    """A wrist doing the assembly task of paper 000 §VI.A, for fitting without the runtime.

    Dwell medians follow the sim's ``average`` profile (cpp/sim/profile.h): collect 4 s at
    WS1, assemble 25 s (7 blocks) / 42 s (13 blocks) at WS2, place 2 s at WS3 / WS4;
    ``time_scale`` shortens every dwell for quick runs.

    Attributes
    ----------
    fps : float
        Camera frame rate [Hz].
    hand_speed : float
        Mean wrist speed of a reach [m/s].
    tremor : float
        sd of the wrist's small motion while dwelling [m].
    noise : float
        sd of the camera noise on every joint [m].
    visit_scatter : float
        sd of where in a station one visit works [m].
    time_scale : float
        Factor on every dwell time [-].
    """

    fps: float = 30.0
    hand_speed: float = 0.7
    tremor: float = 0.004
    noise: float = 0.008
    visit_scatter: float = 0.012
    time_scale: float = 1.0
    dwell_median_s: dict[str, float] = field(
        default_factory=lambda: {"WS1": 4.0, "WS2_7": 25.0, "WS2_13": 42.0, "place": 2.0}
    )
    dwell_spread: float = 0.2

    def task(
        self, rng: np.random.Generator, t0_s: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray, list[tuple[str, float, float]]]:
        """One task: frame times [s], wrist (N, 3) [m], and the true visits
        (station, start [s], end [s])."""
        if not (self.fps > 0 and self.time_scale > 0):
            raise InputError("SyntheticWorker needs fps > 0 and time_scale > 0")
        dt = 1.0 / self.fps
        products = [7, 7, 13, 13]
        rng.shuffle(products)
        plan: list[tuple[str, float]] = []
        for n in products:
            plan.append(("WS1", self._dwell(rng, "WS1")))
            plan.append(("WS2", self._dwell(rng, f"WS2_{n}")))
            plan.append(("WS3" if n == 7 else "WS4", self._dwell(rng, "place")))
        ts: list[np.ndarray] = []
        xs: list[np.ndarray] = []
        visits = []
        t = t0_s
        pos = np.asarray(STATIONS["WS2"]) + [0.0, -0.15, WORK_HEIGHT + 0.1]  # rest
        for station, dwell in plan:
            goal = np.asarray(STATIONS[station]) + [0.0, 0.0, WORK_HEIGHT]
            goal = goal + rng.normal(0.0, self.visit_scatter, 3) * [1, 1, 0.3]
            dist = float(np.linalg.norm(goal - pos))
            reach = max(0.5, dist / self.hand_speed) * math.exp(rng.normal(0.0, 0.15))
            n = max(2, round(reach / dt))
            s = np.arange(1, n + 1) / n
            mj = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum-jerk profile
            path = pos + np.outer(mj, goal - pos)
            path[:, 2] += 0.08 * np.sin(np.pi * s)  # lift over the table
            xs.append(path)
            ts.append(t + np.arange(1, n + 1) * dt)
            t += n * dt
            m = max(1, round(dwell / dt))
            work = goal + rng.normal(0.0, self.tremor, (m, 3))
            xs.append(work)
            ts.append(t + np.arange(1, m + 1) * dt)
            visits.append((station, t, t + m * dt))
            t += m * dt
            pos = goal
        wrist = np.vstack(xs) + rng.normal(0.0, self.noise, (sum(len(x) for x in xs), 3))
        return np.concatenate(ts), wrist, visits

    def _dwell(self, rng: np.random.Generator, key: str) -> float:
        med = self.dwell_median_s[key] * self.time_scale
        return float(med * math.exp(rng.normal(0.0, self.dwell_spread)))


def write_skeleton_log(
    path: str | os.PathLike,
    t_s: np.ndarray,
    wrist: np.ndarray,
    rng: np.random.Generator,
    noise: float = 0.008,
) -> Path:
    """Write frames as ``skeleton_t`` on HRC_SKELETON, the way the camera bridge would:
    the right arm follows the wrist, joints a camera does not see are NaN, confidence 0."""
    from hrc_cpp._core import runtime
    from hrc_cpp.msg import skeleton_t

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    log = lcm.EventLog(str(path), "w", overwrite=True)
    try:
        shoulder = np.array([0.15, -0.55, 1.25])
        for i, (t, w) in enumerate(zip(t_s, wrist, strict=False)):
            s = skeleton_t()
            s.utime = round(t * 1e6)
            s.frame = i
            s.person_id = 0
            s.num_joints = NUM_JOINTS
            pos = [[math.nan] * 3 for _ in range(NUM_JOINTS)]
            conf = [0.0] * NUM_JOINTS
            sh = shoulder + rng.normal(0.0, noise, 3)
            pos[RIGHT_SHOULDER] = list(sh)
            pos[RIGHT_ELBOW] = list((sh + w) / 2 + [0.05, 0.0, -0.15])
            pos[RIGHT_WRIST] = list(w)
            for j in (RIGHT_SHOULDER, RIGHT_ELBOW, RIGHT_WRIST):
                conf[j] = 0.9
            s.position = pos
            s.confidence = conf
            log.write_event(s.utime, runtime.CHANNEL_SKELETON, s.encode())
    finally:
        log.close()
    return path


def write_access_log(
    path: str | os.PathLike,
    work_log: Sequence[tuple[int, float, float]],
    skeleton_log: str | os.PathLike | None = None,
) -> Path:
    """Write a work log as HRC_ACCESS enter / exit events (after the skeleton frames of
    ``skeleton_log`` if given), so the timeline and lcm-spy show it."""
    from hrc_cpp._core import runtime
    from hrc_cpp.msg import access_event_t

    events = []
    if skeleton_log is not None:
        for ev in lcm.EventLog(str(skeleton_log), "r"):
            events.append((ev.timestamp, ev.channel, ev.data))
    for skt, start, end in work_log:
        for kind, t in ((access_event_t.ENTER, start), (access_event_t.EXIT, end)):
            e = access_event_t()
            e.utime = round(t * 1e6)
            e.skt = int(skt)
            e.kind = kind
            e.duration_s = end - start if kind == access_event_t.EXIT else 0.0
            e.position = [math.nan] * 3
            e.mahalanobis = math.nan
            events.append((e.utime, runtime.CHANNEL_ACCESS, e.encode()))
    events.sort(key=lambda x: x[0])
    path = Path(path)
    out = lcm.EventLog(str(path), "w", overwrite=True)
    try:
        for ts, ch, data in events:
            out.write_event(ts, ch, data)
    finally:
        out.close()
    return path


def access_accuracy(
    visits: Sequence[tuple[str, float, float]],
    work_log: Sequence[tuple[int, float, float]],
    skt_station: Sequence[str | None],
) -> float:
    """Share of true station visits the work log recognises (paper 000 §VI "access
    accuracy"), by the runtime's one rule (``hrc_cpp._core.runtime.access_accuracy``): a
    visit counts when an access of an SKT at its station overlaps it; NaN with no visits."""
    from hrc_cpp._core import runtime

    return float(runtime.access_accuracy(list(visits), list(work_log), list(skt_station)).rate)


@dataclass
class SyntheticResult:
    """What the synthetic demonstration produced."""

    __repr__ = short_repr

    model: Any
    logs: list[Path]
    work_logs: list[list[tuple[int, float, float]]]
    accuracy: list[float]
    pictures: list[Path]
    model_dir: Path | None


def synthetic_demo(
    out_dir: str | os.PathLike,
    *,
    tasks: int = 3,
    seed: int = 1,
    worker: SyntheticWorker | None = None,
    quiet: bool = False,
) -> SyntheticResult:
    """Synthetic demonstration → skeleton logs → fitted cell model → work logs.

    Parameters
    ----------
    out_dir : path-like
        Gets ``demonstration/task_NN.lcmlog`` (skeletons), ``…_access.lcmlog`` (skeletons
        and the tracked accesses), ``model/`` and ``timeline_task_00.png``.
    tasks : int
        Demonstration tasks (paper 000 §VI.B uses 8).
    seed : int
        Seed of every draw.
    """
    from hrc_cpp import fit, io, timeline

    if tasks < 1:
        raise InputError(f"synthetic demo needs at least 1 task, got {tasks}")
    say = (lambda s: None) if quiet else _say
    out_dir = Path(out_dir)
    worker = worker or SyntheticWorker()
    rng = np.random.default_rng(seed)
    logs_, visits_, trajs = [], [], []
    t0 = 0.0
    for i in range(tasks):
        t, wrist, visits = worker.task(rng, t0_s=t0 + 1.0)
        t0 = float(t[-1])
        p = write_skeleton_log(
            out_dir / "demonstration" / f"task_{i:02d}.lcmlog", t, wrist, rng, worker.noise
        )
        logs_.append(p)
        visits_.append(visits)
        trajs.append(io.read_lcm_log(p))
        say(
            f"demonstration task {i}: {len(t)} frames, {t[-1] - t[0]:.0f} s, "
            f"{len(visits)} station visits -> {p}"
        )
    model = fit.fit_cell_model(
        trajs,
        station_layout=STATIONS,
        fps=worker.fps,
        progress=not quiet,
    )
    stations = [s.station for s in model.skts]
    say(f"\ncell model: {len(model.skts)} SKTs")
    for k, s in enumerate(model.skts):
        edges = model.work_time_edges[k]
        say(
            f"  SKT {k}: {s.station or '-':<4} mean ({s.mean[0]:+.3f}, {s.mean[1]:+.3f}, "
            f"{s.mean[2]:+.3f}) m, sd {np.sqrt(np.diag(s.covariance)).round(3).tolist()} m, "
            f"access radius {s.access_radius:.2f}, human-error threshold {edges[0]:.2f} s"
        )
    skt_set, params = model.skt_set(), model.tracker_params()
    work_logs = [fit.track_trajectory(skt_set, params, tr) for tr in trajs]
    acc = [access_accuracy(v, w, stations) for v, w in zip(visits_, work_logs, strict=False)]
    say("\nwork log of demonstration task 0 (paper 000 §III.B):")
    for skt, s, e in work_logs[0]:
        say(f"  {s - trajs[0].t[0]:7.1f} s  SKT {skt} {stations[skt] or '-':<4} {e - s:5.1f} s")
    for i, a in enumerate(acc):
        say(
            f"task {i}: access accuracy {a:.3f} ({len(work_logs[i])} accesses, "
            f"{len(visits_[i])} visits)"
        )
    model_dir = None
    if hasattr(model, "save"):
        model_dir = out_dir / "model"
        model.save(model_dir)
        _add_trajectory_picture(model, logs_, model_dir)
        say(f"cell model -> {model_dir}")
    pictures = []
    for i in range(min(tasks, 1)):
        alog = write_access_log(
            out_dir / "demonstration" / f"task_{i:02d}_access.lcmlog", work_logs[i], logs_[i]
        )
        fig = timeline.task_figure(
            alog,
            title=f"synthetic demonstration task {i}",
            skt_labels=[f"SKT {k} {s or ''}" for k, s in enumerate(stations)],
        )
        png = timeline.save(fig, out_dir / f"timeline_task_{i:02d}.png")
        pictures.append(png)
        say(f"timeline -> {png}")
    return SyntheticResult(model, logs_, work_logs, acc, pictures, model_dir)


# -- runtime path ----------------------------------------------------------------------


def runtime_available() -> bool:
    """True when the C++ runtime and simulated worker are bound in this build."""
    try:
        from hrc_cpp._core import runtime, sim
    except ImportError:
        return False
    return hasattr(runtime, "EmbeddedRun") and hasattr(sim, "profiles")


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
    import json

    def value(v: Any) -> Any:
        if v is None:
            return math.nan
        return {k: value(x) for k, x in v.items()} if isinstance(v, dict) else v

    return value(json.loads(summary.to_json()))


def task_run_config(
    cfg: Any,
    spec: Any,
    profile_index: int,
    task_index: int,
    mode: str,
    model_dir: Path | None,
    log_path: Path,
    sim_task_index: int | None = None,
) -> Any:
    """The C++ RunConfig of one task (config.STUDY_RUN_FIELDS says where each field comes
    from; the others are the TOML's own keys, ``cfg.runtime``)."""
    from hrc_cpp._core import runtime

    kv = spec.as_kv()
    # The sim treats task indices >= demo_tasks as after the demonstrations (§VI.B).
    kv.setdefault("demo_tasks", str(cfg.demonstration_tasks))
    sim_index = task_index if sim_task_index is None else sim_task_index
    rc = runtime.RunConfig()
    for k, v in getattr(cfg, "runtime", {}).items():  # set by their TOML keys
        setattr(rc, k, v)
    rc.profile = kv
    rc.seed = cfg.task_seed(profile_index, sim_index)
    rc.task_index = sim_index
    rc.mode = mode
    rc.lcm_url = cfg.lcm_url
    rc.duration_s = cfg.task_time_limit_s
    rc.model_dir = str(model_dir) if model_dir is not None else ""
    rc.log_path = str(log_path)
    if mode in _selection.LEARNING_MODES:
        rc.learning_path = str(cfg.journal(spec.name, log_path.parents[2]))
        rc.reteach = cfg.reteach
        rc.ask_margin = cfg.ask_margin
    return rc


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
    from hrc_cpp._core import runtime

    log_path.parent.mkdir(parents=True, exist_ok=True)
    rc = task_run_config(
        cfg, spec, profile_index, task_index, mode, model_dir, log_path, sim_task_index
    )
    sim_index = rc.task_index
    if rc.learning_path:
        Path(rc.learning_path).parent.mkdir(parents=True, exist_ok=True)
    summary = summary_fields(runtime.EmbeddedRun(rc).run())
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


def _fit_from_logs(log_paths: Sequence[Path], model_dir: Path, quiet: bool) -> Any:
    """Fit SKTs and thresholds from the demonstration logs' skeletons (§III.B-C)."""
    from hrc_cpp import fit, io

    trajs = [io.read_lcm_log(p) for p in log_paths]
    model = fit.fit_cell_model(trajs, station_layout=STATIONS, fps=30.0, progress=not quiet)
    model.save(model_dir)
    return model


def _add_trajectory_picture(model: Any, log_paths: Sequence[Path], model_dir: Path) -> Path:
    """The bundle's trajectory.png (docs/cell_model.md): the demonstrations' wrist paths and
    the fitted SKTs, added after the bundle is saved."""
    from hrc_cpp import io, plots
    from hrc_cpp.model import add_file

    trajs = [io.read_lcm_log(p) for p in log_paths]
    return add_file(model_dir, "trajectory.png", plots.trajectory_png(model, trajs))


def _write_results(path: Path, results: Sequence[ProfileResult], status: str = "complete") -> Path:
    """results.csv: one row per finished task (``task_index`` is the NN of its log's
    ``task_NN.lcmlog``); ``status`` says whether the run finished (``complete``) or
    stopped before its last task (``partial``)."""
    import csv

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
    """``hrc run``: the phases a RunConfig describes (hrc_cpp.config), per profile.

    Per profile: the demonstration phase (mode operator) unless ``model_dir`` is set,
    a cell model fitted from its skeleton logs into ``OUT/PROFILE/model``, then the
    evaluation phase in ``cfg.mode``. Writes ``OUT/PROFILE/PHASE/task_NN.lcmlog``,
    a timeline picture per evaluation task and ``OUT/results.csv``; logs (logger
    ``hrc_cpp.study``, INFO, unless ``quiet``) a line per task; calls ``on_task`` with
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
    import tempfile

    from hrc_cpp import HrcError
    from hrc_cpp.model import made_public, move_into_place, output_lock

    if not runtime_available():
        raise HrcError(
            "hrc run needs the C++ runtime (hrc_cpp._core.runtime.EmbeddedRun), "
            "which this build does not have; `hrc demo --synthetic` runs without it"
        )
    from hrc_cpp import timeline

    say = (lambda s: None) if quiet else _say
    final = Path(out_dir) if out_dir is not None else cfg.out_dir
    results: list[ProfileResult] = []
    with output_lock(final):
        if final.exists() and not final.is_dir():
            raise HrcError(f"--out {final} is a file; give a folder for the run's output")
        if final.is_dir() and any(final.iterdir()):
            if not force:
                raise HrcError(
                    f"--out {final} is not empty (an earlier run?); pass --force to replace "
                    "it once this run is complete, or choose another --out"
                )
            if not (final / "results.csv").is_file():
                raise HrcError(
                    f"--out {final} holds files but no results.csv: it is not an earlier "
                    "run's output, so not even --force replaces it; choose another --out"
                )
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
        hold = stack.enter_context(_stop_signals())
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
                    model = _fit_from_logs(demo_logs, res.model_dir, quiet)
                    if pictures:
                        _add_trajectory_picture(model, demo_logs, res.model_dir)
                    say(
                        f"{spec.name}: cell model of {len(model.skts)} SKTs at "
                        f"{', '.join(s.station or '-' for s in model.skts)}"
                    )
                labels = None
                if res.model_dir is not None and cfg.evaluation_tasks:
                    from hrc_cpp.model import CellModel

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
                    say(
                        f"{spec.name}: {cfg.mode} task {j}: access accuracy "
                        f"{t.access_accuracy:.3f} ({t.visits} visits), achievement "
                        f"{t.achievement_rate:.3f}, {t.decisions} decisions "
                        f"({t.wrong_decisions} wrong), {t.wall_s:.1f} s wall"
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
def _stop_signals() -> Iterator[Callable[[], contextlib.AbstractContextManager[None]]]:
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


def demo(
    out_dir: str | os.PathLike, *, seed: int = 1, tasks: int | None = None, synthetic: bool = False
) -> Any:
    """``hrc demo``: the runtime study in small if built, else the synthetic demonstration.

    With the runtime: profiles ``skilled``, ``average`` and ``small_skt`` (failure cause
    1), ``tasks`` demonstration (operator) and ``tasks`` before-learning (rule-based)
    tasks each.
    """
    t0 = time.perf_counter()
    if synthetic or not runtime_available():
        if not synthetic:
            _say("hrc demo: the C++ runtime is not in this build; synthetic demonstration")
        result = synthetic_demo(out_dir, tasks=tasks or 3, seed=seed)
    else:
        from hrc_cpp import config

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
