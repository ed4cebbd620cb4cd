"""The ``hrc`` subcommands of cli_cell: log summary / export / timeline, spy, run errors."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hrc_cpp.cli import cell as cli_cell
from hrc_cpp.cli import main as cli
from lcm_hub import free_port

DATA = Path(__file__).resolve().parents[1] / "data"
FIXTURE = DATA / "cell_small.lcmlog"


def test_log_summary_prints_table(capsys):
    assert cli.main(["log", "summary", str(FIXTURE)]) == 0
    out = capsys.readouterr().out
    assert "69 events" in out and "2 decode errors" in out
    row = next(line for line in out.splitlines() if line.startswith("HRC_ROBOT_STATE"))
    assert row.split()[:4] == ["HRC_ROBOT_STATE", "robot_state_t", "20", "100.00"]


def test_log_summary_missing_file_is_clean_error(capsys, tmp_path):
    assert cli.main(["log", "summary", str(tmp_path / "nope.lcmlog")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("hrc log summary: error: no LCM log at")


def test_log_export_csv(tmp_path, capsys):
    assert cli.main(["log", "export", str(FIXTURE), "--out", str(tmp_path), "--format", "csv"]) == 0
    out = capsys.readouterr().out.split()
    assert len(out) == 9 and out[-1].endswith("units.json")  # 8 channels and their units
    assert (tmp_path / "HRC_ACCESS.csv").read_text().count("\n") == 5  # header + 4


def test_log_timeline(tmp_path, capsys):
    png = tmp_path / "t.png"
    assert cli.main(["log", "timeline", str(FIXTURE), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_bad_config_is_clean_error(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text('profiles = ["skilled"]\nmod = "operator"\n')
    assert cli.main(["run", "--config", str(p), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert f"{p}: mod: unknown key; did you mean 'mode'?" in err


# -- spy -------------------------------------------------------------------------------


def test_spy_classpath_exists():
    cp = cli_cell.spy_classpath()
    assert [p.name for p in cp] == ["lcm.jar", "hrc_types.jar", "jchart2d.jar"]
    assert all(p.is_file() for p in cp)


def test_spy_print_command(capsys):
    assert cli.main(["spy", "--lcm-url", "tcpq://127.0.0.1:7701", "--print-command"]) == 0
    out = capsys.readouterr().out.strip()
    assert "lcm.spy.Spy --lcm-url tcpq://127.0.0.1:7701" in out
    assert "hrc_types.jar" in out and out.split()[0].endswith("java")


@pytest.mark.parametrize("url", ["memq://", "http://x:1", "tcpq://nohost"])
def test_spy_rejects_unusable_urls(url, capsys):
    assert cli.main(["spy", "--lcm-url", url, "--print-command"]) == 1
    assert "hrc spy: error:" in capsys.readouterr().err


def test_hrc_types_jar_has_our_classes():
    import zipfile

    jar = cli_cell.spy_classpath()[1]
    names = set(zipfile.ZipFile(jar).namelist())
    for t in (
        "skeleton_t",
        "access_event_t",
        "cell_state_t",
        "selection_decision_t",
        "robot_state_t",
        "feedback_t",
        "robot_cmd_t",
        "task_estimate_t",
        "sim_clock_t",
    ):
        assert f"hrc/{t}.class" in names


def _hrc(*args: str, env: dict[str, str], timeout: float) -> subprocess.CompletedProcess:
    code = "import sys; from hrc_cpp.cli.main import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.slow
def test_spy_headless(tmp_path):
    """Without DISPLAY: a clear error, or under Xvfb lcm-spy starts, finds our types, runs."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    port = free_port()
    url = f"tcpq://127.0.0.1:{port}"
    if shutil.which("xvfb-run") is None:
        r = _hrc("spy", "--lcm-url", url, env=env, timeout=60)
        assert r.returncode == 1
        assert "no DISPLAY" in r.stderr and "xvfb" in r.stderr
        return
    hub = subprocess.Popen(
        ["java", "-cp", str(cli_cell.spy_classpath()[0]), "lcm.lcm.TCPService", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(1.0)
        t0 = time.monotonic()
        r = _hrc("spy", "--lcm-url", url, "--duration", "6", env=env, timeout=90)
        elapsed = time.monotonic() - t0
    finally:
        hub.terminate()
        hub.wait(timeout=10)
    assert r.returncode == 0, r.stderr
    assert "running lcm-spy under xvfb-run" in r.stderr
    # lcm-spy scans its class path: the 9 hrc types
    assert "Found 9 LCM types" in r.stdout
    assert "HeadlessException" not in r.stderr
    assert elapsed >= 6.0  # it stayed up until stopped


def test_spy_without_display_or_xvfb_says_what_to_do(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    real_which = shutil.which
    monkeypatch.setattr(
        cli_cell.shutil, "which", lambda name: None if name == "xvfb-run" else real_which(name)
    )
    assert cli.main(["spy", "--lcm-url", "tcpq://127.0.0.1:7702"]) == 1
    err = capsys.readouterr().err
    assert "no DISPLAY: lcm-spy is a window" in err and "install xvfb" in err


def test_timeline_access_intervals_known_answer(tmp_path):
    import lcm
    from hrc_cpp import InputError, msg
    from hrc_cpp.analysis import logs, timeline

    log = logs.read(FIXTURE)
    assert timeline.access_intervals(log) == [(1, 1_200_000, 1_500_000), (0, 1_800_000, 2_100_000)]
    p = tmp_path / "open.lcmlog"
    w = lcm.EventLog(str(p), "w")
    e = msg.access_event_t()
    e.utime, e.skt, e.kind, e.position = 10, 2, msg.access_event_t.ENTER, [0.0] * 3
    w.write_event(10, "HRC_ACCESS", e.encode())
    c = msg.cell_state_t()
    c.utime = 500
    w.write_event(9_000_000, "HRC_CELL", c.encode())  # received later, on another clock
    w.write_event(9_500_000, "OTHER", b"01234567xx")
    w.close()
    # still open at the end: closed at the last message time, not the receive time
    assert timeline.access_intervals(logs.read(p)) == [(2, 10, 500)]
    q = tmp_path / "foreign.lcmlog"
    w = lcm.EventLog(str(q), "w")
    w.write_event(1, "OTHER", b"01234567xx")
    w.close()
    with pytest.raises(InputError, match="no HRC_ACCESS"):
        timeline.plot_task(q, tmp_path / "x.png")


def test_example_analyse_log_runs(tmp_path):
    example = Path(__file__).resolve().parents[2] / "examples" / "analyse_log.py"
    r = subprocess.run(
        [sys.executable, str(example), str(FIXTURE), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        env=os.environ.copy(),
    )
    assert r.returncode == 0, r.stderr
    assert "2 decisions, 1 waited for a human error" in r.stdout
    assert "achievement rate: 0.375 at the end" in r.stdout
    assert (tmp_path / "timeline.png").is_file() and (tmp_path / "csv" / "HRC_CELL.csv").is_file()


def test_version_of_hrc_and_hrc_runtime(capsys):
    import subprocess

    import hrc_cpp
    from test_runtime import _runtime_binary

    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"hrc {hrc_cpp.__version__}"
    out = subprocess.run([str(_runtime_binary()), "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"hrc_runtime {hrc_cpp.__version__}"
