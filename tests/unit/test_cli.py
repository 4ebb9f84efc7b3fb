"""The command line's parser (components/cli.py): every subcommand's ``--help`` names and explains each of its
arguments; the version; the common options before and after the command."""

from __future__ import annotations

import argparse
import contextlib
import io

import pytest

from opportune.components.cli import _parser, main


def commands() -> list[tuple[str, argparse.ArgumentParser]]:
    found: list[tuple[str, argparse.ArgumentParser]] = []

    def walk(parser: argparse.ArgumentParser, path: str) -> None:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, child in action.choices.items():
                    found.append((f"{path} {name}", child))
                    walk(child, f"{path} {name}")

    walk(_parser(), "opportune")
    return found


COMMANDS = commands()


def test_the_walk_finds_every_command():
    names = {name for name, _ in COMMANDS}
    for expected in ("opportune submit", "opportune observe", "opportune bench solve", "opportune list",
                     "opportune logs", "opportune replay", "opportune completion"):  # fmt: skip
        assert expected in names
    assert len(COMMANDS) >= 25


@pytest.mark.parametrize("name,parser", COMMANDS, ids=[n for n, _ in COMMANDS])
def test_help_names_and_explains_each_argument(name, parser):
    text = parser.format_help()
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        assert action.help and action.help != argparse.SUPPRESS, f"{name}: {action.dest} has no help"
        shown = action.option_strings or [action.metavar or action.dest]
        for label in shown:
            assert str(label) in text, f"{name} --help does not name {label}"
        if action.option_strings and action.default not in (None, False, [], argparse.SUPPRESS):
            said = parser._get_formatter()._get_help_string(action)  # what --help prints for it
            assert "default" in said, f"{name}: {action.option_strings[0]} does not say its default"


def test_a_command_of_commands_alone_prints_its_own_help():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["bench"])
    assert code == 2
    assert out.getvalue().startswith("usage: opportune bench") and "reschedule" in out.getvalue()


def test_version():
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and out.getvalue().startswith("opportune 0.")


def test_common_options_work_before_and_after_the_command(capsys):
    assert main(["-q", "list", "pools"]) == 0
    assert main(["list", "pools", "--log-level", "DEBUG"]) == 0
    assert "coffee" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["submit", "cancel", "status"])
def test_a_client_command_alone_has_the_same_arguments_and_help(command):
    from opportune.components.cli import _parser

    def help_of(parser):
        sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
        return sub.choices[command].format_help()

    assert help_of(_parser(only_clients=True)) == help_of(_parser())


@pytest.mark.parametrize(("flag", "value"), [("--gap", "7"), ("--time-limit", "-1"), ("--time-unit", "0")])
def test_a_solve_option_out_of_range_is_refused_naming_the_option(flag, value):
    """What the solve options refuse names the flag it came from, not the options' JSON path
    (checked before any solve: nothing else happens)."""
    from opportune.components.cli import _options
    from opportune.components.domain.pool import load_pool
    from opportune.components.errors import InputError
    from opportune.components.listing import pool_path as find_pool

    pool = load_pool(find_pool("coffee"))
    with pytest.raises(InputError) as exc:
        _options(pool, _parser().parse_args(["solve", "coffee", flag, value]))
    [error] = exc.value.errors
    assert (error.code, error.where) == ("invalid_option", flag) and "$." not in error.detail
