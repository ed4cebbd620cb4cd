from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator

from hrc_cpp.io import Trajectory
from hrc_cpp.model import CellModel

DEFAULT_FPS: float
BANDWIDTH_PER_NOISE: float
FLOOR_PER_NOISE: float
AREA_REACH: float
MIN_NOISE_M: float

class Progress:
    def __init__(self, total: int, enabled: bool = ..., prefix: str = ...) -> None: ...
    def stage(self, what: str) -> None: ...

def wrist_speed(traj: Trajectory, smooth_s: float = ...) -> np.ndarray: ...
def noise_std(
    trajectories: Sequence[Trajectory], masks: Sequence[np.ndarray] | None = ...
) -> float: ...
def as_trajectories(
    X: Any, t: Any = ..., estimator: Any = ..., reset: bool = ...
) -> list[Trajectory]: ...
def access_score(estimator: Any, X: Any, y: Any = ...) -> float: ...

class SktFitter(BaseEstimator):
    work_speed_quantile: float
    smooth_s: float
    bandwidth_m: float | str
    min_dwell_fraction: float
    min_visits: int
    visit_gap_s: float
    min_std_m: float | str
    access_probability: float
    random_state: int
    noise_std_m_: float
    bandwidth_m_: float
    min_std_m_: float
    at_floor_: np.ndarray
    n_merged_: int
    n_features_in_: int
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
        bandwidth_m: float | str = ...,
        min_dwell_fraction: float = ...,
        min_visits: int = ...,
        visit_gap_s: float = ...,
        min_std_m: float | str = ...,
        access_probability: float = ...,
        random_state: int = ...,
    ) -> None: ...
    def work_mask(self, traj: Trajectory) -> np.ndarray: ...
    def fit(self, X: Any, y: Any = ..., t: Any = ...) -> SktFitter: ...
    def skt_set(self) -> Any: ...
    def work_logs(
        self, X: Any, t: Any = ..., tracker: Mapping[str, float] | None = ...
    ) -> list[list[tuple[int, float, float]]]: ...
    def predict(self, X: Any, t: Any = ...) -> np.ndarray: ...
    def score(self, X: Any, y: Any = ..., t: Any = ...) -> float: ...

class WorkTimeFitter(BaseEstimator):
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
    n_skts_: int
    n_features_in_: int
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
        self,
        X: Sequence[Sequence[tuple[int, float]]] | np.ndarray,
        y: Any = ...,
        num_skts: int | None = ...,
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
