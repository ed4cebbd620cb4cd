from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hrc_cpp.io import Trajectory
from hrc_cpp.model import CellModel

DWELL_QUANTILE: float
TRANSIT_QUANTILE: float
DWELL_TARGET: float
TRANSIT_TARGET: float

@dataclass
class FitQualityRow:
    person: str
    fitted_on: str
    applied_to: str
    num_skts: int
    dwell_in: float
    transit_in: float
    accesses: int
    dwell_in_smoothed: float = ...
    transit_in_smoothed: float = ...
    @property
    def self_fit(self) -> bool: ...

def access_mask(t: np.ndarray, log: list[tuple[int, float, float]]) -> np.ndarray: ...
def dwell_transit_shares(
    traj: Trajectory, log: list[tuple[int, float, float]], smooth_s: float = ...
) -> tuple[float, float]: ...
def coverage(
    model: CellModel, traj: Trajectory, smooth_s: float = ...
) -> tuple[float, float, int]: ...
def fit_quality(
    data_dir: str | Path, fps: float = ..., **fit_kw: object
) -> list[FitQualityRow]: ...
def summary(rows: list[FitQualityRow]) -> dict[str, float]: ...
def to_markdown(rows: list[FitQualityRow]) -> str: ...
def main(argv: list[str] | None = ...) -> int: ...
