"""Safety first (paper 000 §IV) as a property of whole embedded runs over random workers,
seeds and tasks: while the arm moves it is at least S_p (ISO/TS 15066 §5.5.4, with an honest
hand speed and reaction time) from the worker's hand and forearm, or it approaches them no
faster than the power-and-force-limiting speed (§5.5.5, Annex A); an unseen worker is a
protective stop; no Bullet contact with the hand exceeds its transient limit; no decision
runs a task at the worker's current or next SKT. The checker (safety_check.py) has its own
geometry; scripts/safety_sweep.py runs the same property over thousands of runs."""

from __future__ import annotations

import pytest
from hrc_cpp._core import robot, runtime
from hrc_cpp.runs import profiles
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from safety_check import Limits, check_log, peak_wrist_speed
from test_runtime import station_model


def test_fast_reach_peaks_over_2_mps_and_v_h_bounds_every_profile():
    # Sampled at the camera's 30 Hz, fast_reach's wrist passes 2 m/s...
    assert peak_wrist_speed("fast_reach", (1, 2), 1.0 / 30.0) >= 2.0
    # ...and at the lockstep tick no profile's wrist outruns the monitor's v_h.
    v_h = robot.SafetyParams().human_speed_mps
    assert v_h >= 1.6  # ISO/TS 15066 §5.5.4
    for name in profiles.names():
        assert peak_wrist_speed(name, (3,), 0.01) <= v_h, name


def assert_the_arm_s_contacts_within_limits(summary, lim, label: str) -> None:
    force = summary.max_hand_force_by_arm_n
    assert force <= lim.p.hand_transient_force_n, f"{label}: the arm's contact {force:.1f} N"
    onset = summary.max_contact_approach_mps
    assert onset <= lim.v_pfl, f"{label}: the arm met the hand at {onset:.3f} m/s > v_pfl"


def embedded_run(tmp_path, profile: str, seed: int, task_index: int, duration_s: float):
    log = tmp_path / f"{profile}_{seed}_{task_index}.lcmlog"
    cfg = runtime.RunConfig()
    cfg.mode = "rule_based"
    cfg.model_dir = str(station_model(tmp_path / "model"))
    cfg.profile = {"base": profile, "name": profile}
    cfg.seed = seed
    cfg.task_index = task_index
    cfg.duration_s = duration_s
    cfg.log_path = str(log)
    summary = runtime.EmbeddedRun(cfg).run()
    lim = Limits.for_run(cfg.tick_us, cfg.skeleton_rate_hz, cfg.control_rate_hz)
    label = f"profile={profile} seed={seed} task_index={task_index}"
    return summary, lim, check_log(str(log), lim, cfg.tick_us, label), label


@settings(
    max_examples=8,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    profile=st.sampled_from(sorted(profiles.names())),
    seed=st.integers(min_value=1, max_value=2**31),
    task_index=st.integers(min_value=0, max_value=20),
)
def test_separation_or_pfl_while_moving_and_no_unsafe_decision(tmp_path, profile, seed, task_index):
    summary, lim, rep, label = embedded_run(tmp_path, profile, seed, task_index, 60.0)
    n = len(rep.violations)
    assert not rep.violations, f"{label}: {n} violations, first: {rep.violations[0]}"
    # ISO/TS 15066's limits are for contacts the arm's motion causes: its share of each
    # contact (robot::ContactAttribution). A worker striking an arm that is held is stopped
    # by a rigid link (hypothesis seed 2: fast_reach seed 22682371 task 0, a ~1.8 m/s
    # strike from below, 374 N = v sqrt(m_H k), Annex A's free hand).
    assert_the_arm_s_contacts_within_limits(summary, lim, label)
    assert rep.states > 0
    assert rep.decisions_run > 0, label  # the property is about runs where the robot acts


@pytest.mark.parametrize("seed,task_index", [(1672722676, 1), (1779150356, 8)])
def test_the_hand_in_bullet_stays_where_the_worker_is_while_the_arm_idles(
    tmp_path, seed, task_index
):
    # Seen in scripts/safety_sweep.py --runs 2000 --duration 25 --seed 2031: 691.7 N and
    # 430.6 N while the arm approached, the monitor seeing the wrist 0.47-0.50 m away. The
    # Bullet hand was 1 m from the worker's: it froze mid-reach while the idle arm skipped
    # its physics steps, then chased the wrist at 54 m/s^2 with a drive that could not
    # brake, overshot by 0.4 m and struck the arm leaving WS3.
    summary, lim, rep, label = embedded_run(tmp_path, "fast_reach", seed, task_index, 25.0)
    assert not rep.violations, f"{label}: {rep.violations[0]}"
    assert_the_arm_s_contacts_within_limits(summary, lim, label)


def test_a_strike_on_the_braking_arm_counts_only_the_arm_s_share(tmp_path):
    # Seen in scripts/safety_sweep.py --runs 1000 --jobs 2 --duration 60 --seed 2032: 335.5 N
    # at t = 56.907 s, counted as the arm's because the link then moved toward the hand at
    # 0.15-0.18 m/s. The arm, stopped at t = 56.871 s, was braking toward the Bullet hand at
    # 0.22 m/s when they met; the hand closed at 2.4 m/s. The arm's share (F v_arm / v_close,
    # Annex A's F = v_rel sqrt(mu k)) is about 30 N; the strike spun joint 3 at 9.8 rad/s.
    summary, lim, rep, label = embedded_run(tmp_path, "fast_reach", 109683140, 3, 57.0)
    assert not rep.violations, f"{label}: {rep.violations[0]}"
    assert summary.max_hand_force_n > 300.0, label  # the strike itself is in the log
    assert_the_arm_s_contacts_within_limits(summary, lim, label)
    assert 0.1 < summary.max_contact_approach_mps < 0.3, label  # braking, not held
    assert summary.max_hand_force_by_arm_n < 0.2 * summary.max_hand_force_n, label


def test_the_fast_worker_is_near_the_moving_arm_and_the_arm_stays_useful(tmp_path):
    # fast_reach near the moving arm: the property is not vacuous, and the arm still works.
    summary, lim, rep, label = embedded_run(tmp_path, "fast_reach", 7, 10, 300.0)
    assert not rep.violations, rep.violations[0]
    assert rep.moving_inside_sp > 100, label  # PFL, not separation, was in charge
    assert rep.max_toward_inside_sp > 0.5 * lim.v_pfl, label
    assert summary.robot_tasks_done >= 6, label
    assert summary.achievement_rate >= 0.75, label


def test_placing_next_to_a_station_s_objects_does_not_kick_the_arm_toward_the_worker(tmp_path):
    # A seeded run where the place stroke once lowered a tray into its neighbour at WS1 with
    # the worker 0.24 m away: the contact kicked joint 3 and the arm approached the hand at
    # 0.87 m/s (t = 146.2 s). Placed square to the station's grid, it touches nothing.
    summary, lim, rep, label = embedded_run(tmp_path, "average", 1, 10, 148.0)
    assert not rep.violations, f"{label}: {rep.violations[0]}"
    assert summary.robot_tasks_done >= 8, label
