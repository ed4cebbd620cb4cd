"""The paper-000 study end to end (§VI: per subject 8 operator tasks, the fit, 8 before,
8 training, 8 after), timed and split: wall time, the tasks' CPU time, the fits (reading
the operator logs included), and the rest (grouping, tests, tables). The targets of the
README's speed table are printed beside the figures; there is no peer that runs this
study, so this bench states figures, not a ratio.

    .venv/bin/python bench/bench_study.py [--subjects 10] [--jobs 2] [--seed 90817]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

TARGET_WALL_S = 120.0  # 10 subjects, --jobs 2, 2 cores
TARGET_FIT_SHARE = 0.10
TARGET_TASK_CPU_S = 0.3  # a 5-minute task, all components embedded (>= 1000x real time)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=90817)
    ap.add_argument("--tasks-per-phase", type=int, default=8)
    args = ap.parse_args()
    from hrc_cpp.experiment import Protocol, run_study

    load = os.getloadavg()[0]
    protocol = Protocol(seed=args.seed, tasks_per_phase=args.tasks_per_phase)
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        result = run_study(args.subjects, out, protocol, jobs=args.jobs, progress=False)
        wall = time.perf_counter() - t0
    tasks = len(result.rows)
    cpu = sum(r.cpu_s for r in result.rows)
    sim = protocol.duration_s
    print(
        f"study: {args.subjects} subjects x {4 * args.tasks_per_phase} tasks, --jobs "
        f"{args.jobs}, seed {args.seed}; load average {load:.2f} at the start, "
        f"{os.getloadavg()[0]:.2f} at the end, {os.cpu_count()} cores"
    )
    print(f"  wall time:            {wall:8.1f} s   (target <= {TARGET_WALL_S:.0f} s)")
    print(
        f"  tasks' CPU time:      {cpu:8.1f} s   ({tasks} tasks, {cpu / tasks:.3f} s each, "
        f"at most {sim:.0f} s simulated; target <= {TARGET_TASK_CPU_S} s for a 5-minute task)"
    )
    print(
        f"  fits:                 {result.fit_s:8.1f} s   ({result.fit_s / wall:.1%} of the wall "
        f"time summed over {args.jobs} process(es); target <= {TARGET_FIT_SHARE:.0%})"
    )
    per_job = (cpu + result.fit_s) / args.jobs
    print(f"  tasks + fits per job: {per_job:8.1f} s   (the rest is start-up and analysis)")
    if result.excluded:
        print(f"  excluded: {result.excluded}")


if __name__ == "__main__":
    main()
