"""Learning from the worker's corrections (paper 000 §V) through the runtime: training runs
journal what was taught, the after-learning robot acts on it, the journal survives kill -9,
and a training run's greedy action is the taught task where the worker taught one."""

from __future__ import annotations

import random
import signal
import subprocess
import time
from pathlib import Path

import pytest
from hrc_cpp import InputError, ModelError
from hrc_cpp._core import learning, runtime, selection
from test_runtime import _runtime_binary, station_model

# Failure cause 1 of §VII: the WS3 SKT is too small to be accessed, so the §IV rule never
# sees a product put down there and never retrieves it; only the worker's corrections can
# teach the robot to.
SMALL_WS3 = {"sd": 0.05, "radius": 3.0}


def small_ws3_model(path: Path) -> Path:
    import json

    station_model(path, **SMALL_WS3)
    doc = json.loads((path / "cell_model.json").read_text())
    doc["skts"][2]["covariance"] = [[1e-6, 0, 0], [0, 1e-6, 0], [0, 0, 1e-6]]  # 1 mm
    (path / "cell_model.json").write_text(json.dumps(doc))
    return path


def run(model: Path, mode: str, seed: int, task: int, journal: Path | None = None, **kw):
    rc = runtime.RunConfig()
    rc.profile = {"base": "skilled", "name": "skilled"}
    rc.seed = seed
    rc.task_index = task
    rc.mode = mode
    rc.model_dir = str(model)
    rc.duration_s = 300.0
    if journal is not None:
        rc.learning_path = str(journal)
    for k, v in kw.items():
        setattr(rc, k, v)
    return runtime.EmbeddedRun(rc).run()


def journal_steps(path: Path) -> list[tuple]:
    states = selection.LearningStates(4, 2)
    j = learning.TeachingJournal(str(path), states.num_states, states.num_actions)
    return [(s.decision_id, s.state, s.action, s.next_state, s.taught, s.revision) for s in j.steps]


def test_training_teaches_what_the_rule_cannot_do_and_after_learning_does_it(tmp_path):
    model = small_ws3_model(tmp_path / "model")
    journal = tmp_path / "teaching.journal"
    training = [run(model, "training", 20 + i, 10 + i, journal) for i in range(3)]
    # Whether a task meets a WS3 product in a state where retrieving it was taught depends
    # on the whole timeline: of seeds 30-33, 32 and 33 do (31 did too before objects were
    # set down square to their station, which moved its timeline).
    after = [run(model, "after_learning", 30 + i, 13 + i, journal) for i in range(4)]
    before = [run(model, "rule_based", 30 + i, 13 + i) for i in range(4)]  # the same tasks
    # The rule never retrieves from WS3: the worker should correct it, and does.
    assert all(s.feedback_should > 0 for s in training)
    assert sum(s.taught for s in training) > 0
    assert training[-1].journal_steps == len(journal_steps(journal))
    taught = [s for s in journal_steps(journal) if s[4] >= 0 and not s[5]]
    assert any(s[4] == 3 for s in taught), taught  # "retrieve from WS3" was taught
    # The Table I counts are per action, not per decision tick.
    assert all(s.feedback_given <= s.feedback_should for s in training)
    assert all(s.feedback_should < 20 for s in training)

    # After learning, the robot carries the WS3 products the rule left there: with WS4's
    # two at most, more than two stored means WS3's were retrieved too.
    assert all(s.stored <= 2 for s in before), [s.stored for s in before]
    assert all(s.decisions_per_task[3] == 0 for s in before)  # the rule never retrieves WS3
    assert any(s.decisions_per_task[3] > 0 for s in after)
    assert any(s.stored > 2 for s in after), [s.stored for s in after]

    def mean(xs, attr):
        return sum(getattr(s, attr) for s in xs) / len(xs)

    assert mean(after, "stored") > mean(before, "stored")
    # Strictly: the taught robot achieves more on the same tasks (0.6875 vs 0.625).
    assert mean(after, "achievement_rate") > mean(before, "achievement_rate")
    assert all(s.journal_steps == len(journal_steps(journal)) for s in after)  # read only


def test_greedy_action_is_the_taught_task_where_feedback_was_given(tmp_path):
    model = small_ws3_model(tmp_path / "model")
    journal = tmp_path / "teaching.journal"
    for i in range(3):
        run(model, "training", 40 + i, 8 + i, journal)
    states = selection.LearningStates(4, 2)
    j = learning.TeachingJournal(str(journal), states.num_states, states.num_actions)
    params = learning.QLearningParams()
    params.alpha, params.gamma = 0.1, 0.9
    learner = learning.FeedbackLearner(states.num_states, states.num_actions, params)
    learner.replay(j)
    by_decision = {s.decision_id: s for s in j.steps if not s.revision}
    taught: dict[int, int] = {}  # state -> the task last taught there
    corrected: set[tuple[int, int]] = set()  # (state, task) the worker corrected
    for s in j.steps:
        step = by_decision[s.decision_id] if s.revision else s
        if s.taught >= 0 and s.taught != step.action:
            taught[step.state] = s.taught
            corrected.add((step.state, step.action))
    assert taught, "the worker taught nothing"
    checked = 0
    for state, task in taught.items():
        if (state, task) in corrected:
            continue  # the taught task was itself corrected later
        tied = {a for a in range(5) if abs(learner.q[state, a] - learner.q[state, task]) < 1e-9}
        assert learner.greedy_action(state) in tied, (states.describe(state), learner.q[state])
        checked += 1
    assert checked > 0


def test_kill_minus_nine_loses_nothing_taught(tmp_path):
    """A training process killed at random moments, again and again: every step on disk
    before a kill is still there, in order, after it; the journal always opens."""
    model = small_ws3_model(tmp_path / "model")
    journal = tmp_path / "teaching.journal"
    exe = _runtime_binary()
    rng = random.Random(7)
    seen: list[tuple] = []
    kills = 0
    for task in range(9):
        cmd = [str(exe), "--component", "all", "--mode", "training", "--learning", str(journal),
               "--model", str(model), "--seed", str(50 + task), "--profile", "skilled",
               "--task-index", str(8 + task), "--duration", "300"]  # fmt: skip
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if task < 8:  # the last one runs to its end
            time.sleep(rng.uniform(0.1, 1.5))
            if p.poll() is None:
                p.send_signal(signal.SIGKILL)
                kills += 1
        p.wait(timeout=120)
        now = journal_steps(journal) if journal.exists() else []
        assert now[: len(seen)] == seen, f"steps lost after the kill of task {task}"
        seen = now
    assert kills >= 3
    assert any(s[4] >= 0 for s in seen), "nothing was taught before the kills"


def test_bad_feedback_and_journals_are_refused(tmp_path):
    model = small_ws3_model(tmp_path / "model")
    with pytest.raises(ModelError, match="learning_path"):
        run(model, "training", 1, 8)
    with pytest.raises(ModelError, match="holds nothing taught"):
        run(model, "after_learning", 1, 8, tmp_path / "missing.journal")
    bad = tmp_path / "bad.journal"
    bad.write_bytes(b"not a journal, just some bytes that are long enough")
    with pytest.raises(ModelError, match="not a teaching journal"):
        run(model, "training", 1, 8, bad)
    states = selection.LearningStates(4, 2)
    params = learning.QLearningParams()
    params.gamma = 0.9
    learner = learning.FeedbackLearner(states.num_states, states.num_actions, params)
    step = learning.TaughtStep()
    step.taught = 7
    with pytest.raises(InputError, match="invalid task number 7"):
        learner.apply(step)
