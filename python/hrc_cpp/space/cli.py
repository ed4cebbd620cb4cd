"""``hrc replan case1|case2|case3 --seed S --out DIR``: paper 001 §IV.B re-planning.

Writes DIR/table.csv (ours beside the paper's Table 1), DIR/spread.csv over the seeds,
and for the first seed DIR/caseN_motion.lcmlog (robot_state_t on HRC_ROBOT_STATE) and
DIR/caseN_motion.png (counterparts of Figs 4-7).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hrc_cpp.space import replan
from hrc_cpp.space.replan import PAPER_PARAMS


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``replan`` to the ``hrc`` parser."""
    p = sub.add_parser(
        "replan",
        help="re-planning by Q-learning, paper 001 cases 1-3 (Table 1)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("cases", nargs="+", choices=["case1", "case2", "case3"], help="cases to run")
    p.add_argument("--seed", type=int, default=1, help="first seed (default 1)")
    p.add_argument("--seeds", type=int, default=1, help="number of seeds: seed .. seed+N-1")
    p.add_argument("--out", type=Path, default=Path("out/replan"), help="output directory")
    d = PAPER_PARAMS
    p.add_argument("--alpha", type=float, help=f"learning rate (paper: {d['alpha']})")
    p.add_argument("--gamma", type=float, help=f"discount rate (paper: {d['gamma']})")
    p.add_argument("--epsilon", type=float, help=f"initial epsilon (paper: {d['epsilon']})")
    p.add_argument(
        "--epsilon-decay", type=float, help=f"epsilon factor per episode ({d['epsilon_decay']})"
    )
    p.add_argument(
        "--deterministic-epsilon",
        type=float,
        help=f"epsilon counted as deterministic ({d['deterministic_epsilon']})",
    )
    p.add_argument(
        "--stable-episodes",
        type=int,
        help=f"episodes without a policy change ({d['stable_episodes']})",
    )
    p.add_argument("--max-episodes", type=int, help=f"episode budget ({d['max_episodes']})")
    p.add_argument(
        "--error-mm",
        type=float,
        dest="measurement_error_mm",
        help=f"case 1 vision error, mean [mm] ({d['measurement_error_mm']})",
    )
    p.add_argument("--no-motion", action="store_true", help="skip the LCM log and picture")
    p.set_defaults(func=cmd_replan)


def cmd_replan(args: argparse.Namespace) -> int:
    if args.seeds < 1:
        raise ValueError("--seeds must be >= 1")
    keys = ("alpha", "gamma", "epsilon", "epsilon_decay", "deterministic_epsilon",
            "stable_episodes", "max_episodes", "measurement_error_mm")  # fmt: skip
    params = {k: getattr(args, k) for k in keys}
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in dict.fromkeys(args.cases):
        case = int(name[-1])
        for seed in range(args.seed, args.seed + args.seeds):
            progress = None if args.quiet else replan.stderr_progress(case, seed)
            result = replan.run_case(case, seed, params, progress)
            rows.append(result.row)
            r = result.row
            print(f"case {case} seed {seed}: {r['states']} states, {r['steps']} steps, "
                  f"{r['episodes']} episodes, {r['seconds']} s, converged {r['converged']}, "
                  f"goal from all starts {r['goal_from_all_starts']}  (paper: "
                  f"{r['paper_steps']} steps, {r['paper_episodes']} episodes, "
                  f"{r['paper_seconds']} s)")  # fmt: skip
            if seed == args.seed and not args.no_motion:
                out = replan.write_outputs(args.out, result, f"case{case}_motion")
                print(f"  motion: {out['log']}, {out['png']} (component in the notch: "
                      f"{out['in_notch']})")  # fmt: skip
            sys.stdout.flush()
    table = replan.write_table(args.out / "table.csv", rows)
    spread = replan.write_spread(args.out / "spread.csv", rows)
    print(f"wrote {table} and {spread}")
    return 0
