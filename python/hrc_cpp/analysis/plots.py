"""Figures of a fitted cell model (matplotlib Figures, Agg canvas; the caller saves them).

``trajectory_figure`` and ``worklog_figure`` return Figures; ``png_bytes`` renders one to
PNG bytes, and ``trajectory_png`` / ``worklog_png`` do both in one call.
"""

from __future__ import annotations

import io as _io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from hrc_cpp.bundle.model import CellModel
from hrc_cpp.recordings.io import Trajectory

__all__ = ["png_bytes", "trajectory_figure", "trajectory_png", "worklog_figure", "worklog_png"]


def _ellipsoid(
    mean: np.ndarray, cov: np.ndarray, radius: float, n: int = 16
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w, v = np.linalg.eigh(cov)
    u = np.linspace(0, 2 * np.pi, n)
    t = np.linspace(0, np.pi, n // 2 + 1)
    sphere = np.stack(
        [
            np.outer(np.cos(u), np.sin(t)),
            np.outer(np.sin(u), np.sin(t)),
            np.outer(np.ones_like(u), np.cos(t)),
        ],
        axis=-1,
    )
    pts = (sphere * (radius * np.sqrt(np.maximum(w, 0)))) @ v.T + mean
    return pts[..., 0], pts[..., 1], pts[..., 2]


def _figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, dpi=100)
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure, path: str | Path | None = None, dpi: int = 150) -> bytes:
    """The figure as a PNG file; also written to ``path`` when given."""
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    data = buf.getvalue()
    if path is not None:
        Path(path).write_bytes(data)
    return data


def trajectory_figure(model: CellModel, trajectories: Sequence[Trajectory] = ()) -> Figure:
    """3D plot of wrist trajectories with the SKTs' access ellipsoids (paper 000 §III.B).

    Parameters
    ----------
    model : hrc_cpp.bundle.model.CellModel
    trajectories : sequence of hrc_cpp.recordings.io.Trajectory
        Drawn as thin lines; when empty, the model's fitted points are drawn.

    Returns
    -------
    matplotlib.figure.Figure
        SKTs are named in the legend (index and station), not at their means, so that the
        names of close SKTs do not overlap.
    """
    fig = _figure((8.5, 6))
    ax = fig.add_subplot(projection="3d")
    handles: list = []
    for tr in trajectories:
        ax.plot(tr.wrist[:, 0], tr.wrist[:, 1], tr.wrist[:, 2], lw=0.5, color="0.6")
    if trajectories:
        handles.append(Line2D([], [], color="0.6", lw=1, label="right wrist"))
    elif len(model.points):
        p = model.points
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=1, color="0.5")
        handles.append(Line2D([], [], ls="none", marker=".", color="0.5", label="fitted points"))
    colors = colormaps["tab10"]
    for k, s in enumerate(model.skts):
        x, y, z = _ellipsoid(np.asarray(s.mean), np.asarray(s.covariance), s.access_radius)
        ax.plot_wireframe(x, y, z, color=colors(k % 10), lw=0.5, alpha=0.8)
        label = f"SKT {k}" + (f" ({s.station})" if s.station else "")
        handles.append(Line2D([], [], color=colors(k % 10), lw=2, label=label))
    ax.set_xlabel("x [m]", labelpad=8)
    ax.set_ylabel("y [m]", labelpad=8)
    ax.set_zlabel("z [m]", labelpad=8)
    ax.tick_params(labelsize=8)
    ax.set_aspect("equal")  # an SKT's ellipsoid keeps its shape: a sphere looks round
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):  # few ticks: a short axis's labels stay apart
        axis.set_major_locator(MaxNLocator(nbins=4))
    ax.set_title(f"Wrist trajectory and {model.num_skts} SKT access ellipsoids")
    fig.legend(handles=handles, loc="center right", fontsize=9, frameon=False)
    fig.subplots_adjust(left=0.0, right=0.78, bottom=0.04, top=0.93)
    return fig


def trajectory_png(
    model: CellModel, trajectories: Sequence[Trajectory] = (), path: str | Path | None = None
) -> bytes:
    """``trajectory_figure`` as PNG bytes (also written to ``path`` when given)."""
    return png_bytes(trajectory_figure(model, trajectories), path)


def worklog_figure(
    log: Sequence[tuple[int, float, float]],
    num_skts: int,
    t_range: tuple[float, float] | None = None,
) -> Figure:
    """Timeline of a work log: one row per SKT, a bar per access interval.

    Parameters
    ----------
    log : sequence of (skt, start_s, end_s)
    num_skts : int
    t_range : (t0, t1), optional
        Time axis limits [s].
    """
    fig = _figure((9, 1.2 + 0.4 * max(num_skts, 1)))
    ax = fig.add_subplot()
    colors = colormaps["tab10"]
    for k in range(num_skts):
        bars = [(s, e - s) for kk, s, e in log if kk == k]
        if bars:
            ax.broken_barh(bars, (k - 0.4, 0.8), color=colors(k % 10))
    ax.set_yticks(range(num_skts), [f"SKT {k}" for k in range(num_skts)])
    ax.set_ylim(-0.6, num_skts - 0.4)
    ax.set_xlabel("time [s]")
    ax.set_title(f"Work log: {len(log)} accesses")
    if t_range is not None:
        ax.set_xlim(*t_range)
    fig.tight_layout()
    return fig


def worklog_png(
    log: Sequence[tuple[int, float, float]],
    num_skts: int,
    path: str | Path | None = None,
    t_range: tuple[float, float] | None = None,
) -> bytes:
    """``worklog_figure`` as PNG bytes (also written to ``path`` when given)."""
    return png_bytes(worklog_figure(log, num_skts, t_range), path)
