"""A misspelt option, subcommand or choice of ``hrc`` is an error (exit status 2, as
argparse's own) that names what was meant, drawn from the parser that failed."""

from __future__ import annotations

import pytest
from hrc_cpp.cli import main as cli


@pytest.fixture(autouse=True)
def _elsewhere(tmp_path, monkeypatch):
    # Nothing of a command that parses after all (an abbreviation) lands in the work tree.
    monkeypatch.chdir(tmp_path)


def _error(capsys, argv: list[str]) -> str:
    """The error line of parsing ``hrc ARGV`` (parsing only: a command line that parses
    runs nothing here), which must exit with argparse's status 2."""
    with pytest.raises(SystemExit) as e:
        cli.build_parser().parse_args(argv)
    assert e.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[0].startswith("usage: ")
    return lines[-1]


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        # The misspelling is reported before the required --out it hides.
        (["study", "--subject", "3"], "hrc study: error: unrecognized arguments: --subject"),
        (["study", "--subjets", "3", "--out", "o"], "hrc study: error: unrecognized arguments"),
        (["run", "--confg", "x.toml"], "hrc run: error: unrecognized arguments: --confg"),
        (["fit", "a.csv", "--bandwith-m", "0.02"], "hrc fit: error: unrecognized arguments"),
        (["log", "export", "f.lcmlog", "--formt", "csv"], "hrc log export: error:"),
        (["--verbos", "demo"], "hrc: error: unrecognized arguments: --verbos"),
    ],
)
def test_a_misspelt_option_names_the_option_meant(capsys, argv, line):
    meant = {
        "--subject": "--subjects",
        "--subjets": "--subjects",
        "--confg": "--config",
        "--bandwith-m": "--bandwidth-m",
        "--formt": "--format",
        "--verbos": "--verbose",
    }
    wrong = next(a for a in argv if a in meant)
    text = _error(capsys, argv)
    assert text.startswith(line)
    assert text.endswith(f"did you mean {meant[wrong]}?"), text


@pytest.mark.parametrize(
    ("argv", "prog", "meant"),
    [
        (["sutdy"], "hrc", "study"),
        (["rnu", "--config", "x.toml"], "hrc", "run"),
        (["log", "sumary", "f.lcmlog"], "hrc log", "summary"),
        (["bridge", "openpos", "d"], "hrc bridge", "openpose"),
    ],
)
def test_a_misspelt_command_names_the_command_meant(capsys, argv, prog, meant):
    text = _error(capsys, argv)
    assert text.startswith(f"{prog}: error: argument ")
    assert "invalid choice" in text and text.endswith(f"did you mean {meant}?"), text


def test_a_misspelt_choice_names_the_choice_meant(capsys):
    text = _error(capsys, ["log", "export", "f.lcmlog", "--format", "cvs"])
    assert text.startswith("hrc log export: error: argument --format: invalid choice: 'cvs'")
    assert text.endswith("did you mean csv?")
    text = _error(capsys, ["cognitive", "--state", "full", "reduse"])
    assert text.startswith("hrc cognitive: error: argument --state: invalid choice: 'reduse'")
    assert text.endswith("did you mean reduced?")


def test_options_are_not_abbreviated(capsys):
    # argparse would take --subj for --subjects: a typo passes, and a script's abbreviation
    # changes meaning when an option is added.
    text = _error(capsys, ["study", "--subj", "3", "--out", "o"])
    assert text == "hrc study: error: unrecognized arguments: --subj; did you mean --subjects?"


def test_several_misspellings_are_named_together(capsys):
    text = _error(capsys, ["study", "--subjets", "3", "--sed", "2", "--out", "o"])
    assert text.endswith("did you mean --subjects for --subjets, --seed for --sed?"), text


def test_without_a_close_match_the_error_says_where_to_look(capsys):
    text = _error(capsys, ["study", "--zzz", "--out", "o"])
    assert text == "hrc study: error: unrecognized arguments: --zzz; see hrc study -h"
    text = _error(capsys, ["log", "summary", "a.lcmlog", "b.lcmlog"])
    assert text.endswith("error: unrecognized arguments: b.lcmlog; see hrc log summary -h")


def test_right_arguments_still_parse():
    parser = cli.build_parser()
    args = parser.parse_args(["-q", "study", "--subjects", "3", "--out=o", "-vv"])
    assert (args.command, args.subjects, str(args.out), args.verbose) == ("study", 3, "o", 2)
    args = parser.parse_args(["log", "export", "f.lcmlog", "--format", "csv", "--out", "d"])
    assert (args.log_command, args.format) == ("export", "csv")
    # A negative number is a value, not a misspelt option.
    args = parser.parse_args(["study", "--out", "o", "--ask-margin", "-0.5"])
    assert args.ask_margin == -0.5
