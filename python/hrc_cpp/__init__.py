"""hrc: a human-robot collaboration cell.

Spatial-Knowledge-Tags fitted from wrist trajectories, task-process and work-time
estimation, rule-based and learned robot task selection, a Bullet SCARA arm, all over LCM.

The cell-model layer (paper 000 §III): read recordings with :func:`read_any`, fit with
:func:`fit_cell_model` (or :class:`SktFitter` / :class:`WorkTimeFitter`), save and load the
bundle with :class:`CellModel`.
"""

from hrc_cpp._core import HrcError, InputError, ModelError, __version__
from hrc_cpp.bundle.model import CellModel
from hrc_cpp.recordings.io import Trajectory, read_any

#: Imported on first use: hrc_cpp.fitting.fit needs scikit-learn, seconds to import.
_FROM_FIT = ("SktFitter", "WorkTimeFitter", "fit_cell_model")


def __getattr__(name: str):
    if name in _FROM_FIT:
        from hrc_cpp.fitting import fit  # Lazy: it imports scikit-learn (seconds)

        return getattr(fit, name)
    raise AttributeError(f"module 'hrc_cpp' has no attribute {name!r}")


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
