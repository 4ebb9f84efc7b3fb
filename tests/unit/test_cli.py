"""The command line's parser (components/cli.py): every subcommand's ``--help`` names and explains each of its
arguments; the version; the common options before and after the command."""

from __future__ import annotations

import argparse
import contextlib
import io

import pytest

from opportune.components.cli import _parser, main
from tests.conftest import ROOT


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


@pytest.mark.parametrize(
    "argv",
    [["up", "office", "--speed", "-5"], ["up", "office", "--speed", "0"], ["up", "office", "--port", "-3"],
     ["up", "office", "--port", "70000"], ["up", "office", "--robot", "bad/x"], ["demo", "--limit", "-1"],
     ["status", "--robot", "a:b"], ["observe", "--robot", "bad x"], ["replay", str(ROOT / "recordings" / "demo.mcap"), "--robot", "bad/x"],
     ["status", "--timeout", "-1"], ["submit", "GoTo", "--attempts", "0"], ["submit", "GoTo", "--wait", "-1"],
     ["observe", "--frames", "0"], ["observe", "--interval", "-1"], ["logs", "task", "--lines", "-3"],
     ["attach", "navigation", "--speed", "-3"], ["dashboard", "--speed", "0"], ["foxglove", "--listen", "nonsense"],
     ["foxglove", "--listen", "127.0.0.1:99999"], ["attach", "navigation", "--timeout", "-1"],
     ["dashboard", "--timeout", "0"], ["replay", str(ROOT / "recordings" / "demo.mcap"), "--speed", "0"]],
)  # fmt: skip
def test_a_launch_or_client_value_that_cannot_work_is_refused_by_the_parser(argv, capsys):
    """Exit 2 naming the option, before anything starts: a speed of 0 was taken as the file's, a
    negative one hung the launcher, a bad port failed the launch (exit 1), a robot name that cannot
    be a key's chunk ended every command in a traceback, and a negative demo limit ran the demo;
    a negative timeout or wait, no frames, no attempts or fewer than no lines meant nothing."""
    with pytest.raises(SystemExit) as exc:
        _parser(only_clients=argv[0] in ("submit", "cancel", "status")).parse_args(argv)
    assert exc.value.code == 2
    option = next(a for a in argv if a.startswith("--"))
    assert f"{option}: '" in capsys.readouterr().err  # argument --speed: '-5' ... (-n/--lines: '-3')


@pytest.mark.parametrize(
    ("argv", "said"),
    [(["router", "--listen", "tcp/127.0.0.1:99999"], "'tcp/127.0.0.1:99999': port '99999' is not 1 to 65535"),
     (["router", "--listen", "nonsense"], "'nonsense' is not a Zenoh endpoint: PROTOCOL/ADDRESS"),
     (["router", "--listen", "tcp/127.0.0.1"], "'tcp/127.0.0.1': give HOST:PORT after tcp/"),
     (["router", "--listen", "tcp/[::1]"], "'tcp/[::1]': give HOST:PORT after tcp/"),
     (["router", "--listen", "tcp/:7447"], "'tcp/:7447': give HOST:PORT after tcp/"),
     (["router", "--listen", "http/127.0.0.1:80"], "protocol 'http' is not one of tcp, udp, tls, quic, ws, unixsock-stream"),
     (["router", "--listen", "tcp/127.0.0.1:0"], "port '0' is not 1 to 65535"),
     (["router", "--listen", "unixsock-stream/"], "give the socket's path"),
     (["up", "office", "--host", "a", "--connect", "tcp/10.0.0.1:74470"], "port '74470' is not 1 to 65535"),
     (["status", "--connect", "tcp/10.0.0.1"], "give HOST:PORT"), (["submit", "GoTo", "--connect", "x"], "not a Zenoh endpoint"),
     (["observe", "--connect", "tcp/h:x"], "port 'x'"), (["attach", "navigation", "--connect", "udp/h:0"], "port '0'"),
     (["dashboard", "--connect", "nonsense"], "not a Zenoh endpoint"), (["foxglove", "--connect", "nonsense"], "not a Zenoh endpoint"),
     (["replay", str(ROOT / "recordings" / "demo.mcap"), "--connect", "tcp/h:99999"], "port '99999'"),
     (["replay", str(ROOT / "recordings" / "demo.mcap"), "--listen", "nonsense"], "not a Zenoh endpoint"),
     (["replay", str(ROOT / "recordings" / "demo.mcap"), "--listen", "tcp/127.0.0.1:70000"],
      "port '70000' is not 0 to 65535 (0 a free one)")],
)  # fmt: skip
def test_a_zenoh_endpoint_that_cannot_be_one_is_refused_by_the_parser_naming_the_option(argv, said, capsys):
    """``router --listen tcp/127.0.0.1:99999`` exited 1 as a port taken (Zenoh's "invalid port value"),
    ``--listen nonsense`` 2 with Zenoh's whole error and its Rust source places; a --connect like them
    failed in Zenoh, or (a client's) waited for a deployment it could never reach."""
    with pytest.raises(SystemExit) as exc:
        _parser(only_clients=argv[0] in ("submit", "cancel", "status")).parse_args(argv)
    assert exc.value.code == 2
    option = "--listen" if "--listen" in argv else "--connect"
    err = capsys.readouterr().err
    assert f"error: argument {option}: " in err and said in err, err


@pytest.mark.parametrize(
    "endpoint",
    ["tcp/127.0.0.1:7447", "tcp/[::1]:7447", "tcp/::1:7447", "tcp/localhost:7447", "tcp/0.0.0.0:65535",
     "tcp/127.0.0.1:7447#iface=lo", "tcp/127.0.0.1:7447?prio=1-7#iface=lo", "udp/224.0.0.224:7447#iface=lo",
     "tls/router.example:7447", "quic/10.0.0.1:7447", "ws/127.0.0.1:8000", "unixsock-stream//tmp/zenoh.sock",
     "tcp/[fe80::1%eth0]:7447"],
)  # fmt: skip
def test_a_zenoh_endpoint_of_every_form_zenoh_takes_passes_as_given(endpoint):
    """Zenoh's form, PROTOCOL/ADDRESS[?METADATA][#CONFIG]: the address ends at the first ? or #."""
    assert _parser().parse_args(["router", "--listen", endpoint]).listen == [endpoint]
    assert _parser(only_clients=True).parse_args(["status", "--connect", endpoint]).connect == [endpoint]


def test_replay_listens_on_a_free_port_when_given_port_0():
    """``replay --listen tcp/127.0.0.1:0`` (a test's, or anyone's without a port to spare) passes; a
    router's port 0 does not (above)."""
    recording = str(ROOT / "recordings" / "demo.mcap")
    assert _parser().parse_args(["replay", recording, "--listen", "tcp/127.0.0.1:0"]).listen == ["tcp/127.0.0.1:0"]


def test_list_maps_says_something_of_each_map(capsys):
    """A map file has no description (the map is a wire type): the list said the name alone."""
    assert main(["list", "maps"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("office"))
    assert "20 locations" in line and "edges" in line, line


def test_a_place_a_command_cannot_write_is_said_not_a_traceback(tmp_path, capsys):
    """``schema --out``, ``certs DIR``, ``plot -o`` into a folder that cannot be made: the file and why,
    exit 2; a chart's suffix no format has is refused naming -o, before anything is drawn."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    for argv in (["schema", "--out", str(blocker / "json")], ["certs", str(blocker / "creds")],
                 ["plot", str(ROOT / "recordings" / "demo.mcap"), "-o", str(blocker / "x.png")]):  # fmt: skip
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and str(blocker) in err and "Traceback" not in err, err
    out = tmp_path / "chart.txt"
    assert main(["plot", str(ROOT / "recordings" / "demo.mcap"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "error: -o:" in err and "png" in err and not out.exists(), err


def test_a_client_given_credentials_its_profile_does_not_read_warns_as_up_does(tmp_path, capsys, monkeypatch):
    """``opportune status --credentials DIR`` with the plain ``client`` profile: said, as ``up`` says it,
    then the client goes on (nothing listens here: unreachable, exit 3)."""
    import socket

    monkeypatch.setenv("OPPORTUNE_RUNTIME_DIR", str(tmp_path))
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    argv = ["status", "--connect", f"tcp/127.0.0.1:{port}", "--credentials", str(tmp_path), "--timeout", "0.2"]
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert f"warning: --credentials {tmp_path} is not used: Zenoh profile 'client'" in err, err
    assert "Traceback" not in err
