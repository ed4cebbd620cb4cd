"""Timeline and summary on message time, checked on a log recorded by Debian's lcm-logger
(receive time = wall clock, message time = sim time), and the figures' legends and labels."""

from __future__ import annotations

import itertools
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from hrc_cpp._core import runtime
from hrc_cpp.analysis import logs, plots, timeline
from hrc_cpp.bundle.model import CellModel
from lcm_hub import free_port, wait_port
from matplotlib.text import Text
from test_view import station_cell_model

DATA = Path(__file__).resolve().parents[1] / "data"
FIXTURE = DATA / "cell_small.lcmlog"
LCM_JAR = Path("/usr/share/java/lcm.jar")
SIM_S, SPEED = 10.0, 5.0


@pytest.fixture(scope="module")
def logger_recording(tmp_path_factory):
    """A 10 s embedded run played by lcm-logplayer at 5x through LCM's TCP hub into
    lcm-logger: the recording's event times are the wall clock."""
    for tool in ("java", "lcm-logger", "lcm-logplayer"):
        assert shutil.which(tool), f"scripts/setup.sh --tests installs {tool}"
    d = tmp_path_factory.mktemp("timeline")
    model = station_cell_model(d / "model")
    cfg = runtime.RunConfig()
    cfg.mode, cfg.model_dir, cfg.seed, cfg.duration_s = "rule_based", str(model), 3, SIM_S
    cfg.stop_when_finished = False
    cfg.profile = {"base": "average", "name": "average"}
    cfg.log_path = str(d / "sim.lcmlog")
    runtime.EmbeddedRun(cfg).run()
    port = free_port()
    url = f"tcpq://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(subprocess.Popen(["java", "-cp", str(LCM_JAR), "lcm.lcm.TCPService",
                                       str(port)], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))  # fmt: skip
        wait_port(port)
        logger = subprocess.Popen(
            ["lcm-logger", f"--lcm-url={url}", "-f", str(d / "rec.lcmlog")],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        procs.append(logger)
        time.sleep(1.0)  # the logger connects and subscribes
        subprocess.run(
            ["lcm-logplayer", f"--lcm-url={url}", "-s", str(SPEED), cfg.log_path],
            check=True,
            timeout=60,
            capture_output=True,
        )
        time.sleep(0.5)
        logger.send_signal(signal.SIGINT)
        logger.wait(timeout=10)
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=10)
    return d / "sim.lcmlog", d / "rec.lcmlog"


@pytest.mark.slow
def test_timeline_of_a_logger_recording_runs_from_zero_to_the_task_length(logger_recording):
    sim, rec = logger_recording
    log = logs.read(rec)
    assert log.events == logs.read(sim).events  # nothing lost through the hub
    receive = [c.first_utime for c in log.channels.values()]
    assert min(receive) > 1.6e15  # wall clock [us], 2020s
    fig = timeline.task_figure(log, profile="average", task=0)
    for ax in fig.axes:
        lo, hi = ax.get_xlim()
        assert lo == 0.0 and hi == pytest.approx(SIM_S, abs=1e-3)
        for line in ax.get_lines():  # every drawn point lies on the task's time axis
            x = np.asarray(line.get_xdata(), dtype=float)
            assert x.size == 0 or (x.min() >= -1e-9 and x.max() <= SIM_S + 1e-9)
    assert "profile average, rule_based, task 0" == fig._suptitle.get_text()


@pytest.mark.slow
def test_summary_gives_message_time_beside_receive_time(logger_recording):
    sim, rec = logger_recording
    s = {c.channel: c for c in logs.summary(rec).channels}
    orig = {c.channel: c for c in logs.summary(sim).channels}
    sk = s["HRC_SKELETON"]
    assert sk.msg_rate_hz == pytest.approx(30.0, rel=0.01)  # the worker's camera rate
    assert sk.rate_hz == pytest.approx(30.0 * SPEED, rel=0.15)  # played 5x faster
    for name, c in s.items():  # message time passes through the hub unchanged
        o = orig[name]
        assert (c.first_msg_utime, c.last_msg_utime, c.timed) == (
            o.first_msg_utime,
            o.last_msg_utime,
            o.timed,
        )
    summ = logs.summary(rec)
    assert summ.msg_duration_s == pytest.approx(SIM_S, abs=1e-6)
    assert summ.duration_s == pytest.approx(SIM_S / SPEED, rel=0.15)
    text = logs.format_summary(summ)
    assert f"{SIM_S:.3f} s of message time" in text
    row = next(line for line in text.splitlines() if line.startswith("HRC_SKELETON"))
    assert row.split()[-3:] == ["30.00", "0.000", f"{SIM_S:.3f}"]


def _texts(fig):
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    found = fig.findobj(Text)
    unique = {id(t): t for t in found if t.get_text().strip() and t.get_visible()}
    return [(t.get_text(), t.get_window_extent(r)) for t in unique.values()]


def test_timeline_figure_legend_title_and_units():
    fig = timeline.task_figure(FIXTURE, profile="skilled", mode="rule_based", task=3)
    assert fig._suptitle.get_text() == "profile skilled, rule_based, task 3"
    legend = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts]
    # the fixture's decisions start tasks 1 and 3 (tests/data/make_fixtures.py)
    assert "decision: task 1 refill blocks" in legend
    assert "decision: task 3 retrieve WS3" in legend
    assert "worker feedback (task number)" in legend
    texts = _texts(fig)
    assert not any("(--)" in t for t, _ in texts)
    fig_box = fig.bbox
    for ax in fig.axes:
        if ax.get_legend():  # legends inside the figure, readable size
            box = ax.get_legend().get_window_extent()
            assert box.x1 <= fig_box.x1 + 1 and box.y0 >= fig_box.y0 - 1
            assert all(t.get_fontsize() >= 9 for t in ax.get_legend().texts)
    # feedback marks are drawn above the task level, apart from the commands' marks
    ax_r = fig.axes[1]
    fb = next(line for line in ax_r.get_lines() if line.get_label().startswith("worker feedback"))
    cmd = next(line for line in ax_r.get_lines() if line.get_label() == "command")
    assert set(np.round(fb.get_ydata(), 6)).isdisjoint(np.round(cmd.get_ydata(), 6))


def test_trajectory_figure_has_a_legend_and_no_overlapping_labels(demo_trajectories, tmp_path):
    model = CellModel.load(station_cell_model(tmp_path / "m"))  # four SKTs 0.1-0.4 m apart
    fig = plots.trajectory_figure(model, demo_trajectories[:2])
    legend = [t.get_text() for t in fig.legends[0].texts]
    assert legend == ["right wrist", "SKT 0 (WS1)", "SKT 1 (WS2)", "SKT 2 (WS3)", "SKT 3 (WS4)"]
    texts = [(t, b) for t, b in _texts(fig) if not t.lstrip("-−").replace(".", "").isdigit()]
    for (ta, a), (tb, b) in itertools.combinations(texts, 2):
        assert not a.overlaps(b), (ta, tb)
    assert plots.png_bytes(fig)[:8] == b"\x89PNG\r\n\x1a\n"


def test_feedback_bursts_become_one_mark_with_a_count():
    from types import SimpleNamespace as F

    fbs = [F(utime=t, correct_task=k) for t, k in
           [(0, 1), (500, 1), (1000, 1), (1200, 2), (5000, 1), (5600, 1)]]  # fmt: skip
    assert timeline.feedback_groups(fbs, min_gap_us=750) == [
        (0, 1000, 1, 3),
        (1200, 1200, 2, 1),
        (5000, 5600, 1, 2),
    ]
    assert timeline.feedback_groups(fbs, min_gap_us=1) == [
        (f.utime, f.utime, f.correct_task, 1) for f in fbs
    ]
