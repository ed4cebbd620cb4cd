"""LCM log reading, summary and export on the committed fixture (tests/data/make_fixtures.py)."""

from __future__ import annotations

import csv
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from hrc_cpp import InputError, msg
from hrc_cpp.analysis import logs

DATA = Path(__file__).resolve().parents[1] / "data"
FIXTURE = DATA / "cell_small.lcmlog"

# channel: (type, count, rate [Hz], decode errors), as make_fixtures.py writes them
EXPECTED = {
    "FOREIGN_PING": ("?", 1, 0.0, 1),
    "HRC_ACCESS": ("access_event_t", 4, 3 / 0.9, 0),
    "HRC_CELL": ("cell_state_t", 6, 1.0, 1),
    "HRC_DECISION": ("selection_decision_t", 2, 0.5, 0),
    "HRC_FEEDBACK": ("feedback_t", 1, 0.0, 0),
    "HRC_ROBOT_CMD": ("robot_cmd_t", 2, 0.5, 0),
    "HRC_ROBOT_STATE": ("robot_state_t", 20, 100.0, 0),
    "HRC_SKELETON": ("skeleton_t", 30, 25.0, 0),
    "HRC_TASK_ESTIMATE": ("task_estimate_t", 3, 2.0, 0),
}


def test_summary_exact_counts():
    s = logs.summary(FIXTURE)
    assert s.events == 69
    assert s.decode_errors == 2
    assert not s.truncated
    assert [c.channel for c in s.channels] == sorted(EXPECTED)
    for c in s.channels:
        type_name, count, rate, errors = EXPECTED[c.channel]
        assert (c.type_name, c.count, c.decode_errors) == (type_name, count, errors), c
        assert c.rate_hz == pytest.approx(rate, rel=1e-9)
    cell = next(c for c in s.channels if c.channel == "HRC_CELL")
    assert (cell.first_utime, cell.last_utime) == (1_000_000, 6_000_000)
    assert s.duration_s == pytest.approx(5.0)


def test_format_summary_table():
    text = logs.format_summary(logs.summary(FIXTURE))
    lines = text.splitlines()
    assert "69 events" in lines[0] and "2 decode errors" in lines[0]
    row = next(line for line in lines if line.startswith("HRC_SKELETON"))
    assert row.split() == ["HRC_SKELETON", "skeleton_t", "30", "25.00", "0.000", "1.160", "0"] + [
        "25.00",
        "0.000",
        "1.160",
    ]  # the fixture's receive times equal its message times


def test_types_resolved_by_fingerprint_and_channel():
    types = logs.message_types()
    assert len(types) == 9
    assert all(len(ts) == 1 for ts in types.values())  # no two hrc types share a fingerprint
    log = logs.read(FIXTURE)
    (fb,) = log.messages("HRC_FEEDBACK")
    assert type(fb).__name__ == "feedback_t"
    assert (fb.decision_id, fb.robot_task, fb.correct_task) == (2, 3, 4)
    assert all(type(m).__name__ == "robot_cmd_t" for m in log.messages("HRC_ROBOT_CMD"))


def test_read_values_and_frames():
    f = logs.read(FIXTURE).frames()
    sk = f["HRC_SKELETON"]
    assert sk["utime"].tolist() == [1_000_000 + 40_000 * i for i in range(30)]
    assert sk["log_utime"].dtype == np.int64
    assert np.all(np.isnan(sk["l_ear_z"]))
    assert sk["l_ear_confidence"].tolist() == [0.0] * 30
    assert sk["r_wrist_x"].iloc[0] == pytest.approx(0.0, abs=0.03)
    assert sk["r_wrist_x"].iloc[-1] == pytest.approx(-0.40, abs=0.03)
    d = f["HRC_DECISION"]
    assert d["executable_retrieve_ws3"].tolist() == [False, True]
    assert d["human_error"].dtype == bool
    assert d["reason"].tolist() == ["fixture decision 1", "fixture decision 2"]
    # the map objects lcm-gen returns for boolean arrays are materialised: read twice
    assert logs.read(FIXTURE).frames()["HRC_DECISION"]["executable_refill_blocks"].all()


def test_read_only_some_channels_keeps_counts():
    log = logs.read(FIXTURE, channels={"HRC_CELL"})
    assert len(log.messages("HRC_CELL")) == 5
    assert log.messages("HRC_SKELETON") == []
    assert log.channels["HRC_SKELETON"].count == 30


def test_decode_errors_not_raised_but_decode_is_strict():
    good = msg.cell_state_t().encode()
    with pytest.raises(InputError, match="malformed cell_state_t"):
        logs.decode(good[:-3])
    with pytest.raises(InputError, match="left over"):
        logs.decode(good + b"\0")
    with pytest.raises(InputError, match="unknown message fingerprint 0123456789abcdef"):
        logs.decode(bytes.fromhex("0123456789abcdef"))
    assert logs.decode(good).assemblies_total == 0


def test_truncated_file_tail_counts_one_error(tmp_path):
    cut = tmp_path / "cut.lcmlog"
    data = FIXTURE.read_bytes()
    cut.write_bytes(data[:-40])
    s = logs.summary(cut)
    assert s.truncated
    assert s.events == 68
    assert s.decode_errors == 2  # the foreign message + the cut-off tail (the last event)
    assert "file cut short" in logs.format_summary(s)


def test_not_a_log(tmp_path):
    junk = tmp_path / "junk.lcmlog"
    junk.write_bytes(b"this is not an lcm log\n" * 10)
    with pytest.raises(InputError, match="is not an LCM log"):
        logs.summary(junk)
    with pytest.raises(InputError, match="no LCM log at"):
        logs.summary(tmp_path / "missing.lcmlog")


def test_empty_log_is_empty(tmp_path):
    import lcm

    p = tmp_path / "empty.lcmlog"
    lcm.EventLog(str(p), "w").close()
    s = logs.summary(p)
    assert (s.events, s.decode_errors, s.channels, s.duration_s) == (0, 0, [], 0.0)


def test_export_csv(tmp_path):
    files = logs.export(FIXTURE, tmp_path / "csv", "csv")
    names = [f.name for f in files]
    assert names == sorted(f"{c}.csv" for c in EXPECTED if c != "FOREIGN_PING") + ["units.json"]
    with open(tmp_path / "csv" / "HRC_CELL.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 5  # the truncated sixth did not decode
    assert [int(r["blocks_ws1"]) for r in rows] == [20, 17, 14, 11, 8]
    assert rows[0]["finished"] == "False"
    with open(tmp_path / "csv" / "HRC_SKELETON.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 30
    assert len(rows[0]) == 2 + 4 + 18 * 3 + 18  # t, log_utime, scalars, position, confidence
    assert math.isnan(float(rows[0]["l_ear_y"]))
    with open(tmp_path / "csv" / "HRC_ROBOT_STATE.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[19]["q_0"]) == pytest.approx(1.9)
    assert rows[19]["task"] == "refill_blocks"


def test_export_parquet(tmp_path):
    import pyarrow.parquet as pq  # scripts/requirements-test.txt

    files = logs.export(FIXTURE, tmp_path, "parquet")
    assert len(files) == 8
    t = pq.read_table(tmp_path / "HRC_DECISION.parquet")
    assert t.num_rows == 2
    assert t.column("reason").to_pylist() == ["fixture decision 1", "fixture decision 2"]
    assert t.column("executable_retrieve_ws3").to_pylist() == [False, True]


def test_export_bad_format(tmp_path):
    with pytest.raises(InputError, match="use one of csv, parquet"):
        logs.export(FIXTURE, tmp_path, "xlsx")


def test_fixture_is_reproducible(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_fixtures", DATA / "make_fixtures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.cell_small(tmp_path / "again.lcmlog")
    assert (tmp_path / "again.lcmlog").read_bytes() == FIXTURE.read_bytes()


def test_random_payload_corruption_never_raises(tmp_path):
    """Seeded sweep: flip bytes in payloads and cut some short. read() never crashes, reports
    every event it was sure to find damaged, never an untouched one, and decodes each
    untouched event to the very message make_fixtures.py wrote."""
    import lcm

    rng = np.random.default_rng(7)
    src = list(lcm.EventLog(str(FIXTURE), "r"))
    # The fixture's own two bad events (make_fixtures.py): a foreign fingerprint and a
    # cell_state_t cut short.
    bad_in_fixture = {("FOREIGN_PING", 1_234_567 + 1_000_000), ("HRC_CELL", 6_000_000)}
    assert {(ev.channel, ev.timestamp) for ev in src} >= bad_in_fixture
    types = {t.__name__: t for t in vars(msg).values() if isinstance(t, type)}
    for trial in range(20):
        p = tmp_path / f"c{trial}.lcmlog"
        out = lcm.EventLog(str(p), "w")
        sure, touched = set(bad_in_fixture), set(bad_in_fixture)
        for ev in src:
            key = (ev.channel, ev.timestamp)
            data = bytearray(ev.data)
            flipped = cut = False
            if rng.random() < 0.3:
                i = int(rng.integers(0, len(data)))
                data[i] ^= int(rng.integers(1, 256))
                flipped = True
                if i < 8:  # the fingerprint: no type matches any more
                    sure.add(key)
            if rng.random() < 0.1:
                data = data[: int(rng.integers(0, len(data) + 1))]
                cut = len(data) < len(ev.data)
                if cut and not flipped:  # every byte of a message is needed
                    sure.add(key)
            if flipped or cut:
                touched.add(key)
            out.write_event(ev.timestamp, ev.channel, bytes(data))
        out.close()
        log = logs.read(p)
        assert log.events == 69
        assert sum(c.count for c in log.channels.values()) == 69
        decoded = {
            (c.name, ts): m
            for c in log.channels.values()
            for ts, m in zip(c.log_utime, c.messages, strict=True)
        }
        reported = {(ev.channel, ev.timestamp) for ev in src} - decoded.keys()
        assert log.decode_errors == len(reported) == 69 - len(decoded)
        assert sure <= reported, (trial, sure - reported)
        assert reported <= touched, (trial, reported - touched)
        for ev in src:
            key = (ev.channel, ev.timestamp)
            if key not in touched:
                m = decoded[key]
                assert type(m) is types[EXPECTED[ev.channel][0]], key
                assert m.encode() == ev.data, key
        assert len(sure) > 2 and len(touched) < 69  # the sweep damages some, spares most
    shutil.rmtree(tmp_path)
