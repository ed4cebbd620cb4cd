"""Files: nothing half-written, nothing silently lost (docs/files.md).

Crafted and damaged LCM logs, recordings too big or not text, bundles out of bounds,
output folders locked, runs killed part-way.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import hrc_cpp
import lcm
import numpy as np
import pytest
from conftest import CENTRES, TEST_DATA, synth_wrist, task_order
from hrc_cpp import msg
from hrc_cpp._core import sim
from hrc_cpp.analysis import logs
from hrc_cpp.bundle.model import CellModel, lock_path, output_lock
from hrc_cpp.cli.main import main
from hrc_cpp.recordings import io, lcmlog
from hrc_cpp.runs import config, profiles, study

FIXTURE = TEST_DATA / "cell_small.lcmlog"
HEADER = struct.Struct(">Iqqii")
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}


def hrc(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """``hrc ARGS`` in a child process: a crash shows as a negative return code."""
    return subprocess.run(
        [sys.executable, "-m", "hrc_cpp.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
    )


def event_bytes(number: int, utime: int, channel: str, data: bytes) -> bytes:
    ch = channel.encode()
    return HEADER.pack(0xEDA1DA01, number, utime, len(ch), len(data)) + ch + data


def recording(seed: int = 0, cycles: int = 3) -> tuple[np.ndarray, np.ndarray]:
    t, xyz, _ = synth_wrist(CENTRES, task_order(np.random.default_rng(seed), cycles), seed=seed)
    return t, xyz


def write_csv(path: Path, t: np.ndarray, xyz: np.ndarray) -> Path:
    np.savetxt(path, np.column_stack([t, xyz]), delimiter=",", header="t,x,y,z", comments="")
    return path


# -- LCM logs: headers checked before any length is trusted ----------------------------


def test_reader_agrees_with_liblcm_on_the_fixture():
    with lcmlog.EventReader(FIXTURE) as r:
        ours = list(r)
    ref = list(lcm.EventLog(str(FIXTURE), "r"))
    assert len(ours) == len(ref) == 69
    for a, b in zip(ours, ref, strict=True):
        assert (a.number, a.timestamp, a.channel, a.data) == (
            b.eventnum,
            b.timestamp,
            b.channel,
            b.data,
        )
    offsets = [e.offset for e in ours]
    sizes = [28 + len(e.channel) + len(e.data) for e in ours]
    assert offsets == list(np.cumsum([0, *sizes[:-1]]))  # events lie back to back
    assert offsets[-1] + sizes[-1] == FIXTURE.stat().st_size


def crafted_log(tmp_path: Path, data_len: int = 0x7FFFFFFF) -> tuple[Path, int]:
    """Three good events, then a header claiming ``data_len`` bytes; returns the path and
    the offset of the bad header (hand-computed from the event sizes)."""
    good = b"".join(event_bytes(i, 1_000 * i, "HRC_X", bytes(10)) for i in range(3))
    bad = HEADER.pack(0xEDA1DA01, 3, 3_000, 5, data_len) + b"HRC_X" + bytes(40)
    path = tmp_path / "crafted.lcmlog"
    path.write_bytes(good + bad)
    assert len(good) == 3 * (28 + 5 + 10)
    return path, len(good)


def test_a_header_claiming_2gb_stops_reading_at_its_offset(tmp_path):
    path, bad_at = crafted_log(tmp_path)
    with lcmlog.EventReader(path) as r:
        assert [e.number for e in r] == [0, 1, 2]
    assert r.damage.offset == bad_at == 129
    assert "2147483647 bytes of channel and data but only 45 bytes are left" in r.damage.reason
    log = logs.read(path)
    assert (log.events, log.truncated, log.damage.offset) == (3, True, 129)


@pytest.mark.parametrize("command", ["summary", "export", "timeline"])
def test_hrc_log_on_a_crafted_header_does_not_crash(tmp_path, command):
    path, _ = crafted_log(tmp_path)
    extra = {"summary": [], "export": ["--out", str(tmp_path / "x")]}.get(
        command, ["--out", str(tmp_path / "t.png")]
    )
    p = hrc("log", command, str(path), *extra)
    assert p.returncode in (0, 1), p.stderr  # liblcm's reader segfaulted here (-11)
    assert "Traceback" not in p.stderr
    if command == "summary":
        assert p.returncode == 0 and "3 events" in p.stdout and "cut short" in p.stdout
    if command == "export":  # a damaged log is refused (test_export_of_a_log_cut_...)
        assert p.returncode == 1 and "corrupt event at byte 129" in p.stderr
    if command == "timeline":  # HRC_X is not a channel a timeline is drawn from
        assert p.stderr.startswith("hrc log timeline: error: ")


@pytest.mark.parametrize(
    ("tail", "reason"),
    [
        (HEADER.pack(0x12345678, 0, 0, 5, 1) + b"HRC_Xz", "no sync word 0xEDA1DA01"),
        (HEADER.pack(0xEDA1DA01, 0, 0, 5, -1) + b"HRC_X", "claims 5 + -1 bytes"),
        (HEADER.pack(0xEDA1DA01, 0, 0, 0, 1) + b"z", "channel length 0 is outside"),
        (HEADER.pack(0xEDA1DA01, 0, 0, 64, 0) + b"C" * 64, "channel length 64 is outside"),
        (HEADER.pack(0xEDA1DA01, 0, 0, 2, 0) + b"\xff\xfe", "not UTF-8"),
        (HEADER.pack(0xEDA1DA01, 0, 0, 5, 1)[:20], "inside an event header (20 of 28"),
    ],
)
def test_each_kind_of_damage_is_named(tmp_path, tail, reason):
    path = tmp_path / "d.lcmlog"
    good = event_bytes(0, 5, "HRC_X", b"abc")
    path.write_bytes(good + tail)
    with lcmlog.EventReader(path) as r:
        assert len(list(r)) == 1
    assert r.damage.offset == len(good)
    assert reason in r.damage.reason


def test_a_log_cut_at_any_byte_yields_exactly_the_whole_events(tmp_path):
    data = FIXTURE.read_bytes()
    with lcmlog.EventReader(FIXTURE) as r:
        ends = [e.offset + 28 + len(e.channel) + len(e.data) for e in r]
    rng = np.random.default_rng(3)
    for cut in [0, 1, 27, 28, *rng.integers(0, len(data), 40).tolist(), len(data)]:
        p = tmp_path / "cut.lcmlog"
        p.write_bytes(data[:cut])
        with lcmlog.EventReader(p) as r:
            n = len(list(r))
        assert n == sum(e <= cut for e in ends)
        assert (r.damage is None) == (cut in (0, *ends))


def test_export_of_a_log_cut_inside_an_event_is_refused_unless_allow_partial(tmp_path, capsys):
    data = FIXTURE.read_bytes()
    with lcmlog.EventReader(FIXTURE) as r:
        events = list(r)
    cut_event = events[40]
    assert len(cut_event.data) > 1
    cut = cut_event.offset + 28 + len(cut_event.channel) + len(cut_event.data) // 2
    path = tmp_path / "cut.lcmlog"
    path.write_bytes(data[:cut])  # as a logger killed while writing event 40 leaves it
    out = tmp_path / "x"
    assert main(["log", "export", str(path), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(
        f"hrc log export: error: {path}: corrupt event at byte {cut_event.offset}: "
    )
    assert "nothing exported: pass --allow-partial to export the 40 whole event(s)" in err
    assert not out.exists()  # no tables that look whole

    assert main(["log", "export", str(path), "--out", str(out), "--allow-partial"]) == 0
    captured = capsys.readouterr()
    assert f"warning: {path}: corrupt event at byte {cut_event.offset}: " in captured.err
    assert "exported the 40 whole event(s) before byte" in captured.err
    whole = tmp_path / "whole.lcmlog"
    whole.write_bytes(data[: cut_event.offset])  # the events before the damage, undamaged
    assert main(["log", "export", str(whole), "--out", str(tmp_path / "ref")]) == 0
    assert capsys.readouterr().err.count("warning") == 0
    got = {f.name: f.read_bytes() for f in out.iterdir()}
    assert got and got == {f.name: f.read_bytes() for f in (tmp_path / "ref").iterdir()}
    assert sorted(captured.out.split()) == sorted(str(out / name) for name in got)


def skeleton_log(path: Path, seed: int = 0) -> tuple[Path, int]:
    """A camera's log of a recorded wrist: skeleton_t on HRC_SKELETON, only the right wrist
    seen (the other joints NaN, confidence 0)."""
    t, xyz = recording(seed)
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for i, (ti, w) in enumerate(zip(t + 1.0, xyz, strict=True)):
        s = msg.skeleton_t()
        s.utime, s.frame, s.num_joints = round(ti * 1e6), i, sim.NUM_JOINTS
        s.position = [[math.nan] * 3 for _ in range(sim.NUM_JOINTS)]
        s.confidence = [0.0] * sim.NUM_JOINTS
        s.position[sim.RIGHT_WRIST], s.confidence[sim.RIGHT_WRIST] = list(w), 0.9
        log.write_event(s.utime, logs.SKELETON, s.encode())
    log.close()
    return path, len(t)


def test_read_lcm_log_keeps_the_frames_before_a_corrupt_tail(tmp_path):
    path, n = skeleton_log(tmp_path / "s.lcmlog")
    whole = path.stat().st_size
    with open(path, "ab") as f:
        f.write(HEADER.pack(0xEDA1DA01, n, 0, 12, 0x7FFFFFF0) + b"HRC_SKELETON")
    tr = io.read_lcm_log(path)
    assert tr.report.frames_read == n
    assert tr.report.damage.startswith(f"corrupt event at byte {whole}:")
    assert f"read stopped at the corrupt event at byte {whole}" in tr.report.summary()
    ref = io.read_lcm_log(skeleton_log(tmp_path / "ref.lcmlog")[0])
    np.testing.assert_array_equal(tr.wrist, ref.wrist)


@pytest.mark.slow
def test_hrc_fit_on_a_crafted_log_does_not_crash(tmp_path):
    path, bad_at = crafted_log(tmp_path)
    p = hrc("fit", str(path), "--out", str(tmp_path / "m"), "--quiet")
    assert p.returncode == 1, p.stderr
    assert p.stderr.startswith("hrc fit: error: ")
    assert f"before the corrupt event at byte {bad_at}" in p.stderr


# -- recordings: bounded memory, bounded lines, text only, units -----------------------


def test_block_parsing_equals_a_whole_file_parse(tmp_path, monkeypatch):
    monkeypatch.setattr(io, "_BLOCK_BYTES", 97)  # many blocks, lines cut across blocks
    rng = np.random.default_rng(7)
    rows = rng.normal(0.0, 0.3, (300, 18))
    rows[50] = np.nan
    txt = tmp_path / "trial.txt"
    np.savetxt(txt, rows, fmt="%.6f")
    tr = io.read_human_assembly(txt, spike_m=10.0)
    keep = np.isfinite(rows[:, 3])
    np.testing.assert_array_equal(tr.wrist, np.loadtxt(txt)[keep, 3:6])
    assert tr.report.frames_read == 300 and tr.report.nan_rows == 1

    t = np.arange(300) / 30.0
    csv_path = write_csv(tmp_path / "w.csv", t, rows[:, :3])
    with open(csv_path, "a") as f:
        f.write("\n10.1,0.1,,0.2\n")  # a blank row (skipped) and an empty cell (NaN)
    tr = io.read_csv(csv_path, spike_m=10.0)
    assert tr.report.frames_read == 301 and tr.report.nan_rows == 2
    np.testing.assert_array_equal(tr.wrist, rows[keep, :3])


def clean_by_hand(t, w, spike_m):
    """clean_wrist's three rules, one frame at a time (the reference)."""
    seen = [i for i in range(len(t)) if all(np.isfinite(w[i]))]
    fresh = [i for j, i in enumerate(seen) if j == 0 or any(w[i] != w[seen[j - 1]])]
    n = len(fresh)
    keep = []
    for j, i in enumerate(fresh):
        window = [fresh[min(max(j + d, 0), n - 1)] for d in range(-2, 3)]
        med = np.median(w[window], axis=0)
        if n < 5 or np.linalg.norm(w[i] - med) <= spike_m:
            keep.append(i)
    return keep, len(t) - len(seen), len(seen) - n, n - len(keep)


@pytest.mark.parametrize("block", [1, 4, 7, 1 << 18])
def test_clean_in_blocks_equals_the_frame_by_frame_rules(monkeypatch, block):
    monkeypatch.setattr(io, "_CLEAN_BLOCK", block)
    rng = np.random.default_rng(block)
    n = 60
    w = np.cumsum(rng.normal(0, 0.005, (n, 3)), axis=0)
    w[rng.choice(n, 6, replace=False)] = np.nan
    for i in rng.choice(np.arange(1, n), 8, replace=False):
        w[i] = w[i - 1]  # repeats (some after a NaN row: compared with the last seen)
    w[rng.choice(n, 5, replace=False)] += 0.3  # dropouts
    t = np.arange(n) / 30.0
    tr = io.clean_wrist(t, w, io.ReadReport(frames_read=n))
    keep, nan, rep, drop = clean_by_hand(t, w, io.DEFAULT_SPIKE_M)
    np.testing.assert_array_equal(tr.t, t[keep])
    np.testing.assert_array_equal(tr.wrist, w[keep])
    assert (tr.report.nan_rows, tr.report.repeated, tr.report.dropouts) == (nan, rep, drop)


@pytest.mark.parametrize(
    ("line", "match"),
    [("1,2,3\n", ":205: 3 columns"), ("1,2,x,4\n", ":205: not a number: 'x'")],
)
def test_csv_errors_name_the_line_in_a_later_block(tmp_path, monkeypatch, line, match):
    monkeypatch.setattr(io, "_BLOCK_BYTES", 101)
    p = tmp_path / "w.csv"
    lines = ["t,x,y,z\n"] + [f"{i / 30},0.1,0.2,0.3\n" for i in range(203)] + [line]
    p.write_text("".join(lines))
    with pytest.raises(hrc_cpp.InputError, match=match):
        io.read_csv(p)


PEAK_RSS = """
import resource, sys
from hrc_cpp.recordings import io
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
tr = io.read_human_assembly(sys.argv[1], spike_m=10.0)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(len(tr), (after - before) / 1024)
"""


def test_reading_a_long_recording_takes_memory_for_the_wrist_only(tmp_path):
    # 4e5 rows of 18 numbers: read as Python lists they took > 200 MB; the wrist
    # columns are 10 MB (bench/fit_memory.py measures a 1e7-row fit).
    n = 400_000
    rng = np.random.default_rng(1)
    rows = np.round(rng.uniform(-0.5, 0.5, (n, 18)), 3)
    txt = tmp_path / "long.txt"
    np.savetxt(txt, rows, fmt="%.3f")
    p = subprocess.run(
        [sys.executable, "-c", PEAK_RSS, str(txt)], capture_output=True, text=True, env=ENV
    )
    assert p.returncode == 0, p.stderr
    frames, grown_mb = p.stdout.split()
    assert int(frames) > 0.99 * n
    assert float(grown_mb) < 120.0


def test_fit_on_dev_zero_is_a_clear_error(tmp_path):
    p = hrc("fit", "/dev/zero", "--out", str(tmp_path / "m"), timeout=30)
    assert p.returncode == 1
    assert p.stderr.startswith("hrc fit: error: /dev/zero: binary data (a NUL byte)")


def test_a_line_without_end_is_an_error(tmp_path):
    p = tmp_path / "one_line.txt"
    p.write_bytes(b"1 " * 100_000)
    with pytest.raises(hrc_cpp.InputError, match="line longer than 65536 bytes"):
        io.read_human_assembly(p)


def test_millimetres_are_detected_and_converted(tmp_path):
    t, xyz = recording(1)
    mm = write_csv(tmp_path / "mm.csv", t, xyz * 1000.0)
    with pytest.raises(hrc_cpp.InputError, match="looks like millimetres: pass --units mm"):
        io.read_csv(mm)
    assert main(["fit", str(mm), "--out", str(tmp_path / "bad"), "--quiet"]) == 1
    out = tmp_path / "model"
    assert main(["fit", str(mm), "--units", "mm", "--out", str(out), "--quiet"]) == 0
    means = np.array([s.mean for s in CellModel.load(out).skts])
    assert means.shape == (4, 3)
    for c in CENTRES:  # every true work area has an SKT within 1 cm
        assert np.min(np.linalg.norm(means - c, axis=1)) < 0.01
    np.testing.assert_allclose(
        io.read_csv(mm, units="mm").wrist,
        io.read_any(write_csv(tmp_path / "m.csv", t, xyz)).wrist,
        rtol=1e-12,
    )


def test_bundle_is_saved_before_the_picture(tmp_path, monkeypatch):
    from hrc_cpp.analysis import plots

    t, xyz = recording(2)
    rec = write_csv(tmp_path / "r.csv", t, xyz)
    drawn = []

    def fail(model, trajectories=(), path=None):
        drawn.append(max(len(tr) for tr in trajectories))
        raise MemoryError("drawing")

    monkeypatch.setattr(plots, "trajectory_png", fail)
    out = tmp_path / "m"
    assert main(["fit", str(rec), "--out", str(out), "--quiet"]) == 1
    assert CellModel.load(out).num_skts == 4  # the fit is kept
    assert not (out / "trajectory.png").exists()
    assert drawn == [len(t)]


def test_long_trajectories_are_thinned_for_the_picture():
    from hrc_cpp.cli.model import MAX_DRAWN_POINTS, _thinned

    n = 3 * MAX_DRAWN_POINTS + 7
    tr = io.Trajectory(np.arange(n) / 30.0, np.zeros((n, 3)))
    thin = _thinned(tr)
    assert MAX_DRAWN_POINTS // 2 < len(thin) <= MAX_DRAWN_POINTS
    assert thin.t[0] == 0.0


# -- bundles: plausible values, bounded JSON -------------------------------------------


def bundle(tmp_path: Path) -> Path:
    from test_model import random_model

    return random_model(0).save(tmp_path / "b")


def test_a_null_hrc_version_is_not_saved(tmp_path):
    from test_model import random_model

    m = random_model(1)
    m.hrc_version = None
    with pytest.raises(hrc_cpp.ModelError, match="hrc_version"):
        m.save(tmp_path / "b")
    assert not (tmp_path / "b").exists()


def test_deeply_nested_json_is_a_clear_error(tmp_path):
    d = tmp_path / "b"
    d.mkdir()
    (d / "cell_model.json").write_text("[" * 100_000 + "]" * 100_000)
    p = hrc("show", str(d))
    assert p.returncode == 1
    assert p.stderr == (
        f"hrc show: error: {d}/cell_model.json: JSON nested too deeply to be a cell model; "
        "re-run hrc fit\n"
    )


# -- output folders: one writer at a time, no stale temporaries ------------------------

HOLD = """
import sys, time
from hrc_cpp.bundle.model import output_lock
with output_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(60)
"""


def test_a_second_writer_to_a_locked_folder_fails_clearly(tmp_path):
    rec = write_csv(tmp_path / "r.csv", *recording(0))
    out = tmp_path / "m"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True, env=ENV
    )
    try:
        assert holder.stdout.readline() == "held\n"
        p = hrc("fit", str(rec), "--out", str(out), "--quiet")
        assert p.returncode == 1
        assert p.stderr.startswith(
            f"hrc fit: error: {out} is being written by another hrc process (pid {holder.pid}"
        )
        assert "wait for it to finish or write to another --out" in p.stderr
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()
    assert main(["fit", str(rec), "--out", str(out), "--quiet"]) == 0  # the lock went with it
    assert not lock_path(out).exists()


def test_stale_temporaries_of_a_killed_writer_are_removed(tmp_path):
    old = [tmp_path / ".m.tmp-dead1", tmp_path / ".m.old-dead2"]
    for d in old:
        (d / "bundle").mkdir(parents=True)
        os.utime(d, (time.time() - 3600,) * 2)
    other = tmp_path / ".other.tmp-x"
    other.mkdir()
    with output_lock(tmp_path / "m"):
        assert not any(d.exists() for d in old)
        with output_lock(tmp_path / "m"):  # re-entrant in one process
            pass
    assert other.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".other.tmp-x"]


def test_fit_to_a_folder_of_other_files_fails_before_fitting(tmp_path, monkeypatch, capsys):
    from hrc_cpp.fitting import fit

    rec = write_csv(tmp_path / "r.csv", *recording(0))
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("mine")
    monkeypatch.setattr(fit, "fit_cell_model", lambda *a, **k: pytest.fail("fitted"))
    assert main(["fit", str(rec), "--out", str(tmp_path / "notes"), "--quiet"]) == 1
    assert "is not a cell-model bundle; refusing to replace it" in capsys.readouterr().err
    assert (tmp_path / "notes" / "todo.txt").read_text() == "mine"
    monkeypatch.undo()
    (tmp_path / "empty").mkdir()
    assert main(["fit", str(rec), "--out", str(tmp_path / "empty"), "--quiet"]) == 0


def test_outputs_get_ordinary_permissions(tmp_path):
    rec = write_csv(tmp_path / "r.csv", *recording(0))
    out = tmp_path / "m"
    mask = os.umask(0o027)
    try:
        assert main(["fit", str(rec), "--out", str(out), "--quiet"]) == 0
        assert main(["log", "export", str(FIXTURE), "--out", str(tmp_path / "x")]) == 0
    finally:
        os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o750  # not tempfile's 0700 / 0600
    for f in [*out.iterdir(), *(tmp_path / "x").iterdir()]:
        assert f.stat().st_mode & 0o777 == 0o640, f


def test_killed_fit_leaves_no_temporaries_after_the_next(tmp_path):
    rec = write_csv(tmp_path / "r.csv", *recording(0))
    out = tmp_path / "m"
    assert main(["fit", str(rec), "--out", str(out), "--quiet"]) == 0
    (tmp_path / ".m.tmp-killed").mkdir()
    os.utime(tmp_path / ".m.tmp-killed", (1.0, 1.0))
    assert main(["fit", str(rec), "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m", "r.csv"]


# -- names and error lines -------------------------------------------------------------


@pytest.mark.parametrize("name", ["../../evil", "/tmp/evil", "a/b", "..", ".hidden", "x" * 65, ""])
def test_profile_names_are_plain_folder_names(name):
    text = f'[[profiles]]\nbase = "average"\nname = {json.dumps(name)}\n'
    with pytest.raises(config.ConfigError, match=r"profiles\[0\]"):
        config.loads(text)
    if name:
        with pytest.raises(hrc_cpp.InputError, match="not a plain folder name"):
            profiles.load({"base": "average", "name": name})


def test_run_config_from_dev_zero_is_a_clear_error():
    with pytest.raises(config.ConfigError, match="/dev/zero: larger than 1024 kB"):
        config.load("/dev/zero")


def test_shipped_and_usual_names_pass():
    for name in [*config.shipped_profiles(), "subject_3", "S-1.v2"]:
        assert config.name_problem(name) is None


def test_error_lines_name_the_command_and_the_file(tmp_path, capsys):
    assert main(["show", str(tmp_path / "nope")]) == 1
    assert capsys.readouterr().err == (
        f"hrc show: error: {tmp_path / 'nope'}: no cell_model.json; is this a cell-model bundle?\n"
    )
    junk = tmp_path / "junk.lcmlog"
    junk.write_bytes(b"not a log at all, just text")
    assert main(["log", "export", str(junk), "--out", str(tmp_path / "x")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"hrc log export: error: {junk} is not an LCM log: no whole event")
    assert "no sync word" in err


def test_no_message_names_a_command_that_does_not_exist():
    from hrc_cpp._core import runtime

    rc = runtime.RunConfig()
    rc.mode = "rule_based"
    with pytest.raises(hrc_cpp.ModelError, match=r"\(hrc fit\)"):
        runtime.EmbeddedRun(rc).run()
    repo = Path(__file__).resolve().parents[2]
    for tree in ("cpp", "python"):
        for f in (repo / tree).rglob("*.[ch]*"):
            assert "hrc model fit" not in f.read_text(errors="replace"), f
        for f in (repo / tree).rglob("*.py"):
            assert "hrc model fit" not in f.read_text(), f


# -- hrc run: a new folder moved into place; partial runs marked -----------------------

RUN_TOML = textwrap.dedent(
    """\
    mode = "operator"
    seed = {seed}
    task_time_limit_s = 20.0
    profiles = ["average"]
    [tasks]
    demonstration = 0
    evaluation = {tasks}
    """
)


def results_agree_with_logs(out: Path) -> list[dict]:
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        assert Path(r["log"]).parent.parent.parent == out
        assert logs.summary(r["log"]).events == int(r["logged_events"])
    return rows


@pytest.mark.slow
def test_run_killed_over_an_earlier_run_leaves_it_whole(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text(RUN_TOML.format(seed=1, tasks=1))
    out = tmp_path / "out"
    assert main(["run", "--config", str(cfg), "--out", str(out)]) == 0
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert len(results_agree_with_logs(out)) == 1

    cfg.write_text(RUN_TOML.format(seed=2, tasks=3))
    assert main(["run", "--config", str(cfg), "--out", str(out)]) == 1  # not empty
    child = subprocess.Popen(
        [sys.executable, "-m", "hrc_cpp.cli.main", "run", "--config", str(cfg), "--out", str(out)]
        + ["--force"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=ENV,
    )
    try:
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob(".out.tmp-*/average/evaluation/task_00.png")):
            assert time.monotonic() < deadline and child.poll() is None
            time.sleep(0.05)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    (work,) = tmp_path.glob(".out.tmp-*")
    assert (work / "PARTIAL").is_file()

    assert main(["run", "--config", str(cfg), "--out", str(out), "--force"]) == 0
    assert not work.exists() and not (out / "PARTIAL").exists()
    rows = results_agree_with_logs(out)
    assert [r["status"] for r in rows] == ["complete"] * 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "run.toml"]


@pytest.mark.slow
def test_run_stopped_by_sigterm_keeps_its_finished_tasks(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text(RUN_TOML.format(seed=4, tasks=3))
    out = tmp_path / "out"
    child = subprocess.Popen(
        [sys.executable, "-m", "hrc_cpp.cli.main", "run", "--config", str(cfg), "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".out.tmp-*/average/evaluation/task_00.png")):
        assert time.monotonic() < deadline and child.poll() is None
        time.sleep(0.05)
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=60)
    assert child.returncode == 130, err
    assert "finished task(s) are in" in err and "hrc run: interrupted" in err
    assert not out.exists() and not list(tmp_path.glob(".out.tmp-*"))
    partial = tmp_path / "out.partial"
    assert (partial / "PARTIAL").is_file()
    rows = results_agree_with_logs(partial)
    assert 1 <= len(rows) < 3 and {r["status"] for r in rows} == {"partial"}


def test_force_replaces_only_an_earlier_run(tmp_path):
    cfg = config.loads(RUN_TOML.format(seed=3, tasks=1))
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(hrc_cpp.HrcError, match="no results.csv: it is not an earlier run"):
        study.run(cfg, tmp_path, pictures=False, quiet=True, force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


@pytest.mark.slow
def test_run_stopped_by_an_error_marks_its_partial_output(tmp_path, monkeypatch):
    cfg = config.loads(RUN_TOML.format(seed=3, tasks=2))
    real, calls = study.run_task, []

    def second_fails(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise hrc_cpp.HrcError("the sim broke")
        return real(*a, **kw)

    monkeypatch.setattr(study, "run_task", second_fails)
    out = tmp_path / "out"
    with pytest.raises(hrc_cpp.HrcError, match="the sim broke"):
        study.run(cfg, out, pictures=False, quiet=True)
    assert not out.exists()
    partial = tmp_path / "out.partial"
    assert (partial / "PARTIAL").is_file()
    (row,) = results_agree_with_logs(partial)
    assert row["status"] == "partial"
