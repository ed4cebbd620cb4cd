#!/usr/bin/env python3
"""The worker's safety (paper 000 §IV, docs/safety.md) over many random embedded runs.

Each run draws a profile (every shipped one, fast_reach included), a worker seed and a task
index from --seed, runs the cell embedded (rule_based, memq://, LCM log in a temporary
directory) and checks the claim of tests/python/safety_check.py on its log: separation at
least S_p or approach under the PFL speed while the arm moves, a protective stop while the
worker is unseen, no Bullet hand contact over 280 N while the arm approaches the hand, no
decision at the worker's current or next SKT. Prints the violation count, each failing
run's seed, and the figures; contacts while the arm did not approach (the worker striking
it) are counted apart.

    PYTHONPATH=build/dev/stage .venv/bin/python scripts/safety_sweep.py --runs 2000 --jobs 2
"""

from __future__ import annotations

import argparse
import math
import random
import statistics
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "python"))

from hrc_cpp._core import runtime  # noqa: E402
from hrc_cpp.runs import profiles  # noqa: E402
from safety_check import Limits, check_log, peak_wrist_speed  # noqa: E402
from test_runtime import station_model  # noqa: E402


def one_run(args: tuple[str, int, int, float]) -> dict:
    profile, seed, task_index, duration_s = args
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        cfg = runtime.RunConfig()
        cfg.mode = "rule_based"
        cfg.model_dir = str(station_model(tmp_path / "model"))
        cfg.profile = {"base": profile, "name": profile}
        cfg.seed = seed
        cfg.task_index = task_index
        cfg.duration_s = duration_s
        cfg.log_path = str(tmp_path / "run.lcmlog")
        s = runtime.EmbeddedRun(cfg).run()
        lim = Limits.for_run(cfg.tick_us, cfg.skeleton_rate_hz, cfg.control_rate_hz)
        label = f"profile={profile} seed={seed} task_index={task_index}"
        rep = check_log(cfg.log_path, lim, cfg.tick_us, label)
    violations = list(rep.violations)
    if s.max_hand_force_by_arm_n > lim.p.hand_transient_force_n:
        force = s.max_hand_force_by_arm_n
        violations.append(f"{label}: hand contact, the arm's share {force:.1f} N")
    if s.max_contact_approach_mps > lim.v_pfl:
        violations.append(
            f"{label}: the arm met the hand at {s.max_contact_approach_mps:.3f} m/s > v_pfl"
        )
    return {
        "label": label,
        "violations": violations,
        "states": rep.states,
        "moving_inside_sp": rep.moving_inside_sp,
        "unseen": rep.unseen_states,
        "min_sep": rep.min_separation_moving,
        "max_toward": rep.max_toward_inside_sp,
        "force": s.max_hand_force_n,
        "force_by_arm": s.max_hand_force_by_arm_n,
        "contact_approach": s.max_contact_approach_mps,
        "achievement": s.achievement_rate,
        "done": s.robot_tasks_done,
        "decisions": rep.decisions_run,
        "v_pfl": lim.v_pfl,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2000, help="embedded runs (default 2000)")
    ap.add_argument("--duration", type=float, default=60.0, help="simulated time per run [s]")
    ap.add_argument("--jobs", type=int, default=1, help="runs in parallel (processes)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the draws of the runs")
    ap.add_argument(
        "--peaks", action="store_true", help="print each profile's peak wrist speed and exit"
    )
    a = ap.parse_args()
    if a.peaks:
        # The true wrist sampled at the lockstep tick (10 ms) and at the camera (30 Hz).
        for name in sorted(profiles.names()):
            fine = peak_wrist_speed(name, range(1, 6), 0.01)
            camera = peak_wrist_speed(name, range(1, 6), 1.0 / 30.0)
            print(f"{name:12s} peak wrist speed {fine:.2f} m/s (10 ms), {camera:.2f} m/s (30 Hz)")
        return 0
    rng = random.Random(a.seed)
    names = sorted(profiles.names())
    draws = [
        (rng.choice(names), rng.randint(1, 2**31), rng.randint(0, 20), a.duration)
        for _ in range(a.runs)
    ]
    results = []
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for r in tqdm(pool.map(one_run, draws), total=len(draws), unit="run"):
            results.append(r)
            for v in r["violations"][:1]:
                tqdm.write(f"VIOLATION {v}")
    bad = [r for r in results if r["violations"]]
    n_viol = sum(len(r["violations"]) for r in results)
    states = sum(r["states"] for r in results)
    inside = sum(r["moving_inside_sp"] for r in results)
    min_sep = min((r["min_sep"] for r in results), default=math.inf)
    print(f"runs {len(results)} (seed {a.seed}, {a.duration:.0f} s each), profiles {names}")
    print(f"violations {n_viol} in {len(bad)} runs")
    for r in bad:
        print(f"  failing run: {r['label']} ({len(r['violations'])}): {r['violations'][0]}")
    v_pfl = results[0]["v_pfl"] if results else math.nan
    print(f"robot states checked {states}; moving inside S_p {inside} ({inside / states:.1%})")
    print(f"unseen states {sum(r['unseen'] for r in results)}")
    print(f"min separation while moving {min_sep:.3f} m")
    toward = max(r["max_toward"] for r in results)
    print(f"max approach speed inside S_p {toward:.3f} m/s (PFL limit {v_pfl:.3f} m/s)")
    forces = [r["force"] for r in results]
    touched = sum(f > 0.0 for f in forces)
    by_arm = [r["force_by_arm"] for r in results]
    onset = max(r["contact_approach"] for r in results)
    print(
        f"hand contacts in Bullet: {touched} runs, max {max(forces):.1f} N; the arm's share: "
        f"{sum(f > 0.0 for f in by_arm)} runs, max {max(by_arm):.1f} N (limit 280 N); "
        f"fastest arm approach at a contact's onset {onset:.3f} m/s"
    )
    # The extremes, to replay: the hardest contact (a strike) and the arm's largest share.
    for key, what in [("force", "hardest contact"), ("force_by_arm", "the arm's largest share")]:
        top = max(results, key=lambda r, k=key: r[k])
        if top[key] > 0.0:
            print(f"  {what}: {top[key]:.1f} N in {top['label']}")
    print(f"decisions that ran a task {sum(r['decisions'] for r in results)}")
    ach = statistics.mean(r["achievement"] for r in results)
    print(f"mean achievement rate {ach:.3f} (runs of {a.duration:.0f} s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
