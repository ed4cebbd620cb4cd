"""The worker's feedback console (paper 000 §V.B): parsing and the corrected action, then
``hrc feedback`` in a real pseudo-terminal against LCM's Java TCP hub, and in a pipe."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import lcm
import pexpect
import pytest
from hrc_cpp import InputError
from hrc_cpp._core import selection
from hrc_cpp.console import CellView, describe_robot, parse_task, task_label
from hrc_cpp.msg import feedback_t, robot_state_t, selection_decision_t
from lcm_hub import free_port, wait_port

LCM_JAR = Path("/usr/share/java/lcm.jar")
HRC = [sys.executable, "-c", "import sys; from hrc_cpp.cli.main import main; sys.exit(main())"]
# What the worker may type, as the core words it (cpp/common/cell.h task_from_number).
CORE_ALLOWED = (
    "enter 0 (wait), 1 (refill blocks), 2 (supply container), "
    "3 (retrieve from WS3) or 4 (retrieve from WS4)"
)


def robot_state(utime: int, task: int) -> robot_state_t:
    s = robot_state_t()
    s.utime, s.num_joints, s.task, s.motion = utime, 3, task, -1 if task <= 0 else 0
    s.q = s.qd = s.tau = [0.0] * 3
    return s


def decision(utime: int, decision_id: int, task: int, reason: str = "") -> selection_decision_t:
    d = selection_decision_t()
    d.utime, d.decision_id, d.task = utime, decision_id, task
    d.mode = selection_decision_t.RULE_BASED
    d.current_skt = d.estimated_next_skt = -1
    d.num_tasks = 4
    d.executable, d.priority = [True] * 4, [0.0] * 4
    d.reason = reason
    return d


def plain(text: str) -> str:
    """Terminal output without its colour escapes."""
    return re.sub(r"\x1b\[[0-9;]*[A-Za-z]", "", text)


# --- the parts -----------------------------------------------------------------------------


def test_task_names_and_numbers_are_the_cells():
    # paper 000 §VI.A: the robot refills blocks and containers at WS1 and retrieves products
    assert selection.task_names() == [
        "wait",
        "refill_blocks",
        "supply_container",
        "retrieve_ws3",
        "retrieve_ws4",
    ]
    assert [parse_task(s) for s in ("0", "1", " 2 ", "+3", "04\n")] == [0, 1, 2, 3, 4]
    assert task_label(3) == "3 retrieve ws3"


@pytest.mark.parametrize("text", ["5", "7", "-1", "-4", "123456789"])
def test_out_of_range_numbers_are_refused_by_the_core(text):
    with pytest.raises(InputError, match=rf"invalid task number {int(text)}: ") as e:
        parse_task(text)
    assert CORE_ALLOWED in str(e.value)


@pytest.mark.parametrize("text", ["x", "", "3.0", "1e0", "3 4", "0x3", "\uff13", "9999999999"])
def test_non_numbers_are_refused_with_the_task_list(text):
    with pytest.raises(InputError, match="is not a task number") as e:
        parse_task(text)
    for label in ("0 wait", "1 refill blocks", "2 supply container", "4 retrieve ws4"):
        assert label in str(e.value)


def test_robot_task_in_words():
    assert describe_robot(None) == "no robot state yet"
    assert describe_robot(0) == "idle"
    assert describe_robot(4) == "running 4 retrieve ws4"
    assert describe_robot(-2) == "failed 2 supply container"


def test_feedback_corrects_the_robots_current_action():
    v = CellView()
    with pytest.raises(InputError, match="no robot decision seen yet"):
        v.feedback(3)
    v.on_robot_state(robot_state(1_000, 0))
    v.on_decision(decision(2_000, 1, 0))  # idle and waiting: the wait is the action
    f = v.feedback(2)
    assert (f.utime, f.decision_id, f.robot_task, f.correct_task) == (2_000, 1, 0, 2)
    v.on_decision(decision(3_000, 2, 1))  # refill decided, not started yet
    assert v.feedback(3).decision_id == 2
    assert v.on_robot_state(robot_state(3_500, 1))  # started: a change
    assert not v.on_robot_state(robot_state(3_600, 1))
    f = v.feedback(0)  # "you should have waited"
    assert (f.utime, f.decision_id, f.robot_task, f.correct_task) == (3_600, 2, 1, 0)
    with pytest.raises(InputError, match="chose 1 refill blocks in decision 2"):
        v.feedback(1)  # that is what it does: not a correction
    v.on_robot_state(robot_state(9_000, -1))  # refill failed, then idle
    assert v.feedback(4).decision_id == 2
    v.on_robot_state(robot_state(9_001, 0))
    assert v.feedback(2).decision_id == 2  # no decision since the task: still that one
    with pytest.raises(InputError, match="decision 2 is already corrected to 4 retrieve ws4"):
        v.feedback(4)  # feedback is given once (DESIGN.md): a repeat would count twice
    v.on_decision(decision(9_500, 3, 0))
    v.on_decision(decision(9_600, 4, 0))
    f = v.feedback(3)  # the latest wait
    assert (f.utime, f.decision_id, f.robot_task, f.correct_task) == (9_600, 4, 0, 3)


def test_while_a_task_runs_a_later_wait_decision_is_not_the_action():
    v = CellView()
    v.on_decision(decision(1_000, 7, 4))
    v.on_robot_state(robot_state(1_100, 4))
    v.on_decision(decision(1_200, 8, 0))  # a selector deciding while the arm still moves
    f = v.feedback(3)
    assert (f.decision_id, f.robot_task, f.correct_task) == (7, 4, 3)
    v.on_robot_state(robot_state(1_300, 0))  # done: now the robot is waiting
    f = v.feedback(3)
    assert (f.utime, f.decision_id, f.robot_task, f.correct_task) == (1_300, 8, 0, 3)


# --- the program -----------------------------------------------------------------------------


def _start_hub() -> tuple[subprocess.Popen, str]:
    """LCM's own TCP hub on a free loopback port, and its URL."""
    port = free_port()
    hub = subprocess.Popen(
        ["java", "-cp", str(LCM_JAR), "lcm.lcm.TCPService", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_port(port)
    except TimeoutError:
        hub.kill()
        raise
    return hub, f"tcpq://127.0.0.1:{port}"


@pytest.fixture
def hub_url():
    hub, url = _start_hub()
    try:
        yield url
    finally:
        hub.terminate()
        hub.wait(timeout=10)


class Cell:
    """The test's side of the hub: publishes the robot, collects HRC_FEEDBACK."""

    def __init__(self, url: str) -> None:
        self.lc = lcm.LCM(url)
        self.feedback: list[feedback_t] = []
        self.lc.subscribe(
            "HRC_FEEDBACK", lambda _c, data: self.feedback.append(feedback_t.decode(data))
        )

    def publish(self, state: robot_state_t, d: selection_decision_t) -> None:
        self.lc.publish("HRC_ROBOT_STATE", state.encode())
        self.lc.publish("HRC_DECISION", d.encode())

    def show(self, child: pexpect.spawn, state, d, expect: str) -> str:
        """Publish until the console shows ``expect`` (the hub forwards once the console has
        subscribed); returns what the console printed before it."""
        for _ in range(40):
            self.publish(state, d)
            if child.expect_exact([expect, pexpect.TIMEOUT], timeout=0.25) == 0:
                return child.before
        raise AssertionError(f"the console never showed {expect!r}:\n{child.before}")

    def next_feedback(self, timeout_s: float = 5.0) -> feedback_t:
        end = time.monotonic() + timeout_s
        while not self.feedback and time.monotonic() < end:
            self.lc.handle_timeout(50)
        assert self.feedback, "no feedback published"
        return self.feedback.pop(0)


def _spawn(url: str) -> pexpect.spawn:
    child = pexpect.spawn(
        HRC[0],
        [*HRC[1:], "feedback", "--lcm-url", url],
        env={**os.environ, "TERM": "xterm-256color"},
        encoding="utf-8",
        dimensions=(40, 220),
        timeout=15,
    )
    child.expect_exact("task number>")
    return child


def test_console_in_a_terminal_publishes_task_numbers_and_refuses_the_rest(hub_url):
    cell = Cell(hub_url)
    child = _spawn(hub_url)
    child.logfile_read = transcript = io.StringIO()
    try:
        assert "0 wait, 1 refill blocks, 2 supply container, 3 retrieve ws3, 4 retrieve ws4" in (
            child.before
        )
        child.sendline("3")  # nothing heard yet
        child.expect_exact("no robot decision seen yet")
        child.expect_exact("nothing sent")

        shown = cell.show(
            child,
            robot_state(5_000_000, 1),
            decision(4_990_000, 12, 1, "WS1 [blocks] low"),
            "decision 12: 1 refill blocks (rule_based) WS1 [blocks] low",
        )
        assert "robot: running 1 refill blocks" in plain(shown)
        good = decision(4_995_000, 99, 4).encode()
        for junk in (b"junk", good[:-3], b"\0" * 8 + good[8:]):  # short, truncated, foreign
            cell.lc.publish("HRC_DECISION", junk)
        child.expect_exact("a message could not be decoded; ignoring such messages")
        child.sendline("3")
        child.expect_exact("sent")
        child.expect_exact("decision 12, robot chose 1 refill blocks, correct task 3 retrieve ws3")
        f = cell.next_feedback()
        assert (f.utime, f.decision_id, f.robot_task, f.correct_task) == (5_000_000, 12, 1, 3)
        assert "decision 99" not in plain(child.before)

        for typed, why in [
            ("7", f"invalid task number 7: {CORE_ALLOWED}"),
            ("x", "'x' is not a task number: type a task number (0 wait, 1 refill blocks"),
            ("-1", f"invalid task number -1: {CORE_ALLOWED}"),
        ]:
            child.sendline(typed)
            child.expect_exact("refused")
            child.expect_exact(why)
            child.expect_exact("nothing sent")

        # The robot is idle and the selector waits: a correction of that wait. The hub keeps
        # one sender's order, so this being the next feedback means the refusals sent nothing.
        shown = cell.show(
            child,
            robot_state(6_000_000, 0),
            decision(6_000_000, 13, 0, "nothing to do"),
            "decision 13: 0 wait (rule_based) nothing to do",
        )
        assert "robot: idle" in plain(shown)
        child.sendline("2")
        child.expect_exact("decision 13, robot chose 0 wait, correct task 2 supply container")
        f = cell.next_feedback()
        assert (f.decision_id, f.robot_task, f.correct_task) == (13, 0, 2)
        assert f.utime == 6_000_000
        cell.lc.handle_timeout(300)
        assert cell.feedback == []

        child.sendline("q")
        child.expect_exact("feedback console closed")
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)
    assert child.exitstatus == 0
    assert "Traceback" not in transcript.getvalue()


@pytest.mark.parametrize("stop", ["ctrl-c", "eof"])
def test_console_quits_cleanly_on_ctrl_c_and_end_of_input(hub_url, stop):
    child = _spawn(hub_url)
    child.logfile_read = transcript = io.StringIO()
    try:
        child.sendintr() if stop == "ctrl-c" else child.sendeof()
        child.expect_exact("feedback console closed")
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)
    assert child.exitstatus == 0 and child.signalstatus is None
    assert "Traceback" not in transcript.getvalue()
    assert "KeyboardInterrupt" not in transcript.getvalue()


def test_console_in_a_pipe_prints_plain_lines(hub_url):
    r = subprocess.run(
        [*HRC, "feedback", "--lcm-url", hub_url],
        input="x\n3\n",
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert "\x1b" not in r.stdout and "task number>" not in r.stdout
    assert lines[1] == "robot: no robot state yet"
    assert any(s.startswith("refused: 'x' is not a task number") for s in lines)
    assert any(s.startswith("refused: no robot decision seen yet") for s in lines)
    assert lines[-1] == "feedback console closed"


def test_console_without_a_hub_says_so():
    r = subprocess.run(
        [*HRC, "feedback", "--lcm-url", f"tcpq://127.0.0.1:{free_port()}"],
        input="",
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 1
    assert "hrc feedback: error: cannot open LCM at 'tcpq://127.0.0.1:" in r.stderr
    assert "is the hub running?" in r.stderr


def test_console_says_when_the_hub_goes_away():
    hub, url = _start_hub()
    try:
        child = _spawn(url)
    finally:
        hub.terminate()
        hub.wait(timeout=10)
    try:
        child.expect_exact(f"hrc feedback: error: lost LCM at '{url}'")
        child.expect_exact("did the hub stop?")
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)
    assert child.exitstatus == 1
