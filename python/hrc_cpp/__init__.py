"""hrc: a human-robot collaboration cell.

Spatial-Knowledge-Tags fitted from wrist trajectories, task-process and work-time
estimation, rule-based and learned robot task selection, a Bullet SCARA arm, all over LCM.
"""

from hrc_cpp._core import HrcError, InputError, ModelError, __version__

__all__ = ["HrcError", "InputError", "ModelError", "__version__"]
