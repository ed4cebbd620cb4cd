"""The ``hrc`` command: fit a cell model, run and teach the cell, run the study, see and read
its logs, and run paper 001's learning space robot."""

from __future__ import annotations

import argparse
import difflib
import logging
import re
import sys
from collections.abc import Iterable, Iterator
from typing import Any

from hrc_cpp import HrcError, __version__, bridges, console
from hrc_cpp.cli import cell, model
from hrc_cpp.experiment import cli as experiment_cli
from hrc_cpp.runs import hub
from hrc_cpp.space import cli as space_cli
from hrc_cpp.space import cognitive, truss
from hrc_cpp.view import cli as view_cli


class HelpFormatter(argparse.HelpFormatter):
    """Every option's default in its help, in one style (``(default: X)``), unless the help
    describes it in words or there is none to say (a flag, no default). A default written by
    hand, ``(X)`` or ``(default X)``, is replaced by the standard one."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        d = action.default
        if (
            d is None
            or d is argparse.SUPPRESS
            or isinstance(d, bool)
            or d == ""
            or action.nargs == 0
            or not (action.option_strings or action.nargs in ("?", "*"))
        ):
            return action.help
        values = {str(d)} | ({f"{d:g}"} if isinstance(d, float) else set())
        for v in values:
            for hand in (f" ({v})", f" (default {v})", f" (default: {v})", f"default {v}"):
                text = text.replace(hand, "")
        if "default" in text:  # said in words: "(default: the configuration's out_dir)"
            return text
        shown = f"{d:g}" if isinstance(d, float) else "%(default)s"  # 10, not 10.0
        return f"{text} (default: {shown})" if text else f"default: {shown}"


def _close(word: str, candidates: Iterable[object]) -> str | None:
    """The one of ``candidates`` (strings among them) closest to ``word``, if any is close."""
    words = [c for c in candidates if isinstance(c, str)]
    match = difflib.get_close_matches(word, words, n=1)
    return match[0] if match else None


# A value such as -0.5 or -3 is not an option (argparse's own rule, for parsers that have
# no option that looks like a negative number, as none of hrc's has).
_NEGATIVE_NUMBER = re.compile(r"^-\d+$|^-\d*\.\d+$")


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, saying "did you mean ...?" for a misspelt option, subcommand or
    choice (Python 3.11's argparse has no ``suggest_on_error``), with the suggestion drawn
    from the options and subcommands of the parser that failed (exit status 2, as
    argparse's own errors).

    Options are not abbreviated (``allow_abbrev=False``): ``--subject`` is an error that
    names ``--subjects``, not silently ``--subjects``, and no abbreviation in a script
    changes meaning when an option is added.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def add_subparsers(self, **kwargs: Any) -> Any:
        # Each subcommand checks its own arguments: argparse would leave the leftovers to
        # the top-level parser, which can only suggest from its own options.
        kwargs.setdefault("parser_class", _SubcommandParser)
        return super().add_subparsers(**kwargs)

    def parse_args(self, args: Any = None, namespace: Any = None) -> Any:
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            self._unrecognized(extras)
        return ns

    def _check_value(self, action: argparse.Action, value: Any) -> None:
        try:
            super()._check_value(action, value)
        except argparse.ArgumentError as e:
            match = _close(value, action.choices or ()) if isinstance(value, str) else None
            if match is None:
                raise
            raise argparse.ArgumentError(action, f"{e.message}; did you mean {match}?") from None

    def _unknown_options(self, args: list[str]) -> list[str]:
        """The arguments argparse would take for options this parser does not have."""
        unknown = []
        for a in args:
            if a == "--":
                break
            if len(a) < 2 or a[0] not in self.prefix_chars or " " in a:
                continue
            if _NEGATIVE_NUMBER.match(a):
                continue
            name = a.split("=", 1)[0] if a[1] in self.prefix_chars else a[:2]  # -qq, -n5
            if name not in self._option_string_actions:
                unknown.append(a)
        return unknown

    def _unrecognized(self, extras: list[str]) -> None:
        """Exits (status 2) naming ``extras`` and the options they may have meant."""
        options = [s for a in self._actions for s in a.option_strings]
        hints = []
        for a in extras:
            if len(a) > 1 and a[0] in self.prefix_chars and not _NEGATIVE_NUMBER.match(a):
                word = a.split("=", 1)[0]
                match = _close(word, options)
                if match is not None:
                    hints.append((word, match))
        message = f"unrecognized arguments: {' '.join(extras)}"
        if len(hints) == 1:
            message += f"; did you mean {hints[0][1]}?"
        elif hints:
            message += "; did you mean " + ", ".join(f"{m} for {w}" for w, m in hints) + "?"
        else:
            message += f"; see {self.prog} -h"
        self.error(message)


class _SubcommandParser(ArgumentParser):
    """A subcommand's parser (``hrc study``): its own misspelt options are its errors."""

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        args = list(sys.argv[1:] if args is None else args)
        help_asked = any(a in ("-h", "--help") for a in args)
        if not help_asked and not _is_group(self):
            # Before argparse parses: a misspelt option is the likelier fault than the
            # required option it reports first (--ot DIR: "--out is required").
            unknown = self._unknown_options(args)
            if unknown:
                self._unrecognized(unknown)
        ns, extras = super().parse_known_args(args, namespace)
        if extras:
            self._unrecognized(extras)
        return ns, extras


def subparsers(
    parser: argparse.ArgumentParser, name: str = "hrc"
) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    """(command line, parser) of ``parser`` and of every subcommand under it, depth first."""
    yield name, parser
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for n, p in a.choices.items():
                yield from subparsers(p, f"{name} {n}")


# One name per kind of value, for the options that do not name theirs: by name, else by type.
_METAVARS = {"out": "DIR", "model": "DIR", "config": "FILE", "lcm_url": "URL", "seed": "N"}
_TYPE_METAVARS: dict[Any, str] = {int: "N", float: "X"}


def _is_group(p: argparse.ArgumentParser) -> bool:
    return any(isinstance(a, argparse._SubParsersAction) for a in p._actions)


def _add_verbosity(p: argparse.ArgumentParser, default: object) -> None:
    p.add_argument("-v", "--verbose", action="count", default=default, help="debug messages too")
    p.add_argument(
        "-q",
        "--quiet",
        action="count",
        default=default,
        help="no progress bar, warnings and errors only (-qq: errors only)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="hrc", description=__doc__)
    parser.add_argument("--version", action="version", version=f"hrc {__version__}")
    _add_verbosity(parser, 0)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    # Each group of subcommands lives beside the code it drives and registers itself here.
    model.register(sub)  # fit, show, worklog
    cell.register(sub)  # demo, run, log, spy
    console.register(sub)  # feedback
    hub.register(sub)  # hub
    view_cli.register(sub)  # view
    bridges.register(sub)  # bridge openpose
    cognitive.register(sub)  # cognitive (paper 001 §V)
    truss.register(sub)  # truss (paper 001 §II–III)
    space_cli.register(sub)  # replan
    experiment_cli.register(sub)  # study
    # One style for every subcommand: defaults shown, positionals in capitals like the
    # options' metavars, -v / -q accepted after the subcommand too (hrc run -q ...).
    for _, p in subparsers(parser):
        p.formatter_class = HelpFormatter
        for a in p._actions:
            if a.metavar is not None or a.dest == argparse.SUPPRESS or a.choices:
                continue
            if not a.option_strings:
                a.metavar = a.dest.upper()
            elif a.nargs != 0:
                a.metavar = _METAVARS.get(a.dest) or _TYPE_METAVARS.get(a.type)
        if p is not parser and not _is_group(p):
            _add_verbosity(p, argparse.SUPPRESS)
    return parser


class _Formatter(logging.Formatter):
    """Progress as it is; warnings and errors, and debug lines, named as such."""

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        if record.levelno == logging.INFO:
            return text
        if record.levelno == logging.DEBUG:
            return f"debug: {record.name}: {text}"
        return f"{record.levelname.lower()}: {text}"


class _StderrHandler(logging.StreamHandler):
    """A handler on whatever ``sys.stderr`` is when a record comes (it may be replaced)."""

    @property
    def stream(self) -> Any:
        return sys.stderr

    @stream.setter
    def stream(self, value: object) -> None:
        pass


def setup_logging(verbose: int = 0, quiet: int = 0) -> int:
    """Send the hrc_cpp loggers to stderr at INFO, one step down per ``-v`` and up per
    ``-q``; returns the level. Replaces the handler an earlier call installed."""
    level = min(max(logging.INFO + 10 * (quiet - verbose), logging.DEBUG), logging.CRITICAL)
    log = logging.getLogger("hrc_cpp")
    for h in [h for h in log.handlers if getattr(h, "hrc_cli", False)]:
        log.removeHandler(h)
    handler = _StderrHandler()
    handler.hrc_cli = True  # type: ignore[attr-defined]
    handler.setFormatter(_Formatter())
    log.addHandler(handler)
    log.setLevel(level)
    return level


def main(argv: list[str] | None = None) -> int:
    """Run one ``hrc`` command. A failure is one line on stderr, ``hrc COMMAND: error:
    what (file, field) and what to do``, and exit status 1 (130 when interrupted)."""
    args = build_parser().parse_args(argv)
    setup_logging(args.verbose, args.quiet)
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
