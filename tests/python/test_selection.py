"""Python API of the task selector (paper 000 §IV) and the learning core it builds on.

The C++ logic is tested in tests/cpp/{selection,learning}; these tests check that the
bindings carry values, arrays and errors across faithfully and that a selector and a
learner can be driven from Python end to end.
"""

from __future__ import annotations

import hrc_cpp
import numpy as np
import pytest
from hrc_cpp._core import learning, selection

WS1, WS2, WS3, WS4 = 0, 1, 2, 3


def cell_input(current: int, nxt: int, accesses: list[int]) -> selection.SelectionInput:
    inp = selection.SelectionInput()
    inp.utime = 1_000_000
    inp.current_skt = current
    inp.estimated_next_skt = nxt
    inp.skt_station = [WS1, WS2, WS3, WS4, None]
    inp.skt_access_count = accesses
    return inp


def test_rule_based_decision_crosses_with_reason_and_arrays() -> None:
    dut = selection.RuleBasedSelector()
    inp = cell_input(0, 1, [1, 3, 2, 0, 0])
    inp.task_executed_count = np.array([0, 0, 1, 0])
    d = dut.decide(inp)
    assert d.task == 3
    assert d.task_name == "retrieve_ws3"
    assert d.mode == selection.Mode.RULE_BASED
    assert d.decision_id == 1
    assert d.reason == (
        "retrieve_ws3: WS3 accessed 2× vs served 1×; excluded refill_blocks, "
        "supply_container (worker at WS1)"
    )
    assert d.executable.dtype == np.bool_
    np.testing.assert_array_equal(d.executable, [False, False, True, True])
    np.testing.assert_array_equal(d.priority, [1.0, 1.0, 1.0, 0.0])
    assert inp.skt_station == [WS1, WS2, WS3, WS4, None]
    assert "retrieve_ws3" in repr(d)


def test_human_error_and_nothing_executable_wait() -> None:
    dut = selection.RuleBasedSelector()
    d = dut.decide(cell_input(1, 1, [0, 2, 0, 5, 0]))
    assert (d.task, d.human_error) == (0, True)
    inp = cell_input(2, 3, [2, 0, 1, 1, 0])
    inp.robot_can_run = [False, False, True, True]
    d = dut.decide(inp)
    assert (d.task, d.human_error) == (0, False)
    assert d.reason.startswith("wait: no executable task")
    assert d.decision_id == 2


def test_executed_counts_follow_task_feedback_from_python() -> None:
    dut = selection.RuleBasedSelector()
    inp = cell_input(-1, -1, [0, 0, 2, 0, 0])
    assert dut.decide(inp).task == 3
    dut.on_task_started(3, 1_000_000)
    assert dut.running == 3
    dut.on_task_done(3, 2_000_000)
    assert dut.running is None
    np.testing.assert_array_equal(dut.executed_counts, [0, 0, 1, 0])
    dut.on_feedback(selection.Feedback(utime=2_000_001, decision_id=1, task=4))  # ignored


@pytest.mark.parametrize(
    ("field", "value", "needle"),
    [
        ("current_skt", 9, "current_skt"),
        ("skt_access_count", [1, 2], "skt_access_count"),
        ("task_executed_count", [1, 2, 3], "task_executed_count"),
        ("robot_can_run", [True], "robot_can_run"),
        ("wrist_distance_m", [0.1, 0.2, float("nan"), 0.3, 0.4], "wrist_distance_m"),
    ],
)
def test_invalid_input_raises_input_error(field: str, value: object, needle: str) -> None:
    inp = cell_input(0, 1, [0, 0, 0, 0, 0])
    setattr(inp, field, value)
    with pytest.raises(hrc_cpp.InputError, match=needle):
        selection.RuleBasedSelector().decide(inp)


def test_bad_task_and_station_numbers_raise_input_error() -> None:
    dut = selection.RuleBasedSelector()
    with pytest.raises(hrc_cpp.InputError, match="invalid task number 7"):
        dut.on_task_started(7, 0)
    with pytest.raises(hrc_cpp.InputError, match="invalid task number"):
        selection.Feedback(utime=0, decision_id=1, task=-1)
    inp = selection.SelectionInput()
    with pytest.raises(hrc_cpp.InputError, match="invalid station 5"):
        inp.skt_station = [0, 5]
    with pytest.raises(hrc_cpp.ModelError, match="tie_order"):
        selection.RuleBasedSelector(selection.RuleBasedParams(tie_order=[1, 1, 2, 3]))


def test_python_selector_plugs_into_the_interface() -> None:
    class AlwaysWs4(selection.Selector):
        def __init__(self) -> None:
            super().__init__()
            self.started: list[int] = []

        def decide(self, input: selection.SelectionInput) -> selection.Decision:  # noqa: A002
            d = selection.RuleBasedSelector.apply_rule(input, [0, 0, 0, 0])
            d.task = 4
            return d

        def on_task_started(self, task: int, utime: int) -> None:
            self.started.append(task)

        def on_task_done(self, task: int, utime: int, completed: bool) -> None:
            pass

        @property
        def mode(self) -> selection.Mode:  # type: ignore[override]
            return selection.Mode.OPERATOR

    dut = AlwaysWs4()
    assert dut.decide(cell_input(-1, -1, [0, 0, 0, 0, 0])).task == 4
    dut.on_task_started(4, 10)
    assert dut.started == [4]


def test_seeded_sweep_never_picks_the_workers_station() -> None:
    rng = np.random.default_rng(20261212)
    dut = selection.RuleBasedSelector()
    task_station = {1: WS1, 2: WS1, 3: WS3, 4: WS4}
    chosen = 0
    for t in range(500):
        n = int(rng.integers(1, 8))
        inp = selection.SelectionInput()
        inp.utime = t
        inp.skt_station = [None if s < 0 else int(s) for s in rng.integers(-1, 5, n)]
        inp.skt_access_count = rng.integers(0, 4, n)
        inp.current_skt = int(rng.integers(-1, n))
        inp.estimated_next_skt = int(rng.integers(-1, n))
        inp.task_executed_count = rng.integers(0, 3, 4)
        d = dut.decide(inp)
        # Paper 000 §IV, recomputed from the input: a task's priority is the accesses of
        # the SKTs at its station minus the times it ran; tasks at the worker's current or
        # next SKT's station are excluded; the most needed (> 0) runs, ties to task 1 first.
        stations = np.array([-1 if s is None else s for s in inp.skt_station])
        accesses, ran = np.asarray(inp.skt_access_count), np.asarray(inp.task_executed_count)
        need = np.array(
            [accesses[stations == task_station[t]].sum() - ran[t - 1] for t in (1, 2, 3, 4)]
        )
        busy = {stations[k] for k in (inp.current_skt, inp.estimated_next_skt) if k >= 0}
        may_run = np.array([task_station[t] not in busy for t in (1, 2, 3, 4)])
        np.testing.assert_array_equal(d.priority, need)
        np.testing.assert_array_equal(d.executable, may_run)
        candidates = np.where(may_run & (need > 0), need, 0)
        human_error = inp.current_skt >= 0 and inp.current_skt == inp.estimated_next_skt
        expected = 0 if human_error or candidates.max() == 0 else int(np.argmax(candidates)) + 1
        assert d.task == expected, (t, d.reason)
        if d.task == 0:
            continue
        chosen += 1
        for skt in (inp.current_skt, inp.estimated_next_skt):
            if skt >= 0 and inp.skt_station[skt] is not None:
                assert inp.skt_station[skt] != task_station[d.task]
    assert chosen > 50


# --- learning core through the bindings -------------------------------------------------


def test_value_iteration_hand_solved_two_state_mdp() -> None:
    # A stay → A r0, A move → B r1, B stay → B r2, B move → A r0, γ = 0.5: V = (3, 4).
    p = np.zeros((2, 2, 2))
    r = np.zeros((2, 2, 2))
    p[0, 0, 0] = 1
    p[1, 0, 1], r[1, 0, 1] = 1, 1
    p[0, 1, 1], r[0, 1, 1] = 1, 2
    p[1, 1, 0] = 1
    mdp = learning.Mdp(p, r)
    res = learning.value_iteration(mdp, gamma=0.5, tolerance=1e-12)
    np.testing.assert_allclose(res.value, [3.0, 4.0], atol=1e-9)
    np.testing.assert_allclose(res.q, [[1.5, 3.0], [4.0, 1.5]], atol=1e-9)
    np.testing.assert_array_equal(res.policy, [1, 0])
    np.testing.assert_allclose(
        learning.policy_evaluation(mdp, np.array([0, 0]), 0.5, 1e-12), [0.0, 4.0], atol=1e-9
    )
    np.testing.assert_allclose(
        learning.policy_evaluation(mdp, np.full((2, 2), 0.5), 0.5, 1e-12),
        # V = 0.5 Q(stay) + 0.5 Q(move): VA = 0.5(0.5VA) + 0.5(1 + 0.5VB),
        # VB = 0.5(2 + 0.5VB) + 0.5(0.5VA), i.e. 0.75VA = 0.5 + 0.25VB and
        # 0.75VB = 1 + 0.25VA ⇒ VB = 7/4, VA = 5/4 (solved by hand).
        [1.25, 1.75],
        atol=1e-9,
    )
    np.testing.assert_array_equal(mdp.transition, p)
    with pytest.raises(hrc_cpp.ModelError, match="gamma"):
        learning.value_iteration(mdp, gamma=1.5)
    with pytest.raises(hrc_cpp.ModelError, match="sums to"):
        learning.Mdp(p * 0.5 + 0.1, r)


def test_mdp_from_arrays_is_maximum_likelihood() -> None:
    mdp = learning.Mdp.from_arrays(
        np.array([0, 0, 0, 0]),
        np.array([1, 1, 1, 1]),
        np.array([1.0, 2.0, 3.0, -5.0]),
        np.array([1, 1, 1, 0]),
        num_states=2,
        num_actions=2,
    )
    assert mdp.count(0, 1) == 4
    assert mdp.probability(0, 1, 1) == 0.75
    assert mdp.reward(0, 1, 1) == 2.0
    assert not mdp.available(0, 0)
    assert mdp.terminal(1)
    with pytest.raises(hrc_cpp.InputError, match="transition 0"):
        learning.Mdp.from_arrays(np.array([3]), np.array([0]), np.array([0.0]), np.array([0]), 2, 2)


def test_q_learning_converges_and_round_trips_through_a_file(tmp_path) -> None:
    # Deterministic chain 0-1-2-3-4, right from 3 into terminal 4 pays 10, else -1.
    params = learning.QLearningParams(
        alpha=0.5, gamma=0.6, epsilon_initial=1.0, epsilon_decay=0.995, epsilon_min=0.3
    )
    dut = learning.QLearning(5, 2, params, seed=2026)
    rng = np.random.default_rng(4242)
    for _ in range(3000):
        s = int(rng.integers(0, 4))
        for _ in range(50):
            a = dut.select_action(s)
            s2 = s + 1 if a == 1 else max(0, s - 1)
            r = 10.0 if s2 == 4 and a == 1 else -1.0
            dut.update(s, a, r, s2, terminal=s2 == 4)
            s = s2
            if s == 4:
                break
        dut.end_episode()
    # V* = (0.2, 2, 5, 10): Q(s, right) = V*(s); Q(s, left) = -1 + 0.6 V*(max(0, s-1)).
    v = np.array([0.2, 2.0, 5.0, 10.0])
    np.testing.assert_allclose(dut.q[:4, 1], v, atol=1e-6)
    np.testing.assert_allclose(dut.q[:4, 0], -1.0 + 0.6 * v[[0, 0, 1, 2]], atol=1e-6)
    assert dut.epsilon == pytest.approx(0.3)

    path = str(tmp_path / "q.bin")
    learning.save_q_table(path, dut)
    rec = learning.load_q_table(path)
    np.testing.assert_array_equal(rec.table.values, dut.q)
    assert rec.episodes == 3000
    other = learning.QLearning(5, 2, params, seed=1)
    learning.load_q_table_into(path, other)
    np.testing.assert_array_equal(other.q, dut.q)
    assert other.epsilon == dut.epsilon

    data = (tmp_path / "q.bin").read_bytes()
    (tmp_path / "cut.bin").write_bytes(data[:-3])
    with pytest.raises(hrc_cpp.ModelError, match="truncated"):
        learning.load_q_table(str(tmp_path / "cut.bin"))
    flipped = bytearray(data)
    flipped[60] ^= 1
    (tmp_path / "bad.bin").write_bytes(bytes(flipped))
    with pytest.raises(hrc_cpp.ModelError, match="checksum"):
        learning.load_q_table(str(tmp_path / "bad.bin"))


def test_q_table_and_params_validate() -> None:
    with pytest.raises(hrc_cpp.ModelError, match="alpha"):
        learning.QLearning(2, 2, learning.QLearningParams(alpha=0.0), seed=0)
    with pytest.raises(hrc_cpp.InputError, match="finite"):
        learning.QTable(np.array([[0.0, np.nan]]))
    t = learning.QTable(np.array([[0.0, 1.0], [2.0, 2.0]]))
    assert t.greedy_action(0) == 1
    assert t.greedy_action(1) == 0
    assert t.greedy_action(0, allowed=[True, False]) == 0
    np.testing.assert_array_equal(t.greedy_policy(), [1, 0])
    assert "alpha=0.1" in repr(learning.QLearningParams())
