from collections.abc import Sequence
from pathlib import Path

from matplotlib.figure import Figure

from hrc_cpp.io import Trajectory
from hrc_cpp.model import CellModel

def png_bytes(fig: Figure, path: str | Path | None = ..., dpi: int = ...) -> bytes: ...
def trajectory_figure(model: CellModel, trajectories: Sequence[Trajectory] = ...) -> Figure: ...
def trajectory_png(
    model: CellModel, trajectories: Sequence[Trajectory] = ..., path: str | Path | None = ...
) -> bytes: ...
def worklog_figure(
    log: Sequence[tuple[int, float, float]],
    num_skts: int,
    t_range: tuple[float, float] | None = ...,
) -> Figure: ...
def worklog_png(
    log: Sequence[tuple[int, float, float]],
    num_skts: int,
    path: str | Path | None = ...,
    t_range: tuple[float, float] | None = ...,
) -> bytes: ...
