"""Plots of a fitted cell model (matplotlib, Agg backend, PNG files)."""

from __future__ import annotations

import io as _io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["trajectory_png", "worklog_png"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _ellipsoid(mean: np.ndarray, cov: np.ndarray, radius: float, n: int = 16):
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


def trajectory_png(model, trajectories: Sequence = (), path: str | Path | None = None) -> bytes:
    """3D plot of wrist trajectories with the SKTs' access ellipsoids.

    Parameters
    ----------
    model : hrc_cpp.model.CellModel
    trajectories : sequence of hrc_cpp.io.Trajectory
        Drawn as thin lines; when empty, the model's fitted points are drawn.
    path : str or Path, optional
        Also write the PNG there.

    Returns
    -------
    bytes
        The PNG file.
    """
    plt = _pyplot()
    fig = plt.figure(figsize=(7, 6), dpi=100)
    ax = fig.add_subplot(projection="3d")
    for tr in trajectories:
        ax.plot(tr.wrist[:, 0], tr.wrist[:, 1], tr.wrist[:, 2], lw=0.5, color="0.6")
    if not trajectories and len(model.points):
        p = model.points
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=1, color="0.5")
    colors = plt.get_cmap("tab10")
    for k, s in enumerate(model.skts):
        x, y, z = _ellipsoid(np.asarray(s.mean), np.asarray(s.covariance), s.access_radius)
        ax.plot_wireframe(x, y, z, color=colors(k % 10), lw=0.4, alpha=0.7)
        label = f"SKT {k}" + (f" {s.station}" if s.station else "")
        ax.text(s.mean[0], s.mean[1], s.mean[2], label, color=colors(k % 10), fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"Wrist trajectory and {model.num_skts} SKTs")
    buf = _io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    data = buf.getvalue()
    if path is not None:
        Path(path).write_bytes(data)
    return data


def worklog_png(
    log: Sequence[tuple[int, float, float]],
    num_skts: int,
    path: str | Path | None = None,
    t_range: tuple[float, float] | None = None,
) -> bytes:
    """Timeline of a work log: one row per SKT, a bar per access interval.

    Parameters
    ----------
    log : sequence of (skt, start_s, end_s)
    num_skts : int
    path : str or Path, optional
        Also write the PNG there.
    t_range : (t0, t1), optional
        Time axis limits [s].

    Returns
    -------
    bytes
        The PNG file.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 1.0 + 0.4 * max(num_skts, 1)), dpi=100)
    colors = plt.get_cmap("tab10")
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
    buf = _io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    data = buf.getvalue()
    if path is not None:
        Path(path).write_bytes(data)
    return data
