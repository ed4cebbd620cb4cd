"""The ``hrc`` command: fit a cell model, inspect it, run the cell, read its logs."""

from __future__ import annotations

import argparse
import sys

from hrc_cpp import HrcError


def build_parser() -> argparse.ArgumentParser:
    # Each group of subcommands lives beside the code it drives and registers itself here.
    from hrc_cpp import bridges, cli_cell, cli_model, console
    from hrc_cpp.experiment import cli as experiment_cli
    from hrc_cpp.view import cli as view_cli

    parser = argparse.ArgumentParser(prog="hrc", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    cli_model.register(sub)  # fit, show, worklog
    cli_cell.register(sub)  # demo, run, log, spy
    console.register(sub)  # feedback
    view_cli.register(sub)  # view
    bridges.register(sub)  # bridge openpose
    experiment_cli.register(sub)  # study
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (HrcError, ValueError, OSError) as e:
        print(f"hrc {args.command}: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
