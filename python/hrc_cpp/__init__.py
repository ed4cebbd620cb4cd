"""hrc: a human-robot collaboration cell.

Spatial-Knowledge-Tags fitted from wrist trajectories, task-process and work-time
estimation, rule-based and learned robot task selection, a Bullet SCARA arm, all over LCM.

The cell-model layer (paper 000 §III): read recordings with :func:`read_any`, fit with
:func:`fit_cell_model` (or :class:`SktFitter` / :class:`WorkTimeFitter`), save and load the
bundle with :class:`CellModel`.
"""

from hrc_cpp._core import HrcError, InputError, ModelError, __version__
from hrc_cpp.fit import SktFitter, WorkTimeFitter, fit_cell_model
from hrc_cpp.io import Trajectory, read_any
from hrc_cpp.model import CellModel

__all__ = [
    "CellModel",
    "HrcError",
    "InputError",
    "ModelError",
    "SktFitter",
    "Trajectory",
    "WorkTimeFitter",
    "__version__",
    "fit_cell_model",
    "read_any",
]
