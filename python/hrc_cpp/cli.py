"""The ``hrc`` command: fit a cell model, run and teach the cell, run the study, see and read
its logs, and run paper 001's learning space robot."""

from __future__ import annotations

import argparse
import sys

from hrc_cpp import HrcError


def build_parser() -> argparse.ArgumentParser:
    # Each group of subcommands lives beside the code it drives and registers itself here.
    from hrc_cpp import __version__, bridges, cli_cell, cli_model, console, hub
    from hrc_cpp.experiment import cli as experiment_cli
    from hrc_cpp.space import cli as space_cli
    from hrc_cpp.space import cognitive, truss
    from hrc_cpp.view import cli as view_cli

    parser = argparse.ArgumentParser(prog="hrc", description=__doc__)
    parser.add_argument("--version", action="version", version=f"hrc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    cli_model.register(sub)  # fit, show, worklog
    cli_cell.register(sub)  # demo, run, log, spy
    console.register(sub)  # feedback
    hub.register(sub)  # hub
    view_cli.register(sub)  # view
    bridges.register(sub)  # bridge openpose
    cognitive.register(sub)  # cognitive (paper 001 §V)
    truss.register(sub)  # truss (paper 001 §II–III)
    space_cli.register(sub)  # replan
    experiment_cli.register(sub)  # study
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one ``hrc`` command. A failure is one line on stderr, ``hrc COMMAND: error:
    what (file, field) and what to do``, and exit status 1 (130 when interrupted)."""
    args = build_parser().parse_args(argv)
    command = " ".join(
        str(c) for c in (args.command, getattr(args, "log_command", None)) if c is not None
    )
    try:
        return int(args.func(args) or 0)
    except (HrcError, ValueError, OSError) as e:
        print(f"hrc {command}: error: {error_text(e)}", file=sys.stderr)
        return 1
    except RecursionError:
        print(
            f"hrc {command}: error: an input is nested too deeply to be read; check the files",
            file=sys.stderr,
        )
        return 1
    except MemoryError:
        print(
            f"hrc {command}: error: out of memory; give fewer or shorter recordings",
            file=sys.stderr,
        )
        return 1
    except KeyboardInterrupt:
        print(f"hrc {command}: interrupted; no output was half-written", file=sys.stderr)
        return 130


def error_text(e: BaseException) -> str:
    """The message of an exception for the error line: an OSError names its file first."""
    if isinstance(e, OSError) and e.strerror and e.filename and str(e.filename) not in e.args:
        return f"{e.filename}: {e.strerror}"
    return str(e)


if __name__ == "__main__":
    sys.exit(main())
