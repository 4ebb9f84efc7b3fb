"""Peer configs (components/runtime/config.py): strict, nested ones too, saying where; a partial options table
overrides only what it names."""

from __future__ import annotations

import msgspec
import msgspec.inspect as mi
import pytest

from opportune.components.errors import InputError
from opportune.components.launcher.deployment import (
    CONFIG_TYPES,
    config_type,
    load_deployment,
    peer_config,
)
from opportune.components.navigation.peer import NavigationConfig
from opportune.components.runtime.config import PeerConfig, decode_config
from opportune.components.task.peer import TaskConfig
from tests.conftest import structs_in


def test_a_peer_config_is_strict_and_says_where():
    ok = decode_config(b'{"robot": "r", "name": "task", "options": {"gap": 0.1}}', TaskConfig)
    assert ok.options.gap == 0.1
    with pytest.raises(InputError) as exc:
        decode_config(b'{"robot": "r", "name": "task", "optoins": {}}', TaskConfig)
    assert "optoins" in str(exc.value)
    with pytest.raises(InputError) as exc:
        decode_config(b'{"robot": "r", "name": "t", "speed": -1}', PeerConfig)
    assert "$.speed" in str(exc.value)


def test_every_config_type_is_strict_nested_ones_too():
    for kind in [*CONFIG_TYPES, "layer"]:
        config = NavigationConfig if kind == "layer" else config_type(kind)
        for struct in structs_in(mi.type_info(config)):
            assert struct.forbid_unknown_fields, f"{config.__name__}: {struct.cls.__name__}"


def test_a_partial_options_table_overrides_only_what_it_names_and_an_unknown_option_is_refused(tmp_path):
    from opportune.components.errors import InputError

    base = 'robot = "r"\nrecord = false\n[[peers]]\nname = "task"\nkind = "task"\n'
    path = tmp_path / "d.toml"
    path.write_text(base + "config = { options = { time_limit_s = 5.0 } }\n")
    (task,) = load_deployment(path).file.peers

    options = peer_config(load_deployment(path), task, hub=0, speed=1).options  # type: ignore[attr-defined]
    assert (options.time_limit_s, options.gap) == (5.0, 0.05)  # the peer's gap kept, not the type's 0.0
    path.write_text(base + "config = { options = { time_limit = 2.0 } }\n")
    with pytest.raises(InputError) as err:
        load_deployment(path)
    (error,) = err.value.errors
    assert error.code == "invalid_field" and error.where.endswith("peers[0].config, options.time_limit"), error


@pytest.mark.parametrize("bad", [":", "/", "*", "$", "?", "#"])
@pytest.mark.parametrize("field", ["robot", "name"])
@pytest.mark.parametrize("kind", [PeerConfig, NavigationConfig, TaskConfig])
def test_a_robot_or_peer_name_that_cannot_be_in_a_key_is_refused_naming_field_value_and_character(kind, field, bad):
    """A peer started directly (``python -m opportune.components.<peer>.peer --config JSON``) took
    a ':' in its robot or name (a Name allows it): it then stopped in a ValueError traceback making
    its keys. Refused when the config is read, by the rule of every key (schemas/keys.py, chunk)."""
    value = f"r{bad}2"
    config = {"robot": "r", "name": "task", field: value}
    with pytest.raises(InputError) as exc:
        decode_config(msgspec.json.encode(config), kind)
    (error,) = exc.value.errors
    assert error.code == "invalid_field" and error.where.startswith(kind.__name__), error
    assert error.detail.startswith(f"{field}: ") and f"{value!r} is not a valid key chunk" in error.detail, error
    assert f"{bad!r} cannot be in a key" in error.detail, error


def test_a_peer_started_with_a_colon_in_its_robot_says_so_in_one_line(capsys):
    from opportune.components.navigation.peer import main

    config = {"robot": "office:2", "name": "navigation", "listen": ["tcp/127.0.0.1:0"], "epoch": 0}
    assert main(["--config", msgspec.json.encode(config).decode()]) == 2  # before any session opens
    err = capsys.readouterr().err
    assert err == ("navigation: NavigationConfig $: robot: robot 'office:2' is not a valid key chunk: ':' cannot be "
                   "in a key (letters, digits, _ . -) [invalid_field]\n"), err  # fmt: skip
