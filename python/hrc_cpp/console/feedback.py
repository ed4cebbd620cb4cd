"""The worker's feedback console, paper 000 §V.B: "the feedback method is the input of a
number (the robot's task number)".

``hrc feedback --lcm-url URL`` listens to HRC_ROBOT_STATE and HRC_DECISION, shows what the
robot is doing and the numbered task list, and publishes each task number the worker types
as a ``feedback_t`` on HRC_FEEDBACK. The task names and the valid numbers are the C++
core's (``hrc_cpp._core.selection.task_names`` / ``task_from_number``).

One thread: ``select()`` waits on the LCM socket and on standard input together, so the
console works the same in a terminal and in a pipe.
"""

from __future__ import annotations

import argparse
import os
import re
import select
import struct
import sys
from dataclasses import dataclass, field
from typing import TextIO

import lcm
from rich.console import Console
from rich.markup import escape

from hrc_cpp import InputError
from hrc_cpp._core import selection
from hrc_cpp.analysis import logs
from hrc_cpp.msg import feedback_t, robot_state_t, selection_decision_t

QUIT = ("q", "quit", "exit")
HELP = ("", "?", "h", "help")
_NUMBER = re.compile(r"[+-]?[0-9]{1,9}")  # fits a C int; the core checks the range


def task_label(task: int) -> str:
    """``"3 retrieve ws3"``: a task's number and its name in the core."""
    names = selection.task_names()
    name = names[task].replace("_", " ") if 0 <= task < len(names) else "unknown task"
    return f"{task} {name}"


def allowed() -> str:
    """What the worker may type, from the core's task list."""
    tasks = ", ".join(task_label(t) for t in range(len(selection.task_names())))
    return f"type a task number ({tasks}), Enter for the list, q to quit"


def parse_task(text: str) -> int:
    """The task number the worker typed; InputError saying what is allowed otherwise."""
    text = text.strip()
    if not _NUMBER.fullmatch(text):
        raise InputError(f"{text!r} is not a task number: {allowed()}")
    return selection.task_from_number(int(text))


def describe_robot(task: int | None) -> str:
    """HRC_ROBOT_STATE's task field in words: T running, 0 idle, -T failed."""
    if task is None:
        return "no robot state yet"
    if task == 0:
        return "idle"
    if task > 0:
        return f"running {task_label(task)}"
    return f"failed {task_label(-task)}"


def mode_name(mode: int) -> str:
    """selection_decision_t's mode in the core's words (``rule_based``, ``training``, ...)."""
    names = {int(m): n.lower() for n, m in selection.Mode.__members__.items()}
    return names.get(mode, f"mode {mode}")


def describe_decision(d: selection_decision_t) -> str:
    return f"decision {d.decision_id}: {task_label(d.task)} ({mode_name(d.mode)}) {d.reason}"


@dataclass
class CellView:
    """What the console has heard of the cell, and which robot action feedback corrects."""

    robot_task: int | None = None
    latest: selection_decision_t | None = None  #: the latest decision
    started: selection_decision_t | None = None  #: the latest decision that started a task
    utime: int = 0  #: the cell's clock as last heard [us]
    sent: set[tuple[int, int]] = field(default_factory=set)  #: (decision_id, correct_task)

    def on_robot_state(self, s: robot_state_t) -> bool:
        """Record a robot state; True when the robot's task changed."""
        self.utime = max(self.utime, s.utime)
        changed = s.task != self.robot_task
        self.robot_task = s.task
        return changed

    def on_decision(self, d: selection_decision_t) -> None:
        self.utime = max(self.utime, d.utime)
        self.latest = d
        if d.task != 0:
            self.started = d

    def corrected(self) -> selection_decision_t:
        """The decision a correction is about: the action the robot is taking.

        While the robot is idle after a wait decision that wait is the action; otherwise
        the action is the latest task the robot started (DESIGN.md: feedback is about an
        action, a task started or a wait while a task was needed).
        """
        if self.latest is None:
            raise InputError("no robot decision seen yet: feedback needs a robot action")
        idle = self.robot_task is None or self.robot_task <= 0
        if (idle and self.latest.task == 0) or self.started is None:
            return self.latest
        return self.started

    def feedback(self, correct_task: int) -> feedback_t:
        """The ``feedback_t`` for the worker's task number (already validated), recorded as
        sent; InputError when there is nothing to correct or it would say nothing new."""
        d = self.corrected()
        if d.task == correct_task:
            raise InputError(
                f"the robot chose {task_label(d.task)} in decision {d.decision_id}: "
                "feedback is for a wrong action, type the task it should have chosen"
            )
        if (d.decision_id, correct_task) in self.sent:
            raise InputError(
                f"decision {d.decision_id} is already corrected to {task_label(correct_task)}"
            )
        self.sent.add((d.decision_id, correct_task))
        f = feedback_t()
        f.utime = self.utime
        f.decision_id = d.decision_id
        f.robot_task = d.task
        f.correct_task = correct_task
        return f


class FeedbackConsole:
    """Listens to the cell, reads task numbers, publishes feedback (paper 000 §V.B)."""

    def __init__(self, lcm_url: str, stdin_fd: int = 0, out: TextIO | None = None) -> None:
        try:
            self._lc = lcm.LCM(lcm_url)
        except RuntimeError as e:
            raise OSError(f"cannot open LCM at {lcm_url!r} ({e}); is the hub running?") from e
        self._url = lcm_url
        self._stdin = stdin_fd
        self._out = Console(file=out or sys.stdout, highlight=False, soft_wrap=True)
        self._interactive = self._out.is_terminal
        self.view = CellView()
        self.decode_errors = 0
        self._shown_decision: tuple | None = None
        self._lc.subscribe(logs.ROBOT_STATE, self._on_robot_state)
        self._lc.subscribe(logs.DECISION, self._on_decision)

    def _say(self, markup: str) -> None:
        if self._interactive:
            self._out.file.write("\r\x1b[K")  # over the prompt; the prompt follows again
        self._out.print(markup)
        self._prompt()

    def _prompt(self) -> None:
        if self._interactive:
            self._out.print("[bold]task number>[/] ", end="")
        self._out.file.flush()

    def _decode(self, cls, data: bytes):
        try:
            return cls.decode(data)
        except (ValueError, IndexError, struct.error):  # UnicodeDecodeError is a ValueError
            self.decode_errors += 1
            if self.decode_errors == 1:
                self._say("[yellow]a message could not be decoded; ignoring such messages[/]")
            return None

    def _on_robot_state(self, _channel: str, data: bytes) -> None:
        s = self._decode(robot_state_t, data)
        if s is not None and self.view.on_robot_state(s):
            self._say(f"robot: [cyan]{escape(describe_robot(s.task))}[/]")

    def _on_decision(self, _channel: str, data: bytes) -> None:
        d = self._decode(selection_decision_t, data)
        if d is None:
            return
        self.view.on_decision(d)
        # A waiting selector decides every period; show a decision when it says something new.
        what = (d.task, d.mode, d.reason)
        if d.task != 0 or what != self._shown_decision:
            self._say(escape(describe_decision(d)))
        self._shown_decision = what

    def show_status(self) -> None:
        v = self.view
        self._out.print(f"robot: [cyan]{escape(describe_robot(v.robot_task))}[/]")
        if v.latest is not None:
            self._out.print(escape("latest " + describe_decision(v.latest)))
        self._out.print(
            "tasks: " + escape(", ".join(map(task_label, range(len(selection.task_names())))))
        )
        self._out.print(escape(allowed()))

    def handle_line(self, line: str) -> bool:
        """Act on one typed line; False when the worker quits."""
        text = line.strip()
        if text.lower() in QUIT:
            return False
        if text.lower() in HELP:
            self.show_status()
        else:
            try:
                f = self.view.feedback(parse_task(text))
            except InputError as e:
                self._out.print(f"[red]refused[/]: {escape(str(e))}; nothing sent")
            else:
                self._lc.publish(logs.FEEDBACK, f.encode())
                self._out.print(
                    f"[green]sent[/]: decision {f.decision_id}, robot chose "
                    f"{escape(task_label(f.robot_task))}, correct task "
                    f"{escape(task_label(f.correct_task))}"
                )
        self._prompt()
        return True

    def run(self) -> int:
        """Until q, end of input or Ctrl-C; returns the exit status."""
        self._out.print(f"hrc feedback on {escape(self._url)} (paper 000 §V.B)")
        self.show_status()
        self._prompt()
        pending = b""
        try:
            while True:
                ready, _, _ = select.select([self._lc.fileno(), self._stdin], [], [])
                if self._lc.fileno() in ready:
                    try:
                        self._lc.handle()
                    except OSError as e:
                        raise OSError(f"lost LCM at {self._url!r} ({e}); did the hub stop?") from e
                if self._stdin in ready:
                    chunk = os.read(self._stdin, 4096)
                    if not chunk:  # end of input
                        if pending and not self.handle_line(pending.decode(errors="replace")):
                            return 0
                        break
                    pending += chunk
                    while b"\n" in pending:
                        line, pending = pending.split(b"\n", 1)
                        if not self.handle_line(line.decode(errors="replace")):
                            return 0
        except KeyboardInterrupt:
            pass
        finally:
            self._out.print()
            self._out.print("feedback console closed")
        return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hrc feedback`` to the ``hrc`` parser."""
    p = sub.add_parser(
        "feedback",
        help="the worker's console: type the task number the robot should do",
        description="Show the robot's task and decisions and publish the task number the "
        "worker types as feedback on HRC_FEEDBACK (paper 000 §V.B).",
    )
    p.add_argument("--lcm-url", required=True, help="LCM URL, e.g. tcpq://127.0.0.1:7700")
    p.set_defaults(func=cmd_feedback)


def cmd_feedback(args: argparse.Namespace) -> int:
    return FeedbackConsole(args.lcm_url).run()
