from collections.abc import Sequence
from pathlib import Path

from hrc_cpp.io import Trajectory
from hrc_cpp.model import CellModel

def trajectory_png(
    model: CellModel, trajectories: Sequence[Trajectory] = ..., path: str | Path | None = ...
) -> bytes: ...
def worklog_png(
    log: Sequence[tuple[int, float, float]],
    num_skts: int,
    path: str | Path | None = ...,
    t_range: tuple[float, float] | None = ...,
) -> bytes: ...
