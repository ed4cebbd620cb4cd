"""``hrc study --scheduler`` on a real Dask cluster on 127.0.0.1, started as a user would
(``dask scheduler`` and two ``dask worker`` processes): the tables of ``--jobs 1`` byte for
byte, also when a worker is killed mid-study; a subject that fails on every retry fails
the study, named."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import psutil
import pytest
from conftest import require
from hrc_cpp import HrcError
from hrc_cpp.cli import main as cli
from hrc_cpp.experiment import Protocol, population, runner
from hrc_cpp.experiment.protocol import SubjectResult

BIN = Path(sys.executable).parent  # the venv's bin: dask and hrc beside this Python
LOOPBACK = "127.0.0.1"
TABLES = ("tasks.csv", "tests.csv", "subjects.csv")
SEED, TASKS = 5, 1
START_S = 120.0  # bound on the cluster's start; generous for a loaded 2-core machine
STUDY_S = 600.0  # bound on one tiny study
STOP_S = 20.0  # SIGTERM, then SIGKILL after this


def _args(subjects: int, duration: float, out: Path, *how: str) -> list[str]:
    return [
        *("study", "--subjects", str(subjects), "--seed", str(SEED)),
        *("--tasks-per-phase", str(TASKS), "--duration", str(duration)),
        *("--quiet", "--no-screenshot", *how, "--out", str(out)),
    ]


def _assert_same_tables(out: Path, ref: Path) -> None:
    for name in TABLES:
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name


def _stop(proc: subprocess.Popen) -> None:
    """End ``proc`` and its process group (a nanny's worker, multiprocessing's helper):
    SIGTERM, then SIGKILL after STOP_S."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=STOP_S)
        deadline = time.monotonic() + STOP_S
        while time.monotonic() < deadline:
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.1)


def _listening(address: str) -> bool:
    host, port = address.removeprefix("tcp://").rsplit(":", 1)
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex((host, int(port))) == 0


@dataclass
class Cluster:
    """A scheduler and its workers, each a process started here in its own session."""

    address: str
    scheduler: subprocess.Popen
    workers: list[subprocess.Popen]
    logs: Path
    client: object = None
    addresses: list[str] = field(default_factory=list)  # every socket they listen on

    def log_tails(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text()[-3000:]}" for p in self.logs.glob("*.log"))


def _start(cmd: list[str], log: Path, cwd: Path) -> subprocess.Popen:
    # Its own session: its group holds the children it spawns, which _stop ends with it.
    with open(log, "wb") as fh:
        return subprocess.Popen(
            cmd, stdout=fh, stderr=subprocess.STDOUT, cwd=cwd, start_new_session=True
        )


def _listen_addresses(procs: list[subprocess.Popen]) -> list[tuple[str, int]]:
    out = []
    for proc in procs:
        p = psutil.Process(proc.pid)
        for q in (p, *p.children(recursive=True)):
            out += [
                (c.laddr.ip, c.laddr.port)
                for c in q.net_connections("inet")
                if c.status == psutil.CONN_LISTEN
            ]
    return out


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    """``dask scheduler`` and two ``dask worker`` processes (one process, one thread
    each), every socket on 127.0.0.1; all stopped afterwards, nothing left listening."""
    dask = BIN / "dask"
    require(dask.exists(), str(dask), "scripts/setup.sh installs dask[distributed]")
    from dask.distributed import Client

    logs = tmp_path / "cluster"
    logs.mkdir()
    sfile = logs / "scheduler.json"
    # --no-dashboard still serves HTTP (health, metrics), by default on 0.0.0.0: hence
    # --dashboard-address. --idle-timeout and --death-timeout end them should this test
    # process die before its finally.
    scheduler = _start(
        [
            *(str(dask), "scheduler", "--host", LOOPBACK, "--port", "0"),
            *("--scheduler-file", str(sfile), "--no-dashboard"),
            *("--dashboard-address", f"{LOOPBACK}:0", "--idle-timeout", "600s"),
        ],
        logs / "scheduler.log",
        logs,
    )
    procs = [scheduler]
    c = None
    try:
        deadline = time.monotonic() + START_S
        while not (sfile.exists() and sfile.stat().st_size > 0):
            assert scheduler.poll() is None, (logs / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "no scheduler file"
            time.sleep(0.1)
        address = json.loads(sfile.read_text())["address"]
        assert address.startswith(f"tcp://{LOOPBACK}:")
        for k in range(2):
            wdir = logs / f"worker{k}"
            wdir.mkdir()
            cmd = [
                *(str(dask), "worker", "--scheduler-file", str(sfile)),
                *("--nworkers", "1", "--nthreads", "1", "--host", LOOPBACK),
                *("--no-dashboard", "--dashboard-address", f"{LOOPBACK}:0"),
                *("--local-directory", str(wdir), "--death-timeout", "60s"),
            ]
            procs.append(_start(cmd, logs / f"worker{k}.log", wdir))
        c = Cluster(address, scheduler, procs[1:], logs)
        c.client = Client(address, timeout=START_S)
        try:
            c.client.wait_for_workers(2, timeout=START_S)
        except TimeoutError:
            pytest.fail(f"the two workers did not join in {START_S} s\n{c.log_tails()}")
        sockets = _listen_addresses(procs)
        assert sockets and {ip for ip, _ in sockets} == {LOOPBACK}, sockets
        c.addresses = [f"tcp://{ip}:{port}" for ip, port in sockets]
        yield c
    finally:
        if c is not None and c.client is not None:
            c.client.close()
        for proc in reversed(procs):  # the workers first: no reconnect attempts
            _stop(proc)
    for proc in procs:
        assert proc.poll() is not None
    left = [a for a in (c.addresses if c else []) if _listening(a)]
    assert not left, f"still listening: {left}"


@pytest.mark.slow
def test_a_study_on_a_dask_cluster_gives_the_tables_of_one_process(cluster, tmp_path):
    assert cli.main(_args(3, 30.0, tmp_path / "jobs1", "--jobs", "1")) == 0
    out = tmp_path / "dask"
    assert cli.main(_args(3, 30.0, out, "--scheduler", cluster.address)) == 0
    _assert_same_tables(out, tmp_path / "jobs1")
    # One machine, so the workers' subject folders are under the same OUT: they wrote
    # them into the study's work folder beside OUT, which then became OUT.
    assert not list(tmp_path.glob(".dask.*"))
    names = [s.name for s in population.draw(3, SEED)]
    assert sorted(p.name for p in (out / "subjects").iterdir()) == names
    for name in names:
        assert (out / "subjects" / name / "model" / "cell_model.json").is_file()


@pytest.mark.slow
def test_a_worker_killed_mid_study_has_its_subject_rerun(cluster, tmp_path):
    out = tmp_path / "dask"
    hrc = BIN / "hrc"
    study_log = tmp_path / "study.log"
    study = _start(
        [str(hrc), *_args(4, 60.0, out, "--scheduler", cluster.address)], study_log, tmp_path
    )
    try:
        # The worker executing a subject, as the worker itself says (nested: pickled by
        # value, the workers cannot import this module).
        def executing(dask_worker):
            return os.getppid(), [str(ts.key) for ts in dask_worker.state.executing]

        deadline = time.monotonic() + STUDY_S
        busy: tuple[int, str] | None = None
        while busy is None:
            assert study.poll() is None, f"the study ended first\n{study_log.read_text()}"
            assert time.monotonic() < deadline, "no worker ran a subject"
            for parent, keys in cluster.client.run(executing).values():
                subject_keys = [k for k in keys if k.startswith("hrc-study-")]
                if subject_keys:
                    busy = parent, subject_keys[0]
                    break
            else:
                time.sleep(0.05)
        parent, key = busy
        (victim,) = [w for w in cluster.workers if w.pid == parent]
        os.kill(victim.pid, signal.SIGKILL)  # the `dask worker` process: its worker follows
        victim.wait(timeout=STOP_S)
        rc = study.wait(timeout=STUDY_S)
    finally:
        _stop(study)
    assert rc == 0, study_log.read_text()
    assert "Traceback" not in study_log.read_text()

    def processing_count(dask_scheduler, key=key):
        return sum(t[0] == key and t[2] == "processing" for t in dask_scheduler.story(key))

    assert cluster.client.run_on_scheduler(processing_count) >= 2  # run, lost, run again
    assert len(cluster.client.nthreads()) == 1  # the other worker did the rest
    assert cli.main(_args(4, 60.0, tmp_path / "jobs1", "--jobs", "1")) == 0
    _assert_same_tables(out, tmp_path / "jobs1")


@pytest.fixture
def local_cluster():
    """An in-process cluster on 127.0.0.1: one worker thread, jobs monkeypatched here."""
    from dask.distributed import LocalCluster

    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        host=LOOPBACK,
        protocol="tcp",
        dashboard_address=None,
    ) as c:
        yield c.scheduler_address


def _fake_subjects(monkeypatch, fail: dict[str, int]) -> list[str]:
    """run_subject replaced: subject NAME raises ``fail[NAME]`` times, then returns one
    placeholder row; returns the log of calls."""
    calls: list[str] = []

    def run_subject(protocol, subject, out_dir, on_task=None):
        calls.append(subject.name)
        if calls.count(subject.name) <= fail.get(subject.name, 0):
            raise OSError(f"{out_dir}: stale file handle")
        return SubjectResult(subject.name, [f"row of {subject.name}"])

    monkeypatch.setattr(runner, "run_subject", run_subject)
    return calls


def test_a_subject_that_fails_once_is_rerun_and_results_keep_subject_order(
    monkeypatch, tmp_path, local_cluster
):
    calls = _fake_subjects(monkeypatch, {"S01": 1})
    subjects = population.draw(3, SEED)
    rows: list[str] = []
    protocol = Protocol(seed=SEED, tasks_per_phase=TASKS, duration_s=30.0)
    got = runner._run_dask(protocol, subjects, tmp_path, local_cluster, rows.append)
    assert [r.name for r in got] == ["S01", "S02", "S03"]
    assert calls.count("S01") == 2
    assert sorted(rows) == ["row of S01", "row of S02", "row of S03"]  # the progress


def test_a_subject_failing_on_every_retry_fails_the_study_named(
    monkeypatch, tmp_path, local_cluster
):
    calls = _fake_subjects(monkeypatch, {"S02": 99})
    subjects = population.draw(3, SEED)
    protocol = Protocol(seed=SEED, tasks_per_phase=TASKS, duration_s=30.0)
    with pytest.raises(HrcError, match=r"^subject S02 failed on the Dask cluster") as e:
        runner._run_dask(protocol, subjects, tmp_path, local_cluster, lambda row: None)
    assert "OSError" in str(e.value) and "stale file handle" in str(e.value)
    assert calls.count("S02") == 1 + runner.DASK_RETRIES


def test_an_unreachable_scheduler_is_an_hrc_error_naming_it(tmp_path):
    import dask

    with socket.socket() as s:  # a port nothing listens on
        s.bind((LOOPBACK, 0))
        address = f"tcp://{LOOPBACK}:{s.getsockname()[1]}"
    protocol = Protocol(seed=SEED, tasks_per_phase=TASKS, duration_s=30.0)
    with (
        dask.config.set({"distributed.comm.timeouts.connect": "1s"}),
        pytest.raises(HrcError, match=f"--scheduler {address}: cannot reach"),
    ):
        runner._run_dask(protocol, population.draw(1, SEED), tmp_path, address, print)
