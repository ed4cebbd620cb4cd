"""Logs as pandas DataFrames (hrc_cpp.analysis.logs.frames), their export, and the ``hrc`` command
line around them: help texts, -v / -q, Ctrl-C in ``hrc run``, results.csv's task_index."""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import lcm
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from hrc_cpp import msg
from hrc_cpp.analysis import logs
from hrc_cpp.cli import main as cli
from hrc_cpp.runs import study
from hypothesis import given, settings
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}

# The log the tests write: message times from T0, receive times 1 h later (another clock).
T0 = 7_000_000  # [us]
RECV = 3_600_000_000  # receive time minus message time [us]
N_FRAMES = 4


def joint_xyz(i: int, j: int) -> list[float]:
    """Position of joint j in frame i [m]: known values to find in the columns."""
    return [0.01 * j + i, 0.5 + 0.01 * j, 1.0 - 0.01 * j]


def write_log(path: Path) -> Path:
    log = lcm.EventLog(str(path), "w", overwrite=True)
    d = msg.selection_decision_t()  # the first message of the log: t = 0
    d.utime, d.decision_id, d.mode, d.task = T0, 1, 3, 4  # after learning, retrieve WS4
    d.num_tasks, d.executable, d.priority = 4, [False, True, False, True], [0.0, 0.5, 0.0, 2.0]
    d.reason = "test"
    log.write_event(T0 + RECV, "HRC_DECISION", d.encode())
    for i in range(N_FRAMES):
        s = msg.skeleton_t()
        s.utime, s.frame, s.num_joints = T0 + 500_000 + 40_000 * i, 10 + i, 18
        s.position = [joint_xyz(i, j) for j in range(18)]
        if i == 0:
            s.position[17] = [float("nan")] * 3  # the left ear not seen
        s.confidence = [0.5] * 18
        log.write_event(s.utime + RECV, "HRC_SKELETON", s.encode())
    for task in (-2, 3, 7):  # task 2 failed; retrieve WS3; a number no constant names
        r = msg.robot_state_t()
        r.utime, r.num_joints, r.task = T0 + 2_000_000, 3, task
        r.q, r.qd, r.tau = [0.1, 0.2, 0.3], [0.0] * 3, [0.0] * 3
        r.y, r.y_ref, r.wrench = [0.4, 0.5, 1.5], [0.0] * 3, [1.0, 2.0, 3.0]
        log.write_event(r.utime + RECV, "HRC_ROBOT_STATE", r.encode())
    e = msg.access_event_t()
    e.utime, e.skt, e.kind, e.duration_s, e.position = T0 + 3_250_000, 2, 2, 1.25, [1, 2, 3]
    log.write_event(e.utime + RECV, "HRC_ACCESS", e.encode())
    log.close()
    return path


@pytest.fixture
def written(tmp_path):
    return write_log(tmp_path / "known.lcmlog")


def test_frames_known_values(written):
    f = logs.frames(written)
    assert list(f) == ["HRC_DECISION", "HRC_SKELETON", "HRC_ROBOT_STATE", "HRC_ACCESS"]
    sk = f["HRC_SKELETON"]
    # seconds from the first message time (the decision), not from the receive time
    assert sk["t"].tolist() == pytest.approx([0.5, 0.54, 0.58, 0.62])
    assert f["HRC_DECISION"]["t"].tolist() == [0.0]
    assert f["HRC_ACCESS"]["t"].tolist() == pytest.approx([3.25])
    assert sk["log_utime"].tolist() == [T0 + RECV + 500_000 + 40_000 * i for i in range(4)]
    # joints by name: the right wrist is COCO-18 joint 4
    assert sk["r_wrist_x"].tolist() == pytest.approx([0.04 + i for i in range(4)])
    assert sk["r_wrist_y"].tolist() == pytest.approx([0.54] * 4)
    assert np.isnan(sk["l_ear_z"][0]) and sk["l_ear_z"][1:].tolist() == pytest.approx([0.83] * 3)
    assert sk["nose_confidence"].tolist() == [0.5] * 4
    assert not any(c.startswith("position") for c in sk.columns)
    assert sk.attrs["units"]["r_wrist_x"] == "m" and sk.attrs["units"]["t"] == "s"
    assert "nose_confidence" not in sk.attrs["units"]

    d = f["HRC_DECISION"]
    assert d["mode"].tolist() == ["after_learning"] and d["task"].tolist() == ["retrieve_ws4"]
    assert list(d["mode"].cat.categories) == [
        "rule_based",
        "training",
        "after_learning",
        "operator",
    ]
    assert d["executable_supply_container"].tolist() == [True]
    assert d["priority_retrieve_ws4"].tolist() == [2.0]

    r = f["HRC_ROBOT_STATE"]
    assert r["task"].tolist() == ["failed_supply_container", "retrieve_ws3", "7"]
    assert r["y_alpha"].tolist() == [1.5] * 3 and r["wrench_nz"].tolist() == [3.0] * 3
    u = r.attrs["units"]
    assert (u["y_x"], u["y_alpha"], u["wrench_fx"], u["wrench_nz"], u["q_0"]) == (
        "m", "rad", "N", "N m", "rad",
    )  # fmt: skip

    a = f["HRC_ACCESS"]
    assert a["kind"].tolist() == ["exit"] and a["position_z"].tolist() == [3.0]
    assert a.attrs["units"]["duration_s"] == "s"
    assert (a.attrs["channel"], a.attrs["type"]) == ("HRC_ACCESS", "access_event_t")


def test_joint_columns_are_the_cpp_skeletons(written):
    from hrc_cpp._core import sim

    (sk,) = logs.frames(written, channels={"HRC_SKELETON"}).values()
    assert sk["t"][0] == pytest.approx(0.5)  # still from the log's first message
    names = [f"{j}_{a}" for j in sim.JOINT_NAMES for a in "xyz"]
    assert [c for c in sk.columns if c[-2:] in ("_x", "_y", "_z")] == names


@settings(max_examples=25, deadline=None)
@given(
    positions=st.lists(
        st.lists(st.floats(-5, 5), min_size=54, max_size=54), min_size=1, max_size=5
    ),
    tasks=st.lists(st.integers(-6, 8), min_size=1, max_size=8),
    gap_us=st.integers(0, 10**9),
)
def test_frames_give_back_every_value_by_name(tmp_path_factory, positions, tasks, gap_us):
    """Random skeletons and task numbers: each value is found under its joint / label."""
    path = tmp_path_factory.mktemp("prop") / "r.lcmlog"
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for i, flat in enumerate(positions):
        s = msg.skeleton_t()
        s.utime, s.num_joints = gap_us + 1000 * i, 18
        s.position = [flat[3 * j : 3 * j + 3] for j in range(18)]
        s.confidence = [1.0] * 18
        log.write_event(0, "HRC_SKELETON", s.encode())
    for k, task in enumerate(tasks):
        c = msg.robot_cmd_t()
        c.utime, c.decision_id, c.task = 1000 * k, k, task
        log.write_event(0, "HRC_ROBOT_CMD", c.encode())
    log.close()
    f = logs.frames(path)
    sk, cmd = f["HRC_SKELETON"], f["HRC_ROBOT_CMD"]
    t0 = min(gap_us, 0)
    assert sk["t"].tolist() == pytest.approx(
        [(gap_us + 1000 * i - t0) * 1e-6 for i in range(len(positions))]
    )
    for j, joint in enumerate(logs.joint_names()):
        for a, axis in enumerate("xyz"):
            assert sk[f"{joint}_{axis}"].tolist() == [p[3 * j + a] for p in positions]
    names = logs.task_labels()
    assert cmd["task"].tolist() == [names.get(t, str(t)) for t in tasks]
    codes = sorted(set(names) | set(tasks))  # every constant, and the numbers without one
    assert list(cmd["task"].cat.categories) == [names.get(k, str(k)) for k in codes]


def test_parquet_round_trip(written, tmp_path):
    files = logs.export(written, tmp_path / "pq", "parquet")
    assert [f.name for f in files] == sorted(f"{c}.parquet" for c in logs.frames(written))
    for name, df in logs.frames(written).items():
        back = pd.read_parquet(tmp_path / "pq" / f"{name}.parquet")
        pd.testing.assert_frame_equal(back, df)
        assert back.attrs == df.attrs
    schema = pq.read_schema(tmp_path / "pq" / "HRC_SKELETON.parquet")
    assert schema.field("r_wrist_x").metadata == {b"unit": b"m"}
    assert schema.field("t").metadata == {b"unit": b"s"}


def test_csv_export_reads_back(written, tmp_path):
    out = tmp_path / "csv"
    assert cli.main(["log", "export", str(written), "--out", str(out)]) == 0
    units = json.loads((out / "units.json").read_text())
    for name, df in logs.frames(written).items():
        back = pd.read_csv(out / f"{name}.csv")
        assert list(back.columns) == list(df.columns)
        for col in df.columns:
            want = (
                df[col].astype(str) if isinstance(df[col].dtype, pd.CategoricalDtype) else df[col]
            )
            np.testing.assert_array_equal(back[col].to_numpy(), want.to_numpy(), err_msg=col)
        assert units[name] == df.attrs["units"]


def test_units_agree_with_the_lcmtypes_comments():
    """Every field whose .lcm comment gives a unit in brackets has that unit."""
    field = re.compile(r"^\s*\w+\s+(\w+)(?:\[[^\]]*\])*\s*;\s*//(.*)$")
    checked = 0
    for lcm_file in sorted((REPO / "lcmtypes" / "hrc").glob("*.lcm")):
        for line in lcm_file.read_text().splitlines():
            m = field.match(line)
            if not m:
                continue
            units = [u for u in re.findall(r"\[([^\],]+)\]", m.group(2))]
            if units:
                have = logs.UNITS[lcm_file.stem].get(m.group(1))
                assert have in (units[0], tuple(units)), (lcm_file.name, m.group(1), units)
                checked += 1
    assert checked >= 20


def test_a_log_of_other_things_gives_no_frames(tmp_path):
    p = tmp_path / "other.lcmlog"
    log = lcm.EventLog(str(p), "w", overwrite=True)
    log.write_event(1, "FOREIGN", bytes(16))
    log.close()
    assert logs.frames(p) == {}
    assert logs.export(p, tmp_path / "x", "parquet") == []


# -- the command line -------------------------------------------------------------------


def test_every_subcommand_has_a_description_and_shows_defaults():
    parser = cli.build_parser()
    leaves = 0
    for name, p in cli.subparsers(parser):
        assert p.description, f"{name} has no description"
        formatter = p._get_formatter()
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction) or a.nargs == 0:
                continue
            shown = a.metavar or a.dest.upper()
            if not a.choices:  # capitals, as argparse names options: DIR, FILE.png, N
                assert shown.split(".")[0].isupper(), (name, shown)
            if a.option_strings and a.default not in (None, "", [], argparse.SUPPRESS):
                text = formatter._expand_help(a)
                said = str(a.default).removesuffix(".0")
                assert "default" in text or f"({said})" in text, (name, a.option_strings, text)
        leaves += not cli._is_group(p)
    assert leaves >= 16
    log_help = dict(cli.subparsers(parser))["hrc log"].format_help()
    for action in ("summary", "export", "timeline"):
        assert action in log_help.split("positional arguments")[0]  # in the description
        assert re.search(rf"^\s+{action}\s+\S", log_help, re.M)  # and listed with its help


def test_verbosity_flags(written, tmp_path, capsys):
    assert cli.main(["log", "export", str(written), "--out", str(tmp_path / "a")]) == 0
    assert "hrc log export: 5 files" in capsys.readouterr().err
    for argv in (["-q", "log", "export"], ["log", "export", "-q"]):
        assert cli.main([*argv, str(written), "--out", str(tmp_path / "b")]) == 0
        assert capsys.readouterr().err == ""
    import logging

    assert cli.setup_logging(verbose=2) == logging.DEBUG
    assert cli.setup_logging(quiet=1) == logging.WARNING
    assert cli.setup_logging() == logging.INFO


# -- hrc run: Ctrl-C, task_index ----------------------------------------------------------


def test_ctrl_c_stops_after_the_running_task(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text(
        'mode = "operator"\nseed = 5\ntask_time_limit_s = 300.0\nprofiles = ["average"]\n'
        "[tasks]\ndemonstration = 0\nevaluation = 3\n"
    )
    out = tmp_path / "out"
    child = subprocess.Popen(
        [sys.executable, "-m", "hrc_cpp.cli.main", "run", "--config", str(cfg), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".out.tmp-*/average/evaluation/task_00.lcmlog")):
        assert time.monotonic() < deadline and child.poll() is None, child.stderr.read()
        time.sleep(0.02)
    child.send_signal(signal.SIGINT)  # while task 0 runs on the C++ runtime
    stdout, err = child.communicate(timeout=60)
    assert child.returncode == 130, err
    assert "Traceback" not in err and "hrc run: interrupted" in err
    assert "%|" not in err  # no progress bar in a pipe
    assert "the 1 finished task(s) are in" in err
    assert not out.exists() and not list(tmp_path.glob(".out.tmp-*"))
    partial = tmp_path / "out.partial"
    assert (partial / "PARTIAL").is_file()
    with open(partial / "results.csv") as fh:
        (row,) = csv.DictReader(fh)  # task 0 finished and kept, tasks 1-2 never started
    assert (row["status"], row["task_index"]) == ("partial", "0")
    assert Path(row["log"]) == partial / "average" / "evaluation" / "task_00.lcmlog"
    assert logs.summary(row["log"]).events == int(row["logged_events"]) > 0
    assert not (partial / "average" / "evaluation" / "task_01.lcmlog").exists()


def test_task_index_is_the_log_file_number(tmp_path):
    from hrc_cpp.runs import config

    cfg = config.loads(
        'mode = "rule_based"\nseed = 3\ntask_time_limit_s = 20.0\nprofiles = ["average"]\n'
        "[tasks]\ndemonstration = 1\nevaluation = 2\n"
    )
    done = []
    study.run(cfg, tmp_path / "out", pictures=False, quiet=True, on_task=done.append)
    assert len(done) == study.task_count(cfg) == 3
    with open(tmp_path / "out" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["phase"], r["task_index"], r["sim_task_index"]) for r in rows] == [
        ("demonstration", "0", "0"),
        ("evaluation", "0", "1"),
        ("evaluation", "1", "2"),
    ]
    for r in rows:
        assert Path(r["log"]).name == f"task_{int(r['task_index']):02d}.lcmlog"
        assert Path(r["log"]).parent.name == r["phase"]
    assert rows[1]["seed"] == str(cfg.task_seed(0, 1))  # seeded by the sim's index


def test_run_shows_a_progress_bar_on_a_terminal(tmp_path):
    import pexpect

    cfg = tmp_path / "run.toml"
    cfg.write_text(
        'mode = "operator"\nseed = 6\ntask_time_limit_s = 20.0\nprofiles = ["average"]\n'
        "[tasks]\ndemonstration = 0\nevaluation = 2\n"
    )
    argv = ["-m", "hrc_cpp.cli.main", "run", "--config", str(cfg), "--out", str(tmp_path / "out")]
    child = pexpect.spawn(sys.executable, argv, env=ENV, encoding="utf-8", timeout=60)
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0, child.before
    text = child.before
    assert re.search(r"hrc run: 100%\|.*\| 2/2 \[\d\d:\d\d<\d\d:\d\d", text), text  # ETA
    assert "average: operator task 1: access accuracy" in text  # log lines above the bar
