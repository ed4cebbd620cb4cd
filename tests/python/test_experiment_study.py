"""End to end: a tiny ``hrc study`` on the C++ runtime, the same bytes however its subjects
are spread (one process, a process pool, a Dask cluster on 127.0.0.1), and its report in a
real headless browser."""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hrc_cpp import InputError
from hrc_cpp.cli import main as cli
from hrc_cpp.experiment import Protocol, population, report, run_study
from hrc_cpp.experiment.protocol import PHASES, TASK_COLUMNS
from hrc_cpp.experiment.runner import TEST_COLUMNS

SUBJECTS, SEED, TASKS, DURATION = 3, 5, 1, 30.0
ARGS = ["--subjects", str(SUBJECTS), "--seed", str(SEED), "--tasks-per-phase", str(TASKS)]
ARGS += ["--duration", str(DURATION), "--quiet"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same tiny study three ways: the CLI on 1 process, 2 processes, a Dask cluster."""
    base = tmp_path_factory.mktemp("study")
    out = {}
    assert cli.main(["study", *ARGS, "--out", str(base / "jobs1")]) == 0
    out["jobs1"] = base / "jobs1"
    protocol = Protocol(seed=SEED, tasks_per_phase=TASKS, duration_s=DURATION)
    run_study(SUBJECTS, base / "jobs2", protocol, jobs=2, progress=False)
    out["jobs2"] = base / "jobs2"
    from dask.distributed import LocalCluster

    with LocalCluster(
        n_workers=1,
        threads_per_worker=2,
        processes=False,
        host="127.0.0.1",
        protocol="tcp",
        dashboard_address=None,
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        run_study(
            SUBJECTS,
            base / "dask",
            protocol,
            scheduler=cluster.scheduler_address,
            progress=False,
        )
    out["dask"] = base / "dask"
    return out


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_tables_are_byte_identical_however_subjects_are_spread(runs):
    for name in ("tasks.csv", "tests.csv", "subjects.csv"):
        ref = (runs["jobs1"] / name).read_bytes()
        assert (runs["jobs2"] / name).read_bytes() == ref, name
        assert (runs["dask"] / name).read_bytes() == ref, name


@pytest.mark.slow
def test_tasks_csv_has_every_task_of_every_phase(runs):
    path = runs["jobs1"] / "tasks.csv"
    assert path.read_text().splitlines()[0] == ",".join(TASK_COLUMNS)
    rows = _rows(path)
    assert len(rows) == SUBJECTS * len(PHASES) * TASKS
    names = [s.name for s in population.draw(SUBJECTS, SEED)]
    assert [r["subject"] for r in rows] == [n for n in names for _ in range(len(PHASES) * TASKS)]
    assert [r["phase"] for r in rows[: len(PHASES)]] == ["operator", "before", "training", "after"]
    assert {r["group"] for r in rows} <= {"high", "low"}
    seeds = [int(r["seed"]) for r in rows]
    assert len(set(seeds)) == len(seeds)  # every task its own draws
    for r in rows:
        rate = float(r["achievement_rate"])
        assert 0.0 <= rate <= 1.0 and (rate * 8).is_integer()  # (made + stored) / (4 + 4)
        acc = float(r["access_accuracy"])
        if r["phase"] == "operator":
            assert math.isnan(acc)  # no cell model yet, no recognizer
        else:
            assert math.isnan(acc) or 0.0 <= acc <= 1.0
        assert min(int(r[k]) for k in ("feedback_should", "feedback_given", "revisions")) >= 0


@pytest.mark.slow
def test_each_subject_has_its_fitted_model_and_no_leftover_logs(runs):
    for s in population.draw(SUBJECTS, SEED):
        sdir = runs["jobs1"] / "subjects" / s.name
        assert (sdir / "model" / "cell_model.json").is_file()
        assert not (sdir / "operator").exists()  # the logs go after the fit without --keep-logs
        assert (sdir / "learning.journal").stat().st_size > 0  # the training tasks' journal
    assert (
        "runtime modes: operator, rule_based, training, after_learning;"
        in (runs["jobs1"] / "report.md").read_text()
    )


@pytest.mark.slow
def test_groups_follow_before_learning_achievement(runs):
    rows = _rows(runs["jobs1"] / "tasks.csv")
    mean: dict[str, list[float]] = {}
    group = {}
    for r in rows:
        group[r["subject"]] = r["group"]
        if r["phase"] == "before":
            mean.setdefault(r["subject"], []).append(float(r["achievement_rate"]))
    high = [np.mean(v) for s, v in mean.items() if group[s] == "high"]
    low = [np.mean(v) for s, v in mean.items() if group[s] == "low"]
    assert high and (not low or min(high) > max(low))


@pytest.mark.slow
def test_tests_csv_pairs_before_and_after(runs):
    path = runs["jobs1"] / "tests.csv"
    assert path.read_text().splitlines()[0] == ",".join(TEST_COLUMNS)
    tests = _rows(path)
    assert [(t["group"], t["metric"]) for t in tests] == [
        (g, m) for g in ("all", "high", "low") for m in ("achievement_rate", "access_accuracy")
    ]
    rows = _rows(runs["jobs1"] / "tasks.csv")
    before = [float(r["achievement_rate"]) for r in rows if r["phase"] == "before"]
    after = [float(r["achievement_rate"]) for r in rows if r["phase"] == "after"]
    t = tests[0]
    assert int(t["n"]) == SUBJECTS * TASKS
    assert float(t["before_mean"]) == pytest.approx(np.mean(before))
    assert float(t["after_mean"]) == pytest.approx(np.mean(after))
    assert t["test"] == "wilcoxon_signed_rank"
    p = float(t["p_value"])
    assert math.isnan(p) or 0.0 <= p <= 1.0


@pytest.mark.slow
def test_report_opens_in_a_headless_browser(runs):
    out = runs["jobs1"]
    for name in ("report.md", "report.html", "fig6.png", "fig7.png", "fig8.png", "fig9.png"):
        assert (out / name).stat().st_size > 0, name
    md = (out / "report.md").read_text()
    assert "5.6 ± 4.84" in md and "9.6 ± 4.8" in md  # the paper's Tables I and III beside ours
    assert "![Fig. 6: access accuracy, all subjects](fig6.png)" in md
    assert not (out / "PARTIAL").exists()
    # Written in a work folder beside OUT and moved into place whole: nothing left beside.
    assert sorted(p.name for p in out.parent.iterdir()) == ["dask", "jobs1", "jobs2"]
    shot = out / "report.png"  # written by the CLI through chromium
    import matplotlib.image

    pixels = matplotlib.image.imread(shot)
    assert pixels.shape[:2] == (2000, 1200)
    gray = pixels[..., :3].mean(axis=2)
    assert gray.std() > 0.05  # not one colour
    assert (gray < 0.5).mean() > 0.01  # text and bars drawn


@pytest.mark.slow
def test_reteach_and_ask_margin_reach_the_after_learning_robot(tmp_path):
    # One subject, one 120 s task per phase: enough training experience for the
    # after-learning MDP to have near-equal values to ask about.
    def after_and_training(**kw):
        protocol = Protocol(seed=5, tasks_per_phase=1, duration_s=120.0, **kw)
        rows = run_study(1, tmp_path / str(len(kw)), protocol, progress=False).rows
        by_phase = {r.phase: r for r in rows}
        assert by_phase["after"].mode == "after_learning"
        return by_phase["after"], by_phase["training"]

    after, training = after_and_training()
    assert after.asks == 0  # the paper's system never asks ...
    assert after.journal_steps == training.journal_steps  # ... nor learns after training
    after, training = after_and_training(reteach=True, ask_margin=1e6)
    assert after.asks > 0  # every decision with two known values is a question
    assert after.journal_steps > training.journal_steps  # re-taught after training


@pytest.mark.slow
def test_a_subject_without_a_cell_model_is_excluded_and_named(tmp_path, monkeypatch):
    from hrc_cpp import ModelError
    from hrc_cpp.runs import study

    real_fit = study.fit_from_logs

    def fit(logs, model_dir, quiet):
        if model_dir.parent.name == "S02":  # as fit_cell_model did for an HMM without exits
            raise ModelError("work_time.hmm[2].transmat rows must be probabilities summing to 1")
        return real_fit(logs, model_dir, quiet)

    monkeypatch.setattr(study, "fit_from_logs", fit)
    protocol = Protocol(seed=SEED, tasks_per_phase=1, duration_s=20.0)
    result = run_study(3, tmp_path, protocol, progress=False)
    assert list(result.excluded) == ["S02"] and "transmat" in result.excluded["S02"]
    assert {r.subject for r in result.rows} == {"S01", "S03"}
    assert sorted(result.groups) == ["S01", "S03"]
    assert [r["group"] for r in _rows(tmp_path / "subjects.csv")][1] == "excluded"
    assert {r["subject"] for r in _rows(tmp_path / "tasks.csv")} == {"S01", "S03"}
    md, _ = report.write_report(result)
    assert "S02 excluded from the analysis: cell model fit failed:" in md.read_text()


def test_protocol_rejects_bad_settings():
    with pytest.raises(InputError, match="tasks per phase"):
        Protocol(tasks_per_phase=0)
    with pytest.raises(InputError, match="ask margin"):
        Protocol(ask_margin=-1.0)
    with pytest.raises(InputError, match="duration"):
        Protocol(duration_s=0.0)


def test_study_rejects_bad_jobs(tmp_path):
    with pytest.raises(InputError, match="--jobs"):
        run_study(1, tmp_path, Protocol(), jobs=0)
    assert cli.main(["study", "--subjects", "0", "--out", str(tmp_path), "--quiet"]) == 1


def test_stars_follow_the_papers_marks():
    assert [report.stars(p) for p in (0.0005, 0.005, 0.03, 0.2, math.nan)] == [
        "***",
        "**",
        "*",
        "n.s.",
        "-",
    ]


# -- Ctrl-C, kill -9, an earlier study in OUT ---------------------------------------------

HRC = Path(sys.executable).parent / "hrc"  # the venv's, beside this Python
EARLIER = {"tasks.csv": "subject,group\nS01,high\n", "report.md": "an earlier, whole study\n"}


def _earlier_study(out: Path) -> dict[str, bytes]:
    """Make ``out`` look like an earlier study's output; returns its files' bytes."""
    out.mkdir()
    for name, text in EARLIER.items():
        (out / name).write_text(text)
    return _files(out)


def _files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*") if p.is_file()}


def _interrupted_study(tmp_path, jobs: int) -> tuple[subprocess.CompletedProcess, Path]:
    """``hrc study --force`` over an earlier study, sent SIGINT (to its process group, as a
    terminal's Ctrl-C is) while the first subject's first task runs."""
    out = tmp_path / "out"
    before = _earlier_study(out)
    args = ["--subjects", "2", "--seed", "5", "--tasks-per-phase", "2", "--duration", "300"]
    child = subprocess.Popen(
        [sys.executable, "-m", "hrc_cpp.cli.main", "study", *args, "--jobs", str(jobs)]
        + ["--keep-logs", "--no-screenshot", "--force", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 90
    while not list(tmp_path.glob(".out.tmp-*/subjects/S0*/operator/task_00.lcmlog")):
        assert time.monotonic() < deadline and child.poll() is None, child.stderr.read()
        time.sleep(0.02)
    os.killpg(child.pid, signal.SIGINT)
    stdout, err = child.communicate(timeout=90)
    assert _files(out) == before  # OUT is only ever replaced by a whole study
    assert not list(tmp_path.glob(".out.*"))  # no work folder, no lock left
    return subprocess.CompletedProcess(child.args, child.returncode, stdout, err), out


def test_ctrl_c_keeps_the_finished_tasks_and_marks_the_study_partial(tmp_path):
    r, out = _interrupted_study(tmp_path, jobs=1)
    assert r.returncode == 130, r.stderr
    assert "Traceback" not in r.stderr and "hrc study: interrupted" in r.stderr
    assert f"{out} is unchanged, the 1 finished task(s) are in" in r.stderr
    partial = tmp_path / "out.partial"
    assert (partial / "PARTIAL").is_file()
    with open(partial / "tasks.csv") as fh:
        (row,) = csv.DictReader(fh)  # the running task finished and kept; no other began
    assert (row["subject"], row["phase"], row["task"], row["group"]) == ("S01", "operator", "0", "")
    assert 0.0 <= float(row["achievement_rate"]) <= 1.0
    assert (partial / "subjects" / "S01" / "operator" / "task_00.lcmlog").is_file()
    assert not (partial / "subjects" / "S01" / "operator" / "task_01.lcmlog").exists()
    for name in ("tests.csv", "subjects.csv", "report.md"):  # of a whole study only
        assert not (partial / name).exists()


def test_ctrl_c_with_worker_processes_ends_them_without_tracebacks(tmp_path):
    r, out = _interrupted_study(tmp_path, jobs=2)
    assert r.returncode == 130, r.stderr
    assert "Traceback" not in r.stderr and "hrc study: interrupted" in r.stderr
    partial = tmp_path / "out.partial"
    assert (partial / "PARTIAL").is_file()
    with open(partial / "tasks.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [list(r) for r in rows[:1]] in ([], [list(TASK_COLUMNS)])
    time.sleep(1.0)  # the workers are gone: no task of theirs lands after the parent's exit
    assert not list(tmp_path.glob("*/subjects/S0*/operator/task_01.lcmlog"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "out.partial"]


def test_a_killed_study_leaves_out_alone_and_a_rerun_needs_force(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["--subjects", "2", "--tasks-per-phase", "1", "--duration", "20", "--seed", "3"]
    args += ["--no-screenshot", "--quiet"]
    child = subprocess.Popen(
        [str(HRC), "study", *args, "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 90
        # The first subject's folder, wherever the study writes it (OUT before the fix).
        while not list(tmp_path.glob("*/subjects/S0*")):
            assert time.monotonic() < deadline and child.poll() is None, child.stderr.read()
            time.sleep(0.02)
    finally:
        child.kill()  # SIGKILL: nothing of the study runs after this
        child.communicate()
    assert not out.exists()  # OUT is only ever a whole study
    (work,) = tmp_path.glob(".out.tmp-*")
    assert (work / "PARTIAL").is_file() and (work / "subjects" / "S01").is_dir()

    before = _earlier_study(out)
    assert cli.main(["study", *args, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"hrc study: error: --out {out} is not empty")
    assert "pass --force to replace it once this study is complete" in err
    assert _files(out) == before
    # The next study into OUT took its lock and removed the killed one's work folder.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]

    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "todo.txt").write_text("mine")
    assert cli.main(["study", *args, "--force", "--out", str(notes)]) == 1
    err = capsys.readouterr().err
    assert "holds files but no tasks.csv: it is not an earlier study's output" in err
    assert (notes / "todo.txt").read_text() == "mine"
    (tmp_path / "file").write_text("x")
    assert cli.main(["study", *args, "--out", str(tmp_path / "file")]) == 1
    assert "is a file; give a folder" in capsys.readouterr().err


def test_a_study_stopped_by_an_error_in_its_report_keeps_out_and_its_tasks(tmp_path, monkeypatch):
    from hrc_cpp import HrcError
    from hrc_cpp.experiment import runner
    from hrc_cpp.experiment.protocol import SubjectResult, TaskRow

    def run_subject(protocol, subject, out_dir, on_task=None, hold=None):
        rows = []
        for k, (phase, _) in enumerate(PHASES):
            rate = 0.25 * int(subject.name[1:])  # S01 low, S02 high
            rows.append(TaskRow(subject.name, phase, 0, k, rate, 0.5, 0, 0, 0, 1.0))
            on_task(rows[-1])
        return SubjectResult(subject.name, rows)

    def finish(result):
        assert result.out_dir.name.startswith(".out.tmp-")  # the work folder, not OUT
        assert (result.out_dir / "tests.csv").is_file()
        raise HrcError("the report broke")

    monkeypatch.setattr(runner, "run_subject", run_subject)
    out = tmp_path / "out"
    before = _earlier_study(out)
    protocol = Protocol(seed=SEED, tasks_per_phase=1, duration_s=20.0)
    with pytest.raises(HrcError, match="the report broke"):
        run_study(2, out, protocol, progress=False, force=True, finish=finish)
    assert _files(out) == before
    partial = tmp_path / "out.partial"
    assert sorted(p.name for p in partial.iterdir()) == ["PARTIAL", "tasks.csv"]
    with open(partial / "tasks.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["subject"] for r in rows] == ["S01"] * 4 + ["S02"] * 4
    assert {r["group"] for r in rows} == {""}  # groups are a whole study's
    result = run_study(2, out, protocol, progress=False, force=True)
    assert result.out_dir == out and (out / "tests.csv").is_file()
    assert not (out / "PARTIAL").exists() and not (out / "report.md").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "out.partial"]


@pytest.mark.slow
def test_a_study_without_chromium_keeps_its_report_and_says_the_picture_is_missing(
    tmp_path, monkeypatch, caplog
):
    """The main job's set-up installs no browser: the tables and the report are written,
    the screenshot is skipped with a warning naming the package."""
    from hrc_cpp import HrcError

    def no_browser() -> str:
        raise HrcError("no chromium on PATH: install it (apt-get install -y chromium)")

    monkeypatch.setattr(report, "browser", no_browser)
    out = tmp_path / "s"
    _earlier_study(out)
    (out / "report.png").write_bytes(b"the earlier study's picture")
    args = ["--subjects", "2", "--seed", str(SEED), "--tasks-per-phase", "1", "--duration", "20"]
    assert cli.main(["study", *args, "--force", "--out", str(out)]) == 0
    assert (out / "report.html").is_file() and (out / "tasks.csv").is_file()
    assert (out / "tasks.csv").read_text() != EARLIER["tasks.csv"]  # replaced whole
    assert not (out / "report.png").exists()  # not the earlier study's either
    assert "report.png not taken: no chromium on PATH" in caplog.text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]
