"""A timeline figure of one task from its LCM log (matplotlib, Agg).

Three panels over the task's time [s]: the worker's SKT accesses (HRC_ACCESS enter/exit
intervals, paper 000 §III.B), the robot's task (HRC_ROBOT_STATE, with HRC_ROBOT_CMD
commands and the worker's feedback HRC_FEEDBACK, §V.B), and the cell's inventory (HRC_CELL,
§VI.A). Every robot decision that starts a task (HRC_DECISION) is a vertical line across
all panels, coloured by its task number (in the legend); waiting for a human error
(§III.C) is a light red band over the time the robot kept re-deciding so.

Time is message time: each message's own ``utime`` (the cell's clock, simulated or wall),
from the first message of the log. The logger's receive time is another clock — the wall
clock when Debian's lcm-logger recorded the log — and is used only for messages without a
``utime`` field.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from hrc_cpp import InputError
from hrc_cpp._core import selection as _selection
from hrc_cpp.analysis import logs

# Labels of the lcmtypes constants: task numbers (robot_cmd_t); decision modes
# (selection::Mode, whose numbers selection_decision_t.mode carries).
TASK_NAMES = tuple(
    n.replace("_", " ").replace("ws", "WS") for _, n in sorted(logs.task_labels().items())
)
MODE_NAMES = {int(m): _selection.mode_name(m) for m in _selection.Mode.__members__.values()}
_INVENTORY = (
    ("blocks_ws1", "blocks at WS1"),
    ("containers_ws1", "containers at WS1"),
    ("products_ws3", "products at WS3"),
    ("products_ws4", "products at WS4"),
    ("stored", "stored"),
    ("assemblies_made", "assemblies made"),
)
# Decision lines by task number (1..4): colours that stay apart from the inventory's.
_TASK_COLORS = {1: "#1b9e77", 2: "#d95f02", 3: "#7570b3", 4: "#e7298a"}
_HUMAN_ERROR_COLOR = "#d62728"
_HUMAN_ERROR_BAND: dict[str, Any] = dict(color=_HUMAN_ERROR_COLOR, alpha=0.15)
#: Waits for a human error less than this apart are one band: the selector re-decides
#: every few tenths of a second while the error lasts [s].
HUMAN_ERROR_GAP_S = 2.0


def message_utime(c: logs.ChannelData) -> np.ndarray:
    """Message time of each decoded message on a channel [us] (ChannelData.message_utime)."""
    return c.message_utime()


def time_span(log: logs.Log) -> tuple[int, int]:
    """(first, last) message time of the log [us] (Log.time_span)."""
    return log.time_span()


def access_intervals(log: logs.Log) -> list[tuple[int, int, int]]:
    """(skt, enter utime, exit utime) [us] from the access events; an access still open at
    the end of the log closes at the log's last message time."""
    end = time_span(log)[1]
    open_at: dict[int, int] = {}
    out = []
    for e in log.messages(logs.ACCESS):
        if e.kind == 1:
            open_at[e.skt] = e.utime
        elif e.kind == 2:
            start = open_at.pop(e.skt, e.utime - round(e.duration_s * 1e6))
            out.append((e.skt, start, e.utime))
    out.extend((skt, t, max(t, end)) for skt, t in open_at.items())
    return sorted(out, key=lambda x: x[1])


def feedback_groups(feedback: Sequence, min_gap_us: float) -> list[tuple[int, int, int, int]]:
    """(first, last utime [us], correct task, count) per burst: consecutive feedback with
    the same task number, each less than ``min_gap_us`` after the one before."""
    out: list[list[int]] = []
    for f in feedback:
        if out and f.correct_task == out[-1][2] and f.utime - out[-1][1] < min_gap_us:
            out[-1][1] = f.utime
            out[-1][3] += 1
        else:
            out.append([f.utime, f.utime, f.correct_task, 1])
    return [(a, b, task, n) for a, b, task, n in out]


def bursts(utimes: Sequence[int], max_gap_us: float) -> list[tuple[int, int, int]]:
    """(first, last utime [us], count) per burst of sorted times, each less than
    ``max_gap_us`` after the one before."""
    out: list[list[int]] = []
    for t in utimes:
        if out and t - out[-1][1] < max_gap_us:
            out[-1][1] = t
            out[-1][2] += 1
        else:
            out.append([t, t, 1])
    return [(a, b, n) for a, b, n in out]


def run_mode(log: logs.Log) -> str:
    """The selection mode of the log's decisions ("" if it has none)."""
    modes = {d.mode for d in log.messages(logs.DECISION)}
    return ", ".join(MODE_NAMES.get(m, f"mode {m}") for m in sorted(modes))


def task_figure(
    log: logs.Log | str | os.PathLike,
    *,
    profile: str = "",
    mode: str = "",
    task: str | int = "",
    title: str = "",
    skt_labels: Sequence[str] | None = None,
) -> Figure:
    """The timeline of the task in ``log`` as a matplotlib Figure (the caller saves it).

    Parameters
    ----------
    log : Log or path-like
        A log read by hrc_cpp.analysis.logs.read, or its path.
    profile, mode, task : str
        Name the worker profile, the selection mode (read from the decisions when empty)
        and the task in the title.
    title : str
        Replaces the title made from profile, mode and task.
    skt_labels : sequence of str, optional
        Label of each SKT index (e.g. its station); "SKT k" by default.

    Raises
    ------
    InputError
        The log has none of the channels a timeline is drawn from.
    """
    if not isinstance(log, logs.Log):
        log = logs.read(log)
    wanted = (logs.ACCESS, logs.ROBOT_STATE, logs.CELL, logs.DECISION, logs.SKELETON)
    if not any(log.messages(c) for c in wanted):
        raise InputError(f"{log.path}: no {', '.join(wanted)} messages to draw a timeline from")
    t0, t1 = time_span(log)

    def sec(us: float | Sequence[float] | np.ndarray) -> np.ndarray:
        return (np.asarray(us, dtype=float) - t0) * 1e-6

    fig = Figure(figsize=(12, 8), layout="constrained")
    FigureCanvasAgg(fig)
    ax_w, ax_r, ax_c = fig.subplots(3, 1, sharex=True, height_ratios=[1.2, 1.1, 1.2])
    legend_kw = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)

    intervals = access_intervals(log)
    n_skt = max((s for s, _, _ in intervals), default=-1) + 1
    for skt, a, b in intervals:
        ax_w.broken_barh(
            [(sec(a), max(sec(b) - sec(a), 1e-3))], (skt - 0.35, 0.7), color=f"C{skt % 10}"
        )
    labels = [
        skt_labels[k] if skt_labels and k < len(skt_labels) else f"SKT {k}" for k in range(n_skt)
    ]
    ax_w.set_yticks(range(n_skt), labels)
    ax_w.set_ylim(-0.7, max(n_skt, 1) - 0.3)
    ax_w.set_ylabel("worker access")
    if not intervals:
        ax_w.text(0.5, 0.5, "no SKT access", transform=ax_w.transAxes, ha="center")

    rs = log.channels.get(logs.ROBOT_STATE)
    if rs and rs.messages:
        t = sec(rs.message_utime())
        task_now = np.maximum([m.task for m in rs.messages], 0)  # -T: task T failed, once
        hold = np.array([m.holding for m in rs.messages], dtype=bool)
        if hold.any():
            ax_r.fill_between(
                t, 0, task_now, where=hold, step="post", color="0.85", label="holding an object"
            )
        ax_r.step(t, task_now, where="post", color="k", lw=1.2, label="task executing")
    cmds = log.messages(logs.ROBOT_CMD)
    if cmds:
        ax_r.plot(
            sec([c.utime for c in cmds]), [c.task for c in cmds], "o", ms=5, mfc="none",
            mec="C0", label="command",
        )  # fmt: skip
    fbs = log.messages(logs.FEEDBACK)
    if fbs:
        # Above the task's level, so that a mark never hides a command; a burst of the same
        # number is one mark with its count, so that marks stay apart.
        groups = feedback_groups(fbs, min_gap_us=(t1 - t0) / 30)
        x = sec([g[0] for g in groups])
        y = [g[2] + 0.3 for g in groups]
        ax_r.plot(
            x, y, "v", ms=8, color=_HUMAN_ERROR_COLOR, mec="white", mew=0.8, ls="none",
            zorder=5, label="worker feedback (task number)",
        )  # fmt: skip
        for xi, yi, (_, end, _, n) in zip(x, y, groups, strict=True):
            if n > 1:  # the burst's extent and count
                ax_r.hlines(yi, xi, sec(end), color=_HUMAN_ERROR_COLOR, lw=1.2, zorder=4)
                ax_r.annotate(
                    f"×{n}", (xi, yi), xytext=(0, 5), textcoords="offset points", fontsize=9,
                    color=_HUMAN_ERROR_COLOR, ha="left", va="bottom",
                )  # fmt: skip
    ax_r.set_yticks(range(len(TASK_NAMES)), [f"{k} {n}" for k, n in enumerate(TASK_NAMES)])
    ax_r.set_ylim(-0.5, len(TASK_NAMES) - 0.3)
    ax_r.set_ylabel("robot task")
    if not (rs or cmds or fbs):
        ax_r.text(0.5, 0.5, "no robot messages in this log", transform=ax_r.transAxes, ha="center")

    cell = log.channels.get(logs.CELL)
    if cell and cell.messages:
        cols = cell.frame(t0)
        t = cols["t"].to_numpy()
        for i, (k, label) in enumerate(_INVENTORY):
            ax_c.step(t, cols[k], where="post", color=f"C{i}", label=label)
        ax_a = ax_c.twinx()
        ax_a.plot(t, cols["achievement_rate"], "--", color="k", lw=1)
        ax_a.set_ylim(0, 1.05)
        ax_a.set_ylabel("achievement rate")
        handles, names = ax_c.get_legend_handles_labels()
        handles.append(Line2D([], [], ls="--", color="k", lw=1))
        names.append("achievement rate (right axis)")
        ax_c.legend(handles, names, **{**legend_kw, "bbox_to_anchor": (1.06, 1.0)})
    else:
        ax_c.text(
            0.5, 0.5, "no HRC_CELL messages in this log", transform=ax_c.transAxes, ha="center"
        )
    ax_c.set_ylabel("inventory [count]")
    ax_c.set_xlabel("time [s]")
    ax_c.set_xlim(0, max(sec(t1), 1e-3))

    # Waits are re-decided every few tenths of a second: draw the decisions that start a
    # task as lines, and each run of waits for a human error (paper 000 §III.C) as one band,
    # so that hundreds of waits do not hatch over the data.
    decision_handles: dict[str, Artist] = {}
    decisions = log.messages(logs.DECISION)
    waits = sorted(d.utime for d in decisions if d.task == 0 and d.human_error)
    min_width = (t1 - t0) * 1e-6 / 400  # [s]: a single wait is still visible
    for a, b, _ in bursts(waits, max_gap_us=HUMAN_ERROR_GAP_S * 1e6):
        for ax in (ax_w, ax_r, ax_c):
            ax.axvspan(sec(a), max(sec(b), sec(a) + min_width), **_HUMAN_ERROR_BAND, lw=0)
        decision_handles.setdefault(
            "waiting: human error", Patch(**_HUMAN_ERROR_BAND, label="waiting: human error")
        )
    for d in decisions:
        if d.task == 0:
            continue
        color = _TASK_COLORS.get(d.task, "0.5")
        name = f"decision: task {d.task} {TASK_NAMES[d.task] if d.task < 5 else ''}"
        for ax in (ax_w, ax_r, ax_c):
            ax.axvline(sec(d.utime), color=color, lw=0.9, alpha=0.8)
        decision_handles.setdefault(name, Line2D([], [], color=color, lw=1.2))
    handles, names = ax_r.get_legend_handles_labels()
    for name in sorted(decision_handles):
        handles.append(decision_handles[name])
        names.append(name)
    if handles:
        ax_r.legend(handles, names, **legend_kw)

    if not title:
        mode = mode or run_mode(log)
        parts = [
            f"profile {profile}" if profile else "",
            mode,
            f"task {task}" if task != "" else "",
        ]
        title = ", ".join(p for p in parts if p) or log.path.name
    fig.suptitle(title, fontsize=13)
    return fig


def save(fig: Figure, png: str | os.PathLike, dpi: int = 150) -> Path:
    """Write a figure to ``png`` (parent directories are created); returns the path."""
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=dpi)
    return png


def plot_task(log: logs.Log | str | os.PathLike, png: str | os.PathLike, **kwargs) -> Path:
    """task_figure(log, **kwargs) written to ``png``; returns the path."""
    return save(task_figure(log, **kwargs), png)
