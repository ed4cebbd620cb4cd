from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from hrc_cpp.io import Trajectory
from hrc_cpp.model import CellModel

class Progress:
    def __init__(self, total: int, enabled: bool = ..., prefix: str = ...) -> None: ...
    def stage(self, what: str) -> None: ...

def wrist_speed(traj: Trajectory, smooth_s: float = ...) -> np.ndarray: ...

class SktFitter:
    work_speed_quantile: float
    smooth_s: float
    bandwidth_m: float
    min_dwell_fraction: float
    min_visits: int
    visit_gap_s: float
    min_std_m: float
    access_probability: float
    random_state: int
    means_: np.ndarray
    covariances_: np.ndarray
    weights_: np.ndarray
    access_radius_: float
    area_centers_: np.ndarray
    area_dwell_s_: np.ndarray
    area_visits_: np.ndarray
    kept_areas_: np.ndarray
    points_: np.ndarray
    n_work_points_: int
    def __init__(
        self,
        work_speed_quantile: float = ...,
        smooth_s: float = ...,
        bandwidth_m: float = ...,
        min_dwell_fraction: float = ...,
        min_visits: int = ...,
        visit_gap_s: float = ...,
        min_std_m: float = ...,
        access_probability: float = ...,
        random_state: int = ...,
    ) -> None: ...
    def work_mask(self, traj: Trajectory) -> np.ndarray: ...
    def fit(self, trajectories: Sequence[Trajectory]) -> SktFitter: ...

class WorkTimeFitter:
    num_classes: int
    error_fraction: float
    n_states: int
    min_accesses: int
    n_iter: int
    random_state: int
    edges_: list[list[float]]
    thresholds_: np.ndarray
    hmms_: list[dict[str, Any] | None]
    durations_: list[np.ndarray]
    def __init__(
        self,
        num_classes: int = ...,
        error_fraction: float = ...,
        n_states: int = ...,
        min_accesses: int = ...,
        n_iter: int = ...,
        random_state: int = ...,
    ) -> None: ...
    def fit(
        self, work_logs: Sequence[Sequence[tuple[int, float]]], num_skts: int
    ) -> WorkTimeFitter: ...

def track_trajectory(
    skt_set: Any, tracker_params: Any, traj: Trajectory
) -> list[tuple[int, float, float]]: ...
def fit_cell_model(
    trajectories: Sequence[Trajectory],
    *,
    skt_fitter: SktFitter | None = ...,
    work_time_fitter: WorkTimeFitter | None = ...,
    tracker: Mapping[str, float] | None = ...,
    smoothing: float = ...,
    station_layout: Mapping[str, Sequence[float]] | None = ...,
    fps: float | None = ...,
    progress: bool = ...,
) -> CellModel: ...
