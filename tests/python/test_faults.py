"""Faults in the multi-process cell, as separate hrc_runtime processes through LCM's Java
TCP hub on a free loopback port.

The fault script (one training run): the followers start before their hub; the selector
is killed with kill -9 and started again, and rejoins; the hub is killed and started
again, and every process reconnects; hostile messages of each kind are published. The
run ends by itself, the summaries say what happened, and nothing taught is lost.

A follower killed for good: the owner ends the run for everyone within its ack timeout,
naming it, with exit status 4; every process writes its partial summary.

Wall-clock pacing: the same components paced by real time, the robot measuring the
skeleton-to-command latency, the owner saying the run is not reproducible."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import lcm
from hrc_cpp._core import learning, selection
from hrc_cpp.msg import robot_cmd_t, sim_clock_t
from lcm_hub import LCM_JAR, free_port, wait_port
from test_hostile_bus import _hostile_messages
from test_runtime import _runtime_binary, station_model

EXIT_REFUSED = 3  # completed, but messages were refused
EXIT_ABORTED = 4  # ended early: a participant stopped answering
NAMES = ["worker", "recognizer", "estimator", "selector", "robot"]
RUN_ID = 424242


class Cell:
    """The hub and the processes of one run, all stopped at the end."""

    def __init__(self, tmp: Path, *flags: str):
        """``flags``: hrc_runtime's options for every process, beside the URL and model."""
        self.tmp, self.port = tmp, free_port()
        self.url = f"tcpq://127.0.0.1:{self.port}"
        model = station_model(tmp / "m")
        self.common = ["--lcm", self.url, "--model", str(model), *flags]
        self.hub: subprocess.Popen | None = None
        self.procs: dict[str, subprocess.Popen] = {}
        self.exe = str(_runtime_binary())

    def start_hub(self) -> None:
        self.hub = subprocess.Popen(
            ["java", "-cp", str(LCM_JAR), "lcm.lcm.TCPService", str(self.port)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        wait_port(self.port)

    def kill_hub(self) -> None:
        assert self.hub is not None
        self.hub.send_signal(signal.SIGKILL)
        self.hub.wait(timeout=10)

    def start(self, name: str, *extra: str, tag: str = "") -> subprocess.Popen:
        args = [self.exe, *self.common, "--summary", str(self.tmp / f"{name}{tag}.json"), *extra]
        args += ["--component", "none" if name == "owner" else name]
        with open(self.tmp / f"{name}{tag}.err", "w") as err:
            p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=err, text=True)
        self.procs[name + tag] = p
        return p

    def start_owner(self) -> subprocess.Popen:
        return self.start("owner", "--clock-owner", "--expect", ",".join(NAMES))

    def start_all(self) -> subprocess.Popen:
        """The hub, every component, then the clock owner (returned)."""
        self.start_hub()
        for n in NAMES:
            self.start(n)
        return self.start_owner()

    def stderr(self, key: str) -> str:
        return (self.tmp / f"{key}.err").read_text()

    def summary(self, key: str) -> dict:
        return json.loads((self.tmp / f"{key}.json").read_text())

    def wait_step(self, step: int, timeout_s: float = 120.0) -> None:
        """Returns once the owner runs tick ``step`` (or a later one): its RUN phase is seen
        on the hub (PREPARE comes first, and a follower killed then has run only step - 1)."""
        lc = lcm.LCM(self.url)
        seen = []

        def on_tick(_channel, data):
            tick = sim_clock_t.decode(data)
            if tick.step >= step and not tick.component and tick.phase == sim_clock_t.RUN:
                seen.append(tick.step)

        lc.subscribe("HRC_SIM_CLOCK", on_tick)
        end = time.monotonic() + timeout_s
        while not seen:
            assert time.monotonic() < end, f"the run never reached step {step}"
            lc.handle_timeout(50)

    def stop(self) -> None:
        for p in [*self.procs.values(), self.hub]:
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=10)


def journal_steps(path: Path) -> list[tuple]:
    states = selection.LearningStates(4, 2)
    j = learning.TeachingJournal(str(path), states.num_states, states.num_actions)
    return [(s.decision_id, s.state, s.action, s.next_state, s.taught) for s in j.steps]


def test_fault_script_run_ends_by_itself_and_loses_nothing(tmp_path):
    journal = tmp_path / "teaching.journal"
    cell = Cell(
        tmp_path, "--mode", "training", "--learning", str(journal), "--seed", "5",
        "--profile", "skilled", "--task-index", "8", "--duration", "40", "--no-early-stop",
        "--run-id", str(RUN_ID),
    )  # fmt: skip
    try:
        # Followers before their hub: they wait for it (they used to abort in select()).
        for n in NAMES:
            cell.start(n)
        time.sleep(1.0)
        assert all(p.poll() is None for p in cell.procs.values()), "a follower gave up"
        cell.start_hub()
        owner = cell.start_owner()

        cell.wait_step(1500)
        cell.procs["selector"].send_signal(signal.SIGKILL)
        cell.procs["selector"].wait(timeout=10)
        taught_before = journal_steps(journal)
        assert taught_before, "nothing taught before the kill: kill later"
        time.sleep(0.5)
        cell.start("selector", tag="_restarted")  # joins at the tick the owner repeats

        cell.wait_step(2500)
        cell.kill_hub()
        time.sleep(1.5)
        cell.start_hub()

        cell.wait_step(3200)
        lc = lcm.LCM(cell.url)
        for channel, data in _hostile_messages():
            lc.publish(channel, data)
        outsider = robot_cmd_t()  # a command not from this run's selector
        outsider.task, outsider.decision_id = 1, 999
        lc.publish("HRC_ROBOT_CMD", outsider.encode())

        assert owner.wait(timeout=240) in (0, EXIT_REFUSED), cell.stderr("owner")
        for key, p in cell.procs.items():
            if key in ("owner", "selector"):
                continue
            assert p.wait(timeout=60) in (0, EXIT_REFUSED), f"{key}: {cell.stderr(key)}"
    finally:
        cell.stop()

    joined = cell.stderr("selector_restarted")
    assert "joins the run at step" in joined
    robot = cell.summary("robot")
    assert robot["ended"] == "completed" and not robot["partial"]
    assert robot["sim_duration_s"] == 40.0
    assert robot["hub_reconnects"] >= 1
    assert "reconnected to the LCM hub" in cell.stderr("robot")
    recognizer = cell.summary("recognizer")
    # The hostile messages were refused and counted, not believed: the future frame and
    # the huge header on HRC_SKELETON, the zero-length strings, the spoofed end of run.
    assert recognizer["decode_errors"] + recognizer["rejected"] >= 2
    assert recognizer["future_frames"] >= 1
    assert cell.summary("worker")["rejected"] >= 1  # the spoofed end-of-run tick
    assert robot["messages"]["HRC_ROBOT_CMD"]["rejected"] == 1  # the outsider's command
    # Nothing taught is lost: the killed selector's steps are all still in the journal,
    # first and in order, and the restarted selector appended to it.
    after = journal_steps(journal)
    assert after[: len(taught_before)] == taught_before
    assert cell.summary("selector_restarted")["journal_steps"] == len(after)


def test_follower_killed_for_good_ends_the_run_for_everyone(tmp_path):
    cell = Cell(
        tmp_path, "--seed", "3", "--duration", "120", "--no-early-stop", "--ack-timeout", "2"
    )
    try:
        owner = cell.start_all()
        cell.wait_step(300)
        killed_at = time.monotonic()
        cell.procs["robot"].send_signal(signal.SIGKILL)
        assert owner.wait(timeout=30) == EXIT_ABORTED
        assert time.monotonic() - killed_at < 10
        for n in NAMES[:-1]:
            assert cell.procs[n].wait(timeout=30) == EXIT_ABORTED, cell.stderr(n)
    finally:
        cell.stop()
    assert "robot stopped answering" in cell.stderr("owner")
    for n in NAMES[:-1]:
        s = cell.summary(n)
        assert s["partial"] and s["ended"] == "aborted: robot stopped answering", n
        assert 3.0 <= s["sim_duration_s"] < 120.0
        assert "robot stopped answering" in cell.stderr(n)


def test_wall_clock_run_measures_latency_and_says_it_is_not_reproducible(tmp_path):
    cell = Cell(tmp_path, "--seed", "2", "--duration", "8", "--no-early-stop", "--clock", "wall")
    try:
        t0 = time.monotonic()
        owner = cell.start_all()
        assert owner.wait(timeout=60) == 0, cell.stderr("owner")
        wall = time.monotonic() - t0
        for n in NAMES:
            assert cell.procs[n].wait(timeout=30) == 0, cell.stderr(n)
    finally:
        cell.stop()
    assert 8.0 <= wall < 20.0  # paced: not faster than real time
    assert "not reproducible" in cell.stderr("owner")
    lat = cell.summary("robot")["command_latency_ms"]
    assert lat["count"] >= 1
    # A decision can wait for the selector's next tick and the estimator's: a few ticks.
    assert 0.0 <= lat["p50"] <= lat["p95"] <= lat["max"] < 500.0
    print(f"skeleton-to-command latency: p50 {lat['p50']:.1f} ms, p95 {lat['p95']:.1f} ms")
