"""One help style for every subcommand: defaults in one form, metavars that name a kind of
value, and hand-written defaults replaced by the shared formatter."""

import argparse
import re

from hrc_cpp.cli import main as cli


def _options(parser):
    for name, p in cli.subparsers(parser):
        for a in p._actions:
            if not isinstance(a, argparse._SubParsersAction) and a.nargs != 0:
                yield name, p, a


def test_every_default_is_shown_once_in_one_form():
    parser = cli.build_parser()
    for name, p, a in _options(parser):
        if a.default in (None, "", argparse.SUPPRESS) or not a.option_strings:
            continue
        text = p._get_formatter()._expand_help(a)
        assert text.count("default") == 1, (name, a.option_strings, text)
        value = f"{a.default:g}" if isinstance(a.default, float) else str(a.default)
        if f"(default: {value})" not in text:  # else said in words, e.g. "(the default)"
            assert re.search(r"\(default: [a-z]|\(the default\)", text), (name, text)
        # no second, hand-written copy of the value: "(10)", "(default 30)"
        assert f"({value})" not in text.replace(f"(default: {value})", ""), text


def test_metavars_name_a_kind_of_value():
    parser = cli.build_parser()
    for name, _, a in _options(parser):
        if a.choices and a.metavar is None:
            continue
        shown = a.metavar or a.dest.upper()
        # N, X, S, DIR, FILE, URL, ADDRESS, FILE.png: not argparse's MAX_EPISODES
        assert "_" not in shown and len(shown) <= 10, (name, a.option_strings, shown)
        assert shown.split(".")[0].isupper(), (name, shown)


def test_formatter_replaces_a_hand_written_default():
    p = argparse.ArgumentParser(formatter_class=cli.HelpFormatter)
    p.add_argument("--fps", type=float, default=30.0, help="frame rate [Hz] (default 30)")
    p.add_argument("--n", type=int, default=10, help="count (10)")
    p.add_argument("--out", default="x", help="folder (default: the configuration's)")
    text = " ".join(p.format_help().split())
    assert "frame rate [Hz] (default: 30)" in text
    assert "count (default: 10)" in text
    assert "folder (default: the configuration's)" in text
    assert "(default 30)" not in text and "(10)" not in text
