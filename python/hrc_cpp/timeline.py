"""A timeline picture of one task from its LCM log (matplotlib, Agg, PNG).

Three panels over the task's time [s]: the worker's SKT accesses (HRC_ACCESS enter/exit
intervals, paper 000 §III.B), the robot's task (HRC_ROBOT_STATE, with HRC_ROBOT_CMD
commands), and the cell's inventory (HRC_CELL, §VI.A). Every robot decision that starts a task
(HRC_DECISION) is a vertical line across all panels labelled with the task number; a
wait for a human error (§III.C) is a red dotted line;
worker feedback (HRC_FEEDBACK, §V.B) is a triangle on the robot panel.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from hrc_cpp import InputError, logs

TASK_NAMES = ("wait", "refill blocks", "supply container", "retrieve WS3", "retrieve WS4")
_INVENTORY = (
    ("blocks_ws1", "blocks at WS1"),
    ("containers_ws1", "containers at WS1"),
    ("products_ws3", "products at WS3"),
    ("products_ws4", "products at WS4"),
    ("stored", "stored"),
    ("assemblies_made", "assemblies made"),
)


def access_intervals(log: logs.Log) -> list[tuple[int, int, int]]:
    """(skt, enter utime, exit utime) [us] from the access events; an access still open at
    the end of the log closes at the last event of the log."""
    end = max((c.last_utime for c in log.channels.values()), default=0)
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


def plot_task(
    log: logs.Log | str | os.PathLike,
    png: str | os.PathLike,
    *,
    title: str = "",
    skt_labels: Sequence[str] | None = None,
) -> Path:
    """Draw the timeline of the task in ``log`` to ``png``.

    Parameters
    ----------
    log : Log or path-like
        A log read by hrc_cpp.logs.read, or its path.
    png : path-like
        Output file (parent directories are created).
    title : str
        Figure title; the log's file name by default.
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
    t0 = min(c.first_utime for c in log.channels.values())

    def sec(us: float | np.ndarray) -> float | np.ndarray:
        return (np.asarray(us, dtype=float) - t0) * 1e-6

    fig = Figure(figsize=(11, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_w, ax_r, ax_c = fig.subplots(3, 1, sharex=True, height_ratios=[1.2, 1.0, 1.2])

    intervals = access_intervals(log)
    skts = sorted({s for s, _, _ in intervals})
    n_skt = max(skts, default=-1) + 1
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
        cols = rs.columns()
        ax_r.step(
            sec(cols["utime"]), cols["task"], where="post", color="k", lw=1.2, label="executing"
        )
        hold = cols["holding"].astype(bool)
        if hold.any():
            ax_r.fill_between(
                sec(cols["utime"]),
                0,
                cols["task"],
                where=hold,
                step="post",
                color="0.8",
                label="holding",
            )
    cmds = log.messages(logs.ROBOT_CMD)
    if cmds:
        ax_r.plot(
            sec([c.utime for c in cmds]),
            [c.task for c in cmds],
            "o",
            ms=5,
            color="C0",
            label="command",
        )
    fbs = log.messages(logs.FEEDBACK)
    if fbs:
        ax_r.plot(
            sec([f.utime for f in fbs]),
            [f.correct_task for f in fbs],
            "v",
            ms=9,
            color="C3",
            label="worker feedback",
        )
    ax_r.set_yticks(range(len(TASK_NAMES)), TASK_NAMES)
    ax_r.set_ylim(-0.5, len(TASK_NAMES) - 0.5)
    ax_r.set_ylabel("robot task")
    if not (rs or cmds or fbs):
        ax_r.text(0.5, 0.5, "no robot messages in this log", transform=ax_r.transAxes, ha="center")
    else:
        ax_r.legend(loc="upper left", bbox_to_anchor=(1.07, 1.0), fontsize=7)

    cell = log.channels.get(logs.CELL)
    if cell and cell.messages:
        cols = cell.columns()
        for i, (k, label) in enumerate(_INVENTORY):
            ax_c.step(sec(cols["utime"]), cols[k], where="post", color=f"C{i}", label=label)
        ax_a = ax_c.twinx()
        ax_a.plot(sec(cols["utime"]), cols["achievement_rate"], "--", color="k", lw=1)
        ax_a.set_ylim(0, 1.05)
        ax_a.set_ylabel("achievement rate (--)")
        ax_c.legend(loc="upper left", bbox_to_anchor=(1.07, 1.0), fontsize=7)
    else:
        ax_c.text(
            0.5, 0.5, "no HRC_CELL messages in this log", transform=ax_c.transAxes, ha="center"
        )
    ax_c.set_ylabel("inventory [count]")
    ax_c.set_xlabel("time [s]")

    # Waits are re-decided every few tenths of a second: draw only the decisions that
    # start a task, and waits for a human error (paper 000 §III.C) in red.
    for d in log.messages(logs.DECISION):
        if d.task == 0 and not d.human_error:
            continue
        color = "C3" if d.human_error else "0.55"
        for ax in (ax_w, ax_r, ax_c):
            ax.axvline(sec(d.utime), color=color, lw=0.8, ls=":" if d.task == 0 else "-")
        if d.task != 0:
            ax_w.annotate(
                str(d.task),
                (sec(d.utime), 1.0),
                xycoords=("data", "axes fraction"),
                fontsize=7,
                ha="center",
                va="bottom",
                color=color,
            )
    fig.suptitle(title or log.path.name)
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=100)
    return png
