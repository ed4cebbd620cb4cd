"""The runtime through Python: the bound EmbeddedRun and load_cell_model, and the cell run
as separate hrc_runtime processes in lockstep through a TCP hub (LCM's Java TCPService and
``hrc hub``), recorded by Debian's lcm-logger, giving the same decisions as the embedded run."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import lcm
import pytest
from conftest import require, require_lcm_tools
from hrc_cpp import ModelError
from hrc_cpp._core import runtime, selection
from hrc_cpp.msg import robot_cmd_t, selection_decision_t
from lcm_hub import HUBS, free_port, start_hub

STATIONS = {  # default hrc::CellLayout work positions [m]
    "WS1": (-0.40, 0.20, 0.80),
    "WS2": (0.00, -0.10, 0.80),
    "WS3": (0.40, 0.20, 0.80),
    "WS4": (0.30, -0.05, 0.80),
}


def station_model(path: Path, sd: float = 0.05, radius: float = 3.0) -> Path:
    """A cell model with one SKT per work station (stands in for a fitted bundle)."""
    k, c = 4, 2
    counts = [
        [[[0 if n in (cur, prev) else 1 for n in range(k)] for _ in range(c)] for cur in range(k)]
        for prev in range(k + 1)
    ]
    model = {
        "schema_version": 1,
        "hrc_version": "test",
        "skts": [
            {
                "mean": list(p),
                "covariance": [[sd**2, 0, 0], [0, sd**2, 0], [0, 0, sd**2]],
                "access_radius": radius,
                "station": name,
                "weight": 0.25,
            }
            for name, p in STATIONS.items()
        ],
        "tracker": {"hysteresis": 0.15, "min_dwell_s": 0.2, "max_gap_s": 0.5},
        "work_time": {"edges": [[1.0], [5.0], [0.8], [0.8]], "hmm": [None] * 4},
        "markov": {"num_classes": c, "smoothing": 1.0, "counts": counts},
    }
    path.mkdir(parents=True, exist_ok=True)
    (path / "cell_model.json").write_text(json.dumps(model))
    return path


def config(model_dir: Path, seed: int, duration_s: float, log: Path | None = None):
    cfg = runtime.RunConfig()
    cfg.mode = "rule_based"
    cfg.model_dir = str(model_dir)
    cfg.seed = seed
    cfg.duration_s = duration_s
    cfg.stop_when_finished = False
    cfg.profile = {"base": "average", "name": "average"}
    if log is not None:
        cfg.log_path = str(log)
    return cfg


def decisions(log: Path) -> list[tuple]:
    out = []
    for ev in lcm.EventLog(str(log), "r"):
        if ev.channel == "HRC_DECISION":
            d = selection_decision_t.decode(ev.data)
            out.append(
                (
                    d.utime,
                    d.decision_id,
                    d.mode,
                    d.task,
                    d.current_skt,
                    d.estimated_next_skt,
                    d.human_error,
                    tuple(d.executable),
                    tuple(d.priority),
                    d.reason,
                )
            )
    return out


def test_load_cell_model_reads_fields_and_names_bad_ones(tmp_path):
    d = station_model(tmp_path / "m")
    m = runtime.load_cell_model(str(d))
    assert m.num_skts == 4
    assert [s.station for s in m.skts] == list(STATIONS)
    assert m.skts[2].mean[0] == pytest.approx(0.40)
    assert m.count(4, 0, 1, 2) == 1.0 and m.count(1, 0, 0, 1) == 0.0
    bad = json.loads((d / "cell_model.json").read_text())
    bad["schema_version"] = runtime.CELL_MODEL_SCHEMA_VERSION + 1
    with pytest.raises(ModelError, match="schema_version"):
        runtime.parse_cell_model(json.dumps(bad))
    bad["schema_version"] = 1
    bad["skts"][1]["access_radius"] = -1
    with pytest.raises(ModelError, match=r"skts\[1\]\.access_radius"):
        runtime.parse_cell_model(json.dumps(bad))


def test_config_validate_says_what_to_fix(tmp_path):
    cfg = runtime.RunConfig()
    with pytest.raises(ModelError, match="model_dir"):
        cfg.validate()  # rule_based without a model
    with pytest.raises(ModelError, match="operator"):
        cfg.mode = "telepathy"  # not a selection.Mode name
    cfg.mode = "operator"
    cfg.validate()
    assert "operator" in repr(cfg)


def test_embedded_run_deterministic_and_summarised(tmp_path):
    d = station_model(tmp_path / "m")
    a = runtime.EmbeddedRun(config(d, 5, 40.0, tmp_path / "a.lcmlog")).run()
    b = runtime.EmbeddedRun(config(d, 5, 40.0, tmp_path / "b.lcmlog")).run()
    assert (b.decisions, b.logged_events) == (a.decisions, a.logged_events)
    c = runtime.EmbeddedRun(config(d, 6, 40.0, tmp_path / "c.lcmlog")).run()
    assert (tmp_path / "a.lcmlog").read_bytes() == (tmp_path / "b.lcmlog").read_bytes()
    assert (tmp_path / "a.lcmlog").read_bytes() != (tmp_path / "c.lcmlog").read_bytes()
    assert a.decisions == len(decisions(tmp_path / "a.lcmlog")) > 0
    assert sum(a.decisions_per_task) == a.decisions
    assert a.messages["HRC_SKELETON"].published == pytest.approx(40 * 30, abs=2)
    assert a.decode_errors == 0
    assert 0.0 <= a.access.rate <= 1.0 and a.access.visits > 0
    assert a.sim_duration_s == pytest.approx(40.0)
    assert c.seed == 6


def _runtime_binary() -> Path:
    import hrc_cpp

    p = Path(hrc_cpp.__file__).parent / "bin" / "hrc_runtime"
    require(p.exists(), f"hrc_runtime ({p})", "scripts/setup.sh installs it next to hrc_cpp")
    return p


def traffic(log: Path) -> dict[str, list[bytes]]:
    """Every message of the cell in a log, per channel, in order; the clock's own ticks and
    acks left out (their number depends on how long processes wait), and the run id of the
    robot's commands set to 0 (drawn anew by every run)."""
    out: dict[str, list[bytes]] = {}
    for ev in lcm.EventLog(str(log), "r"):
        data = bytes(ev.data)
        if ev.channel in ("HRC_SIM_CLOCK", "HRC_SIM_ACK"):
            continue
        if ev.channel == "HRC_ROBOT_CMD":
            cmd = robot_cmd_t.decode(data)
            cmd.run_id = 0
            data = cmd.encode()
        out.setdefault(ev.channel, []).append(data)
    return out


@dataclass
class LockstepRun:
    log: Path  # what lcm-logger recorded from the hub
    wall_s: float  # the clock owner's wall time [s]
    owner: subprocess.CompletedProcess
    followers: dict[str, tuple[int, str]]  # component -> (exit status, stderr)


def run_lockstep_cell(
    tmp_path: Path,
    hub: str | list[str],
    model: Path,
    seed: int,
    duration: float,
    during: Callable[[str], Callable[[], None]] | None = None,
) -> LockstepRun:
    """The five-component cell as hrc_runtime processes in lockstep through the hub started
    by ``hub`` (lcm_hub.start_hub's kind or command), recorded by lcm-logger, each follower
    writing ``tmp_path/<component>.json``. ``during(url)`` is called once the followers are
    up, before the owner starts; what it returns is called when the owner has ended."""
    exe = str(_runtime_binary())
    port = free_port()
    url = f"tcpq://127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []
    try:
        procs.append(start_hub(hub, port))
        hub_log = tmp_path / "hub.lcmlog"
        logger = subprocess.Popen(
            ["lcm-logger", f"--lcm-url={url}", "-f", str(hub_log)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        procs.append(logger)
        common = ["--lcm", url, "--model", str(model), "--seed", str(seed)]
        common += ["--duration", str(duration), "--no-early-stop", "--profile", "average"]
        names = ["worker", "recognizer", "estimator", "selector", "robot"]
        followers = {
            n: subprocess.Popen(
                [exe, "--component", n, *common, "--summary", str(tmp_path / f"{n}.json")],
                stderr=subprocess.PIPE,
                text=True,
            )
            for n in names
        }
        procs.extend(followers.values())
        after = during(url) if during else None
        time.sleep(1.0)  # lcm-logger subscribes once connected; the owner's handshake waits
        t0 = time.monotonic()
        owner = subprocess.run(
            [exe, "--clock-owner", "--component", "none", "--expect", ",".join(names), *common],
            capture_output=True,
            text=True,
            timeout=300,
        )
        wall = time.monotonic() - t0
        if after:
            after()
        ended = {}
        for n, f in followers.items():
            _, err = f.communicate(timeout=30)
            ended[n] = (f.returncode, err)
        time.sleep(0.5)
        logger.send_signal(signal.SIGINT)
        logger.wait(timeout=10)
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    p.kill()
    assert os.path.getsize(hub_log) > 0
    return LockstepRun(hub_log, wall, owner, ended)


def assert_completed(run: LockstepRun) -> None:
    assert run.owner.returncode == 0, run.owner.stderr
    for n, (status, err) in run.followers.items():
        assert status == 0, (n, err)


@pytest.mark.slow
@pytest.mark.parametrize("hub_kind", HUBS)  # LCM's Java TCPService, and hrc hub
def test_lockstep_processes_through_tcp_hub_match_embedded(tmp_path, hub_kind):
    require_lcm_tools()
    model = station_model(tmp_path / "m")
    seed, duration = 9, 20.0
    embedded_log = tmp_path / "embedded.lcmlog"
    runtime.EmbeddedRun(config(model, seed, duration, embedded_log)).run()
    want = decisions(embedded_log)
    assert len(want) > 5
    run = run_lockstep_cell(tmp_path, hub_kind, model, seed, duration)
    assert_completed(run)
    assert decisions(run.log) == want
    assert traffic(run.log) == traffic(embedded_log)  # every message, byte for byte
    worker = json.loads((tmp_path / "worker.json").read_text())
    assert worker["decode_errors"] == 0
    ticks = duration / 0.01
    print(
        f"lockstep through the {hub_kind} hub: {ticks:.0f} ticks in {run.wall_s:.2f} s "
        f"({1e3 * run.wall_s / ticks:.2f} ms per tick)"
    )


@pytest.mark.slow
def test_lockstep_holds_when_the_hub_delivers_ticks_late_to_some_processes(tmp_path):
    # Seen: under load, the lockstep cell's decisions differed from the embedded run's
    # (a process heard another's output of tick k before tick k itself). The jitter hub
    # makes that happen on most ticks.
    require_lcm_tools()
    model = station_model(tmp_path / "m")
    seed, duration = 9, 20.0
    embedded_log = tmp_path / "embedded.lcmlog"
    runtime.EmbeddedRun(config(model, seed, duration, embedded_log)).run()
    hub = [sys.executable, str(Path(__file__).with_name("jitter_hub.py")), "--seed", "3"]
    run = run_lockstep_cell(tmp_path, hub, model, seed, duration)
    assert_completed(run)
    assert decisions(run.log) == decisions(embedded_log)
    assert traffic(run.log) == traffic(embedded_log)


def _non_default(field: dict) -> object:
    """A valid value other than the field's default (numbers doubled, bools flipped)."""
    d = field["default"]
    if field["type"] == "bool":
        return not d
    if field["type"] in ("int", "float"):
        return 2 * d if d else 1
    if d in selection.RUN_MODES:  # the run mode: a name selection::Mode knows
        return next(m for m in selection.RUN_MODES if m != d)
    return "x"


def test_every_run_config_field_has_an_hrc_runtime_flag():
    fields = runtime.RunConfig.fields()
    assert list(fields)[:3] == ["profile", "seed", "task_index"]  # run.h's order
    assert {"tick_us", "decision_period_s", "stop_when_finished"} <= set(fields)
    # The binding's properties are the table's fields.
    rc = runtime.RunConfig()
    for name, f in fields.items():
        assert getattr(rc, name) == f["default"], name
    exe = str(_runtime_binary())
    help_text = subprocess.run([exe, "--help"], capture_output=True, text=True, check=True).stdout
    listed = set(re.findall(r"^  (--[a-z-]+)", help_text, re.MULTILINE))
    flags = [f["flag"] for f in fields.values()]
    assert len(set(flags)) == len(flags)
    assert set(flags) <= listed, set(flags) - listed
    assert "--tick-us N" in help_text and "(default 10000)" in help_text
    # Every flag is accepted with a value of its type (--version ends after parsing).
    args = []
    for f in fields.values():
        args.append(f["flag"])
        if f["type"] == "map":
            args.append("skilled")
        elif f["type"] != "bool":
            args.append(str(_non_default(f)))
    p = subprocess.run([exe, *args, "--version"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    p = subprocess.run([exe, "--tick-us", "fast"], capture_output=True, text=True)
    assert p.returncode == 2 and "--tick-us needs an integer, got 'fast'" in p.stderr


def test_the_summary_json_is_defined_once(tmp_path):
    from hrc_cpp.runs import study

    d = station_model(tmp_path / "m")
    s = runtime.EmbeddedRun(config(d, 5, 10.0)).run()
    doc = json.loads(s.to_json())
    assert doc == json.loads(runtime.summary_json(s))
    assert (doc["decisions"], doc["access_visits"]) == (s.decisions, s.access.visits)
    assert doc["logged_events"] == s.logged_events and doc["seed"] == 5
    fields = study.summary_fields(s)
    assert fields["achievement_rate"] == s.achievement_rate
    assert all(key in fields for key in study.SUMMARY_COLUMNS.values())
    # hrc_runtime --summary writes the same document for the same run.
    out = tmp_path / "summary.json"
    cmd = [str(_runtime_binary()), "--model", str(d), "--seed", "5", "--duration", "10"]
    p = subprocess.run(
        [*cmd, "--no-early-stop", "--summary", str(out)], capture_output=True, text=True
    )
    assert p.returncode == 0, p.stderr
    written = json.loads(out.read_text())
    assert written.keys() == doc.keys()
    timing = ("wall_s", "cpu_s", "command_latency_ms")
    assert {k: v for k, v in written.items() if k not in timing} == {
        k: v for k, v in doc.items() if k not in timing
    }
