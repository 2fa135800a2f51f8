"""docs/cli.md's "Options of every command" names every option and argument the parser has, and no other.

The parser (``cli._parser``) is the truth; a new option without its line in the reference, or a line left
after an option is gone, fails here.
"""

import argparse
import re

from suspension_preview.commands.cli import _parser

from helpers import ROOT

REFERENCE = (ROOT / "docs" / "cli.md").read_text()


def commands():
    """``{None: the top-level parser, name: each command's parser}``."""
    parser = _parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {None: parser, **sub.choices}


def documented(command, text=REFERENCE):
    """The first word of each row of the table under ``### suspension-preview COMMAND`` in ``text``."""
    title = "suspension-preview" + (f" {command}" if command else "")
    section = re.search(rf"^### {re.escape(title)}\n(.*?)(?=^#)", text, re.MULTILINE | re.DOTALL)
    assert section is not None, f"no section '### {title}' in docs/cli.md"
    rows = re.findall(r"^\| `([^` |]+)[^`]*` \|", section.group(1), re.MULTILINE)
    return set(rows)


def arguments(parser, top):
    """What the reference must name of ``parser``: its options (less --help, and --list-scenarios after a
    command, which the page says once) and its positional arguments, by their metavar."""
    names = set()
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.option_strings:
            if action.option_strings == ["--list-scenarios"] and not top:
                continue
            names.update(action.option_strings)
        else:
            names.add(action.metavar or action.dest)
    return names


def test_the_reference_names_every_option_of_every_command():
    for command, parser in commands().items():
        expected = arguments(parser, top=command is None)
        if command == "sweep":  # its positional argument is written as the file it names
            expected = expected - {"sweep"} | {"SWEEP.toml"}
        assert documented(command) == expected, command


def test_a_missing_option_is_found():
    """The reading of the table itself: a row whose option is not in backticks is not counted."""
    assert "--no-plots" in documented("sweep")
    assert "--no-plots" not in documented("sweep", REFERENCE.replace("| `--no-plots` |", "| no-plots |"))
