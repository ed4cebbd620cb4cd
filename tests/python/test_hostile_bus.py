"""Hostile messages on the bus of the multi-process cell: the issue's "seen" list published
into a lockstep run through LCM's Java TCP hub. The run completes with the decisions of a
clean embedded run, every process counts what it refused and exits with status 3."""

from __future__ import annotations

import json
import struct
import threading
from pathlib import Path

import lcm
import pytest
from conftest import require_lcm_tools
from hrc_cpp.msg import selection_decision_t, sim_clock_t, skeleton_t
from test_runtime import config, decisions, run_lockstep_cell, runtime, station_model

EXIT_REFUSED = 3  # hrc_runtime: completed, but messages were refused (docs/hostile_messages.md)


def _zero_length_last_string(msg) -> bytes:
    """The encoding of ``msg`` (last field an empty string) with that string's length 0."""
    b = msg.encode()
    assert b[-5:] == b"\x00\x00\x00\x01\x00"
    return b[:-5] + b"\x00\x00\x00\x00"


def _hostile_messages() -> list[tuple[str, bytes]]:
    future = skeleton_t()
    future.utime = 10**15  # ~31 years after the run's clock started
    future.num_joints = 18
    future.position = [[0.4, 0.2, 0.8]] * 18
    future.confidence = [1.0] * 18
    header = bytearray(skeleton_t().encode())  # 32 bytes, num_joints 0
    header[28:32] = struct.pack(">i", 150_000_000)
    end = sim_clock_t()
    end.step = -1
    end.utime = 37_000_000
    end.run_id = 12345  # not the owner's random 64-bit id
    return [
        ("HRC_SIM_CLOCK", _zero_length_last_string(sim_clock_t())),
        ("HRC_SIM_ACK", _zero_length_last_string(sim_clock_t())),
        ("HRC_DECISION", _zero_length_last_string(selection_decision_t())),
        ("HRC_SKELETON", future.encode()),
        ("HRC_SKELETON", bytes(header)),
        ("HRC_SIM_CLOCK", end.encode()),
    ]


def _inject_at_step(url: str, step: int, stop: threading.Event) -> threading.Thread:
    """Publishes the hostile messages once the owner's tick ``step`` is seen on the hub."""
    lc = lcm.LCM(url)
    seen = threading.Event()

    def on_tick(_channel, data):
        try:
            tick = sim_clock_t.decode(data)
        except (ValueError, struct.error):
            return
        if tick.step >= step and not tick.component:
            seen.set()

    lc.subscribe("HRC_SIM_CLOCK", on_tick)

    def loop():
        while not stop.is_set() and not seen.is_set():
            lc.handle_timeout(50)
        if seen.is_set():
            for channel, data in _hostile_messages():
                lc.publish(channel, data)
        # Reading on until the run is over: closed with ticks unread, the socket is reset
        # (RST), and the hub may drop what it had not read yet, the messages above included.
        while not stop.is_set():
            lc.handle_timeout(50)

    t = threading.Thread(target=loop, daemon=True)
    t.start()
    return t


def _without(log: Path, drop: set[bytes]) -> Path:
    """A copy of the LCM log ``log`` without the events whose bytes are in ``drop``."""
    out = log.with_name(log.stem + "-clean.lcmlog")
    w = lcm.EventLog(str(out), "w", overwrite=True)
    for ev in lcm.EventLog(str(log), "r"):
        if ev.data not in drop:
            w.write_event(ev.timestamp, ev.channel, ev.data)
    w.close()
    return out


@pytest.mark.slow
def test_hostile_messages_into_lockstep_processes_leave_the_clean_decisions(tmp_path):
    require_lcm_tools()
    model = station_model(tmp_path / "m")
    seed, duration = 9, 20.0
    embedded_log = tmp_path / "embedded.lcmlog"
    clean = runtime.EmbeddedRun(config(model, seed, duration, embedded_log)).run()
    assert clean.decode_errors == 0 and clean.rejected == 0
    want = decisions(embedded_log)
    assert len(want) > 5

    stop = threading.Event()

    def inject(url: str):
        injector = _inject_at_step(url, 100, stop)  # 1 s into the 20 s run: time to spare

        def joined() -> None:
            stop.set()
            injector.join(timeout=5)
            assert not injector.is_alive()

        return joined

    try:
        run = run_lockstep_cell(tmp_path, "java", model, seed, duration, during=inject)
    finally:
        stop.set()
    assert run.owner.returncode == EXIT_REFUSED, run.owner.stderr
    assert "refused" in run.owner.stderr
    for n, (status, err) in run.followers.items():
        assert status == EXIT_REFUSED, (n, err)
        assert "HRC_SIM_CLOCK" in err and "another run" in err, (n, err)
    names = list(run.followers)
    hub_log = run.log

    hostile = {data for _, data in _hostile_messages()}
    assert decisions(_without(hub_log, hostile)) == want  # the whole run, the same decisions
    summary = {n: json.loads((tmp_path / f"{n}.json").read_text()) for n in names}
    for n, s in summary.items():
        clock = s["messages"]["HRC_SIM_CLOCK"]
        assert (clock["decode_errors"], clock["rejected"]) == (1, 1), n  # zero-length, end
        assert s["sim_duration_s"] == pytest.approx(duration), n
    for n in ("recognizer", "robot"):  # the two that decode skeletons
        assert summary[n]["messages"]["HRC_SKELETON"]["decode_errors"] == 1, n  # huge count
    assert summary["recognizer"]["future_frames"] == 1
    assert summary["recognizer"]["messages"]["HRC_SKELETON"]["rejected"] == 1
    for n, s in summary.items():  # every process tallies the decisions it hears
        assert s["messages"]["HRC_DECISION"]["decode_errors"] == 1, n
    assert summary["worker"]["wrong_decisions"] == clean.wrong_decisions
