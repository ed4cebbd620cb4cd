"""``hrc replan case1|case2|case3|cell --seed S --out DIR``: paper 001 §IV.B re-planning.

Writes DIR/table.csv (ours beside the paper's Table 1), DIR/spread.csv over the seeds,
and for the first seed DIR/caseN_motion.lcmlog (robot_state_t on HRC_ROBOT_STATE) and
DIR/caseN_motion.png (counterparts of Figs 4-7). ``cell`` runs the robot task "retrieve
WS3" with a box across its path: the blocked motions re-plan around it (docs/space.md),
drawn in DIR/cell_detour.png.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hrc_cpp.space import cell_replan, replan
from hrc_cpp.space.replan import PAPER_PARAMS


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``replan`` to the ``hrc`` parser."""
    p = sub.add_parser(
        "replan",
        help="re-planning by Q-learning, paper 001 cases 1-3 (Table 1)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "cases", nargs="+", choices=["case1", "case2", "case3", "cell"], help="cases to run"
    )
    p.add_argument("--seed", type=int, default=1, help="first seed")
    p.add_argument(
        "--seeds", type=int, default=1, metavar="N", help="number of seeds: seed .. seed+N-1"
    )
    p.add_argument("--out", type=Path, default=Path("out/replan"), help="output directory")
    d = PAPER_PARAMS
    # Defaults: the paper's parameters (Table 1).
    for flag, help_text in (
        ("--alpha", "learning rate"),
        ("--gamma", "discount rate"),
        ("--epsilon", "initial epsilon"),
        ("--epsilon-decay", "epsilon factor per episode"),
        ("--deterministic-epsilon", "epsilon counted as deterministic"),
        ("--stable-episodes", "episodes without a policy change"),
        ("--max-episodes", "episode budget"),
    ):
        key = flag[2:].replace("-", "_")
        p.add_argument(flag, type=type(d[key]), default=d[key], help=help_text)
    p.add_argument(
        "--error-mm",
        type=float,
        default=d["measurement_error_mm"],
        dest="measurement_error_mm",
        help="case 1 vision error, mean [mm]",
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
        if name == "cell":
            _cell(args)
            continue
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
    if not rows:
        return 0
    table = replan.write_table(args.out / "table.csv", rows)
    spread = replan.write_spread(args.out / "spread.csv", rows)
    print(f"wrote {table} and {spread}")
    return 0


def _cell(args: argparse.Namespace) -> None:
    run = cell_replan.run_cell_detour(args.seed)
    print(f"cell seed {args.seed}: {run.status}, {run.replans} re-plans, {run.episodes} "
          f"episodes, {run.replan_seconds:.3f} s re-planning (wall), task {run.elapsed_s:.2f} s "
          f"(simulated), box touched {run.touched_box}: {run.message}")  # fmt: skip
    if not args.no_motion:
        print(f"  picture: {cell_replan.plot_cell_detour(args.out / 'cell_detour.png', run)}")
    sys.stdout.flush()
