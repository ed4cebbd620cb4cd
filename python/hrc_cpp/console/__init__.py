"""The worker's console: feedback to the robot as task numbers (paper 000 §V.B)."""

from hrc_cpp.console.feedback import (
    CellView,
    FeedbackConsole,
    allowed,
    describe_robot,
    parse_task,
    register,
    task_label,
)

__all__ = [
    "CellView",
    "FeedbackConsole",
    "allowed",
    "describe_robot",
    "parse_task",
    "register",
    "task_label",
]
