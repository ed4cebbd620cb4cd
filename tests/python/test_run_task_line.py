"""``hrc run``'s line per evaluation task says what its decision counts are, in words,
with the counts results.csv holds (docs/frames.md defines them)."""

from __future__ import annotations

import csv
import re

from hrc_cpp.cli import main as cli

# A few seconds: one demonstration and one evaluation task of 20 s simulated, deciding
# every 0.25 s (not the default 0.5 s: the line must say the run's own period).
TINY = """\
mode = "rule_based"
seed = 1
task_time_limit_s = 20.0
decision_period_s = 0.25

[tasks]
demonstration = 1
evaluation = 1

[[profiles]]
name = "skilled"
"""

LINE = re.compile(
    r"skilled: rule_based task 0: access accuracy [\d.]+ \(\d+ visits\), achievement [\d.]+, "
    r"(\d+) robot decisions \(one per 0\.25 s while the arm is idle, waits included\), "
    r"(\d+) of them ones the skilled operator would not accept, [\d.]+ s wall$"
)


def test_the_task_line_says_what_its_decision_counts_are(tmp_path, capsys):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "out"
    assert cli.main(["run", "--config", str(cfg), "--out", str(out)]) == 0
    lines = [s for s in capsys.readouterr().err.splitlines() if "rule_based task 0" in s]
    assert len(lines) == 1, lines
    m = LINE.search(lines[0])
    assert m, lines[0]
    assert " wrong)" not in lines[0]  # "N decisions (M wrong)" said nothing of what they were
    with open(out / "results.csv", newline="") as fh:
        row = next(r for r in csv.DictReader(fh) if r["phase"] == "evaluation")
    decisions, wrong = int(m[1]), int(m[2])
    assert (decisions, wrong) == (int(row["decisions"]), int(row["wrong_decisions"]))
    # "One per period while the arm is idle": never more than the task's time allows.
    assert 0 < decisions <= float(row["sim_duration_s"]) / 0.25 + 1
    assert 0 <= wrong <= decisions
